use super::geometry_msgs::{TRANSFORM_STAMPED, TransformStamped};
use super::ros_message;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TFMessage {
    pub transforms: Vec<TransformStamped>,
}
ros_message!(TFMessage, TF_MESSAGE, "tf2_msgs", [TRANSFORM_STAMPED]);
