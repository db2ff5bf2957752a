//! Real ROS 2 as a peer: rclpy 9.1.2 on Fast DDS 3.2 (the Kilted wheels,
//! ROS 2's default RMW), with no DDS settings, sees our nodes as ROS 2
//! tools show them and exchanges data with them both ways.

mod support;

use std::time::Duration;
use support::{ChildGuard, acro, command_in_domain, peer_script, python, repo_root, run_ok};

fn rclpy(domain: u16, args: &[&str]) -> std::process::Command {
    let mut command = command_in_domain(python(), domain);
    command.arg(peer_script("rclpy_peer.py")).args(args);
    command
}

fn spawn(domain: u16, args: &[&str]) -> ChildGuard {
    let mut command = command_in_domain(acro(), domain);
    command.args(args);
    ChildGuard::spawn(&format!("acro {}", args[0]), command)
}

#[test]
fn rclpy_sees_every_topic_with_its_type_and_each_endpoint_on_its_node() {
    let domain = 131;
    let model = repo_root().join("policy_models/stand_still.onnx");
    let _sim = spawn(domain, &["sim", "--duration", "60"]);
    let _policy = spawn(domain, &["policy", "--model", model.to_str().unwrap()]);
    let out = run_ok("rclpy graph", rclpy(domain, &["graph", "--seconds", "6"]), Duration::from_secs(60));
    let graph: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap();
    let nodes: Vec<&str> = graph["nodes"].as_array().unwrap().iter().map(|n| n[0].as_str().unwrap()).collect();
    for node in ["sim_driver", "policy"] {
        assert!(nodes.contains(&node), "rclpy's node list lacks {node}: {nodes:?}");
    }
    // The README's types, and each endpoint tied to the node that made it (ros2 topic info -v).
    for (topic, ty, publisher) in [
        ("/joint_states", "sensor_msgs/msg/JointState", "sim_driver"),
        ("/imu", "sensor_msgs/msg/Imu", "sim_driver"),
        ("/odometry", "nav_msgs/msg/Odometry", "sim_driver"),
        ("/clock", "rosgraph_msgs/msg/Clock", "sim_driver"),
        ("/tf", "tf2_msgs/msg/TFMessage", "sim_driver"),
        ("/robot_description", "std_msgs/msg/String", "sim_driver"),
        ("/joint_targets", "sensor_msgs/msg/JointState", "policy"),
        ("/policy/status", "acrobotics_msgs/msg/PolicyStatus", "policy"),
    ] {
        assert_eq!(graph["topics"][topic], serde_json::json!([ty]), "{topic}: {}", graph["topics"]);
        let publishers: Vec<&str> = graph["endpoints"][topic]["publishers"].as_array().unwrap().iter().map(|p| p["node"].as_str().unwrap()).collect();
        assert_eq!(publishers, [publisher], "{topic}'s publishers as rclpy sees them");
        // RIHS01 type hashes computed from our .msg texts (INVALID before).
        let def = acro_msgs::registry::definition(ty).unwrap();
        assert_eq!(graph["endpoints"][topic]["publishers"][0]["hash"], acro_msgs::type_hash::type_hash(def).as_str(), "{topic}'s type hash");
    }
    // Every endpoint of every node of ours carries the RIHS01 hash of its
    // type, the ones ros2-client makes itself (/rosout, /parameter_events) too.
    let mut ours_seen = 0;
    for (topic, sides) in graph["endpoints"].as_object().unwrap() {
        for endpoint in ["publishers", "subscriptions"].iter().flat_map(|side| sides[side].as_array().unwrap()) {
            let node = endpoint["node"].as_str().unwrap();
            if !["sim_driver", "policy"].contains(&node) {
                continue;
            }
            ours_seen += 1;
            let ty = endpoint["type"].as_str().unwrap();
            let def = acro_msgs::registry::definition(ty)
                .ok()
                .or_else(|| acro_msgs::services::node_topic_types().into_iter().find(|def| def.ros_name() == ty))
                .unwrap_or_else(|| panic!("{node}'s {topic}: type {ty} is neither registered nor a node topic's"));
            assert_eq!(endpoint["hash"], acro_msgs::type_hash::type_hash(def).as_str(), "{node}'s endpoint on {topic} ({ty})");
        }
    }
    for topic in ["/rosout", "/parameter_events"] {
        let publishers = graph["endpoints"][topic]["publishers"].as_array().unwrap_or_else(|| panic!("rclpy sees no {topic}"));
        for node in ["sim_driver", "policy"] {
            assert!(publishers.iter().any(|p| p["node"] == node), "{topic}'s publishers lack {node}: {publishers:?}");
        }
    }
    assert!(ours_seen >= 20, "only {ours_seen} endpoints of our nodes seen: {}", graph["endpoints"]);
    // ... equal to the one rclpy announces for its own endpoint of the same type.
    let subscriptions = graph["endpoints"]["/joint_states"]["subscriptions"].as_array().unwrap();
    let hash_of = |node: &str| subscriptions.iter().find(|s| s["node"] == node).map(|s| s["hash"].clone());
    assert_eq!(hash_of("policy"), hash_of("rclpy_peer"), "/joint_states readers: {subscriptions:?}");
    assert!(hash_of("rclpy_peer").is_some_and(|h| h.as_str().is_some_and(|h| h.starts_with("RIHS01_"))));
    // The parameter services' request readers and reply writers carry the
    // request's and the response's hash, as rclpy's own parameter services do.
    for srv in acro_msgs::services::all() {
        let service = srv.name.chars().fold(String::new(), |mut snake, c| {
            if c.is_ascii_uppercase() && !snake.is_empty() {
                snake.push('_');
            }
            snake.push(c.to_ascii_lowercase());
            snake
        });
        for (half, prefix, suffix) in [(acro_msgs::services::Half::Request, "rq", "Request"), (acro_msgs::services::Half::Response, "rr", "Reply")] {
            let hash_on = |node: &str| {
                let topic = format!("{prefix}/{node}/{service}{suffix}");
                let endpoints = graph["services"][&topic].as_array().unwrap_or_else(|| panic!("rclpy sees no {topic}: {:?}", graph["services"].as_object().map(|o| o.keys().collect::<Vec<_>>())));
                assert_eq!(endpoints.len(), 1, "{topic}: {endpoints:?}");
                assert_eq!(endpoints[0]["node"], node, "{topic}'s endpoint on its node");
                endpoints[0]["hash"].as_str().unwrap().to_string()
            };
            let ours = acro_msgs::type_hash::service_half_hash(srv, half);
            assert_eq!(hash_on("rclpy_peer"), ours, "rclpy's {}", srv.ros_name(half));
            for node in ["sim_driver", "policy"] {
                assert_eq!(hash_on(node), ours, "{node}'s {}", srv.ros_name(half));
            }
        }
    }
    // Our participants announce the enclave `/`, as rcl's do.
    for node in ["sim_driver", "policy", "rclpy_peer"] {
        assert_eq!(graph["enclaves"][node], "/", "{node}'s enclave: {}", graph["enclaves"]);
    }
    // Sensor streams best effort (sensor-data QoS), the URDF latched (transient local).
    assert_eq!(graph["endpoints"]["/joint_states"]["publishers"][0]["reliability"], 2, "best effort");
    assert_eq!(graph["endpoints"]["/robot_description"]["publishers"][0]["durability"], 1, "transient local");
    let readers: Vec<&str> = graph["endpoints"]["/joint_states"]["subscriptions"].as_array().unwrap().iter().map(|p| p["node"].as_str().unwrap()).collect();
    assert!(readers.contains(&"policy"), "/joint_states readers: {readers:?}");
}

