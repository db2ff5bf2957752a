//! One physics interface for both engines: rapier3d (the default, what
//! the trainer trains in) and MuJoCo (the reference for sim-to-sim
//! checks). The sim driver, `acro eval` and the trainer's evaluations hold
//! a `Box<dyn PhysicsEngine>` and never learn which one they have.

use crate::sim::{RobotStart, SimConfig, SimError, Simulation};
use crate::state::RobotState;
use acro_robot::RobotModel;
use acro_terrain::Terrain;

/// Which physics engine steps the robots.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Engine {
    /// rapier3d: the trainer's engine.
    #[default]
    Rapier,
    /// MuJoCo, from the PyPI wheel's library, loaded at run time.
    Mujoco,
}

impl Engine {
    /// The name in configs and on the command line: `rapier` or `mujoco`.
    pub fn name(self) -> &'static str {
        match self {
            Engine::Rapier => "rapier",
            Engine::Mujoco => "mujoco",
        }
    }
}

impl std::str::FromStr for Engine {
    type Err = String;
    fn from_str(s: &str) -> Result<Engine, String> {
        match s {
            "rapier" => Ok(Engine::Rapier),
            "mujoco" => Ok(Engine::Mujoco),
            other => Err(format!("unknown physics engine {other:?} (rapier or mujoco)")),
        }
    }
}

impl std::fmt::Display for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What every consumer needs from a physics engine: robots on one terrain,
/// stepped at `config().dt` with the explicit PD controller (τ = Kp(q* − q)
/// − Kd·q̇, clamped at each joint's effort limit), their exact state with
/// contacts, resets and the trainer's domain randomisation. Robots never
/// touch each other.
pub trait PhysicsEngine: Send {
    /// Which engine this is.
    fn engine(&self) -> Engine;
    /// The settings it was built with.
    fn config(&self) -> &SimConfig;
    /// Simulated time since the world was made \[s\].
    fn time(&self) -> f64;
    /// Robots in the world.
    fn robot_count(&self) -> usize;
    /// Joint position targets q* of robot `index` in `JOINT_NAMES` order
    /// (held until changed; non-finite targets are ignored).
    fn set_robot_targets(&mut self, index: usize, targets: [f64; 12]);
    /// Robot `index`'s current position targets.
    fn robot_targets(&self, index: usize) -> [f64; 12];
    /// Joint PD gains of robot `index`, per joint, as a robot interface
    /// that carries them sets them: kp 0 with kd > 0 damps the joint
    /// (the bridge's Disarmed and Fault). Held until changed; negative or
    /// non-finite gains are ignored.
    fn set_robot_gains(&mut self, index: usize, kp: [f64; 12], kd: [f64; 12]);
    /// One physics step for every robot.
    fn step(&mut self);
    /// Puts robot `index` back at rest in a new pose, targets at that pose.
    fn reset_robot(&mut self, index: usize, start: RobotStart);
    /// Robot `index`'s state after the last step, written into `out`,
    /// reusing its contact list: once the list has grown, this allocates
    /// nothing (the real-time sim loop reads the state every step).
    fn robot_state_into(&self, index: usize, out: &mut RobotState);
    /// Robot `index`'s state after the last step.
    fn robot_state(&self, index: usize) -> RobotState {
        let mut state = RobotState::default();
        self.robot_state_into(index, &mut state);
        state
    }
    /// Domain randomisation: mass added to robot `index`'s base \[kg\].
    fn set_robot_added_mass(&mut self, index: usize, mass: f64);
    /// Robot `index`'s base mass \[kg\] as the physics sees it.
    fn robot_base_mass(&self, index: usize) -> f64;
    /// Domain randomisation: friction of robot `index`'s shapes (feet included).
    fn set_robot_friction(&mut self, index: usize, friction: f64);
    /// Adds `delta_v` [m/s] to robot `index`'s base velocity (legged_gym's push).
    fn push_robot_base(&mut self, index: usize, delta_v: [f64; 3]);
    /// Height of the terrain's shapes at (x, y) by a vertical ray cast,
    /// robots excluded; −∞ where the ray hits nothing.
    fn collider_height_at(&self, x: f64, y: f64) -> f64;
    /// World pose (position, quaternion x y z w) of every link of robot 0.
    fn body_poses(&self) -> Vec<(String, [f64; 3], [f64; 4])>;

