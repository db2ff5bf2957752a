//! The node layer seen from outside: parameters over ROS 2 services, sim
//! time from /clock, and malformed samples counted instead of crashing.

mod support;

use serde_yaml_ng::Value;
use std::time::Duration;
use support::*;

fn cyclone(args: &[&str], domain: u16) -> std::process::Command {
    let mut command = command_in_domain(python(), domain);
    command.arg(peer_script("cyclone_peer.py")).args(args);
    command
}

#[test]
fn launch_parameters_are_ros_parameters() {
    let domain = 41;
    let mut node = command_in_domain(acro(), domain);
    node.args(["-p", "kp:=80.0", "-p", "label:=anymal", "-p", "joints:=['LF_HAA', 'LF_HFE']", "-p", "rate:=200"]);
    node.args(["--node-name", "pnode", "--namespace", "/robot", "topic", "pub", "/x", "std_msgs/msg/String", "{data: hi}", "--rate", "2"]);
    let _node = ChildGuard::spawn("node with parameters", node);
    let mut list = command_in_domain(acro(), domain);
    list.args(["param", "list", "/robot/pnode", "--timeout", "20"]);
    let names: Vec<String> = run_ok("acro param list", list, Duration::from_secs(30)).lines().map(|l| l.trim().to_string()).collect();
    assert_eq!(names, ["joints", "kp", "label", "rate", "use_sim_time"]);
    for (name, expected) in [("kp", "Double value is: 80.0"), ("rate", "Integer value is: 200"), ("joints", "String values are: [\"LF_HAA\", \"LF_HFE\"]")] {
        let mut get = command_in_domain(acro(), domain);
        get.args(["param", "get", "/robot/pnode", name, "--timeout", "20"]);
        assert_eq!(run_ok("acro param get", get, Duration::from_secs(30)).trim(), expected);
    }
}

#[test]
fn use_sim_time_follows_clock_for_stamps_and_timers() {
    let domain = 42;
    let mut echo = command_in_domain(acro(), domain);
    echo.args(["topic", "echo", "/stamped", "--count", "5", "--wait", "30"]);
    let echo = ChildGuard::spawn("acro topic echo", echo);
    // Sim time runs 5x faster than wall time: 50 ms per message at 100 Hz.
    let _clock = ChildGuard::spawn("cyclone clock", cyclone(&["clock", "--start", "1000", "--step", "0.05", "--rate", "100", "--duration", "20"], domain));
    let mut publisher = command_in_domain(acro(), domain);
    publisher.args(["--use-sim-time", "topic", "pub", "/stamped", "std_msgs/msg/Header", "{frame_id: sim}", "--rate", "2", "--stamp", "--qos", "default"]);
    let publisher = ChildGuard::spawn("acro topic pub --use-sim-time", publisher);
    let started = std::time::Instant::now();
    let (ok, out, err) = echo.finish(Duration::from_secs(40));
    let wall = started.elapsed().as_secs_f64();
    drop(publisher);
    assert!(ok, "{err}");
    let stamps: Vec<f64> = out
        .split("---\n")
        .filter(|d| !d.trim().is_empty())
        .map(|d| {
            let v: Value = serde_yaml_ng::from_str(d).unwrap();
            v["stamp"]["sec"].as_f64().unwrap() + v["stamp"]["nanosec"].as_f64().unwrap() * 1e-9
        })
        .collect();
    assert_eq!(stamps.len(), 5);
    // Stamps are sim time (the clock started at 1000 s), not wall time...
    assert!(stamps.iter().all(|s| (1000.0..1100.0).contains(s)), "{stamps:?}");
    // ...and the 2 Hz timer runs on sim time: 0.5 s of sim time apart (one
    // clock step of jitter), which is 0.1 s of wall time.
    for pair in stamps.windows(2) {
        let gap = pair[1] - pair[0];
        assert!((gap - 0.5).abs() <= 0.051, "gap {gap} in {stamps:?}");
    }
    // 5 messages 0.5 s apart in sim time take ~0.5 s of wall time, not 2 s.
    assert!(wall < 15.0, "took {wall} s");
}

