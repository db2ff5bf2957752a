//! `acro policy`: the actor at 50 Hz. The act step, the runtime (ONNX
//! Runtime through `ort`) and the model check live in the core crate
//! `acro_policy`; [`node`] only moves messages: sensor topics in, the step
//! fed from them ([`step`]), joint targets out.

pub mod config;
pub mod inputs;
pub mod node;
pub mod saturation;
pub mod step;
pub mod tools;

pub use config::PolicyConfig;
