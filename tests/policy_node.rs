//! Sim driver + policy node as real processes: the shipped stand-still
//! model keeps the robot standing, and when the inputs stop the policy
//! stops publishing targets within its bound and says why.

mod support;

use acro_msgs::acrobotics_msgs::PolicyStatus;
use acro_msgs::geometry_msgs::{Twist, Vector3};
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::JointState;
use acro_node::{AcroNode, NodeSettings, QosPreset};
use std::time::{Duration, Instant};
use support::*;

#[test]
fn stand_still_policy_keeps_the_robot_standing_and_stops_on_stale_inputs() {
    let domain = 56;
    let mut sim = command_in_domain(acro(), domain);
    sim.args(["sim"]);
    let sim = ChildGuard::spawn("acro sim", sim);
    let mut policy = command_in_domain(acro(), domain);
    policy.args(["policy", "--model", repo_root().join("policy_models/stand_still.onnx").to_str().unwrap(), "--max-input-age", "0.1"]);
    let _policy = ChildGuard::spawn("acro policy", policy);

    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async move {
        let mut settings = NodeSettings::new("policy_observer");
        settings.domain_id = Some(domain);
        let mut node = AcroNode::new(settings).unwrap();
        let targets = node.subscribe::<JointState>("/joint_targets", QosPreset::Command).unwrap();
        let odometry = node.subscribe::<Odometry>("/odometry", QosPreset::SensorData).unwrap();
        let status = node.subscribe::<PolicyStatus>("/policy/status", QosPreset::Latched).unwrap();

        // Wait for the first target, then watch 10 s.
        let (first, _) = tokio::time::timeout(Duration::from_secs(40), targets.recv()).await.expect("the policy publishes targets");
        assert_eq!(first.name, acro_robot::JOINT_NAMES);
        let start = Instant::now();
        let mut count = 0u32;
        let mut heights = Vec::new();
        let mut worst_tilt: f64 = 0.0;
        while start.elapsed() < Duration::from_secs(10) {
            tokio::time::sleep(Duration::from_millis(20)).await;
            while let Some((t, _)) = targets.try_recv() {
                for (q, q0) in t.position.iter().zip(acro_robot::DEFAULT_JOINT_POSITIONS) {
                    assert!((q - q0).abs() < 1e-6, "stand-still targets are the default pose: {:?}", t.position);
                }
                count += 1;
            }
            while status.try_recv().is_some() {}
            while let Some((o, _)) = odometry.try_recv() {
                let q = o.pose.pose.orientation;
                let [roll, pitch, _] = acro_obs::roll_pitch_yaw([q.x, q.y, q.z, q.w]);
                worst_tilt = worst_tilt.max(roll.abs()).max(pitch.abs());
                heights.push(o.pose.pose.position.z);
            }
        }
        // 50 Hz for 10 s (the machine may be busy: at least 70 %).
        assert!(count >= 350, "{count} targets in 10 s");
        let last_height = *heights.last().expect("odometry");
        assert!((0.50..=0.56).contains(&last_height), "base height {last_height}");
        assert!(worst_tilt < 0.05, "tilt {worst_tilt}");

        // Flood /cmd_vel with speeds outside the trained range and NaN: each
        // is refused and counted, the node keeps publishing targets.
        let cmd_vel = node.publisher::<Twist>("/cmd_vel", QosPreset::Command).unwrap();
        tokio::time::sleep(Duration::from_millis(500)).await; // discovery
        for k in 0..2000 {
            let x = match k % 3 {
                0 => 5.0,
                1 => f64::NAN,
                _ => -1.0,
            };
            cmd_vel.publish(Twist { linear: Vector3 { x, y: 0.0, z: 0.0 }, angular: Vector3::default() });
            if k % 100 == 0 {
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
        }
        let flood_end = Instant::now();
        let refused = loop {
            let (s, _) = tokio::time::timeout(Duration::from_secs(5), status.recv()).await.expect("status after the flood");
            if s.refused_messages >= 500 || flood_end.elapsed() > Duration::from_secs(10) {
                break s;
            }
        };
        assert!(refused.refused_messages >= 500 && refused.active, "{refused:?}");
        // ... counted against /cmd_vel itself.
        let k = refused.counted_inputs.iter().position(|t| t.ends_with("cmd_vel")).expect("cmd_vel counted");
        assert!(refused.input_refused[k] >= 500, "{refused:?}");
        while targets.try_recv().is_some() {}
        tokio::time::timeout(Duration::from_secs(2), targets.recv()).await.expect("targets go on after the flood");
        drop(cmd_vel);

        // Stop the inputs: kill the sim, then time how long targets keep coming.
        drop(sim);
        let killed = Instant::now();
        let mut last_target = killed;
        while killed.elapsed() < Duration::from_secs(2) {
            tokio::time::sleep(Duration::from_millis(5)).await;
            while targets.try_recv().is_some() {
                last_target = Instant::now();
            }
        }
        let silent_after = (last_target - killed).as_secs_f64();
        assert!(silent_after < 0.3, "targets went on for {silent_after} s after the inputs stopped (bound 0.1 s)");
        // And the status says why.
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            let (s, _) = tokio::time::timeout_at(deadline.into(), status.recv()).await.expect("status");
            if !s.active {
                assert!(s.inactive_reason.contains("s old"), "{}", s.inactive_reason);
                assert!(s.steps > 350);
                break;
            }
        }
        drop((targets, odometry, status));
        node.close().await;
    });
}

