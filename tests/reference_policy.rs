//! A second, independent runner (tests/peers/reference_policy.py, written
//! from policy_models/FORMAT.md and the model's metadata alone) rebuilds the
//! observations of a lock-step run on the course from the recorded sensor
//! sets, runs the model in onnxruntime and must give the targets the policy
//! node published, within 1e-6; with one convention broken on purpose it
//! must not; and the published targets, through the metadata's PD, give the
//! torques the sim applied. A plain and a masked layout. The model's last layer is scaled
//! so that its actions saturate the clip, as the shipped actor's do.

mod support;

use std::time::Duration;
use support::*;

fn record(domain: u16, name: &str, mask: &[&str], seconds: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = scratch_dir(&format!("reference_{name}"));
    let model = dir.join("model.onnx");
    let bag = dir.join("run.mcap");
    let mut write = std::process::Command::new(acro());
    write.args(["model", "random", "--seed", "7", "--gain", "40", "-o", model.to_str().unwrap()]);
    if !mask.is_empty() {
        write.arg("--mask").args(mask);
    }
    run_ok("acro model random", write, Duration::from_secs(30));
    let config = dir.join("policy.toml");
    // ONNX Runtime on both sides: this test holds the observation and action
    // conventions to 1e-6, which needs the same arithmetic. With the portable
    // engine against Python's ONNX Runtime, float32 rounding (1e-7) through
    // this saturating net's ×40 gain and its previous-action feedback grows
    // to whole flips of a clipped action (tests/policy_model.rs holds the
    // portable engine to ONNX Runtime, open loop).
    std::fs::write(&config, format!("model = {:?}\nmode = \"lockstep\"\nvelocity_command = 0.5\ninference = \"onnxruntime\"\n", model.to_str().unwrap())).unwrap();
    let course = repo_root().join("launch_configs/courses/barkour_adapted.toml");
    record_lockstep_run(domain, &["--duration", seconds, "--course", course.to_str().unwrap()], &["--config", config.to_str().unwrap()], &bag);
    (bag, model)
}

fn reference(bag: &std::path::Path, model: &std::path::Path, variant: &str) -> serde_json::Value {
    let mut run = std::process::Command::new(python());
    run.arg(peer_script("reference_policy.py")).arg(bag).arg(model).args(["--command", "0.5", "--variant", variant]);
    let out = run_ok("reference_policy.py", run, Duration::from_secs(300));
    serde_json::from_str(out.trim().lines().last().unwrap()).unwrap_or_else(|e| panic!("{e}: {out}"))
}

fn check(domain: u16, name: &str, mask: &[&str], seconds: &str, at_least: u64) {
    let (bag, model) = record(domain, name, mask, seconds);
    let same = reference(&bag, &model, "none");
    let compared = same["compared"].as_u64().unwrap();
    assert!(compared >= at_least, "{same}");
    assert!(same["worst"].as_f64().unwrap() <= 1e-6, "the reference runner disagrees with the policy node: {same}");
    assert_eq!(same["masked"].as_array().unwrap().len(), mask.len());
    // ... and on to the torque the sim applied, step by step.
    assert!(same["torque_compared"].as_u64().unwrap() >= 3 * at_least, "{same}");
    assert!(same["torque_worst"].as_f64().unwrap() <= 1e-6, "the sim's torques differ from the metadata's PD: {same}");
    // Each broken convention is noticed.
    for variant in ["no_clip", "newest_first", "contacts_permuted", "heights_transposed"] {
        // A masked block is zeros whatever its convention says.
        if (mask.contains(&"history") && variant == "newest_first") || (mask.contains(&"foot_contacts") && variant == "contacts_permuted") {
            continue;
        }
        let broken = reference(&bag, &model, variant);
        assert!(broken["worst"].as_f64().unwrap() > 1e-4, "{variant} went unnoticed: {broken}");
    }
}

#[test]
fn an_independent_runner_from_the_format_document_gives_the_policy_nodes_targets() {
    check(61, "plain", &[], "3", 100);
}

/// Every input ablation of the paper's Table 3 (trainer/configs/paper/mask_*.toml).
#[test]
fn the_same_holds_for_every_masked_layout_of_the_ablations() {
    let blocks = ["base_lin_vel", "base_ang_vel", "roll_pitch", "joint_pos", "joint_vel", "previous_action", "foot_contacts", "history"];
    for (k, block) in blocks.iter().enumerate() {
        assert!(repo_root().join(format!("trainer/configs/paper/mask_{block}.toml")).exists(), "{block} is no ablation of the paper's");
        check(62, &format!("masked_{k}"), &[block], "1.2", 40);
    }
}