#[test]
fn rclpy_drives_the_sim_with_default_qos_targets_and_reads_its_200_hz_joint_states() {
    let domain = 132;
    let _sim = spawn(domain, &["sim", "--duration", "60"]);
    let names = acro_robot::JOINT_NAMES.join(",");
    let mut bend = acro_robot::DEFAULT_JOINT_POSITIONS;
    bend[2] += 0.4; // LF_KFE
    let bend: Vec<String> = bend.iter().map(|v| v.to_string()).collect();
    let out = run_ok("rclpy drive", rclpy(domain, &["drive", "--seconds", "3", "--names", &names, "--knee", "LF_KFE", "--bend", &bend.join(",")]), Duration::from_secs(60));
    let result: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap();
    let rate = result["rate"].as_f64().unwrap();
    assert!(rate > 150.0, "/joint_states at {rate} Hz in rclpy: {result}");
    assert_eq!(result["names"], serde_json::json!(acro_robot::JOINT_NAMES));
    let (before, after) = (result["knee_before"].as_f64().unwrap(), result["knee_after"].as_f64().unwrap());
    assert!(after - before > 0.25, "rclpy's /joint_targets moved LF_KFE from {before} to {after} (asked +0.4 rad)");
}

/// `/course/goals` from a publisher with ROS 2's default QoS (volatile): the
/// policy's transient-local reader cannot match it, so the policy also reads
/// the topic volatile. rclpy still reports the transient-local reader as
/// incompatible (once), as it would for any ROS 2 node that has one.
#[test]
fn a_default_qos_goals_publisher_matches_the_policys_volatile_reader() {
    let domain = 133;
    let model = repo_root().join("policy_models/stand_still.onnx");
    let _policy = spawn(domain, &["policy", "--model", model.to_str().unwrap()]);
    let out = run_ok("rclpy goals", rclpy(domain, &["goals", "--seconds", "4"]), Duration::from_secs(60));
    let result: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap();
    assert_eq!(result["matched"], 1, "the policy's volatile reader: {result}");
    // The transient-local reader is there too, for latched publishers (the course node).
    let durabilities: Vec<i64> = result["readers"].as_array().unwrap().iter().filter(|r| r["node"] == "policy").map(|r| r["durability"].as_i64().unwrap()).collect();
    assert_eq!(durabilities.len(), 2, "{result}");
    assert_eq!(result["incompatible_events"], 1, "rclpy reports the transient-local reader it cannot serve, as ROS 2 does: {result}");
}

