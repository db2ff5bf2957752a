//! The robot bridge's safety layer, free of ROS: a state machine
//!
//!   Disarmed (damping) --arm--> SoftStart (ramp to the default pose)
//!     --reached--> Running (policy targets, bounded) --any fault--> Fault
//!   Fault (damping, latched) --arm (explicit re-arm)--> SoftStart
//!
//! Every output passes `gate::gate` (finite, inside the joint limits less
//! the margin), damping included: interfaces that carry only positions
//! hold the measured pose, made finite and brought inside the limits.
//! Re-arming after a fault is the recovery path: it needs a fresh, finite,
//! upright and still robot, and then the soft start is the stand-up, from
//! the measured pose (joints outside their limits allowed) into the limits
//! and to the default pose.
//!
//! and the checks it makes every cycle. Anchors: rl_sar's Passive state
//! (kp 0, kd > 0) and GetUp ramp, unitree_rl_gym's deploy ritual (ramp to
//! the default pose, damping on exit), go2_control_interface's latched
//! safety flag, ros2_control's `cmd_timeout`.

#![warn(missing_docs)]

pub mod bounds;
pub mod config;
pub mod gate;

pub use bounds::{Bounds, safe_interval};
pub use config::{SafetyConfig, SafetyConfigError};
pub use gate::{GateReport, gate, robot_joint_limits};

use acro_robot::DEFAULT_JOINT_POSITIONS;

/// Why the layer did what it did, held without the heap: the cycle that
/// writes one runs on the bridge's real-time thread. Text past the capacity
/// is cut; the longest reason here is about 120 bytes.
pub type Reason = arrayvec::ArrayString<200>;

/// A [`Reason`] from format arguments, cut on a character boundary where it
/// would not fit (`core::fmt` formats numbers on the stack: no allocation).
pub fn reason_from(args: std::fmt::Arguments<'_>) -> Reason {
    struct Cut<'a>(&'a mut Reason);
    impl std::fmt::Write for Cut<'_> {
        fn write_str(&mut self, text: &str) -> std::fmt::Result {
            for c in text.chars() {
                self.0.try_push(c).map_err(|_| std::fmt::Error)?;
            }
            Ok(())
        }
    }
    let mut reason = Reason::new();
    // A full buffer ends the writing; what fitted stays.
    let _ = std::fmt::write(&mut Cut(&mut reason), args);
    reason
}

/// `format!` for a [`Reason`].
macro_rules! reason {
    ($($arg:tt)*) => {
        $crate::reason_from(format_args!($($arg)*))
    };
}

/// What the robot reports, in model joint order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotState {
    /// Joint positions \[rad\].
    pub positions: [f64; 12],
    /// Joint velocities \[rad/s\].
    pub velocities: [f64; 12],
    /// Base roll \[rad\].
    pub roll: f64,
    /// Base pitch \[rad\].
    pub pitch: f64,
    /// When it was received [s, the bridge's clock].
    pub received: f64,
}

/// A policy command, in model joint order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolicyCommand {
    /// Joint position targets \[rad\].
    pub targets: [f64; 12],
    /// When it was received \[s, the bridge's clock\].
    pub received: f64,
}

/// What goes to the robot this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Output {
    /// kp 0, kd > 0: the joints are damped, not held. `hold` is the pose an
    /// interface that carries only positions sends instead (the measured
    /// pose, through the gate: finite, inside the limits less the margin).
    Damping {
        /// The damping gain \[N·m·s/rad\].
        kd: f64,
        /// The pose sent as targets where the interface carries positions only \[rad\].
        hold: [f64; 12],
    },
    /// Position targets for the robot's PD loop with these gains.
    Position {
        /// The targets \[rad\].
        targets: [f64; 12],
        /// Stiffness \[N·m/rad\].
        kp: f64,
        /// Damping \[N·m·s/rad\].
        kd: f64,
    },
}

