use super::*;
use acro_robot::DEFAULT_JOINT_POSITIONS as DEFAULT;
use proptest::prelude::*;

fn standing(now: f64) -> RobotState {
    RobotState { positions: DEFAULT, velocities: [0.0; 12], roll: 0.0, pitch: 0.0, received: now }
}

/// Damping at the configured gain, its hold pose finite and inside the limits less the margin.
fn is_damping(out: &Output) -> bool {
    let soft = Bounds::from_config(&SafetyConfig::default()).soft;
    matches!(out, Output::Damping { kd, hold } if *kd == 4.0 && hold.iter().zip(soft).all(|(h, (lo, hi))| h.is_finite() && *h >= lo && *h <= hi))
}

fn layer() -> SafetyLayer {
    SafetyLayer::new(SafetyConfig::default()).unwrap()
}

/// Runs cycles at the configured period; the robot follows targets exactly.
fn run_until(layer: &mut SafetyLayer, state: &mut RobotState, from: f64, until: f64, command: Option<[f64; 12]>) -> f64 {
    let dt = layer.config().cycle_period;
    let mut now = from;
    while now < until {
        state.received = now;
        let c = command.map(|targets| PolicyCommand { targets, received: now });
        if let (Output::Position { targets, .. }, _) = layer.cycle(now, Some(state), c.as_ref()) {
            state.positions = targets;
        }
        now += dt;
    }
    now
}

#[test]
fn disarmed_damps_and_never_passes_policy_targets() {
    let mut l = layer();
    let state = standing(0.0);
    let command = PolicyCommand { targets: [0.3; 12], received: 0.0 };
    for k in 0..100 {
        let now = k as f64 * 0.005;
        let (out, t) = l.cycle(now, Some(&RobotState { received: now, ..state }), Some(&PolicyCommand { received: now, ..command }));
        assert!(is_damping(&out), "{out:?}");
        assert!(t.is_none());
    }
    assert_eq!(l.commands_forwarded, 0);
}

#[test]
fn soft_start_ramps_from_the_measured_pose_and_reaches_the_default_before_policy_targets_pass() {
    let mut l = layer();
    let mut state = standing(0.0);
    state.positions = DEFAULT.map(|d| d + 0.4); // lying differently
    for (i, q) in state.positions.iter_mut().enumerate() {
        let (lo, hi) = l.config().position_limit(i);
        *q = q.clamp(lo + 0.06, hi - 0.06);
    }
    let measured = state.positions;
    let t = l.request(Request::Arm, Some(&state), 0.0).unwrap();
    assert_eq!(t.to, "SOFT_START");
    // First target is the measured pose, not the default: no jump.
    let (out, _) = l.cycle(0.0, Some(&state), Some(&PolicyCommand { targets: [0.0; 12], received: 0.0 }));
    let Output::Position { targets, .. } = out else { panic!("{out:?}") };
    assert_eq!(targets, measured);
    let policy = DEFAULT.map(|d| d + 0.02);
    let dt = l.config().cycle_period;
    let mut now = dt;
    while matches!(l.mode(), Mode::SoftStart { .. }) {
        state.received = now;
        let (out, _) = l.cycle(now, Some(&state), Some(&PolicyCommand { targets: policy, received: now }));
        if let Output::Position { targets, .. } = out {
            if matches!(l.mode(), Mode::SoftStart { .. }) {
                assert_ne!(targets, policy, "a policy target passed during soft start");
            }
            state.positions = targets;
        }
        now += dt;
        assert!(now < 5.0);
    }
    assert_eq!(l.mode(), &Mode::Running);
    let off = (0..12).map(|i| (state.positions[i] - DEFAULT[i]).abs()).fold(0.0, f64::max);
    assert!(off <= 0.3, "{off}");
    // Now the policy's targets pass.
    state.received = now;
    let (out, _) = l.cycle(now, Some(&state), Some(&PolicyCommand { targets: policy, received: now }));
    assert_eq!(out, Output::Position { targets: policy, kp: 80.0, kd: 2.0 });
}