/// Our log lines on `/rosout` as `rcl_interfaces/msg/Log`, with the node's
/// logger name and rclcpp's levels (INFO 20, WARN 30): what
/// `ros2 topic echo /rosout` and rqt_console show. The load-time lines,
/// logged before the node existed, are there too.
#[test]
fn the_policys_log_reaches_rclpy_on_rosout_with_its_name_and_levels() {
    let domain = 134;
    let model = repo_root().join("policy_models/stand_still.onnx");
    let mut policy = command_in_domain(acro(), domain);
    policy.args(["--namespace", "/acro", "policy", "--model", model.to_str().unwrap()]).env("ACRO_LOG", "info");
    let _policy = ChildGuard::spawn("acro policy", policy);
    let out = run_ok("rclpy rosout", rclpy(domain, &["rosout", "--seconds", "6"]), Duration::from_secs(60));
    let lines: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap();
    let lines = lines.as_array().unwrap();
    let find = |level: i64, text: &str| lines.iter().find(|l| l["level"] == level && l["msg"].as_str().unwrap().contains(text));
    let warning = find(30, "a format-1 model").unwrap_or_else(|| panic!("the model's format warning at WARN: {lines:?}"));
    assert_eq!(warning["name"], "acro.policy", "rclcpp's logger name for /acro/policy");
    let info = find(20, "inputs older than").unwrap_or_else(|| panic!("the start line at INFO: {lines:?}"));
    assert_eq!(info["name"], "acro.policy");
    assert!(info["line"].as_i64().unwrap() > 0, "with its source line");
    assert!(lines.iter().all(|l| !l["msg"].as_str().unwrap().starts_with("[rosout]")), "no line twice");
}

