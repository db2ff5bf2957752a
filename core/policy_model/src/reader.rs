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
    weights_of(&model.graph.ok_or(ReadError::NoGraph)?)
}

/// The actor's weights among `graph`'s initializers ([`read_weights`]).
fn weights_of(graph: &crate::onnx::GraphProto) -> Result<ActorWeights, ReadError> {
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

/// The weights of `bytes` if its graph is exactly the Acrobotics actor that
/// [`crate::write_onnx`] writes for `info` (the same nodes with the same
/// inputs, outputs and attributes, the same slice and reshape constants, the
/// same input and output), so that a runner that computes that network
/// itself (`acro_policy`'s portable engine) computes what the file says.
/// Err names the first difference: another graph needs a general runtime.
pub fn read_standard_actor(bytes: &[u8], info: &crate::ModelInfo) -> Result<ActorWeights, String> {
    let file = ModelProto::decode(bytes).map_err(|e| ReadError::from(e).to_string())?.graph.ok_or_else(|| ReadError::NoGraph.to_string())?;
    let weights = weights_of(&file).map_err(|e| e.to_string())?;
    let ours = crate::write_onnx(&weights, info).map_err(|e| e.to_string())?;
    let ours = ModelProto::decode(ours.as_slice()).map_err(|e| e.to_string())?.graph.unwrap_or_default();
    if file.node.len() != ours.node.len() {
        return Err(format!("the graph has {} nodes, the Acrobotics actor {}", file.node.len(), ours.node.len()));
    }
    for (a, b) in file.node.iter().zip(&ours.node) {
        if (&a.op_type, &a.input, &a.output, &a.attribute, &a.domain) != (&b.op_type, &b.input, &b.output, &b.attribute, &b.domain) {
            return Err(format!("node {:?} ({}) differs from the Acrobotics actor's {:?}", a.name.as_deref().unwrap_or("?"), a.op_type.as_deref().unwrap_or("?"), b.name.as_deref().unwrap_or("?")));
        }
    }
    // The integer constants (slice bounds, reshape shapes) decide which
    // values each branch reads.
    let constants = |g: &crate::onnx::GraphProto| {
        let mut c: Vec<(Option<String>, Vec<i64>)> = g.initializer.iter().filter(|t| t.data_type == Some(DataType::Int64 as i32)).map(|t| (t.name.clone(), t.int64_data.clone())).collect();
        c.sort();
        c
    };
    if constants(&file) != constants(&ours) {
        return Err("its slice or reshape constants differ from the Acrobotics actor's for this layout".into());
    }
    if file.initializer.len() != ours.initializer.len() {
        return Err(format!("it has {} initializers, the Acrobotics actor {}", file.initializer.len(), ours.initializer.len()));
    }
    let io = |g: &crate::onnx::GraphProto| (g.input.clone(), g.output.clone());
    if io(&file) != io(&ours) {
        return Err("its inputs or outputs differ from the Acrobotics actor's".into());
    }
    Ok(weights)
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
    fn only_the_actors_own_graph_is_read_as_the_standard_actor() {
        let weights = ActorWeights::random(3);
        let info = ModelInfo::standard();
        let bytes = write_onnx(&weights, &info).unwrap();
        assert_eq!(read_standard_actor(&bytes, &info).unwrap(), weights);
        // The same weights in a graph with one activation changed are another network.
        let mut model = ModelProto::decode(bytes.as_slice()).unwrap();
        let graph = model.graph.as_mut().unwrap();
        let elu = graph.node.iter_mut().find(|n| n.op_type.as_deref() == Some("Elu")).unwrap();
        elu.op_type = Some("Relu".into());
        let err = read_standard_actor(&model.encode_to_vec(), &info).unwrap_err();
        assert!(err.contains("differs"), "{err}");
        // A slice that reads other values is another network too.
        let mut model = ModelProto::decode(bytes.as_slice()).unwrap();
        let graph = model.graph.as_mut().unwrap();
        let bound = graph.initializer.iter_mut().find(|t| t.name.as_deref() == Some("heights.starts")).unwrap();
        bound.int64_data[0] += 1;
        assert!(read_standard_actor(&model.encode_to_vec(), &info).unwrap_err().contains("constants"));
    }

    #[test]
    fn a_file_that_is_not_an_actor_is_refused_by_name() {
        assert!(matches!(read_weights(b"\xff\xff\xff"), Err(ReadError::Decode(_))));
        let empty = ModelProto { graph: Some(Default::default()), ..Default::default() }.encode_to_vec();
        let err = read_weights(&empty).unwrap_err();
        assert!(err.to_string().contains("heights.conv1.weight"), "{err}");
    }
}
