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

pub fn apply_targets(message: &JointState, targets: &mut [f64; 12]) -> TargetReport {
    let mut report = TargetReport::default();
    for (name, value) in message.name.iter().zip(&message.position) {
        match JOINT_NAMES.iter().position(|j| j == name) {
            Some(i) if value.is_finite() => {
                targets[i] = *value;
                report.applied += 1;
            }
            Some(_) => report.rejected_values += 1,
            None => report.unknown_names.push(name.clone()),
        }
    }
    if message.position.len() != message.name.len() {
        report.rejected_values += message.name.len().abs_diff(message.position.len());
    }
    let previous = *targets;
    let (gated, gate) = acro_safety::gate(targets, &previous, &acro_safety::robot_joint_limits());
    *targets = gated;
    report.clipped_values = gate.clipped;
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
