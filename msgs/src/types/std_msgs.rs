use super::builtin_interfaces::{TIME, Time};
use super::ros_message;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}
ros_message!(Header, HEADER, "std_msgs", [TIME]);

impl Header {
    pub fn new(stamp: Time, frame_id: impl Into<String>) -> Header {
        Header { stamp, frame_id: frame_id.into() }
    }
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Bool {
    pub data: bool,
}
ros_message!(Bool, BOOL, "std_msgs", []);

/// `std_msgs/String` (named `StringMsg` in Rust to keep `String` usable).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StringMsg {
    pub data: String,
}
pub static STRING: crate::MsgDef = crate::MsgDef { package: "std_msgs", name: "String", text: include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/defs/std_msgs/msg/String.msg")), dependencies: &[] };
impl crate::RosMessage for StringMsg {
    fn definition() -> &'static crate::MsgDef {
        &STRING
    }
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    pub label: String,
    pub size: u32,
    pub stride: u32,
}
ros_message!(MultiArrayDimension, MULTI_ARRAY_DIMENSION, "std_msgs", []);

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    pub dim: Vec<MultiArrayDimension>,
    pub data_offset: u32,
}
ros_message!(MultiArrayLayout, MULTI_ARRAY_LAYOUT, "std_msgs", [MULTI_ARRAY_DIMENSION]);

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Float32MultiArray {
    pub layout: MultiArrayLayout,
    pub data: Vec<f32>,
}
ros_message!(Float32MultiArray, FLOAT32_MULTI_ARRAY, "std_msgs", [MULTI_ARRAY_LAYOUT]);

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Float64MultiArray {
    pub layout: MultiArrayLayout,
    pub data: Vec<f64>,
}
ros_message!(Float64MultiArray, FLOAT64_MULTI_ARRAY, "std_msgs", [MULTI_ARRAY_LAYOUT]);
