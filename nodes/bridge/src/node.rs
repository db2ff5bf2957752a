//! The bridge node's loop: robot state in (renamed for the policy), policy
//! targets in, one safety cycle per period, one robot command out.

use crate::config::BridgeConfig;
use crate::interface::{RobotCommand, command, model_joints, policy_joint_state};
use acro_msgs::acrobotics_msgs::{BridgeStatus, FootContacts, JointPdCommand};
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::grid_map_msgs::GridMap;
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::{Imu, JointState};
use acro_msgs::std_msgs::{Bool, Float64MultiArray, Header};
use acro_msgs::trajectory_msgs::JointTrajectory;
use acro_node::{AcroNode, NodeSettings, Pub, QosPreset, Rate, Sub};
use acro_robot::JOINT_NAMES;
use acro_safety::{Mode, PolicyCommand, Request, RobotState, SafetyLayer, Transition};
use anyhow::Result;
use std::time::{Duration, Instant};

enum CommandPub {
    Forward(Pub<Float64MultiArray>),
    Trajectory(Pub<JointTrajectory>),
    Pd(Pub<JointPdCommand>),
}

impl CommandPub {
    fn publish(&self, command: RobotCommand) {
        match (self, command) {
            (CommandPub::Forward(p), RobotCommand::Forward(m)) => p.publish(m),
            (CommandPub::Trajectory(p), RobotCommand::Trajectory(m)) => p.publish(m),
            (CommandPub::Pd(p), RobotCommand::Pd(m)) => p.publish(m),
            _ => unreachable!("the command shape follows config.output"),
        }
    }
}

/// Targets by our joint names; non-finite values pass (the safety layer
/// faults on them), a missing joint refuses the message.
fn targets_by_name(message: &JointState) -> Result<[f64; 12], String> {
    let mut t = [0.0; 12];
    for (i, joint) in JOINT_NAMES.iter().enumerate() {
        let k = message.name.iter().position(|n| n == joint).ok_or_else(|| format!("lacks joint {joint}"))?;
        t[i] = *message.position.get(k).ok_or_else(|| format!("has no position for {joint}"))?;
    }
    Ok(t)
}

fn report(transition: &Transition) {
    if transition.to == "FAULT" {
        tracing::error!("{} -> {}: {}", transition.from, transition.to, transition.reason);
    } else {
        tracing::info!("{} -> {}: {}", transition.from, transition.to, transition.reason);
    }
}

fn status(safety: &SafetyLayer, now: f64, stamp: Time, refused: (u64, u64)) -> BridgeStatus {
    let state = match safety.mode() {
        Mode::Disarmed => BridgeStatus::DISARMED,
        Mode::SoftStart { .. } => BridgeStatus::SOFT_START,
        Mode::Running => BridgeStatus::RUNNING,
        Mode::Fault { .. } => BridgeStatus::FAULT,
    };
    BridgeStatus {
        header: Header::new(stamp, ""),
        state,
        state_name: safety.mode().name().into(),
        reason: safety.last_reason.clone(),
        estop_latched: safety.estop_latched(),
        soft_start_progress: safety.soft_start_progress(now),
        commands_forwarded: safety.commands_forwarded,
        targets_clipped: safety.targets_clipped,
        faults: safety.faults,
        damping_values_gated: safety.damping_values_gated,
        state_messages_refused: refused.0,
        target_messages_refused: refused.1,
    }
}

