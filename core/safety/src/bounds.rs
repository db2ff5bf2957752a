//! The three bounds on every position target, as one interval per joint:
//! the joint's limits less a margin, the change allowed per cycle from the
//! last target, and the targets whose PD torque Kp(q* − q) − Kd·q̇ stays
//! within the effort limit.

use crate::config::SafetyConfig;

/// Per-joint intervals that every position target is clamped to.
#[derive(Debug, Clone)]
pub struct Bounds {
    /// The description's joint limits \[rad\].
    pub hard: [(f64, f64); 12],
    /// Limits less the margin: targets stay inside.
    pub soft: [(f64, f64); 12],
    /// Largest target change per cycle, per joint \[rad\]: `max_step`, or
    /// less where the joint's velocity limit (times `velocity_margin`) over
    /// one cycle is less, so that the bound itself cannot drive a joint past
    /// its velocity limit.
    pub max_step: [f64; 12],
    /// Effort limits \[N·m\].
    pub effort: [f64; 12],
}

impl Bounds {
    /// The bounds of a (validated) config.
    pub fn from_config(config: &SafetyConfig) -> Bounds {
        let mut hard = [(0.0, 0.0); 12];
        let mut soft = [(0.0, 0.0); 12];
        let mut effort = [0.0; 12];
        let mut max_step = [0.0; 12];
        for i in 0..12 {
            max_step[i] = config.max_step.min(config.velocity_margin * config.velocity_limit(i) * config.cycle_period);
            let (lower, upper) = config.position_limit(i);
            hard[i] = (lower, upper);
            soft[i] = (lower + config.limit_margin, upper - config.limit_margin);
            effort[i] = config.effort_limit(i);
        }
        Bounds { hard, soft, max_step, effort }
    }
}

/// The interval a target for joint `i` must lie in, or None if the bounds
/// do not overlap (then no position command is safe).
pub fn safe_interval(bounds: &Bounds, i: usize, last: Option<f64>, q: f64, qd: f64, kp: f64, kd: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = bounds.soft[i];
    if let Some(last) = last {
        lo = lo.max(last - bounds.max_step[i]);
        hi = hi.min(last + bounds.max_step[i]);
    }
    if kp > 0.0 {
        // |kp (t − q) − kd qd| <= effort  ⇔  t ∈ q + (kd qd ± effort) / kp
        let tau = bounds.effort[i];
        lo = lo.max(q + (kd * qd - tau) / kp);
        hi = hi.min(q + (kd * qd + tau) / kp);
    }
    // A small tolerance keeps rounding from closing an interval of width 0.
    (lo <= hi + 1e-12).then_some((lo, hi.max(lo)))
}