/// Runs a soft start against a robot that follows its targets exactly
/// (or, with `held`, one whose joint 2 does not move); the targets sent.
fn soft_start_targets(config: SafetyConfig, from: [f64; 12], held: bool) -> (SafetyLayer, Vec<[f64; 12]>) {
    let mut l = SafetyLayer::new(config).unwrap();
    let mut state = standing(0.0);
    state.positions = from;
    l.request(Request::Arm, Some(&state), 0.0).unwrap();
    let dt = l.config().cycle_period;
    let mut sent = Vec::new();
    let mut now = 0.0;
    while matches!(l.mode(), Mode::SoftStart { .. }) && now < 30.0 {
        state.received = now;
        let (out, _) = l.cycle(now, Some(&state), Some(&PolicyCommand { targets: DEFAULT, received: now }));
        if let Output::Position { targets, .. } = out {
            sent.push(targets);
            let kept = state.positions[2];
            state.positions = targets;
            if held {
                state.positions[2] = kept;
            }
        }
        now += dt;
    }
    (l, sent)
}

#[test]
fn the_soft_start_commands_at_most_its_share_of_each_velocity_limit_and_takes_as_long_as_that_needs() {
    // A knee folded 3 rad from the default pose, the rest 0.5 rad off; a
    // 1 s minimum: at 50 % of 7.5 rad/s the fold needs 0.8 s, at 20 % 2 s.
    let mut from = DEFAULT.map(|d| d + 0.3);
    for (i, q) in from.iter_mut().enumerate() {
        let (lo, hi) = SafetyConfig::default().position_limit(i);
        *q = q.clamp(lo + 0.06, hi - 0.06);
    }
    from[2] = DEFAULT[2] - 3.0;
    for (speed, least) in [(0.5, 1.0), (0.2, 3.0 / (0.2 * 7.5))] {
        let config = SafetyConfig { soft_start_duration: 1.0, soft_start_speed: speed, ..Default::default() };
        let dt = config.cycle_period;
        let (l, sent) = soft_start_targets(config, from, false);
        assert_eq!(l.mode(), &Mode::Running, "{speed}: {}", l.last_reason);
        let took = sent.len() as f64 * dt;
        assert!(took >= least - 2.0 * dt && took <= least + 0.1, "{speed}: took {took:.3} s, {least:.3} s expected");
        let mut fastest: f64 = 0.0;
        for pair in sent.windows(2) {
            for i in 0..12 {
                fastest = fastest.max((pair[1][i] - pair[0][i]).abs() / dt / 7.5);
            }
        }
        assert!(fastest <= speed + 1e-9, "{speed}: commanded {:.3} of the limit", fastest);
        // Straight in joint space: every joint is the same share of its way at each cycle.
        let mid = sent[sent.len() / 2];
        let share = |i: usize| (mid[i] - from[i]) / (DEFAULT[i] - from[i]);
        assert!((share(2) - share(1)).abs() < 1e-9 && (share(2) - share(7)).abs() < 1e-9);
    }
}

#[test]
fn a_held_joint_pauses_the_ramp_within_its_lag_and_a_stall_is_a_fault_with_the_joint_named() {
    let mut from = DEFAULT;
    from[2] -= 2.0;
    let config = SafetyConfig { soft_start_max_lag: 0.2, soft_start_settle: 1.0, ..Default::default() };
    let (l, sent) = soft_start_targets(config, from, true);
    let Mode::Fault { reason } = l.mode() else { panic!("{:?}", l.mode()) };
    assert!(reason.contains("soft start stalled: LF_KFE lags its ramp"), "{reason}");
    // The PD never wound up past the lag (one ramp step beyond it at most).
    let worst = sent.iter().map(|t| (t[2] - from[2]).abs()).fold(0.0, f64::max);
    assert!(worst <= 0.2 + 0.04, "wound up {worst:.3} rad against the held joint");
}