/// The safety layer's state: ros2_control's lifecycle as a legged robot needs it.
#[derive(Debug, Clone, PartialEq)]
pub enum Mode {
    /// Joints damped; policy commands are not forwarded. The start state.
    Disarmed,
    /// Armed: targets ramp from the measured pose to the default pose.
    SoftStart {
        /// The measured pose when arming \[rad\].
        from: [f64; 12],
        /// When the ramp started \[s\].
        started: f64,
        /// Where the ramp is: the pose it commands \[rad\].
        reference: [f64; 12],
        /// When the reference last moved \[s\] (a stand-up that stalls
        /// longer than `soft_start_settle` is a fault).
        moved: f64,
        /// When the reference reached the default pose \[s\].
        arrived: Option<f64>,
    },
    /// Policy targets go to the robot, through the bounds.
    Running,
    /// Something was wrong (a stale command or state, a tilt, a request): joints damped until re-armed.
    Fault {
        /// What it was.
        reason: Reason,
    },
}

impl Mode {
    /// The mode as `/bridge/status` reports it: DISARMED, SOFT_START, RUNNING or FAULT.
    pub fn name(&self) -> &'static str {
        match self {
            Mode::Disarmed => "DISARMED",
            Mode::SoftStart { .. } => "SOFT_START",
            Mode::Running => "RUNNING",
            Mode::Fault { .. } => "FAULT",
        }
    }
}

/// Operator requests, from topics or services.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    /// Start the soft start (from Disarmed, or from Fault once the robot is still).
    Arm,
    /// Back to damping without a fault (a fault stays until re-armed).
    Disarm,
    /// Emergency stop: a fault that holds until the next accepted arm.
    EStop,
}

/// One change of [`Mode`], as the bridge logs and reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// The mode left ([`Mode::name`]).
    pub from: &'static str,
    /// The mode entered.
    pub to: &'static str,
    /// Why.
    pub reason: Reason,
    /// When \[s, the bridge's clock\].
    pub at: f64,
}

/// The safety layer between the policy and the robot: one [`Mode`] machine and the [`Bounds`] on every target, stepped once per bridge cycle.
pub struct SafetyLayer {
    config: SafetyConfig,
    bounds: Bounds,
    mode: Mode,
    estop_latched: bool,
    /// The last position target sent (the per-cycle step bound is from it).
    last_target: Option<[f64; 12]>,
    /// The last finite measured position of each joint (the damping pose's
    /// fallback for a joint whose reading is not finite).
    last_finite_positions: [f64; 12],
    /// Values the gate changed in damping poses (non-finite or out of limits).
    pub damping_values_gated: u64,
    /// Policy commands sent on to the robot.
    pub commands_forwarded: u64,
    /// Targets the bounds changed.
    pub targets_clipped: u64,
    /// Faults entered.
    pub faults: u64,
    /// The reason of the last transition or refusal.
    pub last_reason: Reason,
}

impl SafetyLayer {
    /// A layer in Disarmed, once the config is valid.
    pub fn new(config: SafetyConfig) -> Result<SafetyLayer, SafetyConfigError> {
        config.validate()?;
        let bounds = Bounds::from_config(&config);
        Ok(SafetyLayer {
            config,
            bounds,
            mode: Mode::Disarmed,
            estop_latched: false,
            last_target: None,
            last_finite_positions: DEFAULT_JOINT_POSITIONS,
            damping_values_gated: 0,
            commands_forwarded: 0,
            targets_clipped: 0,
            faults: 0,
            last_reason: reason!("started disarmed"),
        })
    }

    /// The current mode.
    pub fn mode(&self) -> &Mode {
        &self.mode
    }

    /// The settings it runs with.
    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    /// Whether an emergency stop holds (until the next accepted arm).
    pub fn estop_latched(&self) -> bool {
        self.estop_latched
    }