/// `acro topic info -v` as `ros2 topic info -v`: every endpoint with its
/// node (rclpy's publisher and the sim's subscription), type hash, GID and QoS, after
/// a discovery wait that finds endpoints which appear late.
#[test]
fn topic_info_verbose_ties_rclpys_publisher_and_the_sims_reader_to_their_nodes() {
    let domain = 136;
    let _sim = spawn(domain, &["sim", "--duration", "60"]);
    let _holder = ChildGuard::spawn("rclpy hold", rclpy(domain, &["hold", "--seconds", "40"]));
    let mut info = command_in_domain(acro(), domain);
    info.args(["topic", "info", "-v", "/joint_targets", "--spin-time", "15"]);
    let out = run_ok("acro topic info -v", info, Duration::from_secs(40));
    assert!(out.contains("Type: sensor_msgs/msg/JointState"), "{out}");
    assert!(out.contains("Publisher count: 1"), "{out}");
    let block = |node: &str, kind: &str| out.split("\n\n").any(|b| b.contains(&format!("Node name: {node}\n")) && b.contains(&format!("Endpoint type: {kind}")));
    assert!(block("rclpy_peer", "PUBLISHER"), "rclpy's publisher on its node:\n{out}");
    assert!(block("sim_driver", "SUBSCRIPTION"), "the sim's reader on its node:\n{out}");
    assert!(!out.contains("_NODE_NAME_UNKNOWN_"), "every endpoint has its node:\n{out}");
    // Both endpoints' type hash, rclpy's from Fast DDS and the sim's ours, is JointState's.
    let joint_state = acro_msgs::type_hash::type_hash(acro_msgs::registry::definition("sensor_msgs/msg/JointState").unwrap());
    assert_eq!(out.matches(&format!("Topic type hash: {joint_state}\n")).count(), 2, "{out}");
    let gid = out.lines().find_map(|l| l.strip_prefix("GID: ")).expect("a GID line");
    assert_eq!(gid.split('.').count(), 16, "16 bytes, dotted: {gid}");
}

/// `acro topic info` and `acro topic list` find an rclpy (Fast DDS)
/// publisher on the first call, however long it has run: ten calls of each,
/// the k-th at least k s after rclpy started publishing /joint_targets at
/// 50 Hz (alone on its domain). Fast DDS sends its endpoints to a new participant at once or at
/// its next SEDP heartbeat, a second later; the tools wait until every
/// endpoint that a node lists on `ros_discovery_info` has come (before,
/// with a fixed one-second quiet period, info missed it in 6 of 10 calls).
#[test]
fn topic_info_and_list_find_rclpys_publisher_on_the_first_call_every_time() {
    let domain = 142;
    // rclpy alone on the domain: nothing else has /joint_targets, so list finds it only through rclpy.
    let names = acro_robot::JOINT_NAMES.join(",");
    let pose: Vec<String> = acro_robot::DEFAULT_JOINT_POSITIONS.iter().map(|v| v.to_string()).collect();
    let started = std::time::Instant::now();
    let _publisher = ChildGuard::spawn("rclpy drive", rclpy(domain, &["drive", "--seconds", "90", "--names", &names, "--knee", "LF_KFE", "--bend", &pose.join(",")]));
    let mut misses = Vec::new();
    let mut slowest = Duration::ZERO;
    for k in 1..=10u64 {
        if let Some(wait) = Duration::from_secs(k).checked_sub(started.elapsed()) {
            std::thread::sleep(wait);
        }
        for (what, args) in [("info", vec!["topic", "info", "-v", "/joint_targets"]), ("list", vec!["topic", "list", "-t"])] {
            let age = started.elapsed();
            let mut call = command_in_domain(acro(), domain);
            call.args(&args);
            let out = run_ok(&format!("acro topic {what}"), call, Duration::from_secs(30));
            slowest = slowest.max(started.elapsed() - age);
            let found = match what {
                "info" => out.contains("Publisher count: 1") && out.split("\n\n").any(|b| b.contains("Node name: rclpy_peer\n") && b.contains("Endpoint type: PUBLISHER")),
                _ => out.lines().any(|l| l == "/joint_targets [sensor_msgs/msg/JointState]"),
            };
            if !found {
                misses.push(format!("{what} at {:.1} s:\n{out}", age.as_secs_f64()));
            }
        }
    }
    eprintln!("slowest call {:.2} s", slowest.as_secs_f64());
    assert!(misses.is_empty(), "{} of 20 calls missed rclpy's publisher:\n{}", misses.len(), misses.join("\n"));
}

