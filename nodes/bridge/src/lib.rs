//! `acro bridge`: between the policy node and a robot. The robot's state
//! topics (its joint names and order, mapped by a name table) become the
//! policy's inputs; the policy's `/joint_targets` go through the safety
//! layer (`acro_safety`) to the robot's command interface: a ros2_control
//! forward position controller, a one-point JointTrajectory, or a per-joint
//! PD command.

pub mod config;
pub mod cycle;
pub mod intake;
pub mod interface;
pub mod node;

pub use config::BridgeConfig;
