//! `acro view` against a real Foxglove client: `@foxglove/ws-protocol`
//! from npm, run under node (tests/foxglove_client/client.mjs). The client
//! connects, gets every channel with its schema, subscribes, and decodes
//! the CDR with `@foxglove/rosmsg2-serialization` from the schema the
//! server sent, as the Foxglove app does.

mod support;

use acro_msgs::sensor_msgs::JointState;
use std::collections::BTreeMap;
use std::net::{TcpListener, TcpStream};
use std::process::Command;
use std::time::{Duration, Instant};
use support::*;

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).expect("a free port").port()
}

fn wait_for_server(port: u16, viewer: &ChildGuard) {
    let deadline = Instant::now() + Duration::from_secs(60);
    while TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(Instant::now() < deadline, "{}: nothing listens on port {port}", viewer.name);
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn viewer(domain: u16, port: u16, seconds: u32) -> ChildGuard {
    let mut view = command_in_domain(acro(), domain);
    view.current_dir(repo_root()).args(["view", "--port", &port.to_string(), "--duration", &seconds.to_string()]);
    ChildGuard::spawn("acro view", view)
}

/// Runs the node client to its end, offering only the subprotocols in
/// `offered` (comma-separated), and returns its summary.
fn client_offering(offered: &str, port: u16, seconds: u32, wait_for: &[&str]) -> serde_json::Value {
    let dir = repo_root().join("tests/foxglove_client");
    assert!(dir.join("node_modules/@foxglove/ws-protocol").exists(), "the Foxglove client is not installed: run ./scripts/setup.sh (npm ci in {})", dir.display());
    let mut node = Command::new("node");
    node.current_dir(&dir).env("FOXGLOVE_SUBPROTOCOLS", offered).arg("client.mjs").arg(format!("ws://127.0.0.1:{port}")).arg(seconds.to_string()).args(wait_for);
    let stdout = run_ok("node client.mjs", node, Duration::from_secs(u64::from(seconds) + 30));
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("client summary: {e}\n{stdout}"));
    assert_eq!(summary["errors"], serde_json::json!([]), "the client could not read what it got: {summary:#}");
    summary
}

