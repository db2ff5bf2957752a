//! The bridge's DDS side as a pure step: one event (a robot message, a
//! policy command, an operator request) updates the newest inputs that the
//! safety cycle reads ([`BridgeInputs`]) and says what goes on to the
//! policy, renamed. The node's loop only moves messages; the tests below
//! drive the step without DDS.

use crate::cycle::BridgeInputs;
use crate::interface::{model_joints, policy_joint_state};
use acro_msgs::acrobotics_msgs::FootContacts;
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::grid_map_msgs::GridMap;
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::{Imu, JointState};
use acro_msgs::std_msgs::Bool;
use acro_msgs::tf2_msgs::TFMessage;
use acro_robot_io::{Refused, targets_by_name};
use acro_safety::PolicyCommand;

/// What the bridge's loop hears.
#[allow(clippy::large_enum_variant, reason = "one message at a time, handled at once")]
pub enum BridgeEvent {
    Joints(JointState),
    Imu(Imu),
    Odometry(Odometry),
    Map(GridMap),
    Feet(FootContacts),
    Targets(JointState),
    Arm(Bool),
    EStop(Bool),
    Shutdown,
}

/// What goes on to the policy (and `/tf`) after an event.
#[allow(clippy::large_enum_variant, reason = "published at once")]
pub enum Forward {
    /// The joint states in our names and order, and every leg link's transform.
    Joints(JointState, TFMessage),
    Imu(Imu),
    Odometry(Odometry),
    Map(GridMap),
    Feet(FootContacts),
    Nothing,
}

/// The robot's joint names (in model order) and the model for `/tf`.
pub struct Intake {
    pub robot_names: Vec<String>,
    pub model: acro_robot::RobotModel,
}

impl Intake {
    /// One event at `now` (seconds on the cycle's clock) into `inputs`; a
    /// message the bridge cannot use is refused with the reason and changes
    /// nothing. The shutdown is the loop's business.
    pub fn take_in(&self, inputs: &mut BridgeInputs, event: BridgeEvent, now: f64) -> Result<Forward, Refused> {
        Ok(match event {
            BridgeEvent::Joints(m) => {
                let (q, qd) = model_joints(&m, &self.robot_names)?;
                inputs.joints = Some((q, qd, now));
                Forward::Joints(policy_joint_state(&m, &q, &qd), link_transforms(&self.model, &q, m.header.stamp))
            }
            BridgeEvent::Imu(m) => {
                let o = m.orientation;
                let [roll, pitch, _] = acro_obs::roll_pitch_yaw([o.x, o.y, o.z, o.w]);
                inputs.attitude = Some((roll, pitch, now));
                Forward::Imu(m)
            }
            BridgeEvent::Odometry(m) => Forward::Odometry(m),
            BridgeEvent::Map(m) => Forward::Map(m),
            BridgeEvent::Feet(m) => Forward::Feet(m),
            BridgeEvent::Targets(m) => {
                let stamp = m.header.stamp.to_nanos();
                check_order(stamp, inputs.command_stamp)?;
                inputs.command = Some(PolicyCommand { targets: targets_by_name(&m)?, received: now });
                inputs.command_stamp = stamp;
                Forward::Nothing
            }
            BridgeEvent::Arm(m) => {
                inputs.arm_requests += 1;
                inputs.arm = m.data;
                Forward::Nothing
            }
            BridgeEvent::EStop(m) => {
                inputs.estops += u64::from(m.data);
                Forward::Nothing
            }
            BridgeEvent::Shutdown => Forward::Nothing,
        })
    }
}

/// A policy command whose stamp is not newer than the last one taken came
/// late over the network (reordered or duplicated: UDP delivers either)
/// and is refused, counted in `target_messages_refused`. Unstamped
/// commands (0) are not ordered, and a stamp more than `CLOCK_RESTART`
/// back is a restarted clock (a sim reset under sim time), not a late
/// packet. Stamps come from the policy's clock alone, so no clock sync
/// with the robot is needed.
fn check_order(stamp: i64, last: i64) -> Result<(), Refused> {
    const CLOCK_RESTART: i64 = 1_000_000_000;
    if stamp == 0 || last == 0 || stamp > last || last - stamp > CLOCK_RESTART {
        return Ok(());
    }
    Err(Refused::Invalid(format!("is stamped {:.1} ms before the newest command taken: out of order or duplicated", (last - stamp) as f64 * 1e-6)))
}

