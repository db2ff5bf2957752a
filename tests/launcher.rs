//! acro launch: the shipped launch configs run; Ctrl-C leaves no child
//! behind; a required node's exit code is the launch's; bad files are refused
//! naming the key or path.

mod support;

use std::time::Duration;
use support::*;

fn launch(domain: u16, file: &std::path::Path) -> std::process::Command {
    let mut command = command_in_domain(acro(), domain);
    command.current_dir(repo_root()).arg("launch").arg(file);
    command.env("ACRO_LOG", "info,ros2_client=warn,rustdds=warn");
    command
}

fn pid_alive(pid: i32) -> bool {
    std::path::Path::new(&format!("/proc/{pid}")).exists() && std::fs::read_to_string(format!("/proc/{pid}/stat")).map(|s| !s.contains(") Z ")).unwrap_or(false)
}

#[test]
fn barkour_sim_launch_runs_one_scored_run_and_exits_0() {
    let file = repo_root().join("launch_configs/barkour_sim.toml");
    let (ok, stdout, stderr) = ChildGuard::spawn("acro launch", launch(66, &file)).finish(Duration::from_secs(180));
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stdout.contains("[course] run                      | Completion (%)"), "{stdout}");
    // The score table's row is the shipped model's label from the launch file.
    let launch_file: toml::Value = toml::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    let course = launch_file["node"].as_array().unwrap().iter().find(|n| n["node"].as_str() == Some("course")).unwrap();
    let label = course["config"]["label"].as_str().unwrap();
    assert!(stdout.contains(&format!("[course] {label} ")), "{label}: {stdout}");
    assert!(stderr.contains("required node course exited with 0"), "{stderr}");
}

#[test]
fn sigint_stops_every_child_and_leaves_none_behind() {
    let guard = ChildGuard::spawn("acro launch", launch(67, &repo_root().join("launch_configs/barkour_eval.toml")));
    std::thread::sleep(Duration::from_secs(6));
    guard.interrupt();
    let (_, _, stderr) = guard.finish(Duration::from_secs(30));
    let pids: Vec<i32> = stderr.lines().filter_map(|l| l.split(", pid ").nth(1)).filter_map(|p| p.trim().parse().ok()).collect();
    assert_eq!(pids.len(), 3, "{stderr}");
    for pid in pids {
        assert!(!pid_alive(pid), "child {pid} still running\n{stderr}");
    }
    assert!(stderr.contains("interrupted: stopping the nodes"), "{stderr}");
}

#[test]
fn a_required_nodes_failure_is_the_launch_exit_code() {
    let dir = scratch_dir("launch_failure");
    let file = dir.join("no_sim.toml");
    // A course node with no sim to drive: it gives up after 2 s and exits 1.
    std::fs::write(
        &file,
        format!(
            "domain_id = 68\n[[node]]\nname = 'course'\nnode = 'course'\nrequired = true\n[node.config]\ncourse = '{}'\ninput_timeout = 2.0\noutput_dir = '{}'\n",
            repo_root().join("launch_configs/courses/barkour_adapted.toml").display(),
            dir.join("out").display()
        ),
    )
    .unwrap();
    let mut command = std::process::Command::new(acro());
    command.arg("launch").arg(&file);
    let output = command.output().unwrap();
    assert_eq!(output.status.code(), Some(1), "{}", String::from_utf8_lossy(&output.stderr));
}

#[test]
fn unknown_keys_and_missing_files_are_refused_by_name() {
    let dir = scratch_dir("launch_refused");
    let cases = [
        ("typo.toml", "[[node]]\nname = 's'\nnode = 'sim'\n[node.config]\nsede = 3\n", "sede"),
        ("top.toml", "domain = 3\n[[node]]\nname = 's'\nnode = 'sim'\n", "domain"),
        ("model.toml", "[[node]]\nname = 'p'\nnode = 'policy'\n[node.config]\nmodel = 'policy_models/nope.onnx'\n", "policy_models/nope.onnx"),
        ("course.toml", "[[node]]\nname = 'c'\nnode = 'course'\n[node.config]\ncourse = 'nowhere.toml'\n", "nowhere.toml"),
        ("kind.toml", "[[node]]\nname = 'x'\nnode = 'bridge2'\n", "bridge2"),
        ("both.toml", "[[node]]\nname = 's'\nnode = 'sim'\nrequired = true\nrespawn = true\n", "required and respawn exclude each other"),
        ("delay.toml", "[[node]]\nname = 's'\nnode = 'sim'\nrespawn = true\nrespawn_delay = -1.0\n", "respawn_delay -1"),
        ("delay_alone.toml", "[[node]]\nname = 's'\nnode = 'sim'\nrespawn_delay = 2.0\n", "respawn_delay is set but respawn is not"),
    ];
    for (name, text, expected) in cases {
        let file = dir.join(name);
        std::fs::write(&file, text).unwrap();
        let output = std::process::Command::new(acro()).current_dir(repo_root()).arg("launch").arg(&file).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{name} was accepted");
        assert!(stderr.contains(expected), "{name}: error does not name '{expected}':\n{stderr}");
    }
    let missing = std::process::Command::new(acro()).arg("launch").arg(dir.join("absent.toml")).output().unwrap();
    assert!(String::from_utf8_lossy(&missing.stderr).contains("absent.toml"));
}

