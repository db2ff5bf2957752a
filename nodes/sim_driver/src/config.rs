//! The sim driver's section of a launch file (TOML). Unknown keys are
//! errors, so a typo is caught at start.

use acro_terrain::lanes::Category;
use serde::Deserialize;
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimDriverConfig {
    /// URDF of the robot; the shipped ANYmal C when empty.
    pub robot: Option<PathBuf>,
    pub terrain: TerrainConfig,
    /// A course file (launch_configs/courses/); when set it replaces `terrain`.
    pub course: Option<PathBuf>,
    pub seed: u64,
    /// The physics engine: rapier (the trainer's, the default) or mujoco
    /// (the sim-to-sim check; its library comes from ./scripts/setup.sh).
    pub engine: acro_physics::Engine,
    /// rapier's joints: impulse (fast) or multibody (reference).
    pub backend: acro_physics::JointBackend,
    /// What turns a target into a torque, on either engine: `pd` (the
    /// policies' ideal PD, the default) or `anydrive_lstm` (legged_gym's
    /// ANYdrive actuator network, robots/anymal_c/actuator_net/).
    pub actuator: acro_physics::ActuatorModel,
    pub mode: Mode,
    pub real_time_factor: f64,
    /// Publishing rates \[Hz\]; each must divide the 200 Hz physics rate.
    pub rates: Rates,
    pub imu_noise: ImuNoiseConfig,
    pub elevation_map: ElevationMapConfig,
    /// Targets older than this [s of sim time] are ignored: the robot holds its default pose.
    pub target_timeout: f64,
    /// Stop after this much sim time \[s\] (0: run until stopped).
    pub duration: f64,
    /// Hardware mode: speak a robot's ros2_control-like interface instead
    /// of ours (a stand-in for the bridge's tests and sim_robot.toml).
    pub hardware: Option<HardwareConfig>,
    /// What the robot senses and when its targets act: a realism profile
    /// (`ideal`, `full`, `joint_encoders`, `imu`, `odometry`,
    /// `elevation_map`, `delay`, or a TOML file: acro_realism), as `acro
    /// eval --realism` and the trainer's `env.realism` take it. Unset: ideal.
    /// With it, the sensor topics carry what the robot would read, and
    /// `/ground_truth/odometry` the true pose beside it.
    pub realism: Option<String>,
    /// SCHED_FIFO priority of the realtime mode's stepping thread (1 to 99; 0: normal scheduling).
    pub thread_priority: u8,
    /// Lock the process's memory (mlockall) in realtime mode.
    pub lock_memory: bool,
}

/// The robot interface the sim pretends to be: joint states under the
/// robot's names in its order, and a forward position controller's
/// `std_msgs/Float64MultiArray` in that order instead of /joint_targets.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct HardwareConfig {
    /// The robot's joint names, in the controller's order.
    pub joint_names: Vec<String>,
    /// Our joint for each of them (LF_HAA, ...), same order.
    pub model_joints: Vec<String>,
    #[serde(default = "default_command_topic")]
    pub command_topic: String,
}

fn default_command_topic() -> String {
    "/forward_position_controller/commands".into()
}

