//! The IMU as the robot's would read it: orientation, gyro and
//! accelerometer (specific force, so gravity included: +9.81 up at rest),
//! with optional white noise and constant bias.

use crate::state::RobotState;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Standard gravity \[m/s²\].
pub const GRAVITY: f64 = 9.81;

/// IMU noise and bias (zero: an ideal IMU).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuNoise {
    /// Gyroscope white noise, standard deviation \[rad/s\].
    pub gyro_std: f64,
    /// Accelerometer white noise, standard deviation \[m/s²\].
    pub accel_std: f64,
    /// Constant gyroscope bias \[rad/s\].
    pub gyro_bias: [f64; 3],
    /// Constant accelerometer bias \[m/s²\].
    pub accel_bias: [f64; 3],
}

/// One IMU sample, as `sensor_msgs/Imu` carries it (base frame).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuReading {
    /// (x, y, z, w)
    pub orientation: [f64; 4],
    /// Angular velocity \[rad/s\].
    pub angular_velocity: [f64; 3],
    /// Specific force (acceleration less gravity) \[m/s²\].
    pub linear_acceleration: [f64; 3],
}

/// Reads the IMU from the state; deterministic for a seed.
pub struct Imu {
    noise: ImuNoise,
    rng: ChaCha8Rng,
}

impl Imu {
    /// An IMU with this noise, its draws seeded.
    pub fn new(noise: ImuNoise, seed: u64) -> Imu {
        Imu { noise, rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    /// The IMU's reading of a state: orientation, angular velocity and specific force, with noise.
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn at_rest_the_accelerometer_reads_gravity_up() {
        let state = RobotState { base_orientation: [0.0, 0.0, 0.0, 1.0], ..Default::default() };
        let reading = Imu::new(ImuNoise::default(), 1).read(&state);
        assert_eq!(reading.linear_acceleration, [0.0, 0.0, GRAVITY]);
        // Rolled 90 degrees about x: the base y axis points up, so gravity reads on +y.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let rolled = RobotState { base_orientation: [h, 0.0, 0.0, h], ..Default::default() };
        let a = Imu::new(ImuNoise::default(), 1).read(&rolled).linear_acceleration;
        assert!(a[0].abs() < 1e-9 && (a[1] - GRAVITY).abs() < 1e-9 && a[2].abs() < 1e-9, "{a:?}");
    }

    #[test]
    fn noise_is_deterministic_for_a_seed_and_differs_between_seeds() {
        let noise = ImuNoise { gyro_std: 0.01, accel_std: 0.05, gyro_bias: [0.001, 0.0, 0.0], accel_bias: [0.0; 3] };
        let state = RobotState { base_orientation: [0.0, 0.0, 0.0, 1.0], ..Default::default() };
        let read = |seed| (0..10).map(|_| ()).scan(Imu::new(noise, seed), |imu, _| Some(imu.read(&state))).collect::<Vec<_>>();
        assert_eq!(read(3), read(3));
        assert_ne!(read(3), read(4));
    }
}
