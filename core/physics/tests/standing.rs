//! The robot stands, settles and carries its weight, on both joint backends.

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
fn same_seed_same_trajectory_bit_for_bit() {
    let run = || {
        let model = RobotModel::anymal_c();
        let mut sim = Simulation::new(&model, &Terrain::flat(), SimConfig::default(), [0.0, 0.0, 0.6], 0.3, DEFAULT_JOINT_POSITIONS).unwrap();
        let mut trace = Vec::new();
        for step in 0..400 {
            let mut targets = DEFAULT_JOINT_POSITIONS;
            targets[1] += 0.3 * (step as f64 * 0.05).sin();
            sim.set_targets(targets);
            sim.step();
            let s = sim.state();
            trace.extend(s.base_position.iter().chain(&s.joint_positions).chain(&s.joint_torques).map(|v| v.to_bits()));
        }
        trace
    };
    assert_eq!(run(), run());
}
