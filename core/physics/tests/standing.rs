//! The robot stands, settles and carries its weight, on both joint backends
//! (bit-identical repeats, on both engines, are in engines.rs).

use acro_physics::{JointBackend, SimConfig, Simulation};
use acro_robot::{DEFAULT_JOINT_POSITIONS, RobotModel};
use acro_terrain::Terrain;

fn stand(backend: JointBackend, seconds: f64, spawn_height: f64) -> acro_physics::RobotState {
    let model = RobotModel::anymal_c();
    let config = SimConfig { backend, ..Default::default() };
    let mut sim = Simulation::new(&model, &Terrain::flat(), config, [0.0, 0.0, spawn_height], 0.0, DEFAULT_JOINT_POSITIONS).unwrap();
    sim.set_targets(DEFAULT_JOINT_POSITIONS);
    let steps = (seconds / acro_robot::PHYSICS_DT).round() as usize;
    let mut worst_tilt: f64 = 0.0;
    for step in 0..steps {
        sim.step();
        if step * 5 > steps {
            let [roll, pitch, _] = sim.state().roll_pitch_yaw();
            worst_tilt = worst_tilt.max(roll.abs()).max(pitch.abs());
        }
    }
    let state = sim.state();
    assert!(worst_tilt < 0.05, "{backend:?}: tilt {worst_tilt}");
    state
}

#[test]
fn stands_for_10s_on_flat_ground_with_impulse_joints() {
    let state = stand(JointBackend::Impulse, 10.0, 0.6);
    let z = state.base_position[2];
    assert!((0.50..=0.55).contains(&z), "base height {z}");
    assert!(state.foot_contact.iter().all(|c| *c), "{:?}", state.foot_contact);
    assert!(state.body_contacts.is_empty(), "{:?}", state.body_contacts);
    let weight = RobotModel::anymal_c().total_mass() * 9.81;
    let total: f64 = state.foot_normal_force.iter().sum();
    assert!((total - weight).abs() < 0.05 * weight, "feet carry {total} N of {weight} N");
    for (q, q0) in state.joint_positions.iter().zip(acro_robot::DEFAULT_JOINT_POSITIONS) {
        // Kp 80 sags under load (the knee carries ~15 N m); the sag is the torque over Kp.
        assert!((q - q0).abs() < 0.25, "{:?}", state.joint_positions);
    }
}

#[test]
fn stands_for_10s_on_flat_ground_with_multibody_joints() {
    let state = stand(JointBackend::Multibody, 10.0, 0.6);
    let z = state.base_position[2];
    assert!((0.50..=0.55).contains(&z), "base height {z}");
    assert!(state.foot_contact.iter().all(|c| *c), "{:?}", state.foot_contact);
}

#[test]
fn standing_on_stairs_loads_all_four_feet_with_the_weight() {
    use acro_terrain::lanes::{Category, build_lane};
    let lane = build_lane(Category::Stairs, 5, 1);
    let model = RobotModel::anymal_c();
    // Base over the first treads: front feet a step higher than hind feet.
    let x = 2.45;
    let ground = lane.terrain.height_at(x, 0.0);
    let mut sim = Simulation::new(&model, &lane.terrain, SimConfig::default(), [x, 0.0, ground + 0.62], 0.0, DEFAULT_JOINT_POSITIONS).unwrap();
    for _ in 0..600 {
        sim.step();
    }
    // Average the contact forces over the last 0.5 s: the solver's impulses
    // jitter from step to step, the load they carry does not.
    let mut total = 0.0;
    let mut all_feet = true;
    for _ in 0..100 {
        sim.step();
        let s = sim.state();
        all_feet &= s.foot_contact.iter().all(|c| *c);
        total += s.foot_normal_force.iter().sum::<f64>() / 100.0;
    }
    let weight = model.total_mass() * 9.81;
    assert!(all_feet, "{:?}", sim.state().foot_contact);
    assert!((total - weight).abs() < 0.05 * weight, "feet carry {total:.1} N of {weight:.1} N");
    let s = sim.state();
    assert!(s.body_contacts.is_empty(), "{:?}", s.body_contacts);
}