#[test]
fn a_model_whose_actions_are_nan_publishes_no_target_and_says_why() {
    // Finite on a zero observation (it passes the load check), NaN on every real one.
    let dir = scratch_dir("nan_policy");
    let made = std::process::Command::new(python()).arg(peer_script("bad_models.py")).arg(repo_root().join("policy_models/stand_still.onnx")).arg(&dir).status().unwrap();
    assert!(made.success());
    let domain = 63;
    let mut sim = command_in_domain(acro(), domain);
    sim.args(["sim"]);
    let _sim = ChildGuard::spawn("acro sim", sim);
    let mut policy = command_in_domain(acro(), domain);
    policy.args(["policy", "--model", dir.join("nan_on_input.onnx").to_str().unwrap()]);
    let _policy = ChildGuard::spawn("acro policy", policy);
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async move {
        let mut settings = NodeSettings::new("nan_observer");
        settings.domain_id = Some(domain);
        let mut node = AcroNode::new(settings).unwrap();
        let targets = node.subscribe::<JointState>("/joint_targets", QosPreset::Command).unwrap();
        let status = node.subscribe::<PolicyStatus>("/policy/status", QosPreset::Latched).unwrap();
        // The sim's inputs arrive; every inference is NaN: the status counts
        // them and says why, and not one target goes out.
        let deadline = Instant::now() + Duration::from_secs(40);
        let last = loop {
            let (s, _) = tokio::time::timeout_at(deadline.into(), status.recv()).await.expect("a status counting non-finite actions");
            if s.nonfinite_actions >= 50 {
                break s;
            }
        };
        assert!(!last.active && last.inactive_reason.contains("non-finite actions"), "{last:?}");
        assert_eq!(last.steps, 0, "no step completed");
        tokio::time::sleep(Duration::from_millis(500)).await;
        assert!(targets.try_recv().is_none(), "a target was published from NaN actions");
        drop((targets, status));
        node.close().await;
    });
}

/// Lock-step sim + lock-step policy with a random-weight actor: two runs
/// with the same seed produce bit-identical targets, period by period.
#[test]
fn lockstep_sim_and_policy_runs_are_deterministic() {
    let dir = scratch_dir("lockstep_determinism");
    let model = dir.join("random.onnx");
    acro_model::writer::save(&acro_model::ActorWeights::random(9), &acro_model::ModelInfo::standard(), &model).unwrap();
    let run = |domain: u16| -> std::collections::BTreeMap<i64, Vec<u64>> {
        let mut sim = command_in_domain(acro(), domain);
        sim.args(["sim", "--mode", "lockstep", "--terrain", "stairs", "--level", "3", "--seed", "3"]);
        let _sim = ChildGuard::spawn("acro sim", sim);
        let mut policy = command_in_domain(acro(), domain);
        policy.args(["policy", "--mode", "lockstep", "--model", model.to_str().unwrap()]);
        let _policy = ChildGuard::spawn("acro policy", policy);
        let runtime = tokio::runtime::Runtime::new().unwrap();
        runtime.block_on(async move {
            let mut settings = NodeSettings::new("determinism_observer");
            settings.domain_id = Some(domain);
            let mut node = AcroNode::new(settings).unwrap();
            let targets = node.subscribe::<JointState>("/joint_targets", QosPreset::Default).unwrap();
            let mut seen = std::collections::BTreeMap::new();
            let deadline = Instant::now() + Duration::from_secs(60);
            while seen.len() < 150 && Instant::now() < deadline {
                if let Ok((t, _)) = tokio::time::timeout(Duration::from_secs(1), targets.recv()).await {
                    seen.insert(t.header.stamp.to_nanos(), t.position.iter().map(|v| v.to_bits()).collect());
                }
            }
            drop(targets);
            node.close().await;
            seen
        })
    };
    let first = run(57);
    let second = run(58);
    let common: Vec<&i64> = first.keys().filter(|k| second.contains_key(k)).collect();
    assert!(common.len() >= 100, "only {} periods seen in both runs", common.len());
    // The actor is random, so the robot moves: targets are not all the default pose.
    assert!(first.values().any(|t| t.iter().zip(acro_robot::DEFAULT_JOINT_POSITIONS).any(|(b, d)| (f64::from_bits(*b) - d).abs() > 1e-3)));
    for stamp in common {
        assert_eq!(first[stamp], second[stamp], "targets differ at {} ns", stamp);
    }
}
