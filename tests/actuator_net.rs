//! The ANYdrive actuator network of legged_gym (robots/anymal_c/actuator_net/,
//! converted by robots/tools/convert_actuator_net.py): the ONNX file, run by
//! onnxruntime, and our run of it (acro_physics::actuator, the sim's
//! `actuator = "anydrive_lstm"`) give the TorchScript file's torques (torch)
//! on recorded joint inputs, the sample bag's 15 s of 200 Hz joint states
//! against its targets, with the LSTM's state carried over all 3000 steps
//! (issue 52).

mod support;

use acro_msgs::sensor_msgs::JointState;
use std::time::Duration;
use support::*;

/// Our network's torques for the bag's recorded inputs, as the Python
/// check builds them: for each joint state after the first target, the
/// latest target minus the position, and the velocity, in our joint order.
fn our_torques(bag: &std::path::Path) -> Vec<[f64; 12]> {
    let contents = bag_tools::bag_file::BagContents::read(bag).unwrap();
    let mut messages: Vec<_> = contents.messages.iter().collect();
    messages.sort_by_key(|m| m.log_time);
    let net = acro_physics::actuator::AnydriveNet::builtin().unwrap();
    let mut states = [acro_physics::actuator::JointState::default(); 12];
    let mut target: Option<[f64; 12]> = None;
    let mut rows = Vec::new();
    let ordered = |m: &JointState, values: &[f64]| -> [f64; 12] { acro_robot::JOINT_NAMES.map(|j| values[m.name.iter().position(|n| n == j).unwrap()]) };
    for m in messages {
        let topic = contents.channels[&m.channel].topic.as_str();
        if topic != "/joint_targets" && topic != "/joint_states" {
            continue;
        }
        let js: JointState = acro_msgs::decode(&m.data).unwrap();
        if topic == "/joint_targets" {
            target = Some(ordered(&js, &js.position));
        } else if let Some(t) = target {
            let (q, qd) = (ordered(&js, &js.position), ordered(&js, &js.velocity));
            rows.push(std::array::from_fn(|i| net.torque(&mut states[i], t[i] - q[i], qd[i])));
        }
    }
    rows
}

#[test]
fn the_onnx_actuator_network_gives_the_torchscript_files_torques() {
    let dir = repo_root().join("robots/anymal_c/actuator_net");
    let bag = repo_root().join("bags/barkour_lockstep.mcap");
    let ours = scratch_dir("actuator_net").join("ours.csv");
    let rows = our_torques(&bag);
    std::fs::write(&ours, rows.iter().map(|r| r.iter().map(|v| format!("{v:.9e}")).collect::<Vec<_>>().join(",") + "\n").collect::<String>()).unwrap();
    let mut check = std::process::Command::new(python());
    check.arg(peer_script("actuator_net_check.py")).arg(&bag).arg(dir.join("anydrive_v3_lstm.onnx")).arg(dir.join("anydrive_v3_lstm.pt")).arg(&ours);
    let out = run_ok("actuator_net_check.py", check, Duration::from_secs(300));
    let result: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert!(result["steps"].as_u64().unwrap() >= 3000 && result["joints"] == 12, "{result}");
    // Float32 through the network's ×20 output scale resolves about 1e-5 N·m
    // at these torques (up to 81 N·m): measured worst 3.2e-5 N·m.
    assert!(result["worst_torque"].as_f64().unwrap() < 1e-4, "{result}");
    assert!(result["worst_single_joint"].as_f64().unwrap() < 1e-4, "a batch of one joint differs: {result}");
    assert!(result["worst_state"].as_f64().unwrap() < 1e-5, "{result}");
    // Ours (f64 sums, libm's exp and tanh) on the same inputs: measured worst 1e-5 N·m against torch.
    assert_eq!(result["ours_steps"].as_u64().unwrap(), result["steps"].as_u64().unwrap(), "{result}");
    assert!(result["worst_ours"].as_f64().unwrap() < 1e-4, "our run of the network differs from torch's: {result}");
    // The inputs drive the network over its range (the comparison means something).
    assert!(result["largest_torque"].as_f64().unwrap() > 20.0, "{result}");
}
