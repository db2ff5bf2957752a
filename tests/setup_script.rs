//! The set-up itself (issue 53): `scripts/setup.sh runtime` (the main job's)
//! and `scripts/setup.sh` (the test peers') into a fresh root, as on a fresh
//! machine, each ending with rc 0 and the libraries where the nodes look
//! for them, and loaded from there by the nodes. A set-up step that fails
//! fails here, inside `./scripts/test`, and never silently.

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;
use support::*;

/// `scripts/setup.sh <mode>` with its environment and copies under `root`.
fn setup(root: &Path, mode: Option<&str>) -> (bool, String) {
    let mut command = Command::new(repo_root().join("scripts/setup.sh"));
    command.args(mode).env("ACRO_SETUP_ROOT", root).env_remove("ACRO_WITH_TORCH");
    let (ok, stdout, stderr) = ChildGuard::spawn("scripts/setup.sh", command).finish(Duration::from_secs(900));
    (ok, format!("{stdout}{stderr}"))
}

/// Where the nodes look for a library, relative to the root set up.
fn library(root: &Path, name: &str) -> PathBuf {
    root.join(".cache").join(name).join(format!("lib{name}.so"))
}

#[test]
fn runtime_then_peers_set_up_a_fresh_root_that_the_nodes_load() {
    let root = scratch_dir("setup_script").join("fresh");
    // The main job's set-up: ONNX Runtime only, every other piece skipped with its reason.
    let (ok, log) = setup(&root, Some("runtime"));
    assert!(ok, "setup.sh runtime failed:\n{log}");
    for piece in ["libtorch", "MuJoCo", "Mesa's EGL", "npm"] {
        assert!(log.contains(&format!("setup: skipping {piece}")), "no line says why {piece} was skipped:\n{log}");
    }
    let ort = library(&root, "onnxruntime");
    assert!(ort.exists(), "{} missing after setup.sh runtime:\n{log}", ort.display());
    assert!(!library(&root, "mujoco").exists(), "runtime mode copied MuJoCo, which it does not need");
    // The policy node's loader takes it: a model's contract check runs an inference.
    let mut info = Command::new(acro());
    info.args(["model", "info"]).arg(repo_root().join("policy_models/stand_still.onnx")).env("ORT_DYLIB_PATH", &ort);
    let out = run_ok("acro model info", info, Duration::from_secs(60));
    assert!(out.contains("accepted by this policy node"), "{out}");

    // The peers' set-up on top of it: MuJoCo's library copied, and loaded by the MuJoCo engine.
    let (ok, log) = setup(&root, None);
    assert!(ok, "setup.sh (peers) failed:\n{log}");
    let mujoco = library(&root, "mujoco");
    assert!(mujoco.exists(), "{} missing after setup.sh:\n{log}", mujoco.display());
    for peer in ["cyclonedds", "rclpy", "mujoco", "onnx", "rosbags"] {
        let mut import = Command::new(root.join(".venv/bin/python"));
        import.args(["-c", &format!("import {peer}")]);
        run_ok(&format!("import {peer}"), import, Duration::from_secs(60));
    }
    let mut sim = command_in_domain(acro(), 91);
    sim.args(["sim", "--engine", "mujoco", "--mode", "fast", "--duration", "0.2"]).env("MUJOCO_DYLIB_PATH", &mujoco);
    run_ok("acro sim --engine mujoco", sim, Duration::from_secs(60));

    // A second run is idempotent and installs nothing.
    let (ok, log) = setup(&root, None);
    assert!(ok && !log.contains("installing"), "a second setup.sh was not a no-op:\n{log}");
}

#[test]
fn a_failing_set_up_says_which_command_failed() {
    // A root that cannot be made (a file stands where its folder would be).
    let blocker = scratch_dir("setup_script_failure").join("a_file");
    std::fs::write(&blocker, "").unwrap();
    let (ok, log) = setup(&blocker.join("root"), Some("runtime"));
    assert!(!ok, "setup.sh succeeded into an impossible root:\n{log}");
    assert!(log.contains("setup: FAILED (exit 1) at scripts/setup.sh:") && log.contains("mkdir"), "the failure does not name its command and line:\n{log}");
    let (ok, log) = setup(&scratch_dir("setup_script_mode"), Some("everything"));
    assert!(!ok && log.contains("unknown mode 'everything'"), "{log}");
}
