//! The trainer's core, free of ROS and of the learning framework: reward
//! terms and the terrain curriculum. The trainer binary (`acro-train`)
//! adds the environments and PPO on top; the observation comes from
//! `acro_obs`, the same builder the policy node uses.

#![warn(missing_docs)]

pub mod curriculum;
pub mod env;
pub mod rewards;

pub use curriculum::{Curriculum, CurriculumConfig, LevelChange, Progress};
pub use env::{EnvConfig, EnvError, Episode, LapClock, StepResult, StepTimes, VecEnv};
pub use rewards::{RewardConfig, RewardTerms, StepData};

/// A training configuration value that cannot be used: its key and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {reason}")]
pub struct ConfigError {
    /// The config key, with its section (`env.agents`).
    pub key: String,
    /// What is wrong with it.
    pub reason: String,
}

impl ConfigError {
    /// An error for `key`.
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> ConfigError {
        ConfigError { key: key.into(), reason: reason.into() }
    }
}
