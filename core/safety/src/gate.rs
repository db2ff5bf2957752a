//! The one gate between a computed joint value and an actuator. The
//! bridge's every output (damping poses included), the sim driver's target
//! input, the policy node's targets and the trainer's environments pass it,
//! so that "finite and within the joint limits" is decided in one place.

use acro_robot::DEFAULT_JOINT_POSITIONS;

/// What the gate changed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GateReport {
    /// Values that were NaN or infinite (replaced by the fallback).
    pub non_finite: usize,
    /// Values outside their interval (clamped to it).
    pub clipped: usize,
}

impl GateReport {
    /// Whether the gate replaced or clamped any value.
    pub fn changed(&self) -> bool {
        self.non_finite + self.clipped > 0
    }
}

/// `wanted`, finite and inside `limits`: a non-finite value takes
/// `fallback`'s value for that joint (the default pose where that is not
/// finite either), and every value is clamped into its joint's interval.
pub fn gate(wanted: &[f64; 12], fallback: &[f64; 12], limits: &[(f64, f64); 12]) -> ([f64; 12], GateReport) {
    let mut out = [0.0; 12];
    let mut report = GateReport::default();
    for i in 0..12 {
        let (lo, hi) = limits[i];
        let mut v = wanted[i];
        if !v.is_finite() {
            report.non_finite += 1;
            v = if fallback[i].is_finite() { fallback[i] } else { DEFAULT_JOINT_POSITIONS[i] };
        }
        let clamped = v.clamp(lo, hi);
        if clamped != v {
            report.clipped += 1;
        }
        out[i] = clamped;
    }
    (out, report)
}

/// The shipped robot's joint limits \[rad\], in model order (the URDF is
/// parsed once, on the first call; every caller shares the result).
pub fn robot_joint_limits() -> [(f64, f64); 12] {
    static LIMITS: std::sync::OnceLock<[(f64, f64); 12]> = std::sync::OnceLock::new();
    *LIMITS.get_or_init(|| {
        let model = acro_robot::RobotModel::anymal_c();
        std::array::from_fn(|i| (model.joints[i].lower, model.joints[i].upper))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_values_take_the_fallback_and_everything_lands_inside() {
        let limits = [(-0.5, 0.5); 12];
        let mut wanted = [0.1; 12];
        wanted[0] = f64::NAN;
        wanted[1] = f64::INFINITY;
        wanted[2] = 7.0;
        wanted[3] = f64::NEG_INFINITY;
        let mut fallback = [0.2; 12];
        fallback[3] = f64::NAN; // then the default pose (0.0 for LH_HAA... clamped anyway)
        let (out, report) = gate(&wanted, &fallback, &limits);
        assert_eq!(report, GateReport { non_finite: 3, clipped: 1 });
        assert_eq!((out[0], out[1], out[2], out[4]), (0.2, 0.2, 0.5, 0.1));
        assert_eq!(out[3], DEFAULT_JOINT_POSITIONS[3].clamp(-0.5, 0.5));
        assert!(out.iter().all(|v| v.is_finite() && v.abs() <= 0.5));
        let (same, report) = gate(&[0.1; 12], &fallback, &limits);
        assert_eq!((same, report.changed()), ([0.1; 12], false));
    }

    #[test]
    fn the_robots_limits_are_the_descriptions() {
        let limits = robot_joint_limits();
        assert_eq!(limits[0], (-0.72, 0.49));
        assert!(limits.iter().zip(DEFAULT_JOINT_POSITIONS).all(|((lo, hi), d)| *lo < d && d < *hi));
    }
}