impl HardwareConfig {
    /// For each controller slot, the model joint index.
    pub fn order(&self) -> Result<Vec<usize>, ConfigError> {
        let invalid = |reason: String| ConfigError::Invalid { field: "hardware", reason };
        if self.joint_names.len() != 12 || self.model_joints.len() != 12 {
            return Err(invalid(format!("joint_names and model_joints need 12 entries each (got {} and {})", self.joint_names.len(), self.model_joints.len())));
        }
        let ours: Vec<String> = acro_robot::JOINT_NAMES.map(String::from).to_vec();
        let order = acro_robot_io::slot_order(&self.model_joints, &ours).map_err(|e| invalid(format!("model_joints: {e}")))?;
        Ok(order)
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerrainConfig {
    /// flat, steps, boxes, stairs, gaps, inclined_boxes, slopes, weave_poles.
    pub category: String,
    pub level: u32,
}

#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rates {
    pub joint_states: f64,
    pub imu: f64,
    pub odometry: f64,
    pub foot_contacts: f64,
    pub elevation_map: f64,
    pub tf: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ImuNoiseConfig {
    pub gyro_std: f64,
    pub accel_std: f64,
    pub gyro_bias: [f64; 3],
    pub accel_bias: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ElevationMapConfig {
    /// Side of the robot-centred square map \[m\].
    pub length: f64,
    pub resolution: f64,
}

impl Default for SimDriverConfig {
    fn default() -> Self {
        SimDriverConfig {
            robot: None,
            terrain: TerrainConfig::default(),
            course: None,
            seed: 1,
            engine: acro_physics::Engine::Rapier,
            backend: acro_physics::JointBackend::Impulse,
            actuator: acro_physics::ActuatorModel::Pd,
            mode: Mode::Realtime,
            real_time_factor: 1.0,
            rates: Rates::default(),
            imu_noise: ImuNoiseConfig::default(),
            elevation_map: ElevationMapConfig::default(),
            target_timeout: 0.1,
            duration: 0.0,
            hardware: None,
            realism: None,
            thread_priority: acro_node::RealtimeConfig::default().thread_priority,
            lock_memory: acro_node::RealtimeConfig::default().lock_memory,
        }
    }
}

impl Default for TerrainConfig {
    fn default() -> Self {
        TerrainConfig { category: "flat".into(), level: 0 }
    }
}

impl Default for Rates {
    fn default() -> Self {
        Rates { joint_states: 200.0, imu: 200.0, odometry: 200.0, foot_contacts: 200.0, elevation_map: 20.0, tf: 50.0 }
    }
}

impl Default for ElevationMapConfig {
    fn default() -> Self {
        ElevationMapConfig { length: acro_terrain::grid_map::ROBOT_MAP_LENGTH, resolution: acro_terrain::grid_map::ROBOT_MAP_RESOLUTION }
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Mode::Realtime => "realtime",
            Mode::Lockstep => "lockstep",
            Mode::Fast => "fast",
        })
    }
}

/// How the sim paces its physics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Paced by the wall clock.
    Realtime,
    /// One control period per /joint_targets message (reproducible).
    Lockstep,
    /// As fast as possible, taking targets as they come.
    Fast,
}

impl std::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Mode, String> {
        match s {
            "realtime" => Ok(Mode::Realtime),
            "lockstep" => Ok(Mode::Lockstep),
            "fast" => Ok(Mode::Fast),
            other => Err(format!("'{other}' is not realtime, lockstep or fast")),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read {path}: {reason}")]
    Read { path: String, reason: String },
    #[error("{path}: {reason}")]
    Parse { path: String, reason: String },
    #[error("{field}: {reason}")]
    Invalid { field: &'static str, reason: String },
}

/// Physics steps between two messages of each stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Divisors {
    pub joint_states: u64,
    pub imu: u64,
    pub odometry: u64,
    pub foot_contacts: u64,
    pub elevation_map: u64,
    pub tf: u64,
}

impl SimDriverConfig {
    pub fn category(&self) -> Result<Category, ConfigError> {
        Category::parse(&self.terrain.category)
            .ok_or_else(|| ConfigError::Invalid { field: "terrain.category", reason: format!("'{}' is not one of {:?}", self.terrain.category, Category::ALL.map(|c| c.name())) })
    }

    pub fn divisors(&self) -> Result<Divisors, ConfigError> {
        let physics_rate = 1.0 / acro_robot::PHYSICS_DT;
        let divisor = |field: &'static str, rate: f64| {
            let steps = physics_rate / rate;
            if rate > 0.0 && (steps - steps.round()).abs() < 1e-9 && steps >= 1.0 {
                Ok(steps.round() as u64)
            } else {
                Err(ConfigError::Invalid { field, reason: format!("{rate} Hz does not divide the {physics_rate} Hz physics rate") })
            }
        };
        let r = &self.rates;
        Ok(Divisors {
            joint_states: divisor("rates.joint_states", r.joint_states)?,
            imu: divisor("rates.imu", r.imu)?,
            odometry: divisor("rates.odometry", r.odometry)?,
            foot_contacts: divisor("rates.foot_contacts", r.foot_contacts)?,
            elevation_map: divisor("rates.elevation_map", r.elevation_map)?,
            tf: divisor("rates.tf", r.tf)?,
        })
    }

    /// Every check a bad value would otherwise fail later on.
    pub fn realtime(&self) -> acro_node::RealtimeConfig {
        acro_node::RealtimeConfig { thread_priority: self.thread_priority, lock_memory: self.lock_memory }
    }