/// The moving joints' transforms (parent link -> child link) at `q`.
fn link_transforms(model: &acro_robot::RobotModel, q: &[f64; 12], stamp: Time) -> TFMessage {
    let moving = acro_robot::kinematics::joint_transforms(model, q).into_iter().filter(|t| !t.fixed);
    TFMessage { transforms: moving.map(|t| acro_msgs::geometry_msgs::TransformStamped::new(stamp, &t.parent, &t.child, t.translation, t.rotation)).collect() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use acro_robot::JOINT_NAMES;

    fn intake() -> Intake {
        // A robot that names its joints its own way.
        Intake { robot_names: JOINT_NAMES.iter().map(|j| format!("robot/{j}")).collect(), model: acro_robot::RobotModel::anymal_c() }
    }

    /// The robot's joint states, listed in reverse order.
    fn robot_joints(q: impl Fn(usize) -> f64) -> JointState {
        let order: Vec<usize> = (0..12).rev().collect();
        JointState {
            name: order.iter().map(|&i| format!("robot/{}", JOINT_NAMES[i])).collect(),
            position: order.iter().map(|&i| q(i)).collect(),
            velocity: order.iter().map(|&i| -q(i)).collect(),
            ..Default::default()
        }
    }

    #[test]
    fn robot_joints_reach_the_cycle_and_the_policy_in_model_order() {
        let mut inputs = BridgeInputs::default();
        let forward = intake().take_in(&mut inputs, BridgeEvent::Joints(robot_joints(|i| 0.1 * i as f64)), 2.5).unwrap();
        let (q, qd, at) = inputs.joints.unwrap();
        assert_eq!(at, 2.5);
        for i in 0..12 {
            assert!((q[i] - 0.1 * i as f64).abs() < 1e-12 && (qd[i] + 0.1 * i as f64).abs() < 1e-12);
        }
        let Forward::Joints(to_policy, tf) = forward else { panic!("joint states go on to the policy") };
        assert_eq!(to_policy.name, JOINT_NAMES.iter().map(|s| s.to_string()).collect::<Vec<_>>());
        assert_eq!(to_policy.position, q.to_vec());
        assert_eq!(tf.transforms.len(), 12, "one transform per moving joint");
    }

    #[test]
    fn a_robot_message_without_a_joint_is_refused_and_changes_nothing() {
        let mut inputs = BridgeInputs::default();
        let mut m = robot_joints(|_| 0.0);
        m.name.pop();
        m.position.pop();
        let refused = intake().take_in(&mut inputs, BridgeEvent::Joints(m), 1.0).err().expect("refused");
        assert!(refused.to_string().contains("lacks joint"), "{refused}");
        assert!(inputs.joints.is_none());
        // Policy targets with a joint missing, likewise.
        let mut targets = JointState { name: JOINT_NAMES.iter().map(|s| s.to_string()).collect(), position: vec![0.0; 12], ..Default::default() };
        targets.name.remove(3);
        targets.position.remove(3);
        assert!(intake().take_in(&mut inputs, BridgeEvent::Targets(targets), 1.0).is_err());
        assert!(inputs.command.is_none());
    }

    #[test]
    fn a_command_older_than_the_last_taken_is_refused_and_a_restarted_clock_is_not() {
        let mut inputs = BridgeInputs::default();
        let at = |ms: i64, value: f64| {
            let mut m = JointState { name: JOINT_NAMES.iter().map(|s| s.to_string()).collect(), position: vec![value; 12], ..Default::default() };
            m.header.stamp = Time::from_nanos(ms * 1_000_000);
            BridgeEvent::Targets(m)
        };
        let i = intake();
        i.take_in(&mut inputs, at(5000, 0.1), 1.0).unwrap();
        i.take_in(&mut inputs, at(5020, 0.2), 1.02).unwrap();
        // Reordered (5010 after 5020) and duplicated (5020 again): refused, the newest kept.
        let late = i.take_in(&mut inputs, at(5010, 0.9), 1.03).err().expect("refused");
        assert!(late.to_string().contains("10.0 ms before the newest command"), "{late}");
        assert!(i.take_in(&mut inputs, at(5020, 0.9), 1.03).is_err());
        assert_eq!(inputs.command.unwrap().targets[0], 0.2);
        // A clock that went back 5 s restarted: taken.
        i.take_in(&mut inputs, at(20, 0.3), 1.04).unwrap();
        assert_eq!(inputs.command.unwrap().targets[0], 0.3);
        // Unstamped commands are not ordered.
        i.take_in(&mut inputs, at(0, 0.4), 1.05).unwrap();
        i.take_in(&mut inputs, at(0, 0.5), 1.06).unwrap();
        assert_eq!(inputs.command.unwrap().targets[0], 0.5);
    }

    #[test]
    fn attitude_targets_and_requests_are_kept_for_the_cycle() {
        let mut inputs = BridgeInputs::default();
        let i = intake();
        // Rolled by 0.3 rad about x.
        let mut imu = Imu::default();
        imu.orientation.x = (0.15f64).sin();
        imu.orientation.w = (0.15f64).cos();
        assert!(matches!(i.take_in(&mut inputs, BridgeEvent::Imu(imu), 1.0), Ok(Forward::Imu(_))));
        let (roll, pitch, at) = inputs.attitude.unwrap();
        assert!((roll - 0.3).abs() < 1e-9 && pitch.abs() < 1e-9 && at == 1.0);
        let targets = JointState { name: JOINT_NAMES.iter().map(|s| s.to_string()).collect(), position: (0..12).map(|k| k as f64 * 0.01).collect(), ..Default::default() };
        i.take_in(&mut inputs, BridgeEvent::Targets(targets), 1.5).unwrap();
        let command = inputs.command.unwrap();
        assert_eq!((command.targets[11], command.received), (0.11, 1.5));
        // Every e-stop counts; the newest arm request wins, and each is counted.
        for (data, event) in [(true, 0), (false, 0), (true, 1), (false, 1), (true, 1)] {
            let e = if event == 0 { BridgeEvent::EStop(Bool { data }) } else { BridgeEvent::Arm(Bool { data }) };
            i.take_in(&mut inputs, e, 2.0).unwrap();
        }
        assert_eq!((inputs.estops, inputs.arm_requests, inputs.arm), (1, 3, true));
    }
}