    /// How far the soft start's ramp is, 0 to 1 (1 in Running, 0 otherwise):
    /// the share of the way from the pose at arming to the default pose.
    pub fn soft_start_progress(&self) -> f64 {
        match &self.mode {
            Mode::SoftStart { from, reference, .. } => {
                let whole = (0..12).map(|i| (DEFAULT_JOINT_POSITIONS[i] - from[i]).abs()).fold(0.0, f64::max);
                let left = (0..12).map(|i| (DEFAULT_JOINT_POSITIONS[i] - reference[i]).abs()).fold(0.0, f64::max);
                if whole > 0.0 { (1.0 - left / whole).clamp(0.0, 1.0) } else { 1.0 }
            }
            Mode::Running => 1.0,
            _ => 0.0,
        }
    }

    /// One cycle of the soft start's ramp: the reference moves straight
    /// (every joint arriving together) toward the default pose. No joint
    /// is asked to move faster than `soft_start_speed` × its velocity
    /// limit, and the whole way takes at least `soft_start_duration`. The
    /// ramp waits while any joint lags its reference by more than
    /// `soft_start_max_lag`: against a held leg the PD would otherwise
    /// wind up without bound and release it all at once. Returns whether
    /// the reference moved.
    fn ramp(config: &SafetyConfig, from: &[f64; 12], reference: &mut [f64; 12], measured: &[f64; 12]) -> bool {
        if (0..12).any(|i| (reference[i] - measured[i]).abs() > config.soft_start_max_lag) {
            return false;
        }
        let mut share: f64 = 1.0;
        for i in 0..12 {
            let left = (DEFAULT_JOINT_POSITIONS[i] - reference[i]).abs();
            if left > 0.0 {
                let by_speed = config.soft_start_speed * config.velocity_limit(i) * config.cycle_period;
                let by_duration = (DEFAULT_JOINT_POSITIONS[i] - from[i]).abs() * config.cycle_period / config.soft_start_duration;
                share = share.min(by_speed.min(by_duration) / left);
            }
        }
        let mut moved = false;
        for i in 0..12 {
            let next = if share >= 1.0 { DEFAULT_JOINT_POSITIONS[i] } else { reference[i] + (DEFAULT_JOINT_POSITIONS[i] - reference[i]) * share };
            moved |= next != reference[i];
            reference[i] = next;
        }
        moved
    }

    fn go(&mut self, to: Mode, reason: Reason, now: f64) -> Transition {
        let from = self.mode.name();
        if matches!(to, Mode::Fault { .. }) {
            self.faults += 1;
        }
        self.mode = to;
        self.last_reason = reason;
        Transition { from, to: self.mode.name(), reason, at: now }
    }

    fn fault(&mut self, reason: Reason, now: f64) -> Option<Transition> {
        if matches!(self.mode, Mode::Fault { .. }) {
            return None; // latched: the first reason stays
        }
        Some(self.go(Mode::Fault { reason }, reason, now))
    }

    /// An operator request. Arming from Fault is the explicit re-arm that
    /// clears the latch (e-stop included); it needs a fresh, sane robot state.
    pub fn request(&mut self, request: Request, state: Option<&RobotState>, now: f64) -> Option<Transition> {
        match request {
            Request::EStop => {
                self.estop_latched = true;
                self.fault(reason!("e-stop"), now)
            }
            Request::Disarm => match self.mode {
                Mode::Disarmed => None,
                Mode::Fault { .. } => None, // a fault stays until re-armed
                _ => Some(self.go(Mode::Disarmed, reason!("disarm requested"), now)),
            },
            Request::Arm => {
                if matches!(self.mode, Mode::SoftStart { .. } | Mode::Running) {
                    return None;
                }
                let Some(state) = state else {
                    return Some(self.refuse_arm("no robot state received", now));
                };
                // Joints outside their limits do not block arming: the soft
                // start is the stand-up that brings them in.
                if let Some(problem) = self.state_problem(state, now, false) {
                    return Some(self.refuse_arm(&problem, now));
                }
                let rearm = matches!(self.mode, Mode::Fault { .. });
                if rearm && let Some((i, qd)) = state.velocities.iter().enumerate().find(|(_, v)| v.abs() > self.config.still_velocity) {
                    return Some(self.refuse_arm(
                        &reason!("the robot is not still: {} moves at {qd:.2} rad/s (re-arming needs every joint below {} rad/s)", acro_robot::JOINT_NAMES[i], self.config.still_velocity),
                        now,
                    ));
                }
                self.estop_latched = false;
                Some(self.go(
                    Mode::SoftStart { from: state.positions, started: now, reference: state.positions, moved: now, arrived: None },
                    if rearm { reason!("re-armed: soft start to the default pose") } else { reason!("armed: soft start to the default pose") },
                    now,
                ))
            }
        }
    }

