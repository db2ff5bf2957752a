//! The physics core: one ANYmal C on a terrain, stepped at 200 Hz with
//! explicit PD torques τ = Kp(q* − q) − Kd·q̇ clamped at the effort limit
//! (or, as an option, legged_gym's ANYdrive actuator network: `actuator`),
//! so every torque is known exactly (the torque rewards and the Barkour
//! torque metric need them). No DDS, no ROS: the sim driver and the trainer
//! both use it.

#![warn(missing_docs)]

pub mod actuator;
pub mod engine;
pub mod imu;
#[cfg(feature = "mujoco")]
pub mod mujoco;
pub mod sim;
/// What a step leaves of a robot: [`RobotState`].
pub mod state;

pub use actuator::{ActuatorModel, Actuators};
pub use engine::{Engine, PhysicsEngine, build_engine};

pub use imu::{ImuNoise, ImuReading};
pub use sim::{JointBackend, RobotStart, SimConfig, SimError, Simulation};
pub use state::RobotState;
