//! One safety cycle of the bridge, without DDS: the newest robot state,
//! policy command and operator requests in ([`BridgeInputs`], written by the
//! DDS side), one [`Output`] for the robot and a report out ([`CycleReport`]).
//! The real-time thread runs it; the tests run it directly.

use acro_msgs::acrobotics_msgs::BridgeStatus;
use acro_safety::{Mode, Output, PolicyCommand, Request, RobotState, SafetyLayer, Transition};

/// The newest of everything the DDS side took in. Requests are counters, not
/// values, so that a handoff that only keeps the newest loses none: every
/// e-stop counts, and the newest arm/disarm wins.
#[derive(Debug, Clone, Copy, Default)]
pub struct BridgeInputs {
    /// Positions and velocities in model order, and when they came \[s\].
    pub joints: Option<([f64; 12], [f64; 12], f64)>,
    /// Roll, pitch, and when they came \[s\].
    pub attitude: Option<(f64, f64, f64)>,
    pub command: Option<PolicyCommand>,
    /// The header stamp of the newest policy command taken \[ns\] (0: unstamped).
    pub command_stamp: i64,
    pub estops: u64,
    /// Arm (true) or disarm requests: how many so far, and the newest.
    pub arm_requests: u64,
    pub arm: bool,
}

impl BridgeInputs {
    pub fn robot_state(&self) -> Option<RobotState> {
        match (self.joints, self.attitude) {
            (Some((positions, velocities, t1)), Some((roll, pitch, t2))) => Some(RobotState { positions, velocities, roll, pitch, received: t1.min(t2) }),
            _ => None,
        }
    }
}

/// What one cycle did: the command for the robot and the state for
/// /bridge/status. Written in place each cycle (its reason is fixed-capacity).
#[derive(Debug, Clone)]
pub struct CycleReport {
    pub cycle: u64,
    /// Wall time at the cycle's wake-up: the robot command's stamp.
    pub stamp: acro_msgs::builtin_interfaces::Time,
    pub output: Output,
    /// Whether a robot state was there (a position-only interface gets no command without one).
    pub have_state: bool,
    pub now: f64,
    pub state: u8,
    pub state_name: &'static str,
    pub reason: acro_safety::Reason,
    pub estop_latched: bool,
    pub soft_start_progress: f64,
    pub commands_forwarded: u64,
    pub targets_clipped: u64,
    pub faults: u64,
    pub damping_values_gated: u64,
    /// Transitions so far (the log gets each through a channel).
    pub transitions: u64,
}

impl Default for CycleReport {
    fn default() -> Self {
        CycleReport {
            cycle: 0,
            stamp: acro_msgs::builtin_interfaces::Time::ZERO,
            output: Output::Damping { kd: 0.0, hold: acro_robot::DEFAULT_JOINT_POSITIONS },
            have_state: false,
            now: 0.0,
            state: BridgeStatus::DISARMED,
            state_name: "DISARMED",
            reason: acro_safety::Reason::new(),
            estop_latched: false,
            soft_start_progress: 0.0,
            commands_forwarded: 0,
            targets_clipped: 0,
            faults: 0,
            damping_values_gated: 0,
            transitions: 0,
        }
    }
}

/// The safety layer and what the cycle remembers between cycles.
pub struct BridgeCycle {
    pub safety: SafetyLayer,
    arm_after: f64,
    auto_armed: bool,
    estops_seen: u64,
    arm_requests_seen: u64,
    transitions: u64,
}

impl BridgeCycle {
    pub fn new(safety: SafetyLayer, arm_after: f64) -> BridgeCycle {
        BridgeCycle { safety, arm_after, auto_armed: false, estops_seen: 0, arm_requests_seen: 0, transitions: 0 }
    }

    /// One cycle at `now` \[s\]: requests first, then the safety layer's cycle.
    /// An arm request that came in the same cycle as an e-stop is dropped:
    /// the handoff does not keep their order, and the e-stop wins. Transitions go to `log` (rare; a
    /// transition's reason is fixed-capacity: a cycle allocates nothing).
    pub fn step(&mut self, inputs: &BridgeInputs, now: f64, report: &mut CycleReport, log: &mut dyn FnMut(Transition)) {
        let state = inputs.robot_state();
        let mut note = |t: Option<Transition>, count: &mut u64| {
            if let Some(t) = t {
                *count += 1;
                log(t);
            }
        };
        let estop = inputs.estops > self.estops_seen;
        if estop {
            self.estops_seen = inputs.estops;
            note(self.safety.request(Request::EStop, state.as_ref(), now), &mut self.transitions);
        }
        if inputs.arm_requests > self.arm_requests_seen {
            self.arm_requests_seen = inputs.arm_requests;
            if !estop {
                let request = if inputs.arm { Request::Arm } else { Request::Disarm };
                note(self.safety.request(request, state.as_ref(), now), &mut self.transitions);
            }
        }
        if self.arm_after > 0.0 && !self.auto_armed && now >= self.arm_after && state.is_some() {
            self.auto_armed = true;
            note(self.safety.request(Request::Arm, state.as_ref(), now), &mut self.transitions);
        }
        let (output, transition) = self.safety.cycle(now, state.as_ref(), inputs.command.as_ref());
        note(transition, &mut self.transitions);
        let s = &self.safety;
        report.output = output;
        report.have_state = state.is_some();
        report.now = now;
        report.state = match s.mode() {
            Mode::Disarmed => BridgeStatus::DISARMED,
            Mode::SoftStart { .. } => BridgeStatus::SOFT_START,
            Mode::Running => BridgeStatus::RUNNING,
            Mode::Fault { .. } => BridgeStatus::FAULT,
        };
        report.state_name = s.mode().name();
        report.reason = s.last_reason;
        report.estop_latched = s.estop_latched();
        report.soft_start_progress = s.soft_start_progress();
        report.commands_forwarded = s.commands_forwarded;
        report.targets_clipped = s.targets_clipped;
        report.faults = s.faults;
        report.damping_values_gated = s.damping_values_gated;
        report.transitions = self.transitions;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn standing(now: f64) -> BridgeInputs {
        BridgeInputs { joints: Some((acro_robot::DEFAULT_JOINT_POSITIONS, [0.0; 12], now)), attitude: Some((0.0, 0.0, now)), ..Default::default() }
    }

    #[test]
    fn an_estop_between_two_cycles_is_never_lost_behind_an_arm() {
        let mut cycle = BridgeCycle::new(SafetyLayer::new(acro_safety::SafetyConfig::default()).unwrap(), 0.0);
        let mut report = CycleReport::default();
        let mut log = Vec::new();
        let mut inputs = standing(0.0);
        // Arm, then (before the next cycle) e-stop and arm again: the handoff keeps only the newest set.
        inputs.arm_requests = 1;
        inputs.arm = true;
        cycle.step(&inputs, 0.005, &mut report, &mut |t| log.push(t));
        assert_eq!(report.state_name, "SOFT_START");
        inputs.estops = 1;
        inputs.arm_requests = 2;
        cycle.step(&inputs, 0.010, &mut report, &mut |t| log.push(t));
        assert_eq!(report.state_name, "FAULT", "{log:?}");
        assert!(report.estop_latched);
        assert_eq!(report.transitions as usize, log.len());
    }
}
