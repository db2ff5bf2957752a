//! `/joint_targets` (JointState: names + positions) → targets in model
//! order, matched by name. Unknown names and non-finite values are counted
//! and ignored; joints not named keep their previous target.

use acro_msgs::sensor_msgs::JointState;
use acro_robot::JOINT_NAMES;

#[derive(Debug, Default, Clone, PartialEq)]
pub struct TargetReport {
    pub applied: usize,
    pub unknown_names: Vec<String>,
    pub rejected_values: usize,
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
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matched_by_name_in_any_order() {
        let mut targets = [0.0; 12];
        let message = JointState {
            name: vec!["RH_KFE".into(), "LF_HAA".into(), "NOPE".into(), "LF_HFE".into()],
            position: vec![0.8, 0.1, 5.0, f64::NAN],
            ..Default::default()
        };
        let report = apply_targets(&message, &mut targets);
        assert_eq!(targets[11], 0.8);
        assert_eq!(targets[0], 0.1);
        assert_eq!(targets[1], 0.0);
        assert_eq!(report, TargetReport { applied: 2, unknown_names: vec!["NOPE".into()], rejected_values: 1 });
    }
}
