//! Command-line tools over the ROS 2 graph, for users without a ROS 2
//! install and for our own tests: `acro topic …` and `acro param …`.

pub mod param;
pub mod topic;
