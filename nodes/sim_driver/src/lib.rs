//! `acro sim`: the simulated ANYmal C. A thin node: the physics core does
//! the work, this crate moves its state out as ROS messages and joint
//! targets in.

pub mod config;
pub mod driver;
pub mod messages;
pub mod targets;

pub use config::SimDriverConfig;
pub use driver::run;