    /// The realism profile, loaded and checked (None: ideal).
    pub fn realism_profile(&self) -> Result<Option<acro_realism::RealismProfile>, ConfigError> {
        let Some(name) = &self.realism else { return Ok(None) };
        let profile = acro_realism::RealismProfile::load(name).map_err(|e| ConfigError::Invalid { field: "realism", reason: e.to_string() })?;
        Ok((!profile.is_ideal()).then_some(profile))
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        self.realtime().validate().map_err(|e| ConfigError::Invalid { field: "thread_priority", reason: e.to_string() })?;
        if let Some(path) = &self.course {
            let course = acro_terrain::course::CourseFile::from_file(path).map_err(|e| ConfigError::Invalid { field: "course", reason: e.to_string() })?;
            course.build().map_err(|e| ConfigError::Invalid { field: "course", reason: e.to_string() })?;
        }
        self.category()?;
        self.divisors()?;
        if self.terrain.level >= acro_terrain::lanes::LEVELS {
            return Err(ConfigError::Invalid { field: "terrain.level", reason: format!("{} is not in 0..20", self.terrain.level) });
        }
        if !(self.real_time_factor > 0.0 && self.real_time_factor.is_finite()) {
            return Err(ConfigError::Invalid { field: "real_time_factor", reason: format!("{} must be positive", self.real_time_factor) });
        }
        let e = &self.elevation_map;
        if !(e.resolution > 0.0 && e.length >= e.resolution) {
            return Err(ConfigError::Invalid { field: "elevation_map", reason: format!("length {} / resolution {} make no map", e.length, e.resolution) });
        }
        if !(self.target_timeout > 0.0) {
            return Err(ConfigError::Invalid { field: "target_timeout", reason: "must be positive".into() });
        }
        self.realism_profile()?;
        if let Some(hardware) = &self.hardware {
            hardware.order()?;
            if self.mode == Mode::Lockstep {
                return Err(ConfigError::Invalid { field: "hardware", reason: "a robot does not run in lock-step: use mode realtime".into() });
            }
        }
        Ok(())
    }
}

impl acro_node::config::NodeConfig for SimDriverConfig {
    type Invalid = ConfigError;
    fn validate(&self) -> Result<(), ConfigError> {
        SimDriverConfig::validate(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_typos_are_refused_by_name() {
        SimDriverConfig::default().validate().unwrap();
        let typo = toml::from_str::<SimDriverConfig>("sede = 3").unwrap_err().to_string();
        assert!(typo.contains("sede"), "{typo}");
        let nested = toml::from_str::<SimDriverConfig>("[terrain]\ncategry = 'stairs'").unwrap_err().to_string();
        assert!(nested.contains("categry"), "{nested}");
        let bad: SimDriverConfig = toml::from_str("[rates]\nimu = 150.0").unwrap();
        assert!(bad.validate().unwrap_err().to_string().contains("rates.imu"));
        let bad: SimDriverConfig = toml::from_str("[terrain]\ncategory = 'lava'").unwrap();
        assert!(bad.validate().unwrap_err().to_string().contains("lava"));
    }

    #[test]
    fn modes_are_enums_that_name_their_choices() {
        let config: SimDriverConfig = toml::from_str("mode = 'lockstep'\nbackend = 'multibody'").unwrap();
        assert_eq!((config.mode, config.backend), (Mode::Lockstep, acro_physics::JointBackend::Multibody));
        let bad = toml::from_str::<SimDriverConfig>("mode = 'turbo'").unwrap_err().to_string();
        assert!(bad.contains("turbo") && bad.contains("realtime") && bad.contains("lockstep") && bad.contains("fast"), "{bad}");
        assert_eq!("fast".parse::<Mode>(), Ok(Mode::Fast));
        assert_eq!(Mode::Realtime.to_string(), "realtime");
        // A parameter keeps its string form (ros2 param get shows "lockstep").
        assert_eq!(toml::to_string(&config).unwrap().lines().find(|l| l.starts_with("mode")), Some("mode = \"lockstep\""));
        // The actuator model: the ideal PD unless asked.
        assert_eq!(config.actuator, acro_physics::ActuatorModel::Pd);
        let lstm: SimDriverConfig = toml::from_str("actuator = 'anydrive_lstm'").unwrap();
        assert_eq!(lstm.actuator, acro_physics::ActuatorModel::AnydriveLstm);
        let bad = toml::from_str::<SimDriverConfig>("actuator = 'series_elastic'").unwrap_err().to_string();
        assert!(bad.contains("series_elastic") && bad.contains("pd") && bad.contains("anydrive_lstm"), "{bad}");
    }
}