fn running() -> (SafetyLayer, RobotState, f64) {
    let mut l = layer();
    let mut state = standing(0.0);
    l.request(Request::Arm, Some(&state), 0.0);
    let now = run_until(&mut l, &mut state, 0.0, 2.5, Some(DEFAULT));
    assert_eq!(l.mode(), &Mode::Running);
    (l, state, now)
}

fn assert_fault_latched(l: &mut SafetyLayer, state: &RobotState, now: f64, reason: &str) {
    let Mode::Fault { reason: got } = l.mode().clone() else { panic!("not in fault: {:?}", l.mode()) };
    assert!(got.contains(reason), "{got} lacks {reason}");
    // The cause gone, the fault stays: damping, and disarm does not clear it.
    for k in 0..50 {
        let t = now + k as f64 * 0.005;
        let (out, _) = l.cycle(t, Some(&RobotState { received: t, ..*state }), Some(&PolicyCommand { targets: DEFAULT, received: t }));
        assert!(is_damping(&out), "{out:?}");
    }
    assert!(l.request(Request::Disarm, Some(state), now).is_none());
    assert!(matches!(l.mode(), Mode::Fault { .. }));
    // An explicit re-arm clears it and starts a soft start.
    let t = now + 0.3;
    let tr = l.request(Request::Arm, Some(&RobotState { received: t, ..*state }), t).unwrap();
    assert_eq!((tr.from, tr.to), ("FAULT", "SOFT_START"));
}

#[test]
fn nan_in_a_policy_target_is_a_latched_fault() {
    let (mut l, state, now) = running();
    let mut bad = DEFAULT;
    bad[4] = f64::NAN;
    let (out, t) = l.cycle(now, Some(&RobotState { received: now, ..state }), Some(&PolicyCommand { targets: bad, received: now }));
    assert!(is_damping(&out), "{out:?}");
    assert!(t.unwrap().reason.contains("non-finite policy target for RF_HFE"));
    assert_fault_latched(&mut l, &state, now, "non-finite");
}

#[test]
fn nan_in_the_robot_state_is_a_fault() {
    let (mut l, mut state, now) = running();
    state.velocities[7] = f64::INFINITY;
    state.received = now;
    let (out, _) = l.cycle(now, Some(&state), Some(&PolicyCommand { targets: DEFAULT, received: now }));
    assert!(is_damping(&out), "{out:?}");
    state.velocities[7] = 0.0;
    assert_fault_latched(&mut l, &state, now, "non-finite robot state (velocity of LH_HFE)");
}

#[test]
fn a_stale_robot_state_is_a_fault() {
    let (mut l, state, now) = running();
    let old = RobotState { received: now - 0.06, ..state };
    l.cycle(now, Some(&old), Some(&PolicyCommand { targets: DEFAULT, received: now }));
    assert_fault_latched(&mut l, &state, now, "robot state stale");
}

#[test]
fn a_silent_policy_trips_the_watchdog_within_its_timeout() {
    let (mut l, state, now) = running();
    let last = now;
    let mut t = now;
    loop {
        t += 0.005;
        let (out, tr) = l.cycle(t, Some(&RobotState { received: t, ..state }), Some(&PolicyCommand { targets: DEFAULT, received: last }));
        if let Some(tr) = tr {
            assert!(tr.reason.starts_with("watchdog"), "{}", tr.reason);
            assert!(is_damping(&out), "{out:?}");
            break;
        }
    }
    // 2.5 policy periods (50 ms) plus at most one cycle: under 3 periods.
    assert!(t - last <= 0.050 + 0.005 + 1e-9, "{}", t - last);
    assert_fault_latched(&mut l, &state, t, "watchdog");
}

#[test]
fn e_stop_latches_until_re_armed() {
    let (mut l, state, now) = running();
    let t = l.request(Request::EStop, Some(&state), now).unwrap();
    assert_eq!(t.reason.as_str(), "e-stop");
    assert!(l.estop_latched());
    assert_fault_latched(&mut l, &state, now, "e-stop");
    assert!(!l.estop_latched());
}

