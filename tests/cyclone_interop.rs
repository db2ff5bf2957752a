//! Interop between our processes and Cyclone DDS (an independent ROS 2 DDS
//! implementation, PyPI `cyclonedds`), each test on its own ROS_DOMAIN_ID.

mod support;

use serde_yaml_ng::Value;
use std::time::Duration;
use support::*;

fn cyclone(args: &[&str], domain: u16) -> std::process::Command {
    let mut command = command_in_domain(python(), domain);
    command.arg(peer_script("cyclone_peer.py")).args(args);
    command
}

fn json_field<'a>(json: &'a serde_json::Value, key: &str) -> &'a serde_json::Value {
    json.get(key).unwrap_or_else(|| panic!("no '{key}' in {json}"))
}

/// Our publisher → Cyclone subscriber: every message arrives, every field intact.
fn stream_to_cyclone(domain: u16, topic: &str, ros_type: &str, idl_type: &str, values: &str, rate: u32, seconds: u32) {
    let dir = scratch_dir(&format!("stream_{domain}"));
    let values_file = dir.join("values.yaml");
    std::fs::write(&values_file, values).unwrap();
    let count = rate * seconds;
    let receiver = ChildGuard::spawn(
        "cyclone receive",
        cyclone(&["receive", "--topic", topic, "--type", idl_type, "--expect-file", values_file.to_str().unwrap(), "--count", &count.to_string(), "--timeout", "40"], domain),
    );
    let mut publisher = command_in_domain(acro(), domain);
    publisher.args(["topic", "pub", topic, ros_type, values, "--rate", &rate.to_string(), "--times", &count.to_string()]);
    publisher.args(["--stamp", "--qos", "default", "--wait-for-subscriber", "20"]);
    let publisher = ChildGuard::spawn("acro topic pub", publisher);
    let (ok, out, err) = receiver.finish(Duration::from_secs(60));
    let (pub_ok, _, pub_err) = publisher.finish(Duration::from_secs(30));
    assert!(ok, "cyclone receiver failed: {out}\n{err}");
    assert!(pub_ok, "acro topic pub failed: {pub_err}");
    let summary: serde_json::Value = serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert_eq!(json_field(&summary, "received").as_u64(), Some(count as u64), "{summary}");
    assert_eq!(json_field(&summary, "extra").as_u64(), Some(0), "{summary}");
    assert_eq!(json_field(&summary, "mismatches").as_array().map(|m| m.len()), Some(0), "{summary}");
    assert_eq!(json_field(&summary, "stamps_increasing").as_bool(), Some(true), "{summary}");
}

#[test]
fn cyclone_receives_200hz_joint_states_for_5s_without_loss() {
    let values = "{header: {frame_id: base}, \
        name: [LF_HAA, LF_HFE, LF_KFE, RF_HAA, RF_HFE, RF_KFE, LH_HAA, LH_HFE, LH_KFE, RH_HAA, RH_HFE, RH_KFE], \
        position: [0.0, 0.4, -0.8, 0.0, 0.4, -0.8, 0.0, -0.4, 0.8, 0.0, -0.4, 0.8], \
        velocity: [0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7, -0.8, 0.9, -1.0, 1.1, -1.2], \
        effort: [1.5, 2.5, .nan, .inf, -.inf, 0.0, -0.0, 1.0e-300, 80.0, -80.0, 3.25, 4.0]}";
    stream_to_cyclone(31, "/joint_states", "sensor_msgs/msg/JointState", "JointState", values, 200, 5);
}

#[test]
fn cyclone_receives_a_grid_map_stream_for_5s_without_loss() {
    // 2.5 m x 2.5 m at 4 cm: 63 x 63 cells, column-major with column_index
    // first (grid_map_ros), a step at x = 0.3 m and unknown (NaN) cells.
    let cells = 63usize;
    let mut data = Vec::with_capacity(cells * cells);
    for column in 0..cells {
        for row in 0..cells {
            let height = if row < 20 { 0.2 } else { 0.0 } + column as f64 * 0.001;
            data.push(if (row + column) % 17 == 0 { ".nan".to_string() } else { format!("{height}") });
        }
    }
    let values = format!(
        "{{header: {{frame_id: odom}}, info: {{resolution: 0.04, length_x: 2.52, length_y: 2.52, \
         pose: {{position: {{x: 1.0, y: -0.5, z: 0.0}}, orientation: {{w: 1.0}}}}}}, \
         layers: [elevation], basic_layers: [elevation], \
         data: [{{layout: {{dim: [{{label: column_index, size: {cells}, stride: {}}}, {{label: row_index, size: {cells}, stride: {cells}}}], data_offset: 0}}, \
         data: [{}]}}], outer_start_index: 3, inner_start_index: 5}}",
        cells * cells,
        data.join(", ")
    );
    stream_to_cyclone(32, "/elevation_map", "grid_map_msgs/msg/GridMap", "GridMap", &values, 20, 5);
}