#[test]
fn malformed_samples_are_counted_and_dropped() {
    let domain = 43;
    let dir = scratch_dir("malformed");
    let values = dir.join("values.yaml");
    std::fs::write(&values, "{name: [LF_HAA], position: [0.5]}").unwrap();
    let mut echo = command_in_domain(acro(), domain);
    echo.args(["topic", "echo", "/joint_states", "--type", "sensor_msgs/msg/JointState", "--count", "3", "--wait", "30"]);
    let echo = ChildGuard::spawn("acro topic echo", echo);
    let _peer = ChildGuard::spawn(
        "cyclone publish",
        cyclone(&["publish", "--topic", "/joint_states", "--type", "JointState", "--values-file", values.to_str().unwrap(), "--malformed-first", "4", "--count", "20", "--rate", "10"], domain),
    );
    let (ok, out, err) = echo.finish(Duration::from_secs(40));
    assert!(ok, "echo must survive malformed samples: {err}");
    assert_eq!(out.matches("---\n").count(), 3, "{out}");
    assert!(out.contains("- 0.5"), "{out}");
    assert!(err.contains("4 malformed samples dropped"), "{err}");
}

/// A node's parameters are its config's keys, typed: an unknown name or a
/// wrong type is refused at start, naming it; a good one overrides the
/// config and every key is served to `ros2 param`.
#[test]
fn node_parameters_are_declared_and_typed() {
    let model = repo_root().join("policy_models/stand_still.onnx");
    for (param, expected) in [("max_input_agee:=0.2", "'max_input_agee': is not a parameter of this node"), ("max_input_age:=fast", "'max_input_age': is a double, given the string 'fast'")] {
        let mut policy = command_in_domain(acro(), 44);
        policy.args(["-p", param, "policy", "--model", model.to_str().unwrap()]);
        let (ok, out, err) = ChildGuard::spawn("acro policy (bad parameter)", policy).finish(Duration::from_secs(20));
        assert!(!ok, "{param} was accepted");
        assert!(err.contains(expected) && !err.contains("panicked"), "{param}: {out}{err}");
    }
    let domain = 45;
    let mut policy = command_in_domain(acro(), domain);
    policy.args(["--node-name", "typed", "-p", "max_input_age:=0.25", "policy", "--model", model.to_str().unwrap()]);
    let _policy = ChildGuard::spawn("acro policy", policy);
    let mut get = command_in_domain(acro(), domain);
    get.args(["param", "get", "/typed", "max_input_age", "--timeout", "20"]);
    assert_eq!(run_ok("acro param get", get, Duration::from_secs(30)).trim(), "Double value is: 0.25");
    let mut list = command_in_domain(acro(), domain);
    list.args(["param", "list", "/typed", "--timeout", "20"]);
    let names = run_ok("acro param list", list, Duration::from_secs(30));
    for name in ["max_input_age", "mode", "model", "velocity_command", "use_sim_time"] {
        assert!(names.lines().any(|l| l.trim() == name), "{name} missing from\n{names}");
    }
}

/// Only a node with `use_sim_time` reads `/clock`: the sim and a wall-clock
/// policy leave it without a subscriber (ros2-client's spinner used to add a
/// reader that belonged to no node to every node), and a sim-time policy reads it.
#[test]
fn only_nodes_with_sim_time_read_the_clock() {
    let domain = 46;
    let model = repo_root().join("policy_models/stand_still.onnx");
    let mut sim = command_in_domain(acro(), domain);
    sim.arg("sim");
    let _sim = ChildGuard::spawn("acro sim", sim);
    let mut policy = command_in_domain(acro(), domain);
    policy.args(["policy", "--model", model.to_str().unwrap()]);
    let _policy = ChildGuard::spawn("acro policy", policy);
    let subscriptions = || -> usize {
        let mut info = command_in_domain(acro(), domain);
        info.args(["topic", "info", "/clock"]);
        let out = run_ok("acro topic info /clock", info, Duration::from_secs(30));
        out.lines().find_map(|l| l.strip_prefix("Subscription count: ")).unwrap_or_else(|| panic!("{out}")).trim().parse().unwrap()
    };
    std::thread::sleep(Duration::from_secs(3));
    assert_eq!(subscriptions(), 0, "a node without use_sim_time reads /clock");
    let mut timed = command_in_domain(acro(), domain);
    timed.args(["--use-sim-time", "--node-name", "timed_policy", "policy", "--model", model.to_str().unwrap()]);
    let _timed = ChildGuard::spawn("acro policy --use-sim-time", timed);
    std::thread::sleep(Duration::from_secs(3));
    // (Two readers: the node layer's and, with use_sim_time, still the
    // spinner's own; issue 21 is to make that one reader owned by the node.)
    assert_eq!(subscriptions(), 2, "the sim-time policy reads /clock");
}
