use super::builtin_interfaces::{DURATION, Duration};
use super::ros_message;
use super::std_msgs::{HEADER, Header};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointTrajectoryPoint {
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    pub accelerations: Vec<f64>,
    pub effort: Vec<f64>,
    pub time_from_start: Duration,
}
ros_message!(JointTrajectoryPoint, JOINT_TRAJECTORY_POINT, "trajectory_msgs", [DURATION]);

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointTrajectory {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub points: Vec<JointTrajectoryPoint>,
}
ros_message!(JointTrajectory, JOINT_TRAJECTORY, "trajectory_msgs", [HEADER, JOINT_TRAJECTORY_POINT]);
