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
