//! The project's own messages (`msgs/defs/acrobotics_msgs/msg`).

use super::geometry_msgs::{POINT, Point};
use super::ros_message;
use super::std_msgs::{HEADER, Header};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FootContacts {
    pub header: Header,
    pub names: Vec<String>,
    pub in_contact: Vec<bool>,
    pub normal_force: Vec<f64>,
    pub body_contacts: Vec<String>,
}
ros_message!(FootContacts, FOOT_CONTACTS, "acrobotics_msgs", [HEADER]);

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CourseEvent {
    pub header: Header,
    pub kind: u8,
    pub run_index: u32,
    pub obstacle: String,
    pub gate_index: u32,
    pub run_time: f64,
    pub position: Point,
    pub detail: String,
}
ros_message!(CourseEvent, COURSE_EVENT, "acrobotics_msgs", [HEADER, POINT]);

impl CourseEvent {
    pub const START: u8 = 0;
    pub const GATE_PASSED: u8 = 1;
    pub const OBSTACLE_COMPLETED: u8 = 2;
    pub const OBSTACLE_FAILED: u8 = 3;
    pub const TRIP: u8 = 4;
    pub const FINISH: u8 = 5;
    pub const TIMEOUT: u8 = 6;
    pub const ABORTED: u8 = 7;
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BarkourScore {
    pub header: Header,
    pub run_index: u32,
    pub seed: u64,
    pub completed: bool,
    pub score: f64,
    pub run_time: f64,
    pub expected_time: f64,
    pub commanded_speed: f64,
    pub gates_passed: u32,
    pub gates_total: u32,
    pub obstacles_completed: u32,
    pub obstacles_failed: u32,
    pub trips: u32,
    pub penalties: u32,
    pub mean_torque_squared: f64,
    pub trajectory_length: f64,
    pub obstacle_names: Vec<String>,
    pub obstacle_progress: Vec<f64>,
}
ros_message!(BarkourScore, BARKOUR_SCORE, "acrobotics_msgs", [HEADER]);

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PolicyStatus {
    pub header: Header,
    pub model: String,
    pub model_format_version: u32,
    pub active: bool,
    pub inactive_reason: String,
    pub inference_time_us: f64,
    pub period_error_us: f64,
    pub input_names: Vec<String>,
    pub input_ages: Vec<f64>,
    pub steps: u64,
    pub skipped_stale: u64,
    pub malformed_messages: u64,
    pub nonfinite_actions: u64,
    pub refused_messages: u64,
    pub counted_inputs: Vec<String>,
    pub input_malformed: Vec<u64>,
    pub input_refused: Vec<u64>,
    pub loop_scheduling: String,
    pub memory_locked: bool,
    pub period_error_max_us: f64,
    pub deadlines_missed: u64,
}
ros_message!(PolicyStatus, POLICY_STATUS, "acrobotics_msgs", [HEADER]);

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BridgeStatus {
    pub header: Header,
    pub state: u8,
    pub state_name: String,
    pub reason: String,
    pub estop_latched: bool,
    pub soft_start_progress: f64,
    pub commands_forwarded: u64,
    pub targets_clipped: u64,
    pub faults: u64,
    pub damping_values_gated: u64,
    pub state_messages_refused: u64,
    pub target_messages_refused: u64,
    pub loop_scheduling: String,
    pub memory_locked: bool,
    pub period_error_max_us: f64,
    pub deadlines_missed: u64,
}
ros_message!(BridgeStatus, BRIDGE_STATUS, "acrobotics_msgs", [HEADER]);

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointPdCommand {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
    pub effort: Vec<f64>,
}
ros_message!(JointPdCommand, JOINT_PD_COMMAND, "acrobotics_msgs", [HEADER]);

impl BridgeStatus {
    pub const DISARMED: u8 = 0;
    pub const SOFT_START: u8 = 1;
    pub const RUNNING: u8 = 2;
    pub const FAULT: u8 = 3;
}
