//! What a real ANYmal C feels that an ideal simulator does not give it:
//! noisy joint encoders, a noisy and biased IMU, odometry from a state
//! estimator that drifts, an elevation map built by ray casts from sensors
//! on the robot (with range noise, the odometry's drift and occlusion
//! shadows that read as unknown), and a delay between a set of targets and
//! its effect.
//!
//! A [`RealismProfile`] says which of these are on and how strong; a section
//! that is absent is ideal. The sim driver, `acro eval` and the trainer's
//! environments take the same profile ([`Perception`] for the sensing,
//! [`ElevationMapper`] for the map, [`DelayLine`] for the targets), so a
//! policy can be trained on what it will be judged on.
//!
//! Defaults and where they come from (each one is a setting):
//! - joint encoders and base velocity: legged_gym's `noise_scales` for
//!   ANYmal C (`dof_pos` 0.01 rad, `dof_vel` 1.5 rad/s, `lin_vel` 0.1 m/s,
//!   uniform), as Gaussians of the same variance (σ = amplitude / √3);
//! - IMU: Xsens MTi-100 series datasheet (a MEMS IMU of the grade legged
//!   robots carry): gyroscope noise density 0.01 °/s/√Hz (0.2 °/s at the
//!   400 Hz the robot reads it), roll/pitch 0.2° static and 0.5° dynamic;
//! - odometry: localised against a map of the course (5 cm, 1°, bounded),
//!   or drifting (`odometry_drift`: 2 % of the distance travelled, 0.1° per
//!   metre in yaw). Assumed: no ANYmal figure is public; the drifting ones
//!   are the order leg-inertial estimators (TSIF, Pronto) are reported at;
//! - depth: Intel RealSense D435 datasheet (a stereo depth camera of the
//!   kind ANYmal C carries; here two, front and back of the base): RMS
//!   depth error below 2 % at 2 m, growing with the square of the range
//!   (stereo), so σ = 0.01 · r² m;
//! - delay: 10 ms between the sensor data and the targets' effect. Assumed
//!   (a policy step, the bridge, one 400 Hz EtherCAT cycle); 0-20 ms is the
//!   range worth testing.

#![warn(missing_docs)]

pub mod delay;
pub mod mapping;
pub mod sensing;

pub use delay::DelayLine;
pub use mapping::ElevationMapper;
pub use sensing::{InEstimatedFrame, Perception, PoseEstimate};

use serde::{Deserialize, Serialize};
use std::path::Path;

/// Joint encoder noise (white, per reading).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointEncoders {
    /// Position noise, standard deviation \[rad\].
    pub position_std: f64,
    /// Velocity noise, standard deviation \[rad/s\].
    pub velocity_std: f64,
}

impl Default for JointEncoders {
    fn default() -> Self {
        JointEncoders { position_std: 0.01 / 3f64.sqrt(), velocity_std: 1.5 / 3f64.sqrt() }
    }
}

/// IMU noise and bias: the gyroscope (the base's angular velocity) and the
/// attitude filter's roll and pitch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuNoise {
    /// Gyroscope white noise, standard deviation \[rad/s\].
    pub gyro_std: f64,
    /// Gyroscope bias, drawn once per run, standard deviation \[rad/s\].
    pub gyro_bias_std: f64,
    /// Roll and pitch error, drawn once per run, standard deviation \[rad\].
    pub tilt_bias_std: f64,
    /// Roll and pitch white noise, standard deviation \[rad\].
    pub tilt_std: f64,
}

impl Default for ImuNoise {
    fn default() -> Self {
        let degree = std::f64::consts::PI / 180.0;
        ImuNoise { gyro_std: 0.2 * degree, gyro_bias_std: 0.2 * degree, tilt_bias_std: 0.2 * degree, tilt_std: 0.3 * degree }
    }
}

/// Where the estimator's pose error comes from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Estimator {
    /// Localised against a map of the course (what a robot that runs a
    /// course with goals fixed in it needs): an error of bounded size that
    /// wanders with the distance travelled (`localisation_*`).
    #[default]
    Localised,
    /// Odometry alone (leg-inertial): an error that grows with the
    /// distance travelled (`*_drift`); the course's goals, fixed at the
    /// start, slide away from where the robot believes them.
    Drifting,
}

