//! The stack's topic table: each topic's name, message type and QoS preset,
//! in one place. The nodes subscribe and publish through these entries
//! (`AcroNode::subscribe_to` / `publisher_for` take the message type from
//! the entry), `acro bag check-replay` takes its sensor set from here, and
//! `tests/topics_table.rs` holds the README's tables to it.
//!
//! Names without a leading `/` resolve in the node's namespace (the
//! deployment runs the policy in `/acro`); the others are absolute.

use acro_msgs::RosMessage;
use acro_msgs::acrobotics_msgs::{BarkourScore, BridgeStatus, CourseEvent, FootContacts, PolicyStatus};
use acro_msgs::geometry_msgs::{PoseArray, Twist};
use acro_msgs::grid_map_msgs::GridMap;
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::rosgraph_msgs::Clock;
use acro_msgs::sensor_msgs::{Imu, JointState};
use acro_msgs::std_msgs::{Bool, StringMsg};
use acro_msgs::tf2_msgs::TFMessage;
use std::marker::PhantomData;

/// The QoS presets of SPEC section 4 (the node layer turns them into DDS QoS).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QosPreset {
    /// Sensor streams: best effort, keep last 5, volatile (rmw "sensor data").
    SensorData,
    /// Commands: reliable, keep last 1, volatile.
    Command,
    /// Results and goals: reliable, keep last 1, transient local, so a late
    /// subscriber still gets the last value.
    Latched,
    /// Reliable keep-last-10 volatile: rclcpp's default profile.
    Default,
}

/// One topic of the table, typed by its message.
pub struct Topic<M> {
    /// The name; relative names resolve in the node's namespace.
    pub name: &'static str,
    /// The preset every publisher and subscription of it uses.
    pub qos: QosPreset,
    message: PhantomData<fn() -> M>,
}

impl<M> Topic<M> {
    const fn new(name: &'static str, qos: QosPreset) -> Topic<M> {
        Topic { name, qos, message: PhantomData }
    }
}

impl<M: RosMessage> Topic<M> {
    /// `pkg/msg/Type`.
    pub fn type_name(&self) -> String {
        M::definition().ros_name()
    }

    /// The untyped row, for tables and tests.
    pub fn row(&self) -> TopicRow {
        TopicRow { name: self.name, type_name: self.type_name(), qos: self.qos }
    }
}

/// A topic of the table without its type parameter.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicRow {
    /// The name as in [`Topic::name`].
    pub name: &'static str,
    /// `pkg/msg/Type`.
    pub type_name: String,
    /// The QoS preset.
    pub qos: QosPreset,
}

impl TopicRow {
    /// The name as it appears with every node in the root namespace.
    pub fn absolute(&self) -> String {
        if self.name.starts_with('/') { self.name.to_string() } else { format!("/{}", self.name) }
    }
}