    fn refuse_arm(&mut self, why: &str, now: f64) -> Transition {
        let reason = reason!("arm refused: {why}");
        self.last_reason = reason;
        Transition { from: self.mode.name(), to: self.mode.name(), reason, at: now }
    }

    /// Why a robot state is unusable now, if it is; `check_limits`: a joint
    /// outside its limits is a problem too (not while standing up).
    fn state_problem(&self, state: &RobotState, now: f64, check_limits: bool) -> Option<Reason> {
        if let Some((i, _)) = state.positions.iter().chain(&state.velocities).enumerate().find(|(_, v)| !v.is_finite()) {
            let joint = acro_robot::JOINT_NAMES[i % 12];
            return Some(reason!("non-finite robot state ({} of {joint})", if i < 12 { "position" } else { "velocity" }));
        }
        if !state.roll.is_finite() || !state.pitch.is_finite() {
            return Some(reason!("non-finite orientation"));
        }
        let age = now - state.received;
        if age > self.config.state_timeout {
            return Some(reason!("robot state stale: {:.3} s old (limit {} s)", age, self.config.state_timeout));
        }
        if state.roll.abs() > self.config.max_roll {
            return Some(reason!("roll {:.3} rad beyond the limit {} rad", state.roll, self.config.max_roll));
        }
        if state.pitch.abs() > self.config.max_pitch {
            return Some(reason!("pitch {:.3} rad beyond the limit {} rad", state.pitch, self.config.max_pitch));
        }
        for (i, q) in state.positions.iter().enumerate().filter(|_| check_limits) {
            let (lower, upper) = self.bounds.hard[i];
            if *q < lower || *q > upper {
                return Some(reason!("joint {} at {q:.3} rad is outside its limits [{lower:.3}, {upper:.3}]", acro_robot::JOINT_NAMES[i]));
            }
        }
        for (i, qd) in state.velocities.iter().enumerate() {
            if qd.abs() > self.config.velocity_limit(i) {
                return Some(reason!("joint {} moves at {qd:.2} rad/s, beyond its limit {} rad/s", acro_robot::JOINT_NAMES[i], self.config.velocity_limit(i)));
            }
        }
        None
    }

    /// One control cycle: the checks, the transitions they cause, and the
    /// output. `state` is the latest robot state, `command` the latest policy
    /// command (either may be missing).
    pub fn cycle(&mut self, now: f64, state: Option<&RobotState>, command: Option<&PolicyCommand>) -> (Output, Option<Transition>) {
        if let Some(state) = state {
            for (last, q) in self.last_finite_positions.iter_mut().zip(state.positions) {
                if q.is_finite() {
                    *last = q;
                }
            }
        }
        let (output, transition) = self.decide(now, state, command);
        // The step bound is between position commands the robot received in
        // a row; after damping the next one starts from the measured pose.
        let output = match output {
            Output::Damping { kd, .. } => {
                self.last_target = None;
                let measured = state.map(|s| s.positions).unwrap_or(self.last_finite_positions);
                let (hold, report) = gate(&measured, &self.last_finite_positions, &self.bounds.soft);
                self.damping_values_gated += (report.non_finite + report.clipped) as u64;
                Output::Damping { kd, hold }
            }
            position => position,
        };
        (output, transition)
    }

