//! Both engines behind the one interface: each stands for 10 s, settles
//! after a drop, repeats a run bit for bit, carries the weight on its feet
//! (the contact forces' sign and frame), and sees the same terrain: ray
//! casts at every category's levels 0, 10 and 19 agree to 1 mm.
//! MuJoCo's library comes from ./scripts/setup.sh (.cache/mujoco).
#![cfg(feature = "mujoco")]

use acro_physics::{Engine, PhysicsEngine, RobotStart, SimConfig, build_engine};
use acro_robot::{DEFAULT_JOINT_POSITIONS, RobotModel};
use acro_terrain::Terrain;
use acro_terrain::lanes::{Category, build_lane};

const ENGINES: [Engine; 2] = [Engine::Rapier, Engine::Mujoco];

fn world(engine: Engine, terrain: &Terrain, base: [f64; 3], yaw: f64) -> Box<dyn PhysicsEngine> {
    let start = RobotStart { base_position: base, yaw, joint_positions: DEFAULT_JOINT_POSITIONS };
    build_engine(engine, &RobotModel::anymal_c(), terrain, SimConfig::default(), &[start]).unwrap_or_else(|e| panic!("{engine}: {e} (run ./scripts/setup.sh)"))
}

fn run_for(sim: &mut dyn PhysicsEngine, seconds: f64) -> f64 {
    let steps = (seconds / sim.config().dt).round() as usize;
    let mut worst_tilt: f64 = 0.0;
    for step in 0..steps {
        sim.step();
        if step * 5 > steps {
            let [roll, pitch, _] = sim.state().roll_pitch_yaw();
            worst_tilt = worst_tilt.max(roll.abs()).max(pitch.abs());
        }
    }
    worst_tilt
}

#[test]
fn each_engine_stands_for_10s_with_the_weight_on_its_feet() {
    let weight = RobotModel::anymal_c().total_mass() * 9.81;
    for engine in ENGINES {
        let mut sim = world(engine, &Terrain::flat(), [0.0, 0.0, 0.6], 0.0);
        assert_eq!(sim.engine(), engine);
        let tilt = run_for(sim.as_mut(), 10.0);
        let state = sim.state();
        assert!(tilt < 0.05, "{engine}: tilt {tilt}");
        let z = state.base_position[2];
        assert!((0.48..=0.56).contains(&z), "{engine}: base height {z}");
        assert!(state.foot_contact.iter().all(|c| *c), "{engine}: {:?}", state.foot_contact);
        assert!(state.body_contacts.is_empty(), "{engine}: {:?}", state.body_contacts);
        let total: f64 = state.foot_normal_force.iter().sum();
        assert!((total - weight).abs() < 0.05 * weight, "{engine}: feet carry {total} N of {weight} N");
        // The terrain pushes the feet up, in the world frame.
        let vertical: f64 = state.foot_force.iter().map(|f| f[2]).sum();
        assert!((vertical - weight).abs() < 0.05 * weight, "{engine}: vertical {vertical} N, forces {:?}", state.foot_force);
        for (q, q0) in state.joint_positions.iter().zip(DEFAULT_JOINT_POSITIONS) {
            assert!((q - q0).abs() < 0.25, "{engine}: {:?}", state.joint_positions);
        }
        let speed = state.base_linear_velocity_world.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(speed < 0.01, "{engine}: still moving at {speed} m/s");
        // Each foot touches at the bottom of its sphere, on the ground.
        let poses = sim.body_poses();
        for (foot, point) in RobotModel::anymal_c().feet().iter().zip(state.foot_contact_point) {
            let point = point.unwrap_or_else(|| panic!("{engine}: {} has no contact point", foot.name));
            let (_, position, orientation) = poses.iter().find(|p| p.0 == foot.link).expect("the shank's pose");
            let offset = acro_physics::state::rotate(*orientation, foot.center);
            let bottom = [position[0] + offset[0], position[1] + offset[1], position[2] + offset[2] - foot.radius];
            let error = (0..3).map(|k| (point[k] - bottom[k]).powi(2)).sum::<f64>().sqrt();
            assert!(error < 1e-3, "{engine}: {} touches at {point:?}, its sphere's bottom is {bottom:?} ({:.2} mm)", foot.name, error * 1e3);
            // The ground is at z = 0; the engines let a loaded foot sink a few millimetres (rapier ~3 mm).
            assert!(point[2].abs() < 5e-3, "{engine}: {} touches at height {}", foot.name, point[2]);
        }
    }
}

