//! The safety layer's settings (the `[safety]` section of robot.toml).

use acro_robot::{JOINT_NAMES, RobotModel};
use serde::Deserialize;

/// The `[safety]` section: gains, timeouts, soft start, margins and limits. Every key is optional.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// PD gains sent with position targets (SoftStart, Running).
    pub kp: f64,
    /// Damping gain sent with position targets.
    pub kd: f64,
    /// Damping gain in Disarmed and Fault (kp is 0 there).
    pub damping_kd: f64,
    /// The bridge's cycle \[s\] (the per-cycle bounds refer to it).
    pub cycle_period: f64,
    /// The policy's period \[s\] and how many of them a command may be old.
    pub policy_period: f64,
    /// How many policy periods old a command may be before it is a fault.
    pub command_timeout_periods: f64,
    /// A robot state older than this \[s\] is a fault.
    pub state_timeout: f64,
    /// Soft start: the shortest ramp time \[s\]; the ramp takes longer
    /// where `soft_start_speed` needs it.
    pub soft_start_duration: f64,
    /// The share of each joint's velocity limit the soft start may command.
    pub soft_start_speed: f64,
    /// The ramp waits while a joint lags its reference by more than this
    /// \[rad\]: no unbounded wind-up against a leg that is held. Lifting
    /// a lying ANYmal needs about 0.4 rad at kp 80 (30 N·m at the knees,
    /// measured on MuJoCo): 0.15 and 0.3 stalled it there.
    pub soft_start_max_lag: f64,
    /// Largest distance from the default pose at the end of the soft start
    /// \[rad\] (a standing ANYmal at kp 80 sags about 0.2 rad at the knees).
    pub soft_start_tolerance: f64,
    /// How long after the ramp the robot may take to get within the
    /// tolerance, and how long the ramp may wait on a lagging joint \[s\].
    pub soft_start_settle: f64,
    /// Targets stay this far inside the joint limits \[rad\].
    pub limit_margin: f64,
    /// Largest target change per cycle \[rad\]; per joint it is also at most
    /// `velocity_margin` × the joint's velocity limit × `cycle_period`.
    pub max_step: f64,
    /// The share of a joint's velocity limit the per-cycle step may ask for
    /// (the robot's PD overshoots a moving target a little).
    pub velocity_margin: f64,
    /// Re-arming after a fault needs every joint slower than this [rad/s]:
    /// the robot damped and still.
    pub still_velocity: f64,
    /// Roll and pitch beyond these \[rad\] are faults.
    pub max_roll: f64,
    /// Pitch beyond this is a fault \[rad\].
    pub max_pitch: f64,
    /// Joint limits \[rad\], effort \[Nm\] and velocity [rad/s] per joint in
    /// model order; empty: from the robot description (the shipped ANYmal C).
    pub position_limits: Vec<[f64; 2]>,
    /// Effort limits \[N·m\] per joint in model order; empty: from the description.
    pub effort_limits: Vec<f64>,
    /// Velocity limits \[rad/s\] per joint in model order; empty: from the description.
    pub velocity_limits: Vec<f64>,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        let model = RobotModel::anymal_c();
        SafetyConfig {
            kp: acro_robot::KP,
            kd: acro_robot::KD,
            damping_kd: 4.0,
            cycle_period: 0.005,
            policy_period: acro_robot::CONTROL_PERIOD,
            command_timeout_periods: 2.5,
            state_timeout: 0.05,
            soft_start_duration: 2.0,
            soft_start_speed: 0.5,
            soft_start_max_lag: 0.6,
            soft_start_tolerance: 0.3,
            soft_start_settle: 2.0,
            limit_margin: 0.05,
            max_step: 0.05,
            velocity_margin: 0.8,
            still_velocity: 1.0,
            max_roll: 0.8,
            max_pitch: 0.8,
            position_limits: model.joints.iter().map(|j| [j.lower, j.upper]).collect(),
            effort_limits: model.joints.iter().map(|j| j.effort).collect(),
            velocity_limits: model.joints.iter().map(|j| j.velocity).collect(),
        }
    }
}

