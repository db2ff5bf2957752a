use super::geometry_msgs::{POSE_WITH_COVARIANCE, PoseWithCovariance, TWIST_WITH_COVARIANCE, TwistWithCovariance};
use super::ros_message;
use super::std_msgs::{HEADER, Header};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}
ros_message!(Odometry, ODOMETRY, "nav_msgs", [HEADER, POSE_WITH_COVARIANCE, TWIST_WITH_COVARIANCE]);