#[test]
fn roll_or_pitch_past_the_limit_is_a_fault() {
    let (mut l, mut state, now) = running();
    state.roll = 0.9;
    state.received = now;
    l.cycle(now, Some(&state), Some(&PolicyCommand { targets: DEFAULT, received: now }));
    state.roll = 0.0;
    assert_fault_latched(&mut l, &state, now, "roll 0.900 rad beyond the limit");
    let (mut l, mut state, now) = running();
    state.pitch = -1.0;
    state.received = now;
    l.cycle(now, Some(&state), Some(&PolicyCommand { targets: DEFAULT, received: now }));
    assert!(matches!(l.mode(), Mode::Fault { reason } if reason.contains("pitch")));
}

#[test]
fn arming_needs_a_fresh_sane_state() {
    let mut l = layer();
    let t = l.request(Request::Arm, None, 0.0).unwrap();
    assert!(t.reason.contains("no robot state"));
    assert_eq!(l.mode(), &Mode::Disarmed);
    let mut s = standing(0.0);
    s.roll = 1.2;
    let t = l.request(Request::Arm, Some(&s), 0.0).unwrap();
    assert!(t.reason.contains("arm refused: roll"), "{}", t.reason);
}

#[test]
fn a_typo_in_the_config_is_an_error_naming_the_key() {
    let e = toml::from_str::<SafetyConfig>("max_stepp = 0.1").unwrap_err().to_string();
    assert!(e.contains("max_stepp"), "{e}");
    let config = SafetyConfig { max_step: -1.0, ..Default::default() };
    assert_eq!(SafetyLayer::new(config).err().unwrap().key, "max_step");
}

/// Adversarial values: ordinary, huge, tiny, non-finite, at the limits.
fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -3.5f64..3.5,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
        1 => Just(-1e300),
        1 => -0.01f64..0.01,
    ]
}

/// Mostly plausible targets, some huge, a few with non-finite entries.
fn command() -> impl Strategy<Value = [f64; 12]> {
    prop_oneof![
        30 => proptest::array::uniform12(-3.5f64..3.5),
        5 => proptest::array::uniform12(prop_oneof![-3.5f64..3.5, Just(1e300), Just(-1e300), Just(f64::MAX)]),
        1 => proptest::array::uniform12(value()),
    ]
}

#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant, reason = "a test's generated steps, held by value in a Vec")]
enum Step {
    Cycle { command: Option<[f64; 12]>, velocities: [f64; 12], drift: f64, roll: f64, stale: bool, bad_joint: Option<(usize, f64)> },
    Request(Request),
}

fn step() -> impl Strategy<Value = Step> {
    prop_oneof![
        20 => (
            proptest::option::weighted(0.95, command()),
            // Moving joints, or now and then a still robot (re-arming after a fault needs one).
            prop_oneof![1 => proptest::array::uniform12(prop_oneof![499 => -5.0f64..5.0, 1 => -10.0f64..10.0]), 1 => proptest::array::uniform12(-0.5f64..0.5)],
            -0.3f64..0.3,
            prop_oneof![99 => -0.3f64..0.3, 1 => -1.0f64..1.0],
            proptest::bool::weighted(0.003),
            // Now and then the robot reports a joint as NaN, infinite or far outside its limits.
            proptest::option::weighted(0.004, (0usize..12, prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY), -4.0f64..4.0])),
        )
            .prop_map(|(command, velocities, drift, roll, stale, bad_joint)| Step::Cycle { command, velocities, drift, roll, stale, bad_joint }),
        1 => prop_oneof![4 => Just(Request::Arm), 1 => Just(Request::Disarm), 1 => Just(Request::EStop)].prop_map(Step::Request),
    ]
}

/// The property, for one sequence.
static RUNNING_CYCLES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
static ALL_CYCLES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
static DAMPING_CYCLES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