    /// Robot 0's state.
    fn state(&self) -> RobotState {
        self.robot_state(0)
    }
    /// Robot 0's targets (see [`PhysicsEngine::set_robot_targets`]).
    fn set_targets(&mut self, targets: [f64; 12]) {
        self.set_robot_targets(0, targets);
    }
    /// Robot 0's current targets.
    fn targets(&self) -> [f64; 12] {
        self.robot_targets(0)
    }
    /// Pushes robot 0's base (see [`PhysicsEngine::push_robot_base`]).
    fn push_base(&mut self, delta_v: [f64; 3]) {
        self.push_robot_base(0, delta_v);
    }
}

/// Robots at `starts` on `terrain` in the chosen engine.
pub fn build_engine(engine: Engine, model: &RobotModel, terrain: &Terrain, config: SimConfig, starts: &[RobotStart]) -> Result<Box<dyn PhysicsEngine>, SimError> {
    match engine {
        Engine::Rapier => Ok(Box::new(Simulation::new_many(model, terrain, config, starts)?)),
        Engine::Mujoco => mujoco_engine(model, terrain, config, starts),
    }
}

#[cfg(feature = "mujoco")]
fn mujoco_engine(model: &RobotModel, terrain: &Terrain, config: SimConfig, starts: &[RobotStart]) -> Result<Box<dyn PhysicsEngine>, SimError> {
    Ok(Box::new(crate::mujoco::MujocoSimulation::new_many(model, terrain, config, starts)?))
}

#[cfg(not(feature = "mujoco"))]
fn mujoco_engine(_: &RobotModel, _: &Terrain, _: SimConfig, _: &[RobotStart]) -> Result<Box<dyn PhysicsEngine>, SimError> {
    Err(SimError::EngineUnavailable("this build has no MuJoCo engine: build with the `mujoco` feature (on by default)".into()))
}

impl PhysicsEngine for Simulation {
    fn engine(&self) -> Engine {
        Engine::Rapier
    }
    fn config(&self) -> &SimConfig {
        Simulation::config(self)
    }
    fn time(&self) -> f64 {
        Simulation::time(self)
    }
    fn robot_count(&self) -> usize {
        Simulation::robot_count(self)
    }
    fn set_robot_targets(&mut self, index: usize, targets: [f64; 12]) {
        Simulation::set_robot_targets(self, index, targets);
    }
    fn robot_targets(&self, index: usize) -> [f64; 12] {
        Simulation::robot_targets(self, index)
    }
    fn set_robot_gains(&mut self, index: usize, kp: [f64; 12], kd: [f64; 12]) {
        Simulation::set_robot_gains(self, index, kp, kd);
    }
    fn step(&mut self) {
        Simulation::step(self);
    }
    fn reset_robot(&mut self, index: usize, start: RobotStart) {
        Simulation::reset_robot(self, index, start);
    }
    fn robot_state_into(&self, index: usize, out: &mut RobotState) {
        Simulation::robot_state_into(self, index, out);
    }
    fn set_robot_added_mass(&mut self, index: usize, mass: f64) {
        Simulation::set_robot_added_mass(self, index, mass);
    }
    fn robot_base_mass(&self, index: usize) -> f64 {
        Simulation::robot_base_mass(self, index)
    }
    fn set_robot_friction(&mut self, index: usize, friction: f64) {
        Simulation::set_robot_friction(self, index, friction);
    }
    fn push_robot_base(&mut self, index: usize, delta_v: [f64; 3]) {
        Simulation::push_robot_base(self, index, delta_v);
    }
    fn collider_height_at(&self, x: f64, y: f64) -> f64 {
        Simulation::collider_height_at(self, x, y)
    }
    fn body_poses(&self) -> Vec<(String, [f64; 3], [f64; 4])> {
        Simulation::body_poses(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn engine_names_round_trip_and_unknown_ones_are_refused() {
        for engine in [Engine::Rapier, Engine::Mujoco] {
            assert_eq!(engine.name().parse::<Engine>().unwrap(), engine);
        }
        assert!("bullet".parse::<Engine>().unwrap_err().contains("rapier or mujoco"));
        #[derive(serde::Deserialize)]
        struct Section {
            engine: Engine,
        }
        let section: Section = toml::from_str("engine = \"mujoco\"").unwrap();
        assert_eq!(section.engine, Engine::Mujoco);
        assert!(toml::from_str::<Section>("engine = \"MuJoCo\"").is_err());
    }
}