/// Cyclone publisher → our subscriber (`acro topic echo`): same values.
fn cyclone_to_echo(domain: u16, topic: &str, idl_type: &str, values: &str) -> Vec<Value> {
    let dir = scratch_dir(&format!("echo_{domain}"));
    let values_file = dir.join("values.yaml");
    std::fs::write(&values_file, values).unwrap();
    let mut echo = command_in_domain(acro(), domain);
    echo.args(["topic", "echo", topic, "--count", "5", "--wait", "30"]);
    let echo = ChildGuard::spawn("acro topic echo", echo);
    let publisher = ChildGuard::spawn(
        "cyclone publish",
        cyclone(&["publish", "--topic", topic, "--type", idl_type, "--values-file", values_file.to_str().unwrap(), "--count", "40", "--rate", "20", "--timeout", "30"], domain),
    );
    let (ok, out, err) = echo.finish(Duration::from_secs(45));
    drop(publisher);
    assert!(ok, "acro topic echo failed: {err}\n{out}");
    let docs: Vec<Value> = out.split("---\n").filter(|d| !d.trim().is_empty()).map(|d| serde_yaml_ng::from_str(d).unwrap()).collect();
    assert_eq!(docs.len(), 5, "{out}");
    docs
}

#[test]
fn our_echo_shows_joint_states_published_by_cyclone() {
    let values = "{header: {frame_id: 'höhe/base'}, name: [LF_HAA, RH_KFE], position: [0.25, -1.5], velocity: [], effort: [12.0, -7.5]}";
    let docs = cyclone_to_echo(33, "/joint_states", "JointState", values);
    let expected: Value = serde_yaml_ng::from_str(values).unwrap();
    let mut stamps = Vec::new();
    for doc in &docs {
        for field in ["name", "position", "velocity", "effort"] {
            assert_eq!(doc[field], expected[field], "{field} in {doc:?}");
        }
        assert_eq!(doc["header"]["frame_id"], expected["header"]["frame_id"]);
        stamps.push(doc["header"]["stamp"]["sec"].as_i64().unwrap());
    }
    assert!(stamps.windows(2).all(|w| w[1] > w[0]), "stamps {stamps:?}");
}

#[test]
fn our_echo_shows_twists_published_by_cyclone() {
    let values = "{linear: {x: 0.6, y: -0.125, z: 0.0}, angular: {x: 0.0, y: 0.0, z: 0.25}}";
    let docs = cyclone_to_echo(34, "/cmd_vel", "Twist", values);
    let expected: Value = serde_yaml_ng::from_str(values).unwrap();
    for doc in &docs {
        assert_eq!(doc, &expected);
    }
}

#[test]
fn cyclone_sees_our_node_name_and_namespace_in_ros_discovery_info() {
    let domain = 35;
    let mut node = command_in_domain(acro(), domain);
    node.args(["--node-name", "probe", "--namespace", "/robot1", "topic", "pub", "chatter", "std_msgs/msg/String", "{data: hi}", "--rate", "5", "--times", "100"]);
    let _node = ChildGuard::spawn("acro topic pub", node);
    let out = run_ok("cyclone discovery", cyclone(&["discovery", "--expect-node", "/robot1/probe", "--timeout", "30"], domain), Duration::from_secs(45));
    let seen: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let nodes = json_field(&seen, "nodes").as_array().unwrap();
    let ours = nodes.iter().find(|n| n["namespace"] == "/robot1" && n["name"] == "probe");
    let ours = ours.unwrap_or_else(|| panic!("/robot1/probe not in {seen}"));
    // The node announces its endpoints: at least the chatter writer.
    assert!(ours["writers"].as_u64().unwrap() >= 1, "{ours}");
}
