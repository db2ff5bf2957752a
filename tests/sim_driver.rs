//! The sim driver process seen from outside: its topics at their rates by
//! a Cyclone DDS peer, lock-step advance, and the elevation map decoded
//! independently in Python.

mod support;

use acro_msgs::sensor_msgs::JointState;
use acro_node::{AcroNode, NodeSettings, QosPreset};
use std::time::Duration;
use support::*;

fn cyclone(args: &[&str], domain: u16) -> std::process::Command {
    let mut command = command_in_domain(python(), domain);
    command.arg(peer_script("cyclone_peer.py")).args(args);
    command
}

fn sim(domain: u16, args: &[&str]) -> ChildGuard {
    let mut command = command_in_domain(acro(), domain);
    command.arg("sim").args(args);
    ChildGuard::spawn("acro sim", command)
}

#[test]
fn sim_publishes_every_topic_at_its_rate_to_cyclone() {
    let domain = 51;
    let _sim = sim(domain, &["--duration", "60"]);
    let topics = ["/clock:Clock", "/joint_states:JointState", "/imu:Imu", "/odometry:Odometry", "/foot_contacts:FootContacts", "/elevation_map:GridMap", "/tf:TFMessage"];
    let mut args = vec!["rates", "--duration", "4", "--timeout", "40"];
    args.extend(topics);
    let out = run_ok("cyclone rates", cyclone(&args, domain), Duration::from_secs(60));
    let result: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let rate = |t: &str| result[t]["rate"].as_f64().unwrap();
    let clock = rate("/clock");
    // Nominal 200 Hz; the sim runs in real time unless this 2-core machine is starved.
    assert!(clock > 120.0, "/clock at {clock} Hz: {result}");
    for (topic, per_clock) in [("/joint_states", 1.0), ("/imu", 1.0), ("/odometry", 1.0), ("/foot_contacts", 1.0), ("/tf", 0.25), ("/elevation_map", 0.1)] {
        let ratio = rate(topic) / clock;
        assert!((ratio - per_clock).abs() < 0.1 * per_clock + 0.01, "{topic}: {} Hz vs /clock {clock} Hz", rate(topic));
    }
    let last = |t: &str| &result[t]["last"];
    let names: Vec<&str> = last("/joint_states")["name"].as_array().unwrap().iter().map(|n| n.as_str().unwrap()).collect();
    assert_eq!(names, acro_robot::JOINT_NAMES);
    assert_eq!(last("/odometry")["header"]["frame_id"], "odom");
    assert_eq!(last("/odometry")["child_frame_id"], "base");
    assert_eq!(last("/tf")["transforms"][0]["child_frame_id"], "base");
    // The full tree, as robot_state_publisher gives it: odom -> base, then
    // every link from its parent, each parent already in the tree.
    let mut frames = vec!["odom".to_string()];
    for t in last("/tf")["transforms"].as_array().unwrap() {
        let parent = t["header"]["frame_id"].as_str().unwrap();
        assert!(frames.iter().any(|f| f == parent), "/tf: {parent} comes before its own parent: {}", last("/tf"));
        frames.push(t["child_frame_id"].as_str().unwrap().to_string());
    }
    let mut links: Vec<String> = acro_robot::RobotModel::anymal_c().urdf.links.iter().map(|l| l.name.clone()).collect();
    links.push("odom".into());
    links.sort();
    frames.sort();
    assert_eq!(frames, links, "/tf names every link of the URDF once");
    assert_eq!(last("/elevation_map")["layers"][0], "elevation");
    let feet: Vec<&str> = last("/foot_contacts")["names"].as_array().unwrap().iter().map(|n| n.as_str().unwrap()).collect();
    assert_eq!(feet, acro_robot::FOOT_NAMES);
    // Standing still: the accelerometer reads gravity, up.
    let az = last("/imu")["linear_acceleration"]["z"].as_f64().unwrap();
    assert!((az - 9.81).abs() < 0.5, "imu z {az}");
    let z = last("/odometry")["pose"]["pose"]["position"]["z"].as_f64().unwrap();
    assert!((0.45..0.65).contains(&z), "base height {z}");
}

#[test]
fn lockstep_advances_exactly_one_control_period_per_target() {
    lockstep_and_reset(52, "rapier");
}

/// The same lock-step and /sim/reset contract with the sim on MuJoCo.
#[test]
fn lockstep_advances_exactly_one_control_period_per_target_on_mujoco() {
    lockstep_and_reset(139, "mujoco");
}

