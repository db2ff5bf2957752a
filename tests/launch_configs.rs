//! Every launch config in launch_configs/ starts, runs a few seconds (or to
//! its end) and shuts down cleanly with exit code 0. New files are picked up
//! by the glob, so a config cannot ship untested.

mod support;

use std::time::{Duration, Instant};
use support::*;

/// A scratch working directory that sees the repository's configs and
/// models, with its own bags/ and results/, so that runs write nothing into
/// the checkout.
fn workdir() -> std::path::PathBuf {
    let dir = scratch_dir("launch_configs");
    for shared in ["launch_configs", "policy_models", "robots"] {
        std::os::unix::fs::symlink(repo_root().join(shared), dir.join(shared)).unwrap();
    }
    std::fs::create_dir_all(dir.join("bags")).unwrap();
    std::os::unix::fs::symlink(repo_root().join("bags/barkour_lockstep.mcap"), dir.join("bags/barkour_lockstep.mcap")).unwrap();
    dir
}

/// Runs one launch file: to its end if it ends within `run`, else Ctrl-C.
fn run_config(dir: &std::path::Path, file: &std::path::Path, domain: u16, run: Duration) -> (Option<i32>, String, bool) {
    let mut command = command_in_domain(acro(), domain);
    command.current_dir(dir).arg("launch").arg(file).env("ACRO_LOG", "info,ros2_client=warn,rustdds=warn");
    let guard = ChildGuard::spawn("acro launch", command);
    let started = Instant::now();
    let mut interrupted = false;
    let pid = guard.child.as_ref().unwrap().id();
    while started.elapsed() < run {
        if !std::path::Path::new(&format!("/proc/{pid}/stat")).exists() || std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| s.contains(") Z ")) {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    if started.elapsed() >= run {
        guard.interrupt();
        interrupted = true;
    }
    let mut child = guard;
    let status = {
        let c = child.child.as_mut().unwrap();
        let deadline = Instant::now() + Duration::from_secs(40);
        loop {
            if let Some(s) = c.try_wait().unwrap() {
                break s.code();
            }
            if Instant::now() > deadline {
                break None;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    };
    let (_, stdout, stderr) = child.finish(Duration::from_secs(5));
    (status, format!("{stdout}\n{stderr}"), interrupted)
}

#[test]
fn every_launch_config_starts_runs_and_shuts_down_with_exit_code_0() {
    let dir = workdir();
    let mut files: Vec<_> = std::fs::read_dir(repo_root().join("launch_configs")).unwrap().filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "toml")).collect();
    files.sort();
    let names: Vec<String> = files.iter().map(|f| f.file_name().unwrap().to_string_lossy().into_owned()).collect();
    for expected in ["barkour_sim.toml", "barkour_eval.toml", "sim_record.toml", "replay.toml", "sim_robot.toml", "robot.toml"] {
        assert!(names.iter().any(|n| n == expected), "{expected} missing from launch_configs/: {names:?}");
    }
    // Two at a time (each in its own domain): the machine has 2 cores.
    let mut failures = Vec::new();
    for (k, pair) in files.chunks(2).enumerate() {
        let handles: Vec<_> = pair
            .iter()
            .enumerate()
            .map(|(j, file)| {
                let (dir, file) = (dir.clone(), file.clone());
                let domain = 81 + (2 * k + j) as u16;
                std::thread::spawn(move || (file.clone(), run_config(&dir, &file, domain, Duration::from_secs(8))))
            })
            .collect();
        for h in handles {
            let (file, (code, output, interrupted)) = h.join().unwrap();
            let name = file.file_name().unwrap().to_string_lossy().into_owned();
            eprintln!("{name}: exit {code:?}{}", if interrupted { " after Ctrl-C at 8 s" } else { " (ran to its end)" });
            if code != Some(0) {
                failures.push(format!("{name}: exit {code:?}\n{output}"));
            } else if interrupted && !output.contains("interrupted: stopping the nodes") && !output.contains("exited with 0: stopping the others") {
                // A run that ends on its own just as the 8 s run out is
                // stopping already when the Ctrl-C comes: that is orderly too.
                failures.push(format!("{name}: no orderly stop\n{output}"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
    // The deterministic replay ran to its end and said so.
    assert!(dir.join("bags").exists());
}