/// A `[safety]` value that was refused, with the key and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("safety.{key}: {reason}")]
pub struct SafetyConfigError {
    /// The key, without the `safety.` prefix.
    pub key: &'static str,
    /// What is wrong with it.
    pub reason: String,
}

impl SafetyConfig {
    /// How old a policy command may be \[s\]: `policy_period` × `command_timeout_periods`.
    pub fn command_timeout(&self) -> f64 {
        self.policy_period * self.command_timeout_periods
    }
    /// Joint `i`'s position limits \[rad\] (model order).
    pub fn position_limit(&self, i: usize) -> (f64, f64) {
        (self.position_limits[i][0], self.position_limits[i][1])
    }
    /// Joint `i`'s effort limit \[N·m\].
    pub fn effort_limit(&self, i: usize) -> f64 {
        self.effort_limits[i]
    }
    /// Joint `i`'s velocity limit \[rad/s\].
    pub fn velocity_limit(&self, i: usize) -> f64 {
        self.velocity_limits[i]
    }

    /// Refuses non-positive gains, periods and timeouts, limit lists of the wrong length, and limits that leave nothing inside the margin.
    pub fn validate(&self) -> Result<(), SafetyConfigError> {
        let err = |key: &'static str, reason: String| Err(SafetyConfigError { key, reason });
        let positive = [
            ("kp", self.kp),
            ("damping_kd", self.damping_kd),
            ("cycle_period", self.cycle_period),
            ("policy_period", self.policy_period),
            ("command_timeout_periods", self.command_timeout_periods),
            ("state_timeout", self.state_timeout),
            ("soft_start_duration", self.soft_start_duration),
            ("soft_start_tolerance", self.soft_start_tolerance),
            ("soft_start_max_lag", self.soft_start_max_lag),
            ("max_step", self.max_step),
            ("still_velocity", self.still_velocity),
            ("max_roll", self.max_roll),
            ("max_pitch", self.max_pitch),
        ];
        for (key, value) in positive {
            if !(value > 0.0 && value.is_finite()) {
                return err(key, format!("{value} must be positive"));
            }
        }
        if !(self.soft_start_speed > 0.0 && self.soft_start_speed <= 1.0) {
            return err("soft_start_speed", format!("{} must be in (0, 1]: a share of each joint's velocity limit", self.soft_start_speed));
        }
        if !(self.velocity_margin > 0.0 && self.velocity_margin <= 1.0) {
            return err("velocity_margin", format!("{} must be in (0, 1]", self.velocity_margin));
        }
        if !(self.kd >= 0.0) || !(self.limit_margin >= 0.0) || !(self.soft_start_settle >= 0.0) {
            return err("kd", "kd, limit_margin and soft_start_settle must not be negative".into());
        }
        for (key, len) in [("position_limits", self.position_limits.len()), ("effort_limits", self.effort_limits.len()), ("velocity_limits", self.velocity_limits.len())] {
            if len != 12 {
                return err(key, format!("has {len} entries, one per joint ({}) is needed", JOINT_NAMES.join(", ")));
            }
        }
        for i in 0..12 {
            let [lower, upper] = self.position_limits[i];
            if !(upper - lower > 2.0 * self.limit_margin) {
                return err("position_limits", format!("{}: [{lower}, {upper}] leaves nothing inside the margin {}", JOINT_NAMES[i], self.limit_margin));
            }
            if !(self.effort_limits[i] > 0.0) || !(self.velocity_limits[i] > 0.0) {
                return err("effort_limits", format!("{}: effort and velocity limits must be positive", JOINT_NAMES[i]));
            }
            let default = acro_robot::DEFAULT_JOINT_POSITIONS[i];
            if default < lower + self.limit_margin || default > upper - self.limit_margin {
                return err("position_limits", format!("{}: the default pose {default} is outside [{lower}, {upper}] less the margin", JOINT_NAMES[i]));
            }
        }
        Ok(())
    }
}