// The robot's sensors (sim → policy, course; robot → bridge → policy).
/// Sim time, for nodes with `use_sim_time`.
pub const CLOCK: Topic<Clock> = Topic::new("/clock", QosPreset::SensorData);
/// Joint positions, velocities and torques (200 Hz).
pub const JOINT_STATES: Topic<JointState> = Topic::new("joint_states", QosPreset::SensorData);
/// The base IMU (200 Hz).
pub const IMU: Topic<Imu> = Topic::new("imu", QosPreset::SensorData);
/// The base pose and twist in `odom` (200 Hz).
pub const ODOMETRY: Topic<Odometry> = Topic::new("odometry", QosPreset::SensorData);
/// The sim's true base pose and twist, beside the estimate on `odometry`
/// when a realism profile makes that an estimate (the course node scores on
/// it then). Absolute, as `/clock`: the sim's truth, wherever the robot's
/// topics are namespaced (behind the bridge, `/robot/...`).
pub const GROUND_TRUTH_ODOMETRY: Topic<Odometry> = Topic::new("/ground_truth/odometry", QosPreset::SensorData);
/// Which feet (and other bodies) touch the ground.
pub const FOOT_CONTACTS: Topic<FootContacts> = Topic::new("foot_contacts", QosPreset::SensorData);
/// Where the feet touch, for viewers.
pub const FOOT_CONTACT_POINTS: Topic<PoseArray> = Topic::new("foot_contacts/points", QosPreset::SensorData);
/// The robot-centric elevation map (GridMap, layer `elevation`).
pub const ELEVATION_MAP: Topic<GridMap> = Topic::new("elevation_map", QosPreset::SensorData);
/// Every moving link's transform.
pub const TF: Topic<TFMessage> = Topic::new("/tf", QosPreset::Default);
/// Fixed links' transforms, latched.
pub const TF_STATIC: Topic<TFMessage> = Topic::new("/tf_static", QosPreset::Latched);
/// The URDF, latched, as robot_state_publisher offers it.
pub const ROBOT_DESCRIPTION: Topic<StringMsg> = Topic::new("/robot_description", QosPreset::Latched);
// The policy.
/// The policy's joint position targets (50 Hz).
pub const JOINT_TARGETS: Topic<JointState> = Topic::new("joint_targets", QosPreset::Command);
/// The policy's state, inputs and loop timing.
pub const POLICY_STATUS: Topic<PolicyStatus> = Topic::new("/policy/status", QosPreset::Latched);
/// The commanded velocity (the course sends its speed here).
pub const CMD_VEL: Topic<Twist> = Topic::new("cmd_vel", QosPreset::Command);
// The course.
/// The course's goal points, latched.
pub const COURSE_GOALS: Topic<PoseArray> = Topic::new("/course/goals", QosPreset::Latched);
/// Gates, trips, falls and the end of each run.
pub const COURSE_EVENTS: Topic<CourseEvent> = Topic::new("/course/events", QosPreset::Default);
/// Each run's score, latched.
pub const COURSE_SCORE: Topic<BarkourScore> = Topic::new("/course/score", QosPreset::Latched);
/// Restart the sim with the seed in the text (empty: the next seed).
pub const SIM_RESET: Topic<StringMsg> = Topic::new("/sim/reset", QosPreset::Command);
// The bridge.
/// Arm (true) or disarm the bridge.
pub const BRIDGE_ARM: Topic<Bool> = Topic::new("/bridge/arm", QosPreset::Command);
/// Emergency stop: latches the bridge in damping.
pub const BRIDGE_ESTOP: Topic<Bool> = Topic::new("/bridge/estop", QosPreset::Command);
/// The bridge's safety state, counters and loop timing.
pub const BRIDGE_STATUS: Topic<BridgeStatus> = Topic::new("/bridge/status", QosPreset::Latched);

/// The lock-step sensor set, by absolute name: a policy acts once all of
/// these carry the same control-period stamp (`completes_a_set`), in this
/// order. (Spelled out: a const cannot prefix the entries' names; a test
/// holds them equal.)
pub const LOCKSTEP_SENSORS: [&str; 5] = ["/joint_states", "/imu", "/odometry", "/foot_contacts", "/elevation_map"];

/// Every topic the sim, policy and course nodes use (the README's first table).
pub fn sim_stack() -> Vec<TopicRow> {
    vec![
        CLOCK.row(),
        JOINT_STATES.row(),
        IMU.row(),
        ODOMETRY.row(),
        GROUND_TRUTH_ODOMETRY.row(),
        FOOT_CONTACTS.row(),
        FOOT_CONTACT_POINTS.row(),
        ELEVATION_MAP.row(),
        TF.row(),
        ROBOT_DESCRIPTION.row(),
        JOINT_TARGETS.row(),
        POLICY_STATUS.row(),
        CMD_VEL.row(),
        COURSE_GOALS.row(),
        COURSE_EVENTS.row(),
        COURSE_SCORE.row(),
        SIM_RESET.row(),
    ]
}

/// The bridge's own topics (its robot-side and policy-side sensor topics
/// are the sensor entries above under its configured prefixes).
pub fn bridge() -> Vec<TopicRow> {
    vec![BRIDGE_ARM.row(), BRIDGE_ESTOP.row(), BRIDGE_STATUS.row(), TF.row(), ROBOT_DESCRIPTION.row()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_carry_the_ros_type_and_an_absolute_name() {
        let rows = sim_stack();
        let joint_states = rows.iter().find(|r| r.name == "joint_states").unwrap();
        assert_eq!((joint_states.absolute().as_str(), joint_states.type_name.as_str()), ("/joint_states", "sensor_msgs/msg/JointState"));
        let mut names: Vec<String> = rows.iter().map(TopicRow::absolute).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), rows.len(), "each topic once");
        let sensors = [JOINT_STATES.row(), IMU.row(), ODOMETRY.row(), FOOT_CONTACTS.row(), ELEVATION_MAP.row()];
        assert_eq!(LOCKSTEP_SENSORS.to_vec(), sensors.iter().map(TopicRow::absolute).collect::<Vec<_>>());
    }
}