fn channels(summary: &serde_json::Value) -> BTreeMap<String, (String, String, String)> {
    summary["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (c["topic"].as_str().unwrap().to_string(), (c["encoding"].as_str().unwrap().into(), c["schemaName"].as_str().unwrap().into(), c["schemaEncoding"].as_str().unwrap().into())))
        .collect()
}

/// Both dialects at once, from one server: the Foxglove app's name
/// (`foxglove.sdk.v1`) and ws-protocol's (`foxglove.websocket.v1`, what
/// Lichtblick offers, which the SDK alone refuses with HTTP 400). Each
/// client offers only its own and gets it back, and the channels, the URDF
/// and the data.
#[test]
fn a_foxglove_client_gets_every_sim_topic_with_its_schema_and_decodes_it() {
    let domain = 161;
    let mut sim = command_in_domain(acro(), domain);
    sim.current_dir(repo_root()).args(["sim", "--mode", "realtime", "--course", "launch_configs/courses/barkour_adapted.toml"]);
    let sim = ChildGuard::spawn("acro sim", sim);
    // The sim is up first, so its latched URDF predates the client: it must come as a late joiner's.
    std::thread::sleep(Duration::from_secs(3));
    let port = free_port();
    let view = viewer(domain, port, 60);
    wait_for_server(port, &view);
    let wait_for = ["/joint_states:20", "/acro/scene:3", "/robot_description:1", "/elevation_map:2", "/foot_contacts:20"];
    let summaries: Vec<(&str, serde_json::Value)> = std::thread::scope(|scope| {
        let clients: Vec<_> = ["foxglove.sdk.v1", "foxglove.websocket.v1"].into_iter().map(|offered| (offered, scope.spawn(move || client_offering(offered, port, 30, &wait_for)))).collect();
        clients.into_iter().map(|(offered, c)| (offered, c.join().unwrap())).collect()
    });
    drop(view);
    drop(sim);
    for (offered, summary) in &summaries {
        assert_eq!(summary["protocol"], *offered, "the subprotocol the server picked for a client offering only {offered}");
        check_sim_summary(summary);
    }
}

fn check_sim_summary(summary: &serde_json::Value) {
    let channels = channels(summary);
    let expected = [
        ("/clock", "rosgraph_msgs/msg/Clock"),
        ("/joint_states", "sensor_msgs/msg/JointState"),
        ("/imu", "sensor_msgs/msg/Imu"),
        ("/odometry", "nav_msgs/msg/Odometry"),
        ("/foot_contacts", "acrobotics_msgs/msg/FootContacts"),
        ("/elevation_map", "grid_map_msgs/msg/GridMap"),
        ("/tf", "tf2_msgs/msg/TFMessage"),
        ("/robot_description", "std_msgs/msg/String"),
    ];
    for (topic, type_name) in expected {
        assert_eq!(channels.get(topic), Some(&("cdr".to_string(), type_name.to_string(), "ros2msg".to_string())), "{topic} in {channels:?}");
    }
    assert_eq!(channels.get("/acro/scene"), Some(&("protobuf".into(), "foxglove.SceneUpdate".into(), "protobuf".into())));
    let counts = &summary["counts"];
    for topic in ["/joint_states", "/foot_contacts"] {
        assert!(counts[topic].as_u64().unwrap_or(0) >= 20, "{topic}: {counts}");
    }
    assert!(counts["/acro/scene"].as_u64().unwrap_or(0) >= 3, "the terrain, and the map and contacts as they change: {counts}");
    // The terrain entity alone is many kilobytes: the course's primitives.
    assert!(summary["firstBytes"]["/acro/scene"].as_u64().unwrap() > 1000, "{summary}");
    let description = summary["description"].as_str().expect("the latched /robot_description reached a client that joined after it was sent");
    assert!(description.contains("<robot name=\"anymal_c\""), "{}", &description[..200.min(description.len())]);
    let states = summary["jointStates"].as_array().unwrap();
    let names: Vec<&str> = states[0]["name"].as_array().unwrap().iter().map(|n| n.as_str().unwrap()).collect();
    assert_eq!(names, acro_robot::JOINT_NAMES);
    for state in states {
        let position = state["position"].as_array().unwrap();
        assert_eq!(position.len(), 12);
        assert!(position.iter().all(|p| p.as_f64().is_some_and(f64::is_finite)), "{state}");
    }
}

#[test]
fn a_played_bag_reaches_the_client_with_the_values_it_recorded() {
    let domain = 162;
    let port = free_port();
    let view = viewer(domain, port, 90);
    wait_for_server(port, &view);
    // The client subscribes to each channel as acro view advertises it,
    // which is when the player's topics appear in discovery.
    let mut node = Command::new("node");
    let dir = repo_root().join("tests/foxglove_client");
    node.current_dir(&dir).args(["client.mjs", &format!("ws://127.0.0.1:{port}"), "40", "/joint_states:500"]);
    let client = ChildGuard::spawn("node client.mjs", node);
    std::thread::sleep(Duration::from_secs(1));
    let mut play = command_in_domain(acro(), domain);
    play.current_dir(repo_root()).args(["bag", "play", "bags/barkour_lockstep.mcap"]);
    run_ok("acro bag play", play, Duration::from_secs(120));
    let (ok, stdout, stderr) = client.finish(Duration::from_secs(60));
    drop(view);
    assert!(ok, "client failed\n{stdout}\n{stderr}");
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("client summary: {e}\n{stdout}"));
    assert_eq!(summary["errors"], serde_json::json!([]), "{summary:#}");
    assert_eq!(channels(&summary).get("/joint_states").map(|c| c.1.as_str()), Some("sensor_msgs/msg/JointState"));

    // Every decoded message equals the bag's message with the same stamp, bit for bit.
    let bag = bag_tools::bag_file::BagContents::read(&repo_root().join("bags/barkour_lockstep.mcap")).expect("the sample bag");
    let recorded: BTreeMap<(i32, u32), Vec<f64>> = bag
        .messages
        .iter()
        .filter(|m| bag.topic(m) == "/joint_states")
        .map(|m| {
            let state: JointState = acro_msgs::decode(&m.data).expect("recorded joint states decode");
            ((state.header.stamp.sec, state.header.stamp.nanosec), state.position)
        })
        .collect();
    let received = summary["jointStates"].as_array().unwrap();
    assert!(received.len() >= 500, "{} joint states reached the client", received.len());
    for state in received {
        let stamp = (state["stamp"][0].as_i64().unwrap() as i32, state["stamp"][1].as_u64().unwrap() as u32);
        let position: Vec<f64> = state["position"].as_array().unwrap().iter().map(|p| p.as_f64().unwrap()).collect();
        assert_eq!(recorded.get(&stamp), Some(&position), "stamp {stamp:?}");
    }
}

