//! `acro launch FILE.toml`: a launch file names nodes; each becomes a child
//! process `acro <node> --config <its section>` with its name, namespace,
//! parameters, remaps, domain and clock. Every section is checked before
//! anything starts (unknown keys and missing files are errors naming them).
//! Logs come back prefixed with the node's name; a required node's exit ends
//! the launch with its exit code; Ctrl-C stops the children in reverse order
//! with SIGINT, then SIGTERM, then SIGKILL.

pub mod file;
pub mod run;

pub use file::{LaunchFile, NodeEntry, NodeKind};
pub use run::launch;