    fn decide(&mut self, now: f64, state: Option<&RobotState>, command: Option<&PolicyCommand>) -> (Output, Option<Transition>) {
        // The pose is filled in by `cycle`, through the gate.
        let damping = Output::Damping { kd: self.config.damping_kd, hold: [0.0; 12] };
        let mut transition = None;
        let active = matches!(self.mode, Mode::SoftStart { .. } | Mode::Running);
        if active {
            let standing_up = matches!(self.mode, Mode::SoftStart { .. });
            let problem = match state {
                None => Some(reason!("no robot state")),
                Some(s) => self.state_problem(s, now, !standing_up),
            };
            if let Some(problem) = problem {
                transition = self.fault(problem, now);
            }
        }
        if matches!(self.mode, Mode::Running) {
            match command {
                None => transition = self.fault(reason!("watchdog: no policy command"), now),
                Some(c) => {
                    let age = now - c.received;
                    if let Some(i) = c.targets.iter().position(|t| !t.is_finite()) {
                        transition = self.fault(reason!("non-finite policy target for {}", acro_robot::JOINT_NAMES[i]), now);
                    } else if age > self.config.command_timeout() {
                        transition = self.fault(reason!("watchdog: policy command {:.3} s old (limit {:.3} s)", age, self.config.command_timeout()), now);
                    }
                }
            }
        }
        let (Some(state), true) = (state, matches!(self.mode, Mode::SoftStart { .. } | Mode::Running)) else {
            return (damping, transition);
        };
        let wanted = match &mut self.mode {
            Mode::SoftStart { from, started, reference, moved, arrived } => {
                // The first cycle sends the measured pose itself: no jump.
                if now > *started && Self::ramp(&self.config, from, reference, &state.positions) {
                    *moved = now;
                }
                let t = *reference;
                let at_default = t == DEFAULT_JOINT_POSITIONS;
                if at_default && arrived.is_none() {
                    *arrived = Some(now.max(*started + self.config.soft_start_duration));
                }
                let (started, moved, arrived) = (*started, *moved, *arrived);
                let off = (0..12).map(|i| (state.positions[i] - DEFAULT_JOINT_POSITIONS[i]).abs()).fold(0.0, f64::max);
                // The shortest soft start is `soft_start_duration`, even from the default pose.
                if at_default && off <= self.config.soft_start_tolerance && now - started >= self.config.soft_start_duration - 1e-9 {
                    transition = Some(self.go(Mode::Running, reason!("default pose reached (within {off:.3} rad) after {:.2} s: forwarding policy targets", now - started), now));
                } else if arrived.is_some_and(|a| now - a > self.config.soft_start_settle) {
                    transition = self.fault(reason!("soft start did not reach the default pose: {off:.3} rad off after {:.1} s", now - started), now);
                    return (damping, transition);
                } else if !at_default && now - moved > self.config.soft_start_settle {
                    let (i, lag) = (0..12).map(|i| (i, (t[i] - state.positions[i]).abs())).fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
                    transition = self.fault(
                        reason!("soft start stalled: {} lags its ramp by {lag:.3} rad (limit {} rad) for {:.1} s", acro_robot::JOINT_NAMES[i], self.config.soft_start_max_lag, now - moved),
                        now,
                    );
                    return (damping, transition);
                }
                t
            }
            Mode::Running => command.expect("checked above").targets,
            _ => unreachable!("only active modes get here"),
        };
        let (kp, kd) = (self.config.kp, self.config.kd);
        let mut targets = [0.0; 12];
        let mut clipped = false;
        for i in 0..12 {
            let Some((lo, hi)) = safe_interval(&self.bounds, i, self.last_target.map(|t| t[i]), state.positions[i], state.velocities[i], kp, kd) else {
                transition = self.fault(reason!("no safe target for {}: limits, step bound and torque bound do not overlap at q = {:.3}", acro_robot::JOINT_NAMES[i], state.positions[i]), now);
                return (damping, transition);
            };
            targets[i] = wanted[i].clamp(lo, hi);
            clipped |= targets[i] != wanted[i];
        }
        if clipped {
            self.targets_clipped += 1;
        }
        if matches!(self.mode, Mode::Running) {
            self.commands_forwarded += 1;
        }
        self.last_target = Some(targets);
        (Output::Position { targets, kp, kd }, transition)
    }
}

#[cfg(test)]
mod tests;