#[test]
fn each_engine_settles_after_a_drop() {
    for engine in ENGINES {
        let mut sim = world(engine, &Terrain::flat(), [0.0, 0.0, 1.0], 0.0);
        let tilt = run_for(sim.as_mut(), 3.0);
        let state = sim.state();
        assert!(tilt < 0.1, "{engine}: tilt {tilt}");
        assert!((0.45..=0.56).contains(&state.base_position[2]), "{engine}: {}", state.base_position[2]);
        let spin = state.base_angular_velocity.iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(spin < 0.05, "{engine}: {spin} rad/s after 3 s");
    }
}

#[test]
fn each_engine_repeats_a_run_bit_for_bit() {
    for engine in ENGINES {
        let run = || {
            let mut sim = world(engine, &Terrain::flat(), [0.0, 0.0, 0.6], 0.3);
            let mut trace = Vec::new();
            for step in 0..400 {
                let mut targets = DEFAULT_JOINT_POSITIONS;
                targets[1] += 0.3 * (step as f64 * 0.05).sin();
                sim.set_targets(targets);
                sim.step();
                let s = sim.state();
                trace.extend(s.base_position.iter().chain(&s.joint_positions).chain(&s.joint_torques).chain(&s.foot_normal_force).map(|v| v.to_bits()));
            }
            trace
        };
        assert_eq!(run(), run(), "{engine}");
    }
}

#[test]
fn the_state_follows_a_commanded_heading_and_joint_motion_the_same_way() {
    // Same start, same targets: the engines agree on the frames (yaw, joint
    // signs, body-frame velocity), if not on the exact trajectory.
    let states: Vec<_> = ENGINES
        .iter()
        .map(|engine| {
            let mut sim = world(*engine, &Terrain::flat(), [0.0, 0.0, 0.6], 0.8);
            let mut targets = DEFAULT_JOINT_POSITIONS;
            targets[0] = 0.3; // LF_HAA outwards
            sim.set_targets(targets);
            run_for(sim.as_mut(), 1.0);
            sim.state()
        })
        .collect();
    let (a, b) = (&states[0], &states[1]);
    let yaw = |s: &acro_physics::RobotState| s.roll_pitch_yaw()[2];
    assert!((yaw(a) - yaw(b)).abs() < 0.05, "yaw {} vs {}", yaw(a), yaw(b));
    for j in 0..12 {
        assert!((a.joint_positions[j] - b.joint_positions[j]).abs() < 0.05, "joint {j}: {} vs {}", a.joint_positions[j], b.joint_positions[j]);
    }
    let poses_a: Vec<String> = world(Engine::Rapier, &Terrain::flat(), [0.0; 3], 0.0).body_poses().into_iter().map(|p| p.0).collect();
    let mut poses_b: Vec<String> = world(Engine::Mujoco, &Terrain::flat(), [0.0; 3], 0.0).body_poses().into_iter().map(|p| p.0).collect();
    let mut sorted_a = poses_a.clone();
    sorted_a.sort();
    poses_b.sort();
    assert_eq!(sorted_a, poses_b, "the same links");
}

#[test]
fn both_engines_see_the_same_terrain_to_1_mm_at_levels_0_10_19() {
    for category in Category::ALL {
        for level in [0, 10, 19] {
            let lane = build_lane(category, level, 7);
            // The robots parked far away so that they do not shadow the rays.
            let rapier = world(Engine::Rapier, &lane.terrain, [-30.0, 0.0, 0.6], 0.0);
            let mujoco = world(Engine::Mujoco, &lane.terrain, [-30.0, 0.0, 0.6], 0.0);
            let mut checked = 0;
            let mut worst: f64 = 0.0;
            for i in 0..=180 {
                for j in 0..=20 {
                    let (x, y) = (i as f64 * 0.1 + 0.013, -2.0 + j as f64 * 0.2 + 0.007);
                    let h = |dx: f64, dy: f64| lane.terrain.height_at(x + dx, y + dy);
                    // Within 1 cm of an edge the two ray casts may land on different faces.
                    if [(0.01, 0.0), (-0.01, 0.0), (0.0, 0.01), (0.0, -0.01)].iter().any(|(dx, dy)| (h(*dx, *dy) - h(0.0, 0.0)).abs() > 0.02) {
                        continue;
                    }
                    let (a, b) = (rapier.collider_height_at(x, y), mujoco.collider_height_at(x, y));
                    assert!(a.is_finite() && b.is_finite(), "{category:?} {level} at ({x}, {y}): {a} {b}");
                    worst = worst.max((a - b).abs());
                    checked += 1;
                }
            }
            assert!(worst < 1e-3, "{category:?} level {level}: the engines differ by {worst} m");
            assert!(checked > 2_000, "{category:?} level {level}: {checked}");
        }
    }
}

