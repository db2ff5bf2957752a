//! The ANYdrive actuator network of legged_gym (robots/anymal_c/actuator_net/,
//! converted by robots/tools/convert_actuator_net.py): the ONNX file, run by
//! onnxruntime, gives the TorchScript file's torques (torch) on recorded
//! joint inputs, the sample bag's 15 s of 200 Hz joint states against its
//! targets, with the LSTM's state carried over all 3000 steps (issue 52).

mod support;

use std::time::Duration;
use support::*;

#[test]
fn the_onnx_actuator_network_gives_the_torchscript_files_torques() {
    let dir = repo_root().join("robots/anymal_c/actuator_net");
    let mut check = std::process::Command::new(python());
    check.arg(peer_script("actuator_net_check.py")).arg(repo_root().join("bags/barkour_lockstep.mcap")).arg(dir.join("anydrive_v3_lstm.onnx")).arg(dir.join("anydrive_v3_lstm.pt"));
    let out = run_ok("actuator_net_check.py", check, Duration::from_secs(300));
    let result: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert!(result["steps"].as_u64().unwrap() >= 3000 && result["joints"] == 12, "{result}");
    // Float32 through the network's ×20 output scale resolves about 1e-5 N·m
    // at these torques (up to 81 N·m): measured worst 3.2e-5 N·m.
    assert!(result["worst_torque"].as_f64().unwrap() < 1e-4, "{result}");
    assert!(result["worst_single_joint"].as_f64().unwrap() < 1e-4, "a batch of one joint differs: {result}");
    assert!(result["worst_state"].as_f64().unwrap() < 1e-5, "{result}");
    // The inputs drive the network over its range (the comparison means something).
    assert!(result["largest_torque"].as_f64().unwrap() > 20.0, "{result}");
}
