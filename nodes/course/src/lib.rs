//! `acro course`: the course's goals and commanded speed out, the robot's
//! state in, scored by `acro_scoring`; events and scores on the wire, a
//! JSON report per run, and for evaluations the paper's table, CSV and a
//! PNG of every trajectory.

mod aligned;
pub mod config;
pub mod eval;
pub mod node;
pub mod plot;
pub mod readiness;
pub mod record;
pub mod report;
pub mod step;
pub mod video;

pub use config::CourseConfig;