fn lockstep_and_reset(domain: u16, engine: &str) {
    let _sim = sim(domain, &["--mode", "lockstep", "--engine", engine]);
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async {
        let mut settings = NodeSettings::new("lockstep_driver");
        settings.domain_id = Some(domain);
        let mut node = AcroNode::new(settings).unwrap();
        let states = node.subscribe::<JointState>("/joint_states", QosPreset::SensorData).unwrap();
        let targets = node.publisher::<JointState>("/joint_targets", QosPreset::Command).unwrap();
        // Before any target the sim repeats its initial state (stamp 0).
        let (first, _) = tokio::time::timeout(Duration::from_secs(20), states.recv()).await.expect("initial state");
        assert_eq!(first.header.stamp.to_nanos(), 0);
        tokio::time::sleep(Duration::from_millis(300)).await;
        while states.try_recv().is_some() {}
        let mut last_stamp = 0i64;
        for k in 1..=10i64 {
            let target = JointState { name: acro_robot::JOINT_NAMES.map(String::from).to_vec(), position: acro_robot::DEFAULT_JOINT_POSITIONS.to_vec(), ..Default::default() };
            targets.publish(target);
            let mut stamps = Vec::new();
            while stamps.last().is_none_or(|s| *s < k * 20_000_000) {
                let (state, _) = tokio::time::timeout(Duration::from_secs(5), states.recv()).await.unwrap_or_else(|_| panic!("no state after target {k}: {stamps:?}"));
                stamps.push(state.header.stamp.to_nanos());
            }
            // Exactly four physics steps of 5 ms, then the sim waits again.
            let expected: Vec<i64> = (1..=4).map(|i| last_stamp + i * 5_000_000).collect();
            assert_eq!(stamps, expected, "after target {k}");
            last_stamp = *stamps.last().unwrap();
            tokio::time::sleep(Duration::from_millis(100)).await;
            // Nothing more until the next target (a re-announce repeats the same stamp).
            while let Some((state, _)) = states.try_recv() {
                assert_eq!(state.header.stamp.to_nanos(), last_stamp, "sim advanced without a target");
            }
        }
        // A reset puts the robot back at the start with sim time zero.
        let reset = node.publisher::<acro_msgs::std_msgs::StringMsg>("/sim/reset", QosPreset::Command).unwrap();
        tokio::time::sleep(Duration::from_millis(300)).await;
        reset.publish(acro_msgs::std_msgs::StringMsg { data: "7".into() });
        let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
        loop {
            let (state, _) = tokio::time::timeout_at(deadline, states.recv()).await.expect("a state after the reset");
            if state.header.stamp.to_nanos() == 0 {
                break;
            }
        }
        drop((states, targets, reset));
        node.close().await;
    });
}

/// Realtime mode's reset: the DDS side builds the new world, the stepping
/// thread swaps it in. Sim time starts again at zero, and the stepping and
/// publishing go on, the robot standing at the new start.
#[test]
fn a_reset_in_realtime_mode_restarts_the_clock_and_the_stepping_goes_on() {
    use acro_msgs::nav_msgs::Odometry;
    let domain = 171;
    let _sim = sim(domain, &["--duration", "60"]);
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async {
        let mut settings = NodeSettings::new("realtime_reset");
        settings.domain_id = Some(domain);
        let mut node = AcroNode::new(settings).unwrap();
        let odometry = node.subscribe::<Odometry>("/odometry", QosPreset::SensorData).unwrap();
        let reset = node.publisher::<acro_msgs::std_msgs::StringMsg>("/sim/reset", QosPreset::Command).unwrap();
        let next = async || tokio::time::timeout(Duration::from_secs(20), odometry.recv()).await.expect("odometry").0;
        let seconds = |o: &Odometry| o.header.stamp.to_nanos() as f64 * 1e-9;
        let mut before = next().await;
        while seconds(&before) < 1.0 {
            before = next().await;
        }
        reset.publish(acro_msgs::std_msgs::StringMsg { data: "9".into() });
        let mut after = next().await;
        let deadline = std::time::Instant::now() + Duration::from_secs(10);
        while seconds(&after) >= seconds(&before) {
            assert!(std::time::Instant::now() < deadline, "no restart: still at {} s", seconds(&after));
            before = after;
            after = next().await;
        }
        assert!(seconds(&after) < 0.2, "the reset world starts at zero: {} s", seconds(&after));
        while seconds(&after) < 1.0 {
            after = next().await;
        }
        let z = after.pose.pose.position.z;
        assert!((0.45..0.65).contains(&z), "standing after the reset: base at {z} m");
        drop((odometry, reset));
        node.close().await;
    });
}