/// `ros2 param list/get/describe/set` through rclpy's parameter client, on
/// every node kind that runs alone: each lists its config keys with their
/// values and types, and a set is refused with the way to change it (a
/// parameter is read when the node starts; accepting the set would change
/// nothing but the stored value).
#[test]
fn rclpy_lists_gets_and_describes_every_nodes_parameters_and_a_set_is_refused_with_the_fix() {
    let domain = 168;
    let model = repo_root().join("policy_models/stand_still.onnx");
    let _sim = spawn(domain, &["sim", "--duration", "60"]);
    let _policy = spawn(domain, &["policy", "--model", model.to_str().unwrap()]);
    let _bridge = spawn(domain, &["bridge"]);
    let out = run_ok("rclpy params", rclpy(domain, &["params", "--nodes", "/sim_driver,/policy,/bridge", "--set", "use_sim_time_is_not_it"]), Duration::from_secs(90));
    let result: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap();
    // rcl_interfaces ParameterType: 1 bool, 2 integer, 3 double, 4 string.
    let type_of = |v: &serde_json::Value| match v {
        serde_json::Value::Bool(_) => 1,
        serde_json::Value::Number(n) if n.is_i64() => 2,
        serde_json::Value::Number(_) => 3,
        serde_json::Value::String(_) => 4,
        _ => 0,
    };
    for (node, key, value) in [("/sim_driver", "duration", serde_json::json!(60.0)), ("/policy", "mode", serde_json::json!("periodic")), ("/bridge", "thread_priority", serde_json::json!(50))] {
        let params = &result[node];
        assert!(params["error"].is_null(), "{node}: {params}");
        let names: Vec<&str> = params["names"].as_array().unwrap().iter().map(|n| n.as_str().unwrap()).collect();
        assert!(names.len() >= 5 && names.contains(&"use_sim_time"), "{node}: {names:?}");
        assert_eq!(params["values"][key], value, "{node} {key}: {params}");
        for name in names {
            let v = &params["values"][name];
            // Arrays aside, a descriptor's type is the value's.
            if !v.is_array() {
                assert_eq!(params["types"][name], type_of(v), "{node} {name}: value {v}, types {}", params["types"]);
            }
        }
    }
    // Each node answered every name in one request (replies of several KB,
    // fragmented with the related sample identity inline), and its DDS
    // event loop lives on: the sim still publishes after its describe.
    // (RustDDS wrote such a DATA_FRAG one byte long; the length check killed
    // the event loop, so the node went silent; vendor/README.md.)
    assert!(result["/sim_driver"]["names"].as_array().unwrap().len() > 16, "more names than fit one unfragmented reply");
    let echo = run_ok(
        "acro topic echo after the describe",
        {
            let mut c = command_in_domain(acro(), domain);
            c.args(["topic", "echo", "/joint_states", "--once", "--wait", "5"]);
            c
        },
        Duration::from_secs(30),
    );
    assert!(echo.contains("LF_HAA"), "{echo}");
    // A real set, with the value the node has, is refused with the fix.
    let out = run_ok("rclpy params set", rclpy(domain, &["params", "--nodes", "/sim_driver", "--set", "seed"]), Duration::from_secs(90));
    let result: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap();
    let set = &result["/sim_driver"]["set"];
    assert_eq!(set["successful"], false, "{set}");
    assert!(set["reason"].as_str().unwrap().contains("--param seed:=VALUE"), "{set}");
}