/// The state estimator: velocity noise, and a pose error that is bounded
/// (localised) or grows with the distance travelled (drifting).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Odometry {
    /// Base linear velocity noise, standard deviation \[m/s\].
    pub linear_velocity_std: f64,
    /// Localised or drifting.
    pub estimator: Estimator,
    /// Localised: the position error's standard deviation, per axis \[m\].
    pub localisation_position_std: f64,
    /// Localised: the yaw error's standard deviation \[rad\].
    pub localisation_yaw_std: f64,
    /// Localised: the distance over which the error decorrelates \[m\].
    pub localisation_length: f64,
    /// Position drift per metre travelled, as a share of it (a random walk
    /// in x and y) \[m/m\].
    pub position_drift: f64,
    /// Height drift per metre travelled \[m/m\].
    pub height_drift: f64,
    /// Yaw drift per metre travelled, standard deviation \[rad/m\].
    pub yaw_drift: f64,
}

impl Default for Odometry {
    fn default() -> Self {
        let degree = std::f64::consts::PI / 180.0;
        Odometry {
            linear_velocity_std: 0.1 / 3f64.sqrt(),
            estimator: Estimator::Localised,
            localisation_position_std: 0.05,
            localisation_yaw_std: degree,
            localisation_length: 2.0,
            position_drift: 0.02,
            height_drift: 0.005,
            yaw_drift: 0.1 * degree,
        }
    }
}

/// The elevation map as a robot builds it: ray casts from its depth
/// sensors, fused over time in the odometry's frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ElevationMap {
    /// Sensor origins in the base frame (x forward, y left, z up) \[m\].
    pub sensors: Vec<[f64; 3]>,
    /// Nearest range a sensor measures \[m\].
    pub min_range: f64,
    /// Farthest range \[m\].
    pub max_range: f64,
    /// Range noise: σ = `range_noise` · r² \[1/m\].
    pub range_noise: f64,
    /// Time between two scans \[s\].
    pub update_period: f64,
}

impl Default for ElevationMap {
    fn default() -> Self {
        // Two depth sensors, at the front and back of the base a little above
        // its centre: a simplification of the several a robot carries around it.
        ElevationMap { sensors: vec![[0.45, 0.0, 0.05], [-0.45, 0.0, 0.05]], min_range: 0.2, max_range: 2.5, range_noise: 0.01, update_period: 0.1 }
    }
}

/// Delay between a set of targets and its effect.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Delay {
    /// Milliseconds, 0-100 (rounded to the 5 ms physics step).
    pub targets_ms: f64,
}

impl Default for Delay {
    fn default() -> Self {
        Delay { targets_ms: 10.0 }
    }
}

/// What differs from the ideal simulator; an absent section is ideal.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RealismProfile {
    /// Joint encoder noise.
    pub joint_encoders: Option<JointEncoders>,
    /// IMU noise and bias.
    pub imu: Option<ImuNoise>,
    /// Odometry noise and drift.
    pub odometry: Option<Odometry>,
    /// The elevation map from ray casts (absent: the exact terrain around the base).
    pub elevation_map: Option<ElevationMap>,
    /// Target delay.
    pub delay: Option<Delay>,
}

/// Why a profile was refused.
#[derive(Debug, thiserror::Error)]
pub enum RealismError {
    /// Neither a profile's name nor a readable file.
    #[error("realism profile '{0}': not one of ideal, full, joint_encoders, imu, odometry, odometry_drift, elevation_map, delay, nor a TOML file ({1})")]
    Unknown(String, String),
    /// The file does not parse.
    #[error("realism profile {0}: {1}")]
    Parse(String, String),
    /// A value out of its range.
    #[error("realism profile: {0}")]
    Invalid(String),
}

/// The names of the built-in profiles: `ideal`, `full`, and each
/// perturbation alone at its default.
pub const PROFILE_NAMES: [&str; 8] = ["ideal", "full", "joint_encoders", "imu", "odometry", "odometry_drift", "elevation_map", "delay"];

impl RealismProfile {
    /// Every perturbation at its default.
    pub fn full() -> RealismProfile {
        RealismProfile {
            joint_encoders: Some(JointEncoders::default()),
            imu: Some(ImuNoise::default()),
            odometry: Some(Odometry::default()),
            elevation_map: Some(ElevationMap::default()),
            delay: Some(Delay::default()),
        }
    }

    /// Whether nothing differs from the ideal simulator.
    pub fn is_ideal(&self) -> bool {
        *self == RealismProfile::default()
    }

    /// A built-in profile by name, or a TOML file; checked.
    pub fn load(name_or_path: &str) -> Result<RealismProfile, RealismError> {
        let full = RealismProfile::full();
        let profile = match name_or_path {
            "ideal" => RealismProfile::default(),
            "full" => full,
            "joint_encoders" => RealismProfile { joint_encoders: full.joint_encoders, ..Default::default() },
            "imu" => RealismProfile { imu: full.imu, ..Default::default() },
            "odometry" => RealismProfile { odometry: full.odometry, ..Default::default() },
            "odometry_drift" => RealismProfile { odometry: full.odometry.map(|o| Odometry { estimator: Estimator::Drifting, ..o }), ..Default::default() },
            "elevation_map" => RealismProfile { elevation_map: full.elevation_map, ..Default::default() },
            "delay" => RealismProfile { delay: full.delay, ..Default::default() },
            path => {
                let text = std::fs::read_to_string(Path::new(path)).map_err(|e| RealismError::Unknown(path.into(), e.to_string()))?;
                toml::from_str(&text).map_err(|e| RealismError::Parse(path.into(), e.to_string()))?
            }
        };
        profile.validate()?;
        Ok(profile)
    }

