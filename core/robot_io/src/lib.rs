//! The robot I/O layer: what a message names, in our model order. Joints
//! and feet are matched by name, in any order; a message that cannot be used
//! is refused with the reason. The policy node, the bridge and `acro view`
//! read messages through these; no DDS here.

#![warn(missing_docs)]

pub mod topics;

use acro_msgs::acrobotics_msgs::FootContacts;
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::geometry_msgs::{Point, Pose, Quaternion};
use acro_msgs::grid_map_msgs::{GridMap, GridMapInfo};
use acro_msgs::sensor_msgs::JointState;
use acro_msgs::std_msgs::{Float32MultiArray, Header, MultiArrayDimension, MultiArrayLayout};
use acro_robot::{FOOT_NAMES, JOINT_NAMES};
use acro_terrain::grid_map::ElevationGrid;

/// Why a message cannot be used: the node counts it where users look and
/// drops it. Displayed after the message ("a message that lacks joint LF_HAA").
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refused {
    /// A joint or foot we need is not named in the message.
    #[error("lacks {kind} {name}")]
    Missing {
        /// "joint" or "foot".
        kind: &'static str,
        /// Our name for it.
        name: &'static str,
    },
    /// The name is there, its value is not (a position array too short).
    #[error("has no {what} for {name}")]
    NoValue {
        /// Which value: "position", ...
        what: &'static str,
        /// The joint.
        name: &'static str,
    },
    /// A value is NaN or infinite (the joint named).
    #[error("has a non-finite value for {0}")]
    NonFinite(&'static str),
    /// A layout or a value the reader cannot take, described.
    #[error("{0}")]
    Invalid(String),
}

/// Joint positions and velocities in model order, from names in any order.
pub fn joints_by_name(message: &JointState) -> Result<([f64; 12], [f64; 12]), Refused> {
    let mut q = [0.0; 12];
    let mut qd = [0.0; 12];
    for (i, joint) in JOINT_NAMES.iter().enumerate() {
        let k = message.name.iter().position(|n| n == joint).ok_or(Refused::Missing { kind: "joint", name: joint })?;
        q[i] = *message.position.get(k).ok_or(Refused::NoValue { what: "position", name: joint })?;
        qd[i] = message.velocity.get(k).copied().unwrap_or(0.0);
        if !q[i].is_finite() || !qd[i].is_finite() {
            return Err(Refused::NonFinite(joint));
        }
    }
    Ok((q, qd))
}

/// Foot contact flags in model order, from names in any order.
pub fn feet_by_name(message: &FootContacts) -> Result<[bool; 4], Refused> {
    let mut contacts = [false; 4];
    for (i, foot) in FOOT_NAMES.iter().enumerate() {
        let k = message.names.iter().position(|n| n == foot).ok_or(Refused::Missing { kind: "foot", name: foot })?;
        contacts[i] = *message.in_contact.get(k).ok_or(Refused::NoValue { what: "contact flag", name: foot })?;
    }
    Ok(contacts)
}

/// A grid as a GridMap in `frame` (layer `elevation`, column-major with
/// `column_index` first, no circular offset): what `grid_from_message` reads.
pub fn grid_to_message(grid: &ElevationGrid, stamp: Time, frame: &str) -> GridMap {
    let (rows, cols) = (grid.rows as u32, grid.cols as u32);
    GridMap {
        header: Header::new(stamp, frame),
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

/// A GridMap's `elevation` layer as a grid, undoing grid_map's circular
/// buffer offsets; refuses layouts it cannot read.
pub fn grid_from_message(message: &GridMap) -> Result<ElevationGrid, Refused> {
    let unreadable = Refused::Invalid;
    let layer = message.layers.iter().position(|l| l == "elevation").ok_or_else(|| unreadable("has no 'elevation' layer".into()))?;
    let array = message.data.get(layer).ok_or_else(|| unreadable("has fewer data arrays than layers".into()))?;
    let dims = &array.layout.dim;
    if dims.len() != 2 || dims[0].label != "column_index" || dims[1].label != "row_index" {
        return Err(unreadable(format!("layout {:?} is not [column_index, row_index]", dims.iter().map(|d| &d.label).collect::<Vec<_>>())));
    }
    let (cols, rows) = (dims[0].size as usize, dims[1].size as usize);
    if rows == 0 || cols == 0 || array.data.len() != rows * cols {
        return Err(unreadable(format!("has {} values for {rows} x {cols} cells", array.data.len())));
    }
    let resolution = message.info.resolution;
    if !(resolution > 0.0) {
        return Err(unreadable(format!("resolution {resolution} is not positive")));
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

/// Position targets in model order; non-finite values pass (a safety layer
/// downstream faults on them), a missing joint refuses the message.
pub fn targets_by_name(message: &JointState) -> Result<[f64; 12], Refused> {
    let mut t = [0.0; 12];
    for (i, joint) in JOINT_NAMES.iter().enumerate() {
        let k = message.name.iter().position(|n| n == joint).ok_or(Refused::Missing { kind: "joint", name: joint })?;
        t[i] = *message.position.get(k).ok_or(Refused::NoValue { what: "position", name: joint })?;
    }
    Ok(t)
}

/// Why a controller's joint order cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OrderError {
    /// A slot names no joint we know (the slot, our names).
    #[error("'{0}' is none of {1:?}")]
    Unknown(String, Vec<String>),
    /// Two slots name the same joint.
    #[error("'{0}' is named twice")]
    Repeated(String),
}

/// The joint-order map of a controller (ros2_control's forward position
/// controller, a robot's command array): for each of its slots, named
/// `slots`, the index of that joint in `names` (our model order, under the
/// names the robot uses). Every slot must name a joint, none twice. The
/// sim's hardware mode and the bridge both build theirs with this.
pub fn slot_order(slots: &[String], names: &[String]) -> Result<Vec<usize>, OrderError> {
    let mut order: Vec<usize> = Vec::with_capacity(slots.len());
    for slot in slots {
        let k = names.iter().position(|n| n == slot).ok_or_else(|| OrderError::Unknown(slot.clone(), names.to_vec()))?;
        if order.contains(&k) {
            return Err(OrderError::Repeated(slot.clone()));
        }
        order.push(k);
    }
    Ok(order)
}

/// The lock-step trigger rule: the stamps (ns) of the latest message of
/// every required input make a complete sensor set when they are all equal,
/// fall on a control period boundary, and differ from the last set acted on.
/// A lock-step sim (or a bag of one) sends all of them each period; stamps
/// restart at 0 after a sim reset, and the rule takes that as a new set.
/// The policy node and `acro bag check-replay` both decide with this.
pub fn completes_a_set(stamps: impl IntoIterator<Item = Option<i64>>, period_ns: i64, last: Option<i64>) -> Option<i64> {
    let mut stamps = stamps.into_iter();
    let first = stamps.next()??;
    for stamp in stamps {
        if stamp != Some(first) {
            return None;
        }
    }
    (period_ns > 0 && first % period_ns == 0 && last != Some(first)).then_some(first)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(names: &[&str], position: Vec<f64>) -> JointState {
        JointState { name: names.iter().map(|n| n.to_string()).collect(), position, ..Default::default() }
    }

    #[test]
    fn joints_are_matched_by_name_in_any_order() {
        let mut names: Vec<&str> = JOINT_NAMES.to_vec();
        names.reverse();
        let position: Vec<f64> = (0..12).rev().map(f64::from).collect();
        let (q, qd) = joints_by_name(&state(&names, position.clone())).unwrap();
        assert_eq!(q, std::array::from_fn(|i| i as f64));
        assert_eq!(qd, [0.0; 12], "velocities default to 0 when absent");
        assert_eq!(targets_by_name(&state(&names, position)).unwrap(), q);
    }

    #[test]
    fn a_missing_joint_or_a_non_finite_state_is_refused_by_name() {
        let err = joints_by_name(&state(&JOINT_NAMES[1..], vec![0.0; 11])).unwrap_err().to_string();
        assert!(err.contains("LF_HAA"), "{err}");
        let mut nan = vec![0.0; 12];
        nan[4] = f64::NAN;
        assert_eq!(joints_by_name(&state(&JOINT_NAMES, nan.clone())).unwrap_err(), Refused::NonFinite("RF_HFE"));
        // Targets let NaN through to the safety layer, which faults on it.
        assert!(targets_by_name(&state(&JOINT_NAMES, nan)).unwrap()[4].is_nan());
    }

    #[test]
    fn feet_are_matched_by_name() {
        let message = FootContacts { names: vec!["RH_FOOT".into(), "LF_FOOT".into(), "RF_FOOT".into(), "LH_FOOT".into()], in_contact: vec![true, false, true, false], ..Default::default() };
        assert_eq!(feet_by_name(&message).unwrap(), [false, true, false, true]);
        let short = FootContacts { names: vec!["LF_FOOT".into()], in_contact: vec![true], ..Default::default() };
        assert_eq!(feet_by_name(&short).unwrap_err().to_string(), "lacks foot RF_FOOT");
    }

    #[test]
    fn a_set_is_complete_once_every_stamp_meets_at_a_period_boundary() {
        let period = 20_000_000;
        assert_eq!(completes_a_set([Some(40_000_000); 5], period, None), Some(40_000_000));
        assert_eq!(completes_a_set([Some(40_000_000); 5], period, Some(40_000_000)), None, "acted on already");
        assert_eq!(completes_a_set([Some(45_000_000); 5], period, None), None, "between boundaries");
        assert_eq!(completes_a_set([Some(40_000_000), Some(40_000_000), None], period, None), None, "an input missing");
        assert_eq!(completes_a_set([Some(40_000_000), Some(35_000_000)], period, None), None, "stamps differ");
        assert_eq!(completes_a_set([Some(0); 5], period, Some(40_000_000)), Some(0), "after a sim reset");
    }

    #[test]
    fn a_grid_goes_out_as_a_grid_map_and_comes_back_the_same() {
        let step = acro_terrain::Terrain { shapes: vec![acro_terrain::Shape::Box { center: [0.6, 0.0, 0.1], half_extents: [0.2, 1.0, 0.1], rpy: [0.0; 3] }] };
        let grid = ElevationGrid::sample(&step, [0.3, -0.2], 1.0, 0.04);
        let message = grid_to_message(&grid, Time::default(), "odom");
        assert_eq!((message.header.frame_id.as_str(), message.layers.as_slice()), ("odom", ["elevation".to_string()].as_slice()));
        assert_eq!(grid_from_message(&message).unwrap(), grid);
    }

    #[test]
    fn a_controllers_slots_map_to_model_order_and_bad_names_are_refused() {
        let names: Vec<String> = ["a", "b", "c"].map(String::from).to_vec();
        let slots = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(slot_order(&slots(&["c", "a", "b"]), &names), Ok(vec![2, 0, 1]));
        assert_eq!(slot_order(&slots(&["c", "x"]), &names), Err(OrderError::Unknown("x".into(), names.clone())));
        assert_eq!(slot_order(&slots(&["c", "c"]), &names), Err(OrderError::Repeated("c".into())));
    }
}