#[test]
fn elevation_map_decodes_in_python_to_the_terrain_heights() {
    use acro_terrain::lanes::{Category, build_lane};
    let domain = 53;
    let dir = scratch_dir("sim_grid_map");
    let config = dir.join("sim.toml");
    std::fs::write(&config, "seed = 4\nmode = 'lockstep'\n[terrain]\ncategory = 'steps'\nlevel = 10\n[elevation_map]\nlength = 5.0\nresolution = 0.05\n").unwrap();
    let lane = build_lane(Category::Steps, 10, 4);
    let h = |x: f64, y: f64| lane.terrain.height_at(x, y);
    let mut points = Vec::new();
    for i in 0..90 {
        for j in 0..48 {
            let (x, y) = (-1.5 + i as f64 * 0.05 + 0.013, -2.35 + j as f64 * 0.1);
            let near_edge = [(0.06, 0.0), (-0.06, 0.0), (0.0, 0.06), (0.0, -0.06)].iter().any(|(dx, dy)| h(x + dx, y + dy) != h(x, y));
            if !near_edge {
                points.push(format!("- [{x}, {y}, {}]", h(x, y)));
            }
        }
    }
    assert!(points.iter().any(|p| !p.ends_with(", 0]")), "the map must cover a step");
    let points_file = dir.join("points.yaml");
    std::fs::write(&points_file, points.join("\n")).unwrap();
    let _sim = sim(domain, &["--config", config.to_str().unwrap()]);
    let out = run_ok("cyclone grid-check", cyclone(&["grid-check", "--points-file", points_file.to_str().unwrap()], domain), Duration::from_secs(45));
    let result: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(result["rows"], 100, "{result}");
    assert_eq!(result["frame_id"], "odom");
    assert!(result["compared"].as_u64().unwrap() > 2000, "{result}");
    assert_eq!(result["bad_count"], 0, "{result}");
}

/// `/robot_description` is latched, as robot_state_publisher offers it: a
/// Cyclone DDS reader that joins seconds after the sim started still gets
/// the URDF, whole, once.
#[test]
fn a_late_joining_cyclone_reader_gets_the_robot_description() {
    let domain = 94;
    let _sim = sim(domain, &[]);
    std::thread::sleep(Duration::from_secs(4));
    let dir = scratch_dir("robot_description");
    let expect = dir.join("expect.yaml");
    let mut doc = serde_yaml_ng::Mapping::new();
    doc.insert("data".into(), acro_robot::ANYMAL_C_URDF.into());
    std::fs::write(&expect, serde_yaml_ng::to_string(&doc).unwrap()).unwrap();
    let out = run_ok(
        "cyclone receive /robot_description",
        cyclone(&["receive", "--topic", "/robot_description", "--type", "String", "--expect-file", expect.to_str().unwrap(), "--count", "1", "--timeout", "30", "--transient"], domain),
        Duration::from_secs(45),
    );
    let result: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap();
    assert_eq!(result["received"], 1, "{out}");
    assert_eq!(result["extra"], 0, "{out}");
    assert_eq!(result["mismatches"].as_array().unwrap().len(), 0, "{out}");
}

/// What RViz or Foxglove would draw agrees with the physics: a late-joined
/// Cyclone DDS peer takes the URDF from `/robot_description`, chains `/tf`
/// to each foot sphere, and finds its bottom within 1 mm of the sim's
/// contact point (`/foot_contacts/points`) at the same stamp, on both engines.
#[test]
fn feet_from_the_urdf_and_tf_sit_on_the_sims_contact_points_to_1_mm() {
    for (domain, engine) in [(163, "rapier"), (164, "mujoco")] {
        let _sim = sim(domain, &["--engine", engine]);
        // Joined after the URDF was latched.
        std::thread::sleep(Duration::from_secs(3));
        let out = run_ok("cyclone feet", cyclone(&["feet", "--count", "100", "--timeout", "40"], domain), Duration::from_secs(60));
        let result: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap();
        assert!(result["description_bytes"].as_u64().unwrap() > 10_000, "{engine}: {result}");
        assert_eq!(result["matched"], 100, "{engine}: {result}");
        let error = result["max_error_m"].as_f64().unwrap();
        assert!(error < 1e-3, "{engine}: a foot from /tf is {:.2} mm from its contact point", error * 1e3);
        println!("{engine}: worst foot error {:.3} mm over 100 stamps", error * 1e3);
    }
}
