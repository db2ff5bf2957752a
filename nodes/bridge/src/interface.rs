//! The robot side: its joint states in our order, and our safety output as
//! the robot's command message.

use crate::config::{BridgeConfig, CommandOutput};
use acro_msgs::acrobotics_msgs::JointPdCommand;
use acro_msgs::builtin_interfaces::{Duration as RosDuration, Time};
use acro_msgs::sensor_msgs::JointState;
use acro_msgs::std_msgs::{Float64MultiArray, Header};
use acro_msgs::trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};
use acro_robot::JOINT_NAMES;
use acro_safety::Output;

/// Positions and velocities in model order from the robot's message.
pub fn model_joints(message: &JointState, robot_names: &[String]) -> Result<([f64; 12], [f64; 12]), acro_robot_io::Refused> {
    use acro_robot_io::Refused;
    let mut q = [0.0; 12];
    let mut qd = [0.0; 12];
    for (i, name) in robot_names.iter().enumerate() {
        let k = message.name.iter().position(|n| n == name).ok_or_else(|| Refused::Invalid(format!("lacks joint {name} ({})", JOINT_NAMES[i])))?;
        q[i] = *message.position.get(k).ok_or_else(|| Refused::Invalid(format!("has no position for {name}")))?;
        qd[i] = message.velocity.get(k).copied().unwrap_or(0.0);
    }
    Ok((q, qd))
}

/// Our names and model order, for the policy.
pub fn policy_joint_state(message: &JointState, q: &[f64; 12], qd: &[f64; 12]) -> JointState {
    JointState { header: message.header.clone(), name: JOINT_NAMES.iter().map(|s| s.to_string()).collect(), position: q.to_vec(), velocity: qd.to_vec(), effort: Vec::new() }
}

pub enum RobotCommand {
    Forward(Float64MultiArray),
    Trajectory(JointTrajectory),
    Pd(JointPdCommand),
}

/// The safety output as the configured command. Interfaces that carry only
/// positions express damping as the measured pose (the robot's PD loop then
/// applies only −kd·q̇), as the safety layer's gate made it: finite and
/// inside the joint limits whatever the robot reported.
pub fn command(config: &BridgeConfig, order: &[usize], output: &Output, stamp: Time) -> RobotCommand {
    let (targets, kp, kd) = match output {
        Output::Position { targets, kp, kd } => (*targets, *kp, *kd),
        Output::Damping { kd, hold } => (*hold, 0.0, *kd),
    };
    let in_order: Vec<f64> = order.iter().map(|&i| targets[i]).collect();
    match config.output {
        CommandOutput::JointTrajectory => RobotCommand::Trajectory(JointTrajectory {
            header: Header::new(stamp, ""),
            joint_names: config.robot.joint_names.clone(),
            points: vec![JointTrajectoryPoint { positions: in_order, time_from_start: RosDuration::from_nanos((1e9 / config.rate_hz) as i64), ..Default::default() }],
        }),
        CommandOutput::PdCommand => RobotCommand::Pd(JointPdCommand {
            header: Header::new(stamp, ""),
            name: config.robot.joint_names.clone(),
            velocity: vec![0.0; 12],
            kp: vec![kp; 12],
            kd: vec![kd; 12],
            effort: vec![0.0; 12],
            position: in_order,
        }),
        CommandOutput::ForwardPosition => RobotCommand::Forward(Float64MultiArray { data: in_order, ..Default::default() }),
    }
}
