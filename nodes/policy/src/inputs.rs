//! The latest value of every input, when it arrived, and its conversion
//! into what the observation builder takes. Everything is matched by name;
//! a message that cannot be used is refused with the reason.

use acro_msgs::acrobotics_msgs::FootContacts;
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::grid_map_msgs::GridMap;
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::{Imu, JointState};
use acro_obs::RobotInput;
use acro_robot::{FOOT_NAMES, JOINT_NAMES};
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

pub const REQUIRED: [&str; 5] = ["/joint_states", "/imu", "/odometry", "/foot_contacts", "/elevation_map"];

/// Joint positions and velocities in model order, from names in any order.
pub fn joints_by_name(message: &JointState) -> Result<([f64; 12], [f64; 12]), String> {
    let mut q = [0.0; 12];
    let mut qd = [0.0; 12];
    for (i, joint) in JOINT_NAMES.iter().enumerate() {
        let k = message.name.iter().position(|n| n == joint).ok_or_else(|| format!("lacks joint {joint}"))?;
        q[i] = *message.position.get(k).ok_or_else(|| format!("has no position for {joint}"))?;
        qd[i] = message.velocity.get(k).copied().unwrap_or(0.0);
        if !q[i].is_finite() || !qd[i].is_finite() {
            return Err(format!("has a non-finite value for {joint}"));
        }
    }
    Ok((q, qd))
}

pub fn feet_by_name(message: &FootContacts) -> Result<[bool; 4], String> {
    let mut contacts = [false; 4];
    for (i, foot) in FOOT_NAMES.iter().enumerate() {
        let k = message.names.iter().position(|n| n == foot).ok_or_else(|| format!("lacks foot {foot}"))?;
        contacts[i] = *message.in_contact.get(k).ok_or_else(|| format!("has no contact flag for {foot}"))?;
    }
    Ok(contacts)
}

/// A GridMap's `elevation` layer as a grid, undoing grid_map's circular
/// buffer offsets; refuses layouts it cannot read.
pub fn grid_from_message(message: &GridMap) -> Result<ElevationGrid, String> {
    let layer = message.layers.iter().position(|l| l == "elevation").ok_or("has no 'elevation' layer")?;
    let array = message.data.get(layer).ok_or("has fewer data arrays than layers")?;
    let dims = &array.layout.dim;
    if dims.len() != 2 || dims[0].label != "column_index" || dims[1].label != "row_index" {
        return Err(format!("layout {:?} is not [column_index, row_index]", dims.iter().map(|d| &d.label).collect::<Vec<_>>()));
    }
    let (cols, rows) = (dims[0].size as usize, dims[1].size as usize);
    if rows == 0 || cols == 0 || array.data.len() != rows * cols {
        return Err(format!("has {} values for {rows} x {cols} cells", array.data.len()));
    }
    let resolution = message.info.resolution;
    if !(resolution > 0.0) {
        return Err(format!("resolution {resolution} is not positive"));
    }
    let (outer, inner) = (message.outer_start_index as usize % rows, message.inner_start_index as usize % cols);
    let mut data = vec![f32::NAN; rows * cols];
    for col in 0..cols {
        for row in 0..rows {
            let (stored_row, stored_col) = ((row + outer) % rows, (col + inner) % cols);
            data[col * rows + row] = array.data[stored_col * rows + stored_row];
        }
    }
    let p = &message.info.pose.position;
    Ok(ElevationGrid { center: [p.x, p.y], resolution, rows, cols, data })
}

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
        match stamps {
            [Some(a), Some(b), Some(c), Some(d), Some(e)] if [b, c, d, e].iter().all(|s| *s == a) && a.to_nanos() % period_ns == 0 && last != Some(a.to_nanos()) => Some(a),
            _ => None,
        }
    }

    /// Age of each required input [s] at `now` (infinite if never received).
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
