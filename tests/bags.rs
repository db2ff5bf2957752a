//! acro bag record / info: a bag of a live sim run and of known messages,
//! read back by independent readers (mcap-ros2-support from the bag's own
//! schemas, rosbags from its own ROS 2 definitions).

mod support;

use std::process::Command;
use std::time::Duration;
use support::*;

#[test]
fn recorded_bag_reads_back_in_mcap_and_rosbags_with_the_published_values() {
    let domain = 71;
    let dir = scratch_dir("bag_record");
    let bag = dir.join("run.mcap");
    let mut record = command_in_domain(acro(), domain);
    record.args(["bag", "record", "--all", "-o", bag.to_str().unwrap()]);
    let recorder = ChildGuard::spawn("acro bag record", record);
    let mut sim = command_in_domain(acro(), domain);
    sim.args(["sim", "--duration", "3"]);
    let sim = ChildGuard::spawn("acro sim", sim);
    std::thread::sleep(Duration::from_secs(2));
    let mut probe = command_in_domain(acro(), domain);
    probe.args(["topic", "pub", "/probe", "sensor_msgs/msg/JointState", "{header: {frame_id: 'höhe'}, name: [LF_HAA, RH_KFE], position: [0.25, -1.5], effort: [.inf]}"]);
    probe.args(["--rate", "20", "--times", "20", "--qos", "default", "--wait-for-subscriber", "10"]);
    run_ok("acro topic pub", probe, Duration::from_secs(30));
    let _ = sim.finish(Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(500));
    recorder.interrupt(); // Ctrl-C finishes the file
    let (ok, stdout, stderr) = recorder.finish(Duration::from_secs(20));
    assert!(ok, "recorder: {stdout}\n{stderr}");

    let mut info = Command::new(acro());
    info.arg("bag").arg("info").arg(&bag);
    let info = run_ok("acro bag info", info, Duration::from_secs(20));
    assert!(info.contains("Topic: /probe | Type: sensor_msgs/msg/JointState | Count: 20"), "{info}");
    assert!(info.contains("Compression:       zstd"), "{info}");

    let mut read = Command::new(python());
    read.arg(peer_script("bag_read.py")).arg(&bag).args(["--dump", "/probe"]);
    let out: serde_json::Value = serde_json::from_str(run_ok("bag_read.py", read, Duration::from_secs(120)).trim()).unwrap();
    assert_eq!(out["profile"], "ros2");
    for topic in ["/clock", "/joint_states", "/imu", "/odometry", "/foot_contacts", "/elevation_map", "/tf", "/probe"] {
        let channel = &out["channels"][topic];
        assert_eq!(channel["encoding"], "cdr", "{topic}: {channel}");
        assert_eq!(channel["schema_encoding"], "ros2msg", "{topic}");
        assert!(channel["metadata"]["offered_qos_profiles"].as_str().unwrap().contains("reliability"), "{topic}");
    }
    let probes = out["dumped"]["/probe"].as_array().unwrap();
    assert_eq!(probes.len(), 20);
    for m in probes {
        for decoded in [&m["mcap_ros2"], &m["rosbags"]] {
            assert_eq!(decoded["header"]["frame_id"], "höhe");
            assert_eq!(decoded["name"], serde_json::json!(["LF_HAA", "RH_KFE"]));
            assert_eq!(decoded["position"], serde_json::json!([0.25, -1.5]));
            assert_eq!(decoded["effort"], serde_json::json!(["inf"]));
        }
    }
    // Both readers agree on every message of a standard type, sim topics included.
    assert_eq!(out["mismatches"], serde_json::json!([]), "mcap-ros2-support and rosbags disagree");
    let compared: u64 = out["compared"].as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum();
    assert!(compared > 500, "{compared}");
    let states = out["counts"]["/joint_states"].as_u64().unwrap();
    assert!(states > 200, "{states} joint states in ~3 s at 200 Hz");
    assert!(out["counts"]["/elevation_map"].as_u64().unwrap() > 20);
}

#[test]
fn play_with_clock_publishes_the_bags_time_on_clock() {
    let domain = 88;
    let dir = scratch_dir("bag_play_clock");
    let bag_dir = dir.join("rosbags_bag");
    let mut write = Command::new(python());
    write.arg(peer_script("rosbags_write.py")).arg(&bag_dir).arg("40");
    run_ok("rosbags_write.py", write, Duration::from_secs(60));
    let mcap = std::fs::read_dir(&bag_dir).unwrap().filter_map(|e| e.ok()).map(|e| e.path()).find(|p| p.extension().is_some_and(|x| x == "mcap")).unwrap();
    let mut info = Command::new(acro());
    info.arg("bag").arg("info").arg(&mcap);
    let info = run_ok("acro bag info", info, Duration::from_secs(20));
    let field = |name: &str| -> f64 { info.lines().find(|l| l.starts_with(name)).unwrap().split_whitespace().nth(1).unwrap().parse().unwrap() };
    let (start, end) = (field("Start:"), field("End:"));
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async {
        let mut settings = acro_node::NodeSettings::new("clock_listener");
        settings.domain_id = Some(domain);
        let mut node = acro_node::AcroNode::new(settings).unwrap();
        let clock = node.subscribe::<acro_msgs::rosgraph_msgs::Clock>("/clock", acro_node::QosPreset::SensorData).unwrap();
        let _js = node.subscribe::<acro_msgs::sensor_msgs::JointState>("/joint_states", acro_node::QosPreset::Default).unwrap();
        let mut play = command_in_domain(acro(), domain);
        play.arg("bag").arg("play").arg(&mcap).args(["--clock", "--wait", "20"]);
        let player = ChildGuard::spawn("acro bag play --clock", play);
        let mut times = Vec::new();
        while times.len() < 20 {
            match tokio::time::timeout(Duration::from_secs(20), clock.recv()).await {
                Ok((c, _)) => times.push(c.clock.to_nanos() as f64 * 1e-9),
                Err(_) => break,
            }
        }
        let (ok, _, err) = player.finish(Duration::from_secs(30));
        assert!(ok, "{err}");
        assert!(times.len() >= 20, "{} /clock messages", times.len());
        assert!(times.windows(2).all(|w| w[1] >= w[0]), "the bag's clock runs forward: {times:?}");
        for t in &times {
            assert!(*t >= start - 1e-6 && *t <= end + 1e-6, "/clock {t} outside the bag's {start}..{end}");
        }
        drop(clock);
        node.close().await;
    });
}
