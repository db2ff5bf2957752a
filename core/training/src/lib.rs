//! The trainer's core, free of ROS and of the learning framework: reward
//! terms and the terrain curriculum. The trainer binary (`acro-train`)
//! adds the environments and PPO on top; the observation comes from
//! `acro_obs`, the same builder the policy node uses.

pub mod curriculum;
pub mod env;
pub mod rewards;

pub use curriculum::{Curriculum, CurriculumConfig, LevelChange};
pub use env::{EnvConfig, Episode, StepResult, VecEnv};
pub use rewards::{RewardConfig, RewardTerms, StepData};