#[test]
fn several_robots_and_their_randomisation_stay_apart_in_mujoco() {
    let starts: Vec<RobotStart> = (0..3).map(|k| RobotStart { base_position: [0.0, k as f64 * 0.8, 0.6], yaw: 0.0, joint_positions: DEFAULT_JOINT_POSITIONS }).collect();
    let mut sim = build_engine(Engine::Mujoco, &RobotModel::anymal_c(), &Terrain::flat(), SimConfig::default(), &starts).unwrap();
    let base = sim.robot_base_mass(0);
    sim.set_robot_added_mass(1, 5.0);
    assert!((sim.robot_base_mass(1) - base - 5.0).abs() < 1e-9);
    assert_eq!(sim.robot_base_mass(0), base, "robot 0's model is its own");
    sim.push_robot_base(2, [1.0, 0.0, 0.0]);
    sim.step();
    assert!(sim.robot_state(2).base_linear_velocity_world[0] > 0.5);
    assert!(sim.robot_state(0).base_linear_velocity_world[0].abs() < 0.05);
    for _ in 0..400 {
        sim.step();
    }
    let heavy = sim.robot_state(1).foot_normal_force.iter().sum::<f64>();
    let light = sim.robot_state(0).foot_normal_force.iter().sum::<f64>();
    assert!((heavy - light - 5.0 * 9.81).abs() < 5.0, "{heavy} vs {light}");
    sim.reset_robot(2, starts[2]);
    assert_eq!(sim.robot_state(2).base_position, starts[2].base_position);
}

/// `actuator = "anydrive_lstm"` (legged_gym's ANYdrive network) on both
/// engines: the robot stands on the default targets through the network,
/// its torques within the effort limit and not the PD's, and a reset
/// starts the network's state again (the run after it repeats the first).
#[test]
fn each_engine_stands_through_the_anydrive_actuator_network() {
    use acro_physics::ActuatorModel;
    for engine in ENGINES {
        let start = RobotStart { base_position: [0.0, 0.0, 0.6], yaw: 0.0, joint_positions: DEFAULT_JOINT_POSITIONS };
        let build = |actuator| build_engine(engine, &RobotModel::anymal_c(), &Terrain::flat(), SimConfig { actuator, ..SimConfig::default() }, &[start]).unwrap();
        let mut lstm = build(ActuatorModel::AnydriveLstm);
        let mut pd = build(ActuatorModel::Pd);
        let (tilt, _) = (run_for(lstm.as_mut(), 5.0), run_for(pd.as_mut(), 5.0));
        let state = lstm.state();
        assert!(tilt < 0.1, "{engine}: tilt {tilt} through the network");
        assert!(state.base_position[2] > 0.4, "{engine}: base at {} m", state.base_position[2]);
        assert!(state.joint_torques.iter().all(|t| t.is_finite() && t.abs() <= 80.0), "{engine}: {:?}", state.joint_torques);
        assert_ne!(state.joint_torques, pd.state().joint_torques, "{engine}: the network gave the PD's torques");
        // A reset zeroes the network's state: the same 1 s again gives the same bits.
        let mut first = Vec::new();
        for _ in 0..2 {
            lstm.reset_robot(0, start);
            run_for(lstm.as_mut(), 1.0);
            first.push(lstm.state().joint_positions);
        }
        assert_eq!(first[0], first[1], "{engine}: the run after a reset depends on the network's state before it");
    }
}