/// A lock-step sim + policy run driven from rclpy alone: rclpy commands
/// 0.4 m/s on `/cmd_vel` (the policy's default is 0.6), restarts the run on
/// `/sim/reset`, and sees one `/joint_targets` per 20 ms control period
/// (stamped at its start, none twice), while the robot walks at its command.
#[test]
fn rclpy_drives_a_lock_step_sim_and_policy_run_on_its_own() {
    let domain = 141;
    let model = repo_root().join("policy_models/cpu_small/policy.onnx");
    let _sim = spawn(domain, &["sim", "--mode", "lockstep"]);
    let _policy = spawn(domain, &["policy", "--mode", "lockstep", "--model", model.to_str().unwrap()]);
    let out = run_ok("rclpy lockstep", rclpy(domain, &["lockstep", "--seconds", "8", "--speed", "0.4"]), Duration::from_secs(180));
    let run: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap();
    let odometry: Vec<(f64, f64, f64)> = run["odometry"].as_array().unwrap().iter().map(|o| (o[0].as_f64().unwrap(), o[1].as_f64().unwrap(), o[2].as_f64().unwrap())).collect();
    assert!(odometry.first().is_some_and(|o| o.0 < 0.05), "the run restarts at sim time 0 on rclpy's /sim/reset: {:?}", odometry.first());
    let last = *odometry.last().unwrap();
    assert!(last.0 >= 8.0, "only {} s of sim time", last.0);
    // One target per control period, stamped at its start, none twice. The
    // sim steps once per target, so it gets every one (else the run stalls);
    // rclpy, a third reader of a keep-last-1 topic, may miss one when the run
    // goes 6x faster than real time.
    let stamps: Vec<f64> = run["targets"].as_array().unwrap().iter().map(|t| t.as_f64().unwrap()).collect();
    let periods: Vec<i64> = stamps.iter().map(|t| (t / 0.02).round() as i64).collect();
    assert!(stamps.iter().zip(&periods).all(|(t, k)| (t - *k as f64 * 0.02).abs() < 1e-6), "targets stamped off the period boundaries");
    assert!(periods.windows(2).all(|w| w[1] > w[0]), "a period answered twice: {periods:?}");
    let span = periods.last().copied().unwrap_or(0) + 1;
    assert!(periods.len() as f64 >= 0.95 * span as f64 && span >= 400, "{} targets seen over {span} periods", periods.len());
    let from = odometry.iter().find(|o| o.0 >= 2.0).unwrap();
    let speed = (last.1 - from.1) / (last.0 - from.0);
    let lowest = odometry.iter().map(|o| o.2).fold(f64::INFINITY, f64::min);
    eprintln!("rclpy-driven lock-step run: {speed:.3} m/s at a command of 0.4, lowest base {lowest:.3} m, {:.1} s of wall time", run["wall_s"].as_f64().unwrap());
    assert!((0.3..=0.5).contains(&speed), "{speed:.3} m/s at rclpy's command of 0.4 m/s");
    assert!(lowest > 0.35, "a fall: lowest base {lowest:.3} m");
}

/// ROS 2 tools tie an endpoint to its node through `ros_discovery_info`.
/// Fast DDS answers our discovery about 100 ms after it has our endpoints,
/// so they used to show up for that long as `_NODE_NAME_UNKNOWN_`. Our SEDP
/// now waits for the peer's acknowledgement of our node names: the first
/// sighting of our publisher already names its node, whichever side starts
/// first (polled every 0.5 ms).
#[test]
fn node_names_arrive_no_later_than_the_endpoints_whichever_side_starts_first() {
    let model = repo_root().join("policy_models/stand_still.onnx");
    let model = model.to_str().unwrap();
    let probe = |domain| rclpy(domain, &["names", "--seconds", "20", "--topic", "/policy/status", "--node", "policy"]);
    let check = |out: String, order: &str| {
        let result: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap();
        assert_eq!(result["first_node"], "policy", "{order}: the publisher was first seen without its node: {result}");
        assert_eq!(result["window_ms"], 0.0, "{order}: {result}");
    };
    // rclpy up first, then our node.
    let domain = 137;
    let rclpy_first = probe(domain).stdout(std::process::Stdio::piped()).spawn().unwrap();
    std::thread::sleep(Duration::from_secs(3));
    let _policy = spawn(domain, &["policy", "--model", model]);
    let out = rclpy_first.wait_with_output().unwrap();
    assert!(out.status.success());
    check(String::from_utf8(out.stdout).unwrap(), "rclpy first");
    // Our node up first, then rclpy.
    let domain = 138;
    let _policy = spawn(domain, &["policy", "--model", model]);
    std::thread::sleep(Duration::from_secs(2));
    check(run_ok("rclpy names", probe(domain), Duration::from_secs(60)), "ours first");
}
