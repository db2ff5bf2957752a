use super::builtin_interfaces::{TIME, Time};
use super::ros_message;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}
ros_message!(Clock, CLOCK, "rosgraph_msgs", [TIME]);