#[test]
fn a_drop_from_0_6_m_settles() {
    let model = RobotModel::anymal_c();
    let mut sim = Simulation::new(&model, &Terrain::flat(), SimConfig::default(), [0.0, 0.0, 0.6], 0.0, DEFAULT_JOINT_POSITIONS).unwrap();
    for _ in 0..400 {
        sim.step();
    }
    let s = sim.state();
    let speed = s.base_linear_velocity_world.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(speed < 0.01, "still moving at {speed} m/s after 2 s");
    assert!(s.joint_velocities.iter().all(|v| v.abs() < 0.05), "{:?}", s.joint_velocities);
}

#[test]
fn several_robots_share_a_world_without_touching_each_other() {
    use acro_physics::sim::RobotStart;
    let model = RobotModel::anymal_c();
    // Two robots overlapping in space: their own collision groups keep them apart.
    let starts: Vec<RobotStart> =
        [[0.0, 0.0], [0.2, 0.0], [3.0, 0.0], [3.0, 3.0]].iter().map(|[x, y]| RobotStart { base_position: [*x, *y, 0.6], yaw: 0.0, joint_positions: DEFAULT_JOINT_POSITIONS }).collect();
    let mut sim = Simulation::new_many(&model, &Terrain::flat(), SimConfig::default(), &starts).unwrap();
    assert_eq!(sim.robot_count(), 4);
    sim.set_robot_targets(3, [0.0, 0.8, -1.4, 0.0, 0.8, -1.4, 0.0, -0.8, 1.4, 0.0, -0.8, 1.4]); // crouch
    for _ in 0..600 {
        sim.step();
    }
    for i in 0..3 {
        let s = sim.robot_state(i);
        assert!((0.50..=0.55).contains(&s.base_position[2]), "robot {i} at {:?}", s.base_position);
        assert!(s.body_contacts.is_empty(), "robot {i}: {:?}", s.body_contacts);
        assert!(s.foot_contact.iter().all(|c| *c));
    }
    // Robots 0 and 1 overlap yet stand exactly like a lone robot.
    let lone = {
        let mut alone = Simulation::new(&model, &Terrain::flat(), SimConfig::default(), [0.0, 0.0, 0.6], 0.0, DEFAULT_JOINT_POSITIONS).unwrap();
        for _ in 0..600 {
            alone.step();
        }
        alone.state().base_position[2]
    };
    assert!((sim.robot_state(1).base_position[2] - lone).abs() < 1e-3);
    assert!(sim.robot_state(3).base_position[2] < 0.48, "the crouching robot is lower: {:?}", sim.robot_state(3).base_position);
}

#[test]
fn added_base_mass_scales_the_described_inertial_and_the_robot_still_stands() {
    use acro_physics::{SimConfig, Simulation};
    let model = acro_robot::RobotModel::anymal_c();
    for added in [-5.0, 0.0, 5.0] {
        let mut sim = Simulation::new(&model, &acro_terrain::Terrain::flat(), SimConfig::default(), [0.0, 0.0, 0.6], 0.0, acro_robot::DEFAULT_JOINT_POSITIONS).unwrap();
        let before = {
            sim.step();
            sim.robot_base_mass(0)
        };
        sim.set_robot_added_mass(0, added);
        for _ in 0..400 {
            sim.step();
        }
        let after = sim.robot_base_mass(0);
        assert!((after - before - added).abs() < 1e-3, "added {added}: base {before} -> {after}");
        let z = sim.state().base_position[2];
        assert!((0.4..0.65).contains(&z), "added {added}: base at {z} m after 2 s");
    }
}

#[test]
fn standing_feet_carry_the_weight_vertically() {
    use acro_physics::{SimConfig, Simulation};
    let model = acro_robot::RobotModel::anymal_c();
    let mass: f64 = model.urdf.links.iter().map(|l| l.inertial.mass.value).sum();
    let mut sim = Simulation::new(&model, &acro_terrain::Terrain::flat(), SimConfig::default(), [0.0, 0.0, 0.6], 0.0, acro_robot::DEFAULT_JOINT_POSITIONS).unwrap();
    for _ in 0..400 {
        sim.step();
    }
    let s = sim.state();
    let vertical: f64 = s.foot_force.iter().map(|f| f[2].abs()).sum();
    let horizontal: f64 = s.foot_force.iter().map(|f| (f[0] * f[0] + f[1] * f[1]).sqrt()).sum();
    let weight = mass * 9.81;
    assert!((vertical - weight).abs() < 0.25 * weight, "feet carry {vertical:.0} N of {weight:.0} N");
    assert!(horizontal < 0.2 * vertical, "standing: {horizontal:.0} N sideways");
}
