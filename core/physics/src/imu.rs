//! The IMU as the robot's would read it: orientation, gyro and
//! accelerometer (specific force, so gravity included: +9.81 up at rest),
//! with optional white noise and constant bias.

use crate::state::RobotState;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

pub const GRAVITY: f64 = 9.81;

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuNoise {
    pub gyro_std: f64,
    pub accel_std: f64,
    pub gyro_bias: [f64; 3],
    pub accel_bias: [f64; 3],
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuReading {
    /// (x, y, z, w)
    pub orientation: [f64; 4],
    pub angular_velocity: [f64; 3],
    pub linear_acceleration: [f64; 3],
}

/// Reads the IMU from the state; deterministic for a seed.
pub struct Imu {
    noise: ImuNoise,
    rng: ChaCha8Rng,
}

impl Imu {
    pub fn new(noise: ImuNoise, seed: u64) -> Imu {
        Imu { noise, rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    pub fn read(&mut self, state: &RobotState) -> ImuReading {
        let a = state.base_linear_acceleration_world;
        let specific_force = state.world_to_base([a[0], a[1], a[2] + GRAVITY]);
        let gyro = Normal::new(0.0, self.noise.gyro_std.max(0.0)).expect("finite std");
        let accel = Normal::new(0.0, self.noise.accel_std.max(0.0)).expect("finite std");
        let mut reading = ImuReading { orientation: state.base_orientation, angular_velocity: state.base_angular_velocity, linear_acceleration: specific_force };
        for i in 0..3 {
            reading.angular_velocity[i] += self.noise.gyro_bias[i] + gyro.sample(&mut self.rng);
            reading.linear_acceleration[i] += self.noise.accel_bias[i] + accel.sample(&mut self.rng);
        }
        reading
    }
}
