//! The latest value of every input, when it arrived, and its conversion
//! into what the observation builder takes. Everything is matched by name;
//! a message that cannot be used is refused with the reason.

use acro_msgs::builtin_interfaces::Time;
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::Imu;
use acro_obs::RobotInput;
use acro_terrain::grid_map::ElevationGrid;

/// A value with its arrival time on the node's clock and its header stamp.
#[derive(Debug, Clone)]
pub struct Stamped<T> {
    pub value: T,
    pub arrived: Time,
    pub stamp: Time,
}

#[derive(Debug, Clone, Default)]
pub struct Inputs {
    pub joint_states: Option<Stamped<([f64; 12], [f64; 12])>>,
    pub imu: Option<Stamped<Imu>>,
    pub odometry: Option<Stamped<Odometry>>,
    pub foot_contacts: Option<Stamped<[bool; 4]>>,
    /// Shared, so that handing the set to the control loop copies no map.
    pub elevation_map: Option<Stamped<std::sync::Arc<ElevationGrid>>>,
}

/// The inputs every step needs: the lock-step sensor set.
pub const REQUIRED: [&str; 5] = acro_robot_io::topics::LOCKSTEP_SENSORS;

impl Inputs {
    /// The lock-step trigger: the stamp of a complete sensor set, every
    /// required input stamped at the same control period boundary (a
    /// lock-step sim or a bag of one sends all of them each period), unless
    /// that set was already acted on (`last`).
    pub fn complete_set(&self, period_ns: i64, last: Option<i64>) -> Option<Time> {
        let stamps = [
            self.joint_states.as_ref().map(|s| s.stamp),
            self.imu.as_ref().map(|s| s.stamp),
            self.odometry.as_ref().map(|s| s.stamp),
            self.foot_contacts.as_ref().map(|s| s.stamp),
            self.elevation_map.as_ref().map(|s| s.stamp),
        ];
        acro_robot_io::completes_a_set(stamps.map(|s| s.map(|t| t.to_nanos())), period_ns, last).map(Time::from_nanos)
    }

    /// Age of each required input \[s\] at `now` (infinite if never received).
    pub fn ages(&self, now: Time) -> [f64; 5] {
        let age = |arrived: Option<Time>| arrived.map(|t| (now.to_nanos() - t.to_nanos()) as f64 * 1e-9).unwrap_or(f64::INFINITY);
        [
            age(self.joint_states.as_ref().map(|s| s.arrived)),
            age(self.imu.as_ref().map(|s| s.arrived)),
            age(self.odometry.as_ref().map(|s| s.arrived)),
            age(self.foot_contacts.as_ref().map(|s| s.arrived)),
            age(self.elevation_map.as_ref().map(|s| s.arrived)),
        ]
    }

    /// Why the inputs cannot be used now, or None.
    pub fn stale_reason(&self, now: Time, max_age: f64) -> Option<String> {
        let mut reason = String::new();
        self.write_stale_reason(now, max_age, &mut reason).then_some(reason)
    }

    /// `stale_reason` written into `out` (cleared first; true if stale): the
    /// real-time loop keeps one string and its capacity instead of a new one per tick.
    pub fn write_stale_reason(&self, now: Time, max_age: f64, out: &mut String) -> bool {
        use std::fmt::Write;
        out.clear();
        let ages = self.ages(now);
        match REQUIRED.iter().zip(ages).find(|(_, age)| *age > max_age) {
            Some((name, age)) if age.is_infinite() => write!(out, "no {name} received yet").is_ok(),
            Some((name, age)) => write!(out, "{name} is {age:.3} s old (limit {max_age} s)").is_ok(),
            None => false,
        }
    }

    /// The robot as the observation builder takes it (all required inputs present).
    pub fn robot(&self, velocity_command: f64) -> Option<RobotInput> {
        let (q, qd) = self.joint_states.as_ref()?.value;
        let imu = &self.imu.as_ref()?.value;
        let odometry = &self.odometry.as_ref()?.value;
        let o = imu.orientation;
        let p = odometry.pose.pose.position;
        let v = odometry.twist.twist.linear;
        let w = imu.angular_velocity;
        Some(RobotInput {
            base_orientation: [o.x, o.y, o.z, o.w],
            base_position: [p.x, p.y, p.z],
            base_linear_velocity: [v.x, v.y, v.z],
            base_angular_velocity: [w.x, w.y, w.z],
            joint_positions: q,
            joint_velocities: qd,
            foot_contacts: self.foot_contacts.as_ref()?.value,
            velocity_command,
        })
    }
}
