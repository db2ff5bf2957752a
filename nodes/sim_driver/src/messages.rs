//! Robot state → ROS messages (SPEC section 4 frames: `odom` → `base`,
//! twist in the base frame, grid_map layout for the elevation map).

use acro_msgs::acrobotics_msgs::FootContacts;
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::geometry_msgs::{Point, Pose, PoseArray, Quaternion, Transform, TransformStamped, Vector3};
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::{Imu, JointState};
use acro_msgs::std_msgs::Header;
use acro_msgs::tf2_msgs::TFMessage;
use acro_physics::{ImuReading, RobotState};
use acro_robot::{FOOT_NAMES, JOINT_NAMES};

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

/// The true pose and twist, as `/odometry` carries the estimate.
pub fn ground_truth_odometry(truth: &crate::driver::GroundTruth, stamp: Time) -> Odometry {
    let mut odometry = Odometry { header: Header::new(stamp, ODOM_FRAME), child_frame_id: BASE_FRAME.into(), ..Default::default() };
    let [x, y, z] = truth.position;
    odometry.pose.pose = Pose { position: Point { x, y, z }, orientation: quaternion(truth.orientation) };
    odometry.twist.twist.linear = vector(truth.linear_velocity);
    odometry.twist.twist.angular = vector(truth.angular_velocity);
    odometry
}

pub fn foot_contacts(state: &RobotState, stamp: Time) -> FootContacts {
    FootContacts {
        header: Header::new(stamp, BASE_FRAME),
        names: FOOT_NAMES.iter().map(|n| n.to_string()).collect(),
        in_contact: state.foot_contact.to_vec(),
        normal_force: state.foot_normal_force.to_vec(),
        body_contacts: state.body_contacts.iter().map(|name| name.to_string()).collect(),
    }
}

/// Where each foot touches the terrain (the point on its sphere), in
/// `odom`, one pose per foot in `/foot_contacts`' order; a foot in the air
/// has a NaN position. Orientation is the identity.
pub fn foot_contact_points(state: &RobotState, stamp: Time) -> PoseArray {
    let poses = state
        .foot_contact_point
        .iter()
        .map(|point| {
            let [x, y, z] = point.unwrap_or([f64::NAN; 3]);
            Pose { position: Point { x, y, z }, orientation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 } }
        })
        .collect();
    PoseArray { header: Header::new(stamp, ODOM_FRAME), poses }
}

/// `odom → base` and every moving joint's transform (parent link → child
/// link) from the joint positions, as robot_state_publisher puts them on `/tf`.
pub fn tf(state: &RobotState, model: &acro_robot::RobotModel, stamp: Time) -> TFMessage {
    let mut transforms = vec![TransformStamped {
        header: Header::new(stamp, ODOM_FRAME),
        child_frame_id: BASE_FRAME.into(),
        transform: Transform { translation: vector(state.base_position), rotation: quaternion(state.base_orientation) },
    }];
    transforms.extend(acro_robot::kinematics::joint_transforms(model, &state.joint_positions).into_iter().filter(|t| !t.fixed).map(|t| link_transform(t, stamp)));
    TFMessage { transforms }
}

/// The fixed joints' transforms, for the latched `/tf_static` (None when the model has none).
pub fn tf_static(model: &acro_robot::RobotModel, stamp: Time) -> Option<TFMessage> {
    let transforms: Vec<TransformStamped> = acro_robot::kinematics::joint_transforms(model, &[0.0; 12]).into_iter().filter(|t| t.fixed).map(|t| link_transform(t, stamp)).collect();
    (!transforms.is_empty()).then_some(TFMessage { transforms })
}

fn link_transform(t: acro_robot::kinematics::LinkTransform, stamp: Time) -> TransformStamped {
    TransformStamped::new(stamp, &t.parent, &t.child, t.translation, t.rotation)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tf_tree_puts_every_link_where_the_physics_has_it() {
        let config = crate::config::SimDriverConfig::default();
        let mut world = crate::driver::World::new(&config, 1).unwrap();
        let mut targets = acro_robot::DEFAULT_JOINT_POSITIONS;
        targets[1] += 0.3;
        targets[11] -= 0.4;
        let message = JointState { name: JOINT_NAMES.iter().map(|s| s.to_string()).collect(), position: targets.to_vec(), ..Default::default() };
        for _ in 0..200 {
            world.set_targets_from(&message);
            world.step();
        }
        let state = world.sim.state();
        let model = acro_robot::RobotModel::anymal_c();
        let tf = tf(&state, &model, Time::ZERO);
        assert_eq!(tf.transforms.len(), 13, "odom -> base and the 12 joints");
        // Chain the message's transforms from odom, as a tf listener does.
        let pose = |t: &Transform| {
            nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::new(t.translation.x, t.translation.y, t.translation.z),
                nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z)),
            )
        };
        let mut world_poses = std::collections::HashMap::from([(ODOM_FRAME.to_string(), nalgebra::Isometry3::identity())]);
        while world_poses.len() < tf.transforms.len() + 1 {
            for t in &tf.transforms {
                if let Some(parent) = world_poses.get(&t.header.frame_id).copied() {
                    world_poses.entry(t.child_frame_id.clone()).or_insert(parent * pose(&t.transform));
                }
            }
        }
        let mut worst: f64 = 0.0;
        let bodies = world.sim.body_poses();
        assert_eq!(bodies.len(), 13, "the base and 12 leg links");
        for (name, position, _) in bodies {
            let from_tf = world_poses.get(&name).unwrap_or_else(|| panic!("/tf has no frame {name}"));
            let error = (from_tf.translation.vector - nalgebra::Vector3::from(position)).norm();
            worst = worst.max(error);
        }
        eprintln!("worst link position error from /tf: {worst:e} m");
        assert!(worst < 1e-3, "a link is {worst} m from where the physics has it");
    }
}