#[test]
fn the_foxglove_layout_shows_topics_that_acro_view_serves() {
    let text = std::fs::read_to_string(repo_root().join("launch_configs/foxglove_layout.json")).expect("the layout file");
    let layout: serde_json::Value = serde_json::from_str(&text).expect("the layout is JSON");
    let panels = layout["configById"].as_object().expect("panels");
    assert!(panels.keys().any(|k| k.starts_with("3D!")) && panels.keys().any(|k| k.starts_with("Plot!")), "a 3D view and joint plots: {:?}", panels.keys());
    let three_d = panels.iter().find(|(k, _)| k.starts_with("3D!")).unwrap().1;
    assert_eq!(three_d["layers"]["robot"]["topic"], "/robot_description", "the robot from the URDF topic");
    assert_eq!(three_d["topics"]["/acro/scene"]["visible"], true);
    let readme = std::fs::read_to_string(repo_root().join("README.md")).unwrap();
    // Each topic a panel reads is one the stack publishes (the README's topic table) or the scene.
    let mut topics: Vec<String> = Vec::new();
    for panel in panels.values() {
        for path in panel["paths"].as_array().into_iter().flatten() {
            topics.push(path["value"].as_str().unwrap().split('.').next().unwrap().to_string());
        }
        if let Some(path) = panel["topicPath"].as_str() {
            topics.push(path.to_string());
        }
    }
    assert!(topics.iter().any(|t| t == "/course/score"), "the course score: {topics:?}");
    for topic in topics {
        assert!(readme.contains(&format!("| `{topic}` |")), "{topic} is in no topic table of the README");
    }
}

/// Foxglove's own parser (`@foxglove/rosmsg`, what the app uses for bags
/// and WebSocket channels) reads every `ros2msg` schema we write, and every
/// schema in the sample bag, and builds a CDR reader from each.
#[test]
fn foxglove_parses_every_schema_we_write_and_the_sample_bags() {
    let mut schemas = serde_json::Map::new();
    for def in acro_msgs::registry::all() {
        schemas.insert(def.ros_name(), def.ros2msg_schema().into());
    }
    let bag = bag_tools::bag_file::BagContents::read(&repo_root().join("bags/barkour_lockstep.mcap")).expect("the sample bag");
    for channel in bag.channels.values() {
        assert_eq!(channel.schema_encoding, "ros2msg", "{}", channel.topic);
        schemas.insert(format!("bag {}", channel.topic), String::from_utf8(channel.schema_data.clone()).unwrap().into());
    }
    let dir = repo_root().join("tests/foxglove_client");
    let mut node = std::process::Command::new("node");
    node.current_dir(&dir).arg("parse_schemas.mjs").stdin(std::process::Stdio::piped()).stdout(std::process::Stdio::piped());
    let mut child = node.spawn().expect("node (run ./scripts/setup.sh)");
    use std::io::Write;
    child.stdin.take().unwrap().write_all(serde_json::Value::Object(schemas.clone()).to_string().as_bytes()).unwrap();
    let output = child.wait_with_output().unwrap();
    let result: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&output.stdout)));
    assert_eq!(result["errors"], serde_json::json!({}), "schemas Foxglove cannot read");
    assert_eq!(result["parsed"].as_array().unwrap().len(), schemas.len());
    assert!(schemas.len() > 20, "{} schemas", schemas.len());
}
