//! Robot state → ROS messages (SPEC section 4 frames: `odom` → `base`,
//! twist in the base frame, grid_map layout for the elevation map).

use acro_msgs::acrobotics_msgs::FootContacts;
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::geometry_msgs::{Point, Pose, Quaternion, Transform, TransformStamped, Vector3};
use acro_msgs::grid_map_msgs::{GridMap, GridMapInfo};
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::{Imu, JointState};
use acro_msgs::std_msgs::{Float32MultiArray, Header, MultiArrayDimension, MultiArrayLayout};
use acro_msgs::tf2_msgs::TFMessage;
use acro_physics::{ImuReading, RobotState};
use acro_robot::{FOOT_NAMES, JOINT_NAMES};
use acro_terrain::grid_map::ElevationGrid;

pub const ODOM_FRAME: &str = "odom";
pub const BASE_FRAME: &str = "base";

fn vector([x, y, z]: [f64; 3]) -> Vector3 {
    Vector3 { x, y, z }
}

fn quaternion([x, y, z, w]: [f64; 4]) -> Quaternion {
    Quaternion { x, y, z, w }
}

pub fn joint_state(state: &RobotState, stamp: Time) -> JointState {
    JointState {
        header: Header::new(stamp, ""),
        name: JOINT_NAMES.iter().map(|n| n.to_string()).collect(),
        position: state.joint_positions.to_vec(),
        velocity: state.joint_velocities.to_vec(),
        effort: state.joint_torques.to_vec(),
    }
}

pub fn imu(reading: &ImuReading, stamp: Time) -> Imu {
    Imu {
        header: Header::new(stamp, BASE_FRAME),
        orientation: quaternion(reading.orientation),
        angular_velocity: vector(reading.angular_velocity),
        linear_acceleration: vector(reading.linear_acceleration),
        ..Default::default()
    }
}

pub fn odometry(state: &RobotState, stamp: Time) -> Odometry {
    let mut odometry = Odometry { header: Header::new(stamp, ODOM_FRAME), child_frame_id: BASE_FRAME.into(), ..Default::default() };
    let [x, y, z] = state.base_position;
    odometry.pose.pose = Pose { position: Point { x, y, z }, orientation: quaternion(state.base_orientation) };
    odometry.twist.twist.linear = vector(state.base_linear_velocity);
    odometry.twist.twist.angular = vector(state.base_angular_velocity);
    odometry
}

pub fn foot_contacts(state: &RobotState, stamp: Time) -> FootContacts {
    FootContacts {
        header: Header::new(stamp, BASE_FRAME),
        names: FOOT_NAMES.iter().map(|n| n.to_string()).collect(),
        in_contact: state.foot_contact.to_vec(),
        normal_force: state.foot_normal_force.to_vec(),
        body_contacts: state.body_contacts.clone(),
    }
}

pub fn tf(state: &RobotState, stamp: Time) -> TFMessage {
    TFMessage {
        transforms: vec![TransformStamped {
            header: Header::new(stamp, ODOM_FRAME),
            child_frame_id: BASE_FRAME.into(),
            transform: Transform { translation: vector(state.base_position), rotation: quaternion(state.base_orientation) },
        }],
    }
}

pub fn grid_map(grid: &ElevationGrid, stamp: Time) -> GridMap {
    let (rows, cols) = (grid.rows as u32, grid.cols as u32);
    GridMap {
        header: Header::new(stamp, ODOM_FRAME),
        info: GridMapInfo {
            resolution: grid.resolution,
            length_x: grid.length_x(),
            length_y: grid.length_y(),
            pose: Pose { position: Point { x: grid.center[0], y: grid.center[1], z: 0.0 }, orientation: Quaternion::default() },
        },
        layers: vec!["elevation".into()],
        basic_layers: vec!["elevation".into()],
        data: vec![Float32MultiArray {
            layout: MultiArrayLayout {
                dim: vec![MultiArrayDimension { label: "column_index".into(), size: cols, stride: rows * cols }, MultiArrayDimension { label: "row_index".into(), size: rows, stride: rows }],
                data_offset: 0,
            },
            data: grid.data.clone(),
        }],
        outer_start_index: 0,
        inner_start_index: 0,
    }
}
