//! The ROS 2 grid_map messages (the ROS 2 GridMapInfo has no header; it
//! moved to GridMap), so a real `elevation_mapping` output is understood.

use super::geometry_msgs::{POSE, Pose};
use super::ros_message;
use super::std_msgs::{FLOAT32_MULTI_ARRAY, Float32MultiArray, HEADER, Header};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct GridMapInfo {
    pub resolution: f64,
    pub length_x: f64,
    pub length_y: f64,
    pub pose: Pose,
}
ros_message!(GridMapInfo, GRID_MAP_INFO, "grid_map_msgs", [POSE]);

/// Layers are column-major matrices; `data[i].layout.dim[0]` is
/// `column_index`, `dim[1]` is `row_index` (grid_map_ros convention).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct GridMap {
    pub header: Header,
    pub info: GridMapInfo,
    pub layers: Vec<String>,
    pub basic_layers: Vec<String>,
    pub data: Vec<Float32MultiArray>,
    pub outer_start_index: u16,
    pub inner_start_index: u16,
}
ros_message!(GridMap, GRID_MAP, "grid_map_msgs", [HEADER, GRID_MAP_INFO, FLOAT32_MULTI_ARRAY]);