fn check_sequence(steps: Vec<Step>) -> Result<(), TestCaseError> {
    // A short soft start, so that sequences spend most cycles running.
    let mut l = SafetyLayer::new(SafetyConfig { soft_start_duration: 0.1, soft_start_settle: 0.5, ..Default::default() }).unwrap();
    let config = l.config().clone();
    let bounds = Bounds::from_config(&config);
    let mut state = standing(0.0);
    let mut last: Option<[f64; 12]> = None;
    let mut latest: Option<PolicyCommand> = None;
    let mut now = 0.0;
    l.request(Request::Arm, Some(&state), now);
    for s in steps {
        now += config.cycle_period;
        match s {
            Step::Request(r) => {
                l.request(r, Some(&RobotState { received: now, ..state }), now);
            }
            Step::Cycle { command, velocities, drift, roll, stale, bad_joint } => {
                state.velocities = velocities;
                // A bad reading lasts one cycle (the sensor recovers).
                let healthy = state.positions;
                if let Some((i, q)) = bad_joint {
                    state.positions[i] = q;
                }
                state.roll = roll;
                state.received = if stale { now - 1.0 } else { now };
                // A new command arrived, or the latest one ages.
                if let Some(targets) = command {
                    latest = Some(PolicyCommand { targets, received: now });
                }
                let (out, _) = l.cycle(now, Some(&state), latest.as_ref());
                let measured = state.positions;
                state.positions = healthy;
                ALL_CYCLES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if matches!(l.mode(), Mode::Running) {
                    RUNNING_CYCLES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
                match out {
                    Output::Position { targets, kp, kd } => {
                        for i in 0..12 {
                            let t = targets[i];
                            prop_assert!(t.is_finite());
                            let (lo, hi) = bounds.soft[i];
                            prop_assert!(t >= lo - 1e-9 && t <= hi + 1e-9, "joint {i}: {t} outside [{lo}, {hi}]");
                            if let Some(last) = last {
                                prop_assert!((t - last[i]).abs() <= bounds.max_step[i] + 1e-9, "joint {i}: step {}", t - last[i]);
                                // The step bound never asks for more than the velocity limit.
                                prop_assert!((t - last[i]).abs() <= config.velocity_limit(i) * config.cycle_period + 1e-9);
                            }
                            let torque = kp * (t - measured[i]) - kd * state.velocities[i];
                            prop_assert!(torque.abs() <= bounds.effort[i] + 1e-6, "joint {i}: torque {torque}");
                        }
                        last = Some(targets);
                        // The robot moves toward the target, with some error.
                        for i in 0..12 {
                            let (lo, hi) = bounds.hard[i];
                            state.positions[i] = (targets[i] + drift * 0.1).clamp(lo, hi);
                        }
                    }
                    Output::Damping { kd, hold } => {
                        prop_assert!(kd > 0.0);
                        // Damping on a position-only interface: finite, inside the limits, whatever was measured.
                        for i in 0..12 {
                            let (lo, hi) = bounds.soft[i];
                            prop_assert!(hold[i].is_finite() && hold[i] >= lo - 1e-9 && hold[i] <= hi + 1e-9, "damping pose of joint {i}: {}", hold[i]);
                        }
                        DAMPING_CYCLES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        last = None; // a new soft start begins from the measured pose
                    }
                }
            }
        }
    }
    Ok(())
}

#[test]
fn no_forwarded_command_violates_a_limit_the_step_bound_or_the_torque_bound() {
    // 200 sequences x 500 steps = 10^5 cycles and requests. The value trees
    // of 500-step sequences are deep: run on a thread with a large stack.
    std::thread::Builder::new()
        .stack_size(512 << 20)
        .spawn(|| {
            let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig { cases: 200, ..ProptestConfig::default() });
            runner.run(&proptest::collection::vec(step(), 500), check_sequence).unwrap();
        })
        .unwrap()
        .join()
        .unwrap();
    // The property must have been exercised where it matters: policy targets forwarded.
    let (running, all) = (RUNNING_CYCLES.load(std::sync::atomic::Ordering::Relaxed), ALL_CYCLES.load(std::sync::atomic::Ordering::Relaxed));
    // (10 %: re-arming after a fault waits for a still robot, and sequences
    // spend their faults waiting for one.)
    assert!(all >= 90_000 && running * 100 >= all * 10, "{running} of {all} cycles were running");
    let damping = DAMPING_CYCLES.load(std::sync::atomic::Ordering::Relaxed);
    assert!(damping * 100 >= all * 5, "{damping} of {all} cycles were damping");
}

