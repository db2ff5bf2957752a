//! Deterministic replay: a lock-step sim + policy run recorded to a bag,
//! played set by set into a fresh lock-step policy node, gives the recorded
//! targets (within 1e-6); a different model is caught.

mod support;

use std::time::Duration;
use support::*;

#[test]
fn a_lockstep_recording_replays_into_the_policy_with_identical_targets() {
    let domain = 74;
    let dir = scratch_dir("replay_check");
    let bag = dir.join("lockstep.mcap");
    let model = dir.join("random_3.onnx");
    let other = dir.join("random_4.onnx");
    for (path, seed) in [(&model, "3"), (&other, "4")] {
        let mut write = std::process::Command::new(acro());
        write.args(["model", "random", "--seed", seed, "-o", path.to_str().unwrap()]);
        run_ok("acro model random", write, Duration::from_secs(30));
    }
    // A random model: its targets depend on every input, so any difference shows.
    record_lockstep_run(domain, &["--duration", "3", "--terrain", "steps", "--level", "5"], &["--mode", "lockstep", "--model", model.to_str().unwrap()], &bag);

    let replay = |model: &std::path::Path, domain: u16| {
        let mut policy = command_in_domain(acro(), domain);
        policy.args(["policy", "--mode", "lockstep", "--model", model.to_str().unwrap()]);
        let policy = ChildGuard::spawn("acro policy (replay)", policy);
        let mut check = command_in_domain(acro(), domain);
        check.args(["bag", "check-replay", bag.to_str().unwrap()]);
        let result = ChildGuard::spawn("acro bag check-replay", check).finish(Duration::from_secs(120));
        policy.interrupt();
        let _ = policy.finish(Duration::from_secs(10));
        result
    };
    let (ok, out, err) = replay(&model, domain);
    assert!(ok, "{out}\n{err}");
    assert!(out.contains("deterministic"), "{out}");
    let compared: usize = out.split("compared ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!(compared >= 140, "{compared} periods compared (3 s at 50 Hz)\n{out}");
    let worst: f64 = out.split("worst difference ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!(worst <= 1e-6, "{out}");

    // The same bag into a different model must fail the check.
    let (ok, out, err) = replay(&other, domain);
    assert!(!ok, "a different model passed the replay check:\n{out}");
    assert!(err.contains("replay differs from the recording"), "{out}\n{err}");
}
