//! The policy's act step, one function for every path: the DDS policy node
//! (periodic and lock-step), the bag saturation report and `acro eval` all
//! call [`PolicyStep::act`] — robot input and a height source in, the
//! observation built by `acro_obs`, the actor's clipped actions, joint
//! targets gated into the model's limits out. As copper-rs replays through
//! its live code, the offline evaluation runs this same step.
//!
//! The actor is a trait so the step is unit-tested without ONNX Runtime;
//! [`PolicyRuntime`] (feature `onnxruntime`, on by default) is the real one.

#![warn(missing_docs)]

pub mod portable;
#[cfg(feature = "onnxruntime")]
pub mod runtime;
pub mod step;

#[cfg(feature = "onnxruntime")]
pub use runtime::PolicyRuntime;
pub use step::{Actor, PolicyStep};

use acro_model::ModelInfo;

/// Which code computes the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Inference {
    /// The portable engine for the Acrobotics actor's own graph, ONNX
    /// Runtime for any other graph.
    #[default]
    Auto,
    /// [`portable::PortableActor`]: the same bits on every CPU; only the
    /// Acrobotics actor's graph (others are refused).
    Portable,
    /// ONNX Runtime: any graph, its kernels picked by the CPU's instruction
    /// set (results differ in the last bits between CPUs).
    Onnxruntime,
}

impl std::str::FromStr for Inference {
    type Err = String;
    fn from_str(s: &str) -> Result<Inference, String> {
        match s {
            "auto" => Ok(Inference::Auto),
            "portable" => Ok(Inference::Portable),
            "onnxruntime" => Ok(Inference::Onnxruntime),
            other => Err(format!("unknown inference engine '{other}' (auto, portable or onnxruntime)")),
        }
    }
}

/// Why a model could not be loaded or run; each names the fix where there is one.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// No `libonnxruntime.so` where we looked.
    #[error("ONNX Runtime library not found (looked at {looked}); install it with ./scripts/setup.sh, or point ORT_DYLIB_PATH at libonnxruntime.so")]
    LibraryMissing {
        /// The paths tried.
        looked: String,
    },
    /// The library is there but does not load (wrong version, missing symbols).
    #[error("cannot load ONNX Runtime from {path}: {reason}")]
    LibraryLoad {
        /// The library.
        path: String,
        /// ONNX Runtime's or the loader's message.
        reason: String,
    },
    /// The model file cannot be read or parsed.
    #[error("cannot read model {path}: {reason}")]
    Read {
        /// The model file.
        path: String,
        /// What went wrong.
        reason: String,
    },
    /// The model loads but breaks the contract of `policy_models/FORMAT.md`.
    #[error("model {path} refused: {reason}")]
    Refused {
        /// The model file.
        path: String,
        /// Which part of the contract, and what the model has instead.
        reason: String,
    },
    /// ONNX Runtime failed on an observation.
    #[error("inference failed: {0}")]
    Inference(String),
    /// The actions came out NaN or infinite.
    #[error("the model output non-finite actions ({count} of 12, first {first}): no targets from them")]
    NonFinite {
        /// How many of the 12.
        count: usize,
        /// The first one, `joint = value`.
        first: String,
    },
}

/// The error for actions with non-finite values, if they have any.
pub(crate) fn non_finite(actions: &[f64; 12]) -> Option<RuntimeError> {
    let bad: Vec<usize> = (0..12).filter(|&i| !actions[i].is_finite()).collect();
    let first = *bad.first()?;
    Some(RuntimeError::NonFinite { count: bad.len(), first: format!("{} = {}", acro_robot::JOINT_NAMES[first], actions[first]) })
}

/// Joint position targets for actions: q_default + scale · a, through the
/// safety core's gate into the model's joint limits (its metadata's, checked
/// equal to the robot's at load), as in training.
pub fn targets(info: &ModelInfo, actions: &[f64; 12]) -> [f64; 12] {
    let mut wanted = [0.0; 12];
    for i in 0..12 {
        wanted[i] = info.default_joint_positions[i] + info.action_scale * actions[i];
    }
    let limits: [(f64, f64); 12] = std::array::from_fn(|i| (info.joint_limits[i][0], info.joint_limits[i][1]));
    acro_safety::gate(&wanted, &acro_robot::DEFAULT_JOINT_POSITIONS, &limits).0
}
