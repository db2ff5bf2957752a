//! A bag written by rosbag2 itself (tests/fixtures/rosbag2): `acro bag info`
//! reads it as `ros2 bag info` does, and `acro bag play` plays both of its
//! topics to a Cyclone DDS peer, one of them of a type we do not register.

mod support;

use std::time::Duration;
use support::*;

fn talker() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/rosbag2/talker.mcap")
}

#[test]
fn info_reads_a_rosbag2_bag() {
    let mut info = std::process::Command::new(acro());
    info.args(["bag", "info"]).arg(talker());
    let out = run_ok("acro bag info", info, Duration::from_secs(30));
    for expected in [
        "Duration:          4.531s",
        "Messages:          20",
        "Compression:       zstd",
        "Topic: /topic | Type: std_msgs/msg/String | Count: 10",
        "Topic: /rosout | Type: rcl_interfaces/msg/Log | Count: 10",
        "Topic: /parameter_events | Type: rcl_interfaces/msg/ParameterEvent | Count: 0",
    ] {
        assert!(out.contains(expected), "{expected:?} missing:\n{out}");
    }
}

#[test]
fn a_rosbag2_bag_plays_to_cyclone_with_its_values_and_spacing() {
    let domain = 101;
    let arrivals = |topic: &str, type_name: &str| {
        let mut receive = command_in_domain(python(), domain);
        receive.arg(peer_script("cyclone_peer.py")).args(["arrivals", "--topic", topic, "--type", type_name, "--count", "10", "--timeout", "40"]);
        ChildGuard::spawn("cyclone arrivals", receive)
    };
    let strings = arrivals("/topic", "String");
    let logs = arrivals("/rosout", "Log");
    let mut play = command_in_domain(acro(), domain);
    play.args(["bag", "play"]).arg(talker()).args(["--wait", "20"]);
    let played = run_ok("acro bag play", play, Duration::from_secs(60));
    let received = |peer: ChildGuard| -> Vec<serde_json::Value> {
        let (ok, out, err) = peer.finish(Duration::from_secs(40));
        assert!(ok, "{err}");
        serde_json::from_str(out.trim()).unwrap()
    };
    let strings = received(strings);
    let logs = received(logs);
    assert_eq!(strings.len(), 10, "{strings:?}\n{played}");
    assert_eq!(logs.len(), 10, "{logs:?}\n{played}");
    for k in 0..10 {
        assert_eq!(strings[k]["value"]["data"], format!("Hello, world! {k}"));
        // rcl_interfaces/Log went out as the bag's bytes: Cyclone decodes them.
        assert_eq!(logs[k]["value"]["msg"], format!("Publishing: 'Hello, world! {k}'"));
        assert_eq!(logs[k]["value"]["name"], "minimal_publisher");
        assert_eq!(logs[k]["value"]["level"], 20);
    }
    assert_eq!(logs[0]["value"]["stamp"], serde_json::json!({"sec": 1585866235, "nanosec": 112130688}));
    // Recorded about 500 ms apart (the talker's timer); the played spacing
    // follows the recording (log times from the bag, read by rosbags' mcap reader).
    let recorded_ms = [500.366, 500.057, 500.052, 500.060, 500.099, 499.732, 500.210, 499.962, 530.360];
    let played_ms: Vec<f64> = strings.windows(2).map(|w| (w[1]["t"].as_f64().unwrap() - w[0]["t"].as_f64().unwrap()) * 1e3).collect();
    let mut errors: Vec<f64> = played_ms.iter().zip(recorded_ms).map(|(p, r)| (p - r).abs()).collect();
    errors.sort_by(f64::total_cmp);
    assert!(errors[errors.len() / 2] < 2.0, "median spacing error {} ms: played {played_ms:?}", errors[errors.len() / 2]);
}