pub async fn run(config: BridgeConfig, settings: NodeSettings) -> Result<()> {
    config.validate()?;
    let order = config.controller_order()?;
    let robot_names = config.robot_names();
    let mut safety = SafetyLayer::new(config.safety.clone())?;
    let mut node = AcroNode::new(settings)?;
    let ns = config.policy_namespace.trim_end_matches('/').to_string();
    let policy_topic = |t: &str| format!("{ns}/{t}");
    let r = &config.robot;
    let robot_joints: Sub<JointState> = node.subscribe(&r.joint_states, QosPreset::SensorData)?;
    let robot_imu: Sub<Imu> = node.subscribe(&r.imu, QosPreset::SensorData)?;
    let robot_odometry: Sub<Odometry> = node.subscribe(&r.odometry, QosPreset::SensorData)?;
    let robot_map: Sub<GridMap> = node.subscribe(&r.elevation_map, QosPreset::SensorData)?;
    let robot_feet: Sub<FootContacts> = node.subscribe(&r.foot_contacts, QosPreset::SensorData)?;
    let to_policy_joints: Pub<JointState> = node.publisher(&policy_topic("joint_states"), QosPreset::SensorData)?;
    let to_policy_imu: Pub<Imu> = node.publisher(&policy_topic("imu"), QosPreset::SensorData)?;
    let to_policy_odometry: Pub<Odometry> = node.publisher(&policy_topic("odometry"), QosPreset::SensorData)?;
    let to_policy_map: Pub<GridMap> = node.publisher(&policy_topic("elevation_map"), QosPreset::SensorData)?;
    let to_policy_feet: Pub<FootContacts> = node.publisher(&policy_topic("foot_contacts"), QosPreset::SensorData)?;
    let policy_targets: Sub<JointState> = node.subscribe(&policy_topic("joint_targets"), QosPreset::Command)?;
    let arm: Sub<Bool> = node.subscribe("/bridge/arm", QosPreset::Command)?;
    let estop: Sub<Bool> = node.subscribe("/bridge/estop", QosPreset::Command)?;
    let status_pub: Pub<BridgeStatus> = node.publisher("/bridge/status", QosPreset::Latched)?;
    // The model the policy drives, latched for RViz and Foxglove (a real
    // robot's own description, if it publishes one, is the robot's business).
    let description: Pub<acro_msgs::std_msgs::StringMsg> = node.publisher("/robot_description", QosPreset::Latched)?;
    description.publish(acro_msgs::std_msgs::StringMsg { data: acro_robot::ANYMAL_C_URDF.to_string() });
    let command_pub = match config.output.as_str() {
        "joint_trajectory" => CommandPub::Trajectory(node.publisher(&config.command_topic, QosPreset::Command)?),
        "pd_command" => CommandPub::Pd(node.publisher(&config.command_topic, QosPreset::Command)?),
        _ => CommandPub::Forward(node.publisher(&config.command_topic, QosPreset::Command)?),
    };
    tracing::info!(
        "bridge: {} on {} at {} Hz; robot joints {:?}; policy topics under {ns}/; disarmed (arm on /bridge/arm)",
        config.output,
        config.command_topic,
        config.rate_hz,
        config.robot.joint_names
    );
    let started = Instant::now();
    let mut rate = Rate::new(acro_node::Clock::Wall, Duration::from_secs_f64(1.0 / config.rate_hz));
    let mut joints: Option<([f64; 12], [f64; 12], f64)> = None;
    let mut attitude: Option<(f64, f64, f64)> = None;
    let mut latest_command: Option<PolicyCommand> = None;
    let mut auto_armed = false;
    let mut last_status = Instant::now() - Duration::from_secs(1);
    // Refused: undecodable (malformed) or unusable (dropped: a missing joint, say).
    let refused = |joints: &Sub<JointState>, targets: &Sub<JointState>| {
        let (j, t) = (joints.stats().snapshot(), targets.stats().snapshot());
        (j.malformed + j.dropped, t.malformed + t.dropped)
    };
    status_pub.publish(status(&safety, 0.0, node.now(), (0, 0)));
    loop {
        tokio::select! {
            _ = rate.tick() => {}
            _ = acro_node::shutdown_signal() => break,
        }
        let now = started.elapsed().as_secs_f64();
        while let Some((m, _)) = robot_joints.try_recv() {
            match model_joints(&m, &robot_names) {
                Ok((q, qd)) => {
                    to_policy_joints.publish(policy_joint_state(&m, &q, &qd));
                    joints = Some((q, qd, now));
                }
                Err(reason) => robot_joints.refuse(&reason),
            }
        }
        while let Some((m, _)) = robot_imu.try_recv() {
            let o = m.orientation;
            let [roll, pitch, _] = acro_obs::roll_pitch_yaw([o.x, o.y, o.z, o.w]);
            attitude = Some((roll, pitch, now));
            to_policy_imu.publish(m);
        }
        while let Some((m, _)) = robot_odometry.try_recv() {
            to_policy_odometry.publish(m);
        }
        while let Some((m, _)) = robot_map.try_recv() {
            to_policy_map.publish(m);
        }
        while let Some((m, _)) = robot_feet.try_recv() {
            to_policy_feet.publish(m);
        }
        while let Some((m, _)) = policy_targets.try_recv() {
            match targets_by_name(&m) {
                Ok(targets) => latest_command = Some(PolicyCommand { targets, received: now }),
                Err(reason) => policy_targets.refuse(&reason),
            }
        }
        let state = match (joints, attitude) {
            (Some((positions, velocities, t1)), Some((roll, pitch, t2))) => Some(RobotState { positions, velocities, roll, pitch, received: t1.min(t2) }),
            _ => None,
        };
        let mut transitions = Vec::new();
        while let Some((m, _)) = estop.try_recv() {
            if m.data {
                transitions.extend(safety.request(Request::EStop, state.as_ref(), now));
            }
        }
        while let Some((m, _)) = arm.try_recv() {
            let request = if m.data { Request::Arm } else { Request::Disarm };
            transitions.extend(safety.request(request, state.as_ref(), now));
        }
        if config.arm_after > 0.0 && !auto_armed && now >= config.arm_after && state.is_some() {
            auto_armed = true;
            transitions.extend(safety.request(Request::Arm, state.as_ref(), now));
        }
        let (output, transition) = safety.cycle(now, state.as_ref(), latest_command.as_ref());
        transitions.extend(transition);
        // Without any robot state a position-only interface gets nothing (a
        // pose it never reported is no damping); kp 0 needs no pose.
        if state.is_some() || config.output == "pd_command" {
            command_pub.publish(command(&config, &order, &output, node.now()));
        }
        for t in &transitions {
            report(t);
        }
        if !transitions.is_empty() || last_status.elapsed() >= Duration::from_millis(100) {
            status_pub.publish(status(&safety, now, node.now(), refused(&robot_joints, &policy_targets)));
            last_status = Instant::now();
        }
    }
    tracing::info!("bridge stopped in {}; {} commands forwarded, {} faults", safety.mode().name(), safety.commands_forwarded, safety.faults);
    drop((robot_joints, robot_imu, robot_odometry, robot_map, robot_feet, policy_targets, arm, estop));
    drop((to_policy_joints, to_policy_imu, to_policy_odometry, to_policy_map, to_policy_feet, status_pub, command_pub, description));
    node.close().await;
    Ok(())
}
