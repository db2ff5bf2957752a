//! The actor network (SPEC section 5) as ONNX, written from plain weight
//! arrays so that the trainer only hands over weights.
//!
//! Input `obs` [batch, 1615], output `actions` [batch, 12] (the IsaacLab
//! exporter's names). Heights → 2-D CNN → 32; history (10 × 51) → per-step
//! linear 51 → 30 → 1-D CNN over time → 20; concat(51 + 32 + 20) → MLP
//! 512-256-128 (ELU) → 12 action means.

#![warn(missing_docs)]

pub mod average;
pub mod metadata;
pub mod network;
pub mod reader;
pub mod writer;

/// Generated from `proto/onnx.proto`.
#[allow(clippy::all, missing_docs)]
pub mod onnx {
    include!(concat!(env!("OUT_DIR"), "/onnx.rs"));
}

pub use average::{AverageError, average};
pub use metadata::{MetadataError, ModelInfo};
pub use network::{ActorWeights, Tensor};
pub use reader::{read_standard_actor, read_weights};
pub use writer::write_onnx;