#[test]
fn damping_never_sends_a_non_finite_or_out_of_limit_pose() {
    // Disarmed, the robot reports NaN for one joint and 1.018 rad on LF_HAA (limit 0.49).
    let mut l = layer();
    let soft = Bounds::from_config(l.config()).soft;
    let mut s = standing(0.0);
    s.positions[1] = 0.3;
    l.cycle(0.0, Some(&s), None);
    s.positions[1] = f64::NAN;
    s.positions[0] = 1.018;
    let (out, _) = l.cycle(0.005, Some(&s), None);
    let Output::Damping { hold, .. } = out else { panic!("{out:?}") };
    assert_eq!(hold[1], 0.3, "the last finite reading of the NaN joint");
    assert_eq!(hold[0], soft[0].1, "clamped into the limits less the margin");
    assert!(l.damping_values_gated >= 2);
    // With no state at all, the last finite pose.
    let (out, _) = l.cycle(0.01, None, None);
    assert!(is_damping(&out), "{out:?}");
}

#[test]
fn after_a_fault_a_still_robot_re_arms_and_stands_up_from_outside_its_limits() {
    let (mut l, mut s, now) = running();
    let soft = Bounds::from_config(l.config()).soft;
    // The leg collapses past its limit: a fault.
    s.positions[0] = 1.018;
    s.received = now;
    let (_, t) = l.cycle(now, Some(&s), Some(&PolicyCommand { targets: DEFAULT, received: now }));
    assert!(t.unwrap().reason.contains("outside its limits"));
    // Moving: re-arming is refused, saying why.
    s.velocities[2] = 3.0;
    s.received = now + 0.1;
    let t = l.request(Request::Arm, Some(&s), now + 0.1).unwrap();
    assert!(t.reason.contains("not still"), "{}", t.reason);
    assert_eq!(l.mode().name(), "FAULT");
    // Still: re-armed, and the stand-up keeps every target inside the limits and brings the joint back.
    s.velocities = [0.0; 12];
    s.received = now + 0.2;
    let t = l.request(Request::Arm, Some(&s), now + 0.2).unwrap();
    assert!(t.reason.starts_with("re-armed"), "{}", t.reason);
    let mut at = now + 0.2;
    while !matches!(l.mode(), Mode::Running) && at < now + 8.0 {
        at += l.config().cycle_period;
        s.received = at;
        match l.cycle(at, Some(&s), Some(&PolicyCommand { targets: DEFAULT, received: at })) {
            (Output::Position { targets, .. }, _) => {
                for i in 0..12 {
                    assert!(targets[i] >= soft[i].0 - 1e-9 && targets[i] <= soft[i].1 + 1e-9, "joint {i}: {}", targets[i]);
                }
                s.positions = targets; // the robot follows
            }
            (out, t) => panic!("{out:?} {t:?}"),
        }
    }
    assert_eq!(l.mode(), &Mode::Running, "{}", l.last_reason);
}

#[test]
fn the_step_bound_follows_the_velocity_limits() {
    let config = SafetyConfig::default();
    let bounds = Bounds::from_config(&config);
    for i in 0..12 {
        assert!(bounds.max_step[i] <= config.velocity_margin * config.velocity_limit(i) * config.cycle_period + 1e-12);
        assert!(bounds.max_step[i] <= config.max_step);
    }
    // ANYmal C: 7.5 rad/s x 0.8 x 5 ms = 0.03 rad per cycle (the 0.05 of max_step would be 10 rad/s).
    assert!((bounds.max_step[0] - 0.03).abs() < 1e-12);
}