/// The pid in the newest launcher line that contains `what` (`started policy`, `respawned policy`).
fn pid_from(lines: &std::sync::Mutex<Vec<String>>, what: &str) -> Option<i32> {
    lines.lock().unwrap().iter().rev().find(|l| l.contains(what)).and_then(|l| l.split(", pid ").nth(1)).and_then(|p| p.split(' ').next()).and_then(|p| p.trim().parse().ok())
}

#[test]
fn a_killed_policy_is_damped_by_the_bridge_respawned_by_the_launcher_and_an_arm_resumes() {
    use acro_msgs::acrobotics_msgs::BridgeStatus;
    use acro_msgs::sensor_msgs::JointState;
    use acro_msgs::std_msgs::Bool;
    use acro_node::{AcroNode, NodeSettings, QosPreset};
    let domain = 144;
    // sim_robot.toml as shipped, with the policy respawned 1 s after it dies.
    let mut file: toml::Table = toml::from_str(&std::fs::read_to_string(repo_root().join("launch_configs/sim_robot.toml")).unwrap()).unwrap();
    file.insert("domain_id".into(), toml::Value::Integer(domain as i64));
    for node in file["node"].as_array_mut().unwrap() {
        let node = node.as_table_mut().unwrap();
        if node["name"].as_str() == Some("policy") {
            node.insert("respawn".into(), toml::Value::Boolean(true));
            node.insert("respawn_delay".into(), toml::Value::Float(1.0));
        }
    }
    let path = scratch_dir("launch_respawn").join("sim_robot_respawn.toml");
    std::fs::write(&path, toml::to_string(&file).unwrap()).unwrap();
    let mut guard = ChildGuard::spawn("acro launch", launch(domain, &path));
    let lines = guard.watch_stderr(|_| true);
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async {
        let mut settings = NodeSettings::new("operator");
        settings.domain_id = Some(domain);
        let mut node = AcroNode::new(settings).unwrap();
        let arm = node.publisher::<Bool>("/bridge/arm", QosPreset::Command).unwrap();
        let status = node.subscribe::<BridgeStatus>("/bridge/status", QosPreset::Latched).unwrap();
        let targets = node.subscribe::<JointState>("/acro/joint_targets", QosPreset::Command).unwrap();
        // Running, armed by the launch file's arm_after or, after a stall of this shared machine, by us.
        let running = async |what: &str| {
            let deadline = std::time::Instant::now() + Duration::from_secs(90);
            loop {
                assert!(std::time::Instant::now() < deadline, "{what}: the bridge never ran\n{}", lines.lock().unwrap().join("\n"));
                if let Ok((s, _)) = tokio::time::timeout(Duration::from_secs(1), status.recv()).await {
                    if s.state == BridgeStatus::RUNNING {
                        return;
                    }
                    if s.state == BridgeStatus::FAULT || s.reason.starts_with("arm refused") || s.state == BridgeStatus::DISARMED {
                        arm.publish(Bool { data: true });
                        tokio::time::sleep(Duration::from_millis(500)).await;
                    }
                }
            }
        };
        running("first start").await;
        let first = pid_from(&lines, "started policy").expect("the launcher logs the policy's pid");
        unsafe { libc::kill(first, 9) };
        let killed = std::time::Instant::now();
        // The bridge damps within its watchdog (2.5 policy periods, 50 ms, plus a cycle).
        let fault = loop {
            let (s, _) = tokio::time::timeout(Duration::from_secs(5), status.recv()).await.expect("a status after the kill");
            if s.state == BridgeStatus::FAULT {
                break s;
            }
        };
        assert!(fault.reason.starts_with("watchdog: policy command"), "{}", fault.reason);
        let age: f64 = fault.reason.split("command ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
        assert!(age <= 0.100, "the last command was {age} s old when the bridge damped");
        // The launcher starts the policy again, and its targets flow.
        let respawned = loop {
            if let Some(pid) = pid_from(&lines, "respawned policy") {
                break pid;
            }
            assert!(killed.elapsed() < Duration::from_secs(15), "no respawn\n{}", lines.lock().unwrap().join("\n"));
            tokio::time::sleep(Duration::from_millis(100)).await;
        };
        assert_ne!(respawned, first);
        while targets.try_recv().is_some() {}
        tokio::time::timeout(Duration::from_secs(40), targets.recv()).await.expect("the respawned policy publishes");
        // The fault holds until an operator re-arms; then it runs again.
        running("after the respawn").await;
        eprintln!("policy killed: bridge damped with the last command {:.1} ms old; respawned as pid {respawned}, re-armed {:.1} s after the kill", age * 1e3, killed.elapsed().as_secs_f64());
        node.close().await;
    });
    guard.interrupt();
    let (_, _, _) = guard.finish(Duration::from_secs(30));
    let log = lines.lock().unwrap().join("\n");
    assert!(log.contains("node policy exited with 137: respawning in 1 s"), "{log}");
}