    /// Refuses values no sensor has: negative or non-finite noise, a map
    /// with no sensor or an empty range, a delay beyond 100 ms.
    pub fn validate(&self) -> Result<(), RealismError> {
        let check = |name: &str, value: f64, max: f64| {
            if value.is_finite() && (0.0..=max).contains(&value) { Ok(()) } else { Err(RealismError::Invalid(format!("{name} = {value} is outside 0..={max}"))) }
        };
        if let Some(j) = &self.joint_encoders {
            check("joint_encoders.position_std", j.position_std, 0.5)?;
            check("joint_encoders.velocity_std", j.velocity_std, 20.0)?;
        }
        if let Some(i) = &self.imu {
            check("imu.gyro_std", i.gyro_std, 2.0)?;
            check("imu.gyro_bias_std", i.gyro_bias_std, 1.0)?;
            check("imu.tilt_bias_std", i.tilt_bias_std, 0.5)?;
            check("imu.tilt_std", i.tilt_std, 0.5)?;
        }
        if let Some(o) = &self.odometry {
            check("odometry.linear_velocity_std", o.linear_velocity_std, 2.0)?;
            check("odometry.position_drift", o.position_drift, 0.5)?;
            check("odometry.height_drift", o.height_drift, 0.5)?;
            check("odometry.yaw_drift", o.yaw_drift, 0.5)?;
            check("odometry.localisation_position_std", o.localisation_position_std, 2.0)?;
            check("odometry.localisation_yaw_std", o.localisation_yaw_std, 1.0)?;
            if !(o.localisation_length.is_finite() && o.localisation_length > 0.0) {
                return Err(RealismError::Invalid(format!("odometry.localisation_length = {} is not a positive distance", o.localisation_length)));
            }
        }
        if let Some(m) = &self.elevation_map {
            if m.sensors.is_empty() || m.sensors.iter().flatten().any(|v| !v.is_finite() || v.abs() > 2.0) {
                return Err(RealismError::Invalid("elevation_map.sensors: at least one sensor, each within 2 m of the base".into()));
            }
            check("elevation_map.min_range", m.min_range, 5.0)?;
            check("elevation_map.max_range", m.max_range, 10.0)?;
            if m.max_range <= m.min_range {
                return Err(RealismError::Invalid(format!("elevation_map: max_range {} is not beyond min_range {}", m.max_range, m.min_range)));
            }
            check("elevation_map.range_noise", m.range_noise, 1.0)?;
            if !(m.update_period.is_finite() && m.update_period > 0.0 && m.update_period <= 1.0) {
                return Err(RealismError::Invalid(format!("elevation_map.update_period = {} is not in (0, 1] s", m.update_period)));
            }
        }
        if let Some(d) = &self.delay {
            check("delay.targets_ms", d.targets_ms, 100.0)?;
        }
        Ok(())
    }

    /// The delay in physics steps of `physics_dt` seconds.
    pub fn delay_steps(&self, physics_dt: f64) -> usize {
        self.delay.map(|d| (d.targets_ms / 1000.0 / physics_dt).round() as usize).unwrap_or(0)
    }

    /// The readiness report's conditions, from this profile: ideal, each of
    /// its perturbations alone, then all of them together.
    pub fn conditions(&self) -> Vec<(String, RealismProfile)> {
        let mut out = vec![("ideal".to_string(), RealismProfile::default())];
        let alone = [
            ("joint_encoders", RealismProfile { joint_encoders: self.joint_encoders, ..Default::default() }),
            ("imu", RealismProfile { imu: self.imu, ..Default::default() }),
            ("odometry", RealismProfile { odometry: self.odometry, ..Default::default() }),
            ("elevation_map", RealismProfile { elevation_map: self.elevation_map.clone(), ..Default::default() }),
            ("delay", RealismProfile { delay: self.delay, ..Default::default() }),
        ];
        let present: Vec<_> = alone.into_iter().filter(|(_, p)| !p.is_ideal()).collect();
        let several = present.len() > 1;
        out.extend(present.into_iter().map(|(name, p)| (name.to_string(), p)));
        if several {
            out.push(("all".to_string(), self.clone()));
        }
        out
    }
}

#[cfg(test)]
mod tests;
