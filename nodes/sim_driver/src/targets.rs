//! `/joint_targets` (JointState: names + positions) → targets in model
//! order, matched by name. Unknown names and non-finite values are counted
//! and ignored; joints not named keep their previous target; targets outside
//! the joint limits are clamped into them (the safety core's gate) and counted.

use acro_msgs::sensor_msgs::JointState;
use acro_robot::JOINT_NAMES;

#[derive(Debug, Default, Clone, PartialEq)]
pub struct TargetReport {
    pub applied: usize,
    pub unknown_names: Vec<String>,
    pub rejected_values: usize,
    /// Values clamped into the joint limits.
    pub clipped_values: usize,
}

/// A message's usable targets in model order, within the joint limits:
/// `None` for a joint it does not name (or names with a bad value). Plain
/// data, so that the DDS side can read a message and hand the real-time
/// stepping thread only this.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct ResolvedTargets(pub [Option<f64>; 12]);

impl ResolvedTargets {
    /// Writes the named joints' targets; the number written.
    pub fn apply(&self, targets: &mut [f64; 12]) -> usize {
        let mut applied = 0;
        for (target, value) in targets.iter_mut().zip(&self.0) {
            if let Some(value) = value {
                *target = *value;
                applied += 1;
            }
        }
        applied
    }
}

/// Reads a message: its targets by name, clamped into the joint limits, and
/// what was wrong with it.
pub fn resolve_targets(message: &JointState) -> (ResolvedTargets, TargetReport) {
    let mut report = TargetReport::default();
    // Joints the message does not name stay at the default pose here, which
    // is inside the limits: the gate below clips only what it names.
    let (mut values, mut named) = (acro_robot::DEFAULT_JOINT_POSITIONS, [false; 12]);
    for (name, value) in message.name.iter().zip(&message.position) {
        match JOINT_NAMES.iter().position(|j| j == name) {
            Some(i) if value.is_finite() => {
                (values[i], named[i]) = (*value, true);
                report.applied += 1;
            }
            Some(_) => report.rejected_values += 1,
            None => report.unknown_names.push(name.clone()),
        }
    }
    if message.position.len() != message.name.len() {
        report.rejected_values += message.name.len().abs_diff(message.position.len());
    }
    let (gated, gate) = acro_safety::gate(&values, &values, &acro_safety::robot_joint_limits());
    report.clipped_values = gate.clipped;
    (ResolvedTargets(std::array::from_fn(|i| named[i].then_some(gated[i]))), report)
}

pub fn apply_targets(message: &JointState, targets: &mut [f64; 12]) -> TargetReport {
    let (resolved, report) = resolve_targets(message);
    resolved.apply(targets);
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matched_by_name_in_any_order() {
        let mut targets = [0.0; 12];
        let message = JointState { name: vec!["RH_KFE".into(), "LF_HAA".into(), "NOPE".into(), "LF_HFE".into()], position: vec![0.8, 0.1, 5.0, f64::NAN], ..Default::default() };
        let report = apply_targets(&message, &mut targets);
        assert_eq!(targets[11], 0.8);
        assert_eq!(targets[0], 0.1);
        assert_eq!(targets[1], 0.0);
        assert_eq!(report, TargetReport { applied: 2, unknown_names: vec!["NOPE".into()], rejected_values: 1, clipped_values: 0 });
    }

    #[test]
    fn targets_beyond_the_joint_limits_are_clamped_into_them() {
        let mut targets = acro_robot::DEFAULT_JOINT_POSITIONS;
        let message = JointState { name: vec!["LF_HAA".into(), "LF_KFE".into()], position: vec![1.018, -1e300], ..Default::default() };
        let report = apply_targets(&message, &mut targets);
        let limits = acro_safety::robot_joint_limits();
        assert_eq!((targets[0], targets[2]), (limits[0].1, limits[2].0));
        assert_eq!(report.clipped_values, 2);
    }
}
