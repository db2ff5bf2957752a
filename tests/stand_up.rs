//! The bridge's stand-up on both engines, offline: the safety layer's own
//! cycle (`SafetyLayer::cycle`, what the bridge node runs every 5 ms) in a
//! closed loop with the physics, the robot taking the layer's output as a
//! PD-command interface does (kp 0 with kd in damping). The robot first
//! lies down under the layer's damping, as a disarmed or faulted robot
//! does; then it is armed, and the soft start takes it from that folded
//! pose toward the default pose.
//!
//! What holds today, asserted: the damping folds the robot on both
//! engines, and no target the soft start sends moves faster than
//! `soft_start_speed` (50 %) of the joint's velocity limit. What does not
//! hold yet (issue 54), printed: the stand-up itself. On MuJoCo the knees'
//! contacts with the ground chatter as soon as they carry ~25 N·m and a
//! knee pops 0.04 rad in one 5 ms step (7.7 rad/s measured), whatever the
//! ramp commands (kp 80-400, kd 2-8 and a lag bound all tried); on rapier
//! the legs fold through the thighs (no self-collisions, ±3π knee limits)
//! and the straight ramp from there stalls.

use acro_physics::{Engine, PhysicsEngine, RobotStart, SimConfig, build_engine};
use acro_robot::{DEFAULT_JOINT_POSITIONS, JOINT_NAMES, RobotModel};
use acro_safety::{Mode, Output, PolicyCommand, Request, RobotState, SafetyConfig, SafetyLayer};

/// What the stand-up did.
struct StandUp {
    /// The pose the damping left and the base's height there.
    folded: [f64; 12],
    folded_base_height: f64,
    /// Each joint's fastest target change and measured speed while standing up \[rad/s\].
    commanded_speed: [f64; 12],
    measured_speed: [f64; 12],
    /// How it ended (a transition out of SOFT_START) and when.
    ended: String,
    took: f64,
}

fn layer_state(engine: &dyn PhysicsEngine) -> RobotState {
    let s = engine.state();
    let [roll, pitch, _] = s.roll_pitch_yaw();
    RobotState { positions: s.joint_positions, velocities: s.joint_velocities, roll, pitch, received: s.time }
}

/// Sends one safety output to the robot, as `JointPdCommand` carries it.
fn apply(engine: &mut dyn PhysicsEngine, output: &Output) {
    let (targets, kp, kd) = match *output {
        Output::Position { targets, kp, kd } => (targets, kp, kd),
        Output::Damping { kd, hold } => (hold, 0.0, kd),
    };
    engine.set_robot_gains(0, [kp; 12], [kd; 12]);
    engine.set_targets(targets);
}

fn stand_up(which: Engine, config: &SafetyConfig) -> StandUp {
    let model = RobotModel::anymal_c();
    let start = RobotStart { base_position: [0.0, 0.0, 0.62], yaw: 0.0, joint_positions: DEFAULT_JOINT_POSITIONS };
    let mut engine = build_engine(which, &model, &acro_terrain::Terrain::flat(), SimConfig::default(), &[start]).unwrap_or_else(|e| panic!("{which}: {e}"));
    assert_eq!((config.cycle_period / engine.config().dt).round(), 1.0, "the bridge's cycle is one physics step here");
    let mut layer = SafetyLayer::new(config.clone()).unwrap();
    // Disarmed: the layer damps and the robot lies down; 4 s brings it to rest on both engines.
    while engine.time() < 4.0 {
        let state = layer_state(engine.as_ref());
        let (output, _) = layer.cycle(engine.time(), Some(&state), None);
        assert!(matches!(output, Output::Damping { .. }));
        apply(engine.as_mut(), &output);
        engine.step();
    }
    let folded = engine.state();
    let armed_at = engine.time();
    let transition = layer.request(Request::Arm, Some(&layer_state(engine.as_ref())), armed_at).unwrap();
    assert_eq!(transition.to, "SOFT_START", "{which}: {}", transition.reason);
    let (mut commanded_speed, mut measured_speed) = ([0.0f64; 12], [0.0f64; 12]);
    let mut last_targets: Option<[f64; 12]> = None;
    while engine.time() < armed_at + 20.0 {
        let state = layer_state(engine.as_ref());
        // A stand-in for the policy: the default pose, fresh every cycle.
        let command = PolicyCommand { targets: DEFAULT_JOINT_POSITIONS, received: engine.time() };
        let (output, transition) = layer.cycle(engine.time(), Some(&state), Some(&command));
        if let (Output::Position { targets, .. }, true) = (output, matches!(layer.mode(), Mode::SoftStart { .. })) {
            if let Some(last) = last_targets {
                for i in 0..12 {
                    commanded_speed[i] = commanded_speed[i].max((targets[i] - last[i]).abs() / config.cycle_period);
                }
            }
            last_targets = Some(targets);
        }
        apply(engine.as_mut(), &output);
        engine.step();
        for (peak, qd) in measured_speed.iter_mut().zip(engine.state().joint_velocities) {
            *peak = peak.max(qd.abs());
        }
        if let Some(t) = transition.filter(|t| t.to != "SOFT_START") {
            return StandUp {
                folded: folded.joint_positions,
                folded_base_height: folded.base_position[2],
                commanded_speed,
                measured_speed,
                ended: format!("{}: {}", t.to, t.reason),
                took: engine.time() - armed_at,
            };
        }
    }
    panic!("{which}: still in the soft start after 20 s");
}

fn fastest(speeds: &[f64; 12]) -> (&'static str, f64) {
    let i = (0..12).fold(0, |w, i| if speeds[i] > speeds[w] { i } else { w });
    (JOINT_NAMES[i], speeds[i])
}

#[test]
fn from_the_pose_damping_leaves_the_soft_start_commands_at_most_half_the_velocity_limits_on_rapier_and_mujoco() {
    let model = RobotModel::anymal_c();
    let config = SafetyConfig::default();
    for which in [Engine::Rapier, Engine::Mujoco] {
        let s = stand_up(which, &config);
        let fold = s.folded.iter().zip(DEFAULT_JOINT_POSITIONS).map(|(q, d)| (q - d).abs()).fold(0.0, f64::max);
        let (cj, c) = fastest(&s.commanded_speed);
        let (mj, m) = fastest(&s.measured_speed);
        eprintln!(
            "{which}: folded (base {:.2} m, up to {fold:.2} rad from the default pose); commanded at most {c:.2} rad/s ({cj}), measured up to {m:.2} rad/s ({mj}); ended {:.2} s after arming in {}",
            s.folded_base_height, s.took, s.ended
        );
        // The damping really laid it down: the base near the ground, the legs far from standing.
        assert!(s.folded_base_height < 0.35 && fold > 0.5, "{which}: the damped robot did not fold (base {:.2} m, {fold:.2} rad)", s.folded_base_height);
        for i in 0..12 {
            let limit = config.soft_start_speed * model.joints[i].velocity;
            assert!(s.commanded_speed[i] <= limit + 1e-9, "{which}: the soft start moved {}'s target at {:.3} rad/s (at most {limit})", JOINT_NAMES[i], s.commanded_speed[i]);
        }
    }
}
