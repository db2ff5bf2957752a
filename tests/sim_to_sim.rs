//! Sim-to-sim as real processes: the sim driver on MuJoCo (`--engine
//! mujoco`), the policy node in lock-step with the shipped model, over DDS.
//! The policy cannot tell the engines apart; on flat ground it walks at the
//! commanded 0.6 m/s without a fall in both (measured with the portable
//! engine, the same on every CPU: 0.47 m/s on rapier, 0.52 on MuJoCo).
//! It ran `cpu_small` until 2026-12-24, whose speed on rapier swung from
//! 0.44 to 0.52 m/s with the last bits of its arithmetic (the portable
//! engine against ONNX Runtime): one 10 s walk is one draw.

mod support;

use acro_msgs::nav_msgs::Odometry;
use acro_node::{AcroNode, NodeSettings, QosPreset};
use std::time::{Duration, Instant};
use support::*;

/// (sim time [s], x, z, roll, pitch) of every /odometry message for `seconds` of sim time.
fn walk(domain: u16, engine: &str, seconds: f64) -> Vec<(f64, f64, f64, f64, f64)> {
    let mut sim = command_in_domain(acro(), domain);
    sim.args(["sim", "--mode", "lockstep", "--terrain", "flat", "--engine", engine]);
    let _sim = ChildGuard::spawn("acro sim", sim);
    let mut policy = command_in_domain(acro(), domain);
    policy.args(["policy", "--mode", "lockstep", "--model", repo_root().join("policy_models/paper_cpu_avg_7400_8000/policy.onnx").to_str().unwrap()]);
    let _policy = ChildGuard::spawn("acro policy", policy);
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async move {
        let mut settings = NodeSettings::new("sim_to_sim_observer");
        settings.domain_id = Some(domain);
        let mut node = AcroNode::new(settings).unwrap();
        let odometry = node.subscribe::<Odometry>("/odometry", QosPreset::SensorData).unwrap();
        let mut seen = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(120);
        while seen.last().is_none_or(|s: &(f64, f64, f64, f64, f64)| s.0 < seconds) && Instant::now() < deadline {
            if let Ok((o, _)) = tokio::time::timeout(Duration::from_secs(1), odometry.recv()).await {
                let q = &o.pose.pose.orientation;
                let [roll, pitch, _] = acro_obs::roll_pitch_yaw([q.x, q.y, q.z, q.w]);
                seen.push((o.header.stamp.to_nanos() as f64 * 1e-9, o.pose.pose.position.x, o.pose.pose.position.z, roll, pitch));
            }
        }
        drop(odometry);
        node.close().await;
        seen
    })
}

#[test]
fn the_shipped_model_walks_at_0_6_m_s_on_flat_ground_on_mujoco_and_on_rapier() {
    for (domain, engine) in [(137, "mujoco"), (138, "rapier")] {
        let seen = walk(domain, engine, 12.0);
        let last = seen.last().copied().unwrap_or_else(|| panic!("{engine}: no /odometry"));
        assert!(last.0 >= 12.0, "{engine}: only {:.1} s of sim time in 120 s", last.0);
        let lowest = seen.iter().map(|s| s.2).fold(f64::INFINITY, f64::min);
        let tilt = seen.iter().map(|s| s.3.abs().max(s.4.abs())).fold(0.0, f64::max);
        assert!(lowest > 0.35 && tilt < 0.5, "{engine}: a fall (lowest base {lowest:.2} m, tilt {tilt:.2} rad)");
        // After 2 s of start-up, the mean forward speed against the command.
        let from = seen.iter().find(|s| s.0 >= 2.0).unwrap();
        let speed = (last.1 - from.1) / (last.0 - from.0);
        eprintln!("{engine}: {speed:.3} m/s over {:.1} s, lowest base {lowest:.3} m, tilt {tilt:.3} rad", last.0 - from.0);
        assert!((0.45..=0.75).contains(&speed), "{engine}: {speed:.3} m/s at a command of 0.6");
    }
}
