//! Reads an actor's weights back out of an ONNX file that `writer` wrote,
//! so that a trainer can start from a shipped model (warm start) instead of
//! from random weights.

use crate::network::{ActorWeights, Tensor};
use crate::onnx::{ModelProto, TensorProto, tensor_proto::DataType};
use crate::writer::{HISTORY_STEP_WEIGHT, HISTORY_STEP_WEIGHT_STORED, transpose};
use prost::Message;

/// Why weights could not be read from an ONNX file.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The bytes are not an ONNX protobuf.
    #[error("not an ONNX model: {0}")]
    Decode(#[from] prost::DecodeError),
    /// The model holds no graph.
    #[error("the model has no graph")]
    NoGraph,
    /// A weight the network needs is absent.
    #[error("the model has no initializer {0} (not an Acrobotics actor?)")]
    MissingTensor(String),
    /// A weight has another shape than the network's.
    #[error("initializer {name} has shape {found:?}, the network needs {expected:?}")]
    Shape {
        /// The weight.
        name: String,
        /// Its shape in the file.
        found: Vec<usize>,
        /// The shape the network needs.
        expected: Vec<usize>,
    },
    /// A weight is not stored as raw float32.
    #[error("initializer {name} is not float32 raw data ({reason})")]
    Data {
        /// The weight.
        name: String,
        /// What it is instead.
        reason: String,
    },
}

fn float_data(t: &TensorProto, name: &str) -> Result<Vec<f32>, ReadError> {
    if t.data_type != Some(DataType::Float as i32) {
        return Err(ReadError::Data { name: name.into(), reason: format!("data type {:?}", t.data_type) });
    }
    if !t.float_data.is_empty() {
        return Ok(t.float_data.clone());
    }
    let raw = t.raw_data.as_deref().unwrap_or_default();
    if !raw.len().is_multiple_of(4) {
        return Err(ReadError::Data { name: name.into(), reason: format!("{} raw bytes", raw.len()) });
    }
    Ok(raw.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect())
}

/// The actor's weights in `bytes`, by the names and shapes of
/// `ActorWeights::expected_shapes` (the history step weight is stored
/// transposed for MatMul and is turned back here).
pub fn read_weights(bytes: &[u8]) -> Result<ActorWeights, ReadError> {
    let model = ModelProto::decode(bytes)?;
    let graph = model.graph.ok_or(ReadError::NoGraph)?;
    let find = |name: &str| graph.initializer.iter().find(|t| t.name.as_deref() == Some(name));
    let mut tensors = Vec::new();
    for (name, expected) in ActorWeights::expected_shapes() {
        let transposed = name == HISTORY_STEP_WEIGHT;
        let stored_name = if transposed { HISTORY_STEP_WEIGHT_STORED.to_string() } else { name.to_string() };
        let t = find(&stored_name).ok_or_else(|| ReadError::MissingTensor(stored_name.clone()))?;
        let found: Vec<usize> = t.dims.iter().map(|d| *d as usize).collect();
        let stored_shape = if transposed { vec![expected[1], expected[0]] } else { expected.clone() };
        if found != stored_shape {
            return Err(ReadError::Shape { name: stored_name, found, expected: stored_shape });
        }
        let data = float_data(t, &stored_name)?;
        if data.len() != expected.iter().product::<usize>() {
            return Err(ReadError::Data { name: stored_name, reason: format!("{} values for shape {found:?}", data.len()) });
        }
        // Stored [in, out]; the network's linear weights are [out, in].
        let data = if transposed { transpose(&data, expected[1], expected[0]) } else { data };
        tensors.push(Tensor { name: name.to_string(), shape: expected, data });
    }
    Ok(ActorWeights { tensors })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ModelInfo, write_onnx};

    #[test]
    fn weights_written_to_onnx_read_back_unchanged() {
        let weights = ActorWeights::random(7);
        let bytes = write_onnx(&weights, &ModelInfo::standard()).unwrap();
        assert_eq!(read_weights(&bytes).unwrap(), weights);
    }

    #[test]
    fn a_file_that_is_not_an_actor_is_refused_by_name() {
        assert!(matches!(read_weights(b"\xff\xff\xff"), Err(ReadError::Decode(_))));
        let empty = ModelProto { graph: Some(Default::default()), ..Default::default() }.encode_to_vec();
        let err = read_weights(&empty).unwrap_err();
        assert!(err.to_string().contains("heights.conv1.weight"), "{err}");
    }
}
