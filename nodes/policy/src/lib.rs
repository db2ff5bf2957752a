//! `acro policy`: the actor at 50 Hz. The runtime (ONNX Runtime through
//! `ort`) and the model check live in [`runtime`]; [`node`] only moves
//! messages: sensor topics in, observation built by `acro_obs`, joint
//! targets out.

pub mod config;
pub mod inputs;
pub mod node;
pub mod runtime;
pub mod saturation;
pub mod step;
pub mod tools;

pub use config::PolicyConfig;
pub use runtime::{PolicyRuntime, RuntimeError};
