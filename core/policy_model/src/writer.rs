//! A small ONNX graph writer for this one network (IR 8, opset 17). No
//! maintained Rust crate writes ONNX from plain arrays (burn, tch and
//! candle only read it or need Python), so the graph is built here from the
//! generated protobuf types.

use crate::metadata::ModelInfo;
use crate::network::{self, ActorWeights};
use crate::onnx::{
    AttributeProto, GraphProto, ModelProto, NodeProto, OperatorSetIdProto, StringStringEntryProto, TensorProto, TensorShapeProto, TypeProto, ValueInfoProto, attribute_proto::AttributeType,
    tensor_proto::DataType, tensor_shape_proto::Dimension, tensor_shape_proto::dimension::Value as DimValue, type_proto,
};
use prost::Message;

/// The graph's input name, \[batch, 1615\] (as IsaacLab's exporter names it).
pub const INPUT: &str = "obs";
/// The graph's output name, \[batch, 12\].
pub const OUTPUT: &str = "actions";
/// The one weight stored transposed ([in, out], for MatMul), and its name in the file.
pub(crate) const HISTORY_STEP_WEIGHT: &str = "history.step.weight";
pub(crate) const HISTORY_STEP_WEIGHT_STORED: &str = "history.step.weight_t";

/// `data` as a row-major [rows, cols] matrix, transposed to [cols, rows].
pub(crate) fn transpose(data: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut out = vec![0f32; data.len()];
    for r in 0..rows {
        for c in 0..cols {
            out[c * rows + r] = data[r * cols + c];
        }
    }
    out
}

/// Why a model could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// A weight the network needs is absent.
    #[error("weights lack tensor {0}")]
    MissingTensor(String),
    /// A weight has another shape than the network's.
    #[error("tensor {name} has shape {found:?}, the network needs {expected:?}")]
    Shape {
        /// The weight.
        name: String,
        /// Its shape.
        found: Vec<usize>,
        /// The shape the network needs.
        expected: Vec<usize>,
    },
    /// The file could not be written.
    #[error("cannot write {path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        reason: String,
    },
}

fn float_tensor(name: &str, shape: &[usize], data: &[f32]) -> TensorProto {
    TensorProto {
        name: Some(name.into()),
        dims: shape.iter().map(|d| *d as i64).collect(),
        data_type: Some(DataType::Float as i32),
        raw_data: Some(data.iter().flat_map(|v| v.to_le_bytes()).collect()),
        ..Default::default()
    }
}

fn int_tensor(name: &str, values: &[i64]) -> TensorProto {
    TensorProto { name: Some(name.into()), dims: vec![values.len() as i64], data_type: Some(DataType::Int64 as i32), int64_data: values.to_vec(), ..Default::default() }
}

fn ints(name: &str, values: &[i64]) -> AttributeProto {
    AttributeProto { name: Some(name.into()), r#type: Some(AttributeType::Ints as i32), ints: values.to_vec(), ..Default::default() }
}

fn int(name: &str, value: i64) -> AttributeProto {
    AttributeProto { name: Some(name.into()), r#type: Some(AttributeType::Int as i32), i: Some(value), ..Default::default() }
}

fn float_value_info(name: &str, dims: &[Option<i64>]) -> ValueInfoProto {
    let dim = dims
        .iter()
        .map(|d| Dimension {
            value: Some(match d {
                Some(v) => DimValue::DimValue(*v),
                None => DimValue::DimParam("batch".into()),
            }),
            ..Default::default()
        })
        .collect();
    ValueInfoProto {
        name: Some(name.into()),
        r#type: Some(TypeProto {
            value: Some(type_proto::Value::TensorType(type_proto::Tensor { elem_type: Some(DataType::Float as i32), shape: Some(TensorShapeProto { dim }) })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

/// Builds nodes with unique names.
struct Graph {
    nodes: Vec<NodeProto>,
    initializers: Vec<TensorProto>,
}

impl Graph {
    fn node(&mut self, op: &str, inputs: &[&str], output: &str, attributes: Vec<AttributeProto>) -> String {
        self.nodes.push(NodeProto {
            op_type: Some(op.into()),
            name: Some(format!("{output}/{op}")),
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.into()],
            attribute: attributes,
            ..Default::default()
        });
        output.to_string()
    }

    fn slice(&mut self, input: &str, start: usize, end: usize, output: &str) -> String {
        let (s, e, a) = (format!("{output}.starts"), format!("{output}.ends"), format!("{output}.axes"));
        self.initializers.push(int_tensor(&s, &[start as i64]));
        self.initializers.push(int_tensor(&e, &[end as i64]));
        self.initializers.push(int_tensor(&a, &[1]));
        self.node("Slice", &[input, &s, &e, &a], output, vec![])
    }

    fn reshape(&mut self, input: &str, shape: &[i64], output: &str) -> String {
        let name = format!("{output}.shape");
        self.initializers.push(int_tensor(&name, shape));
        self.node("Reshape", &[input, &name], output, vec![])
    }

    fn gemm_elu(&mut self, input: &str, layer: &str, elu: bool) -> String {
        let out = self.node("Gemm", &[input, &format!("{layer}.weight"), &format!("{layer}.bias")], &format!("{layer}.out"), vec![int("transB", 1)]);
        if elu { self.node("Elu", &[&out], &format!("{layer}.act"), vec![]) } else { out }
    }
}

/// The ONNX bytes of the actor with `weights`, self-described by `info`.
pub fn write_onnx(weights: &ActorWeights, info: &ModelInfo) -> Result<Vec<u8>, WriteError> {
    for (name, shape) in ActorWeights::expected_shapes() {
        let tensor = weights.get(name).ok_or_else(|| WriteError::MissingTensor(name.into()))?;
        if tensor.shape != shape {
            return Err(WriteError::Shape { name: name.into(), found: tensor.shape.clone(), expected: shape });
        }
    }
    let layout = &info.layout;
    let block = |name: &str| layout.block(name).map(|b| (b.offset, b.offset + b.size)).expect("standard layout block");
    let mut g = Graph { nodes: Vec::new(), initializers: Vec::new() };
    for t in &weights.tensors {
        if t.name == HISTORY_STEP_WEIGHT {
            // Applied with MatMul on [batch, 10, 51]: store it as [in, out].
            let (out_n, in_n) = (t.shape[0], t.shape[1]);
            g.initializers.push(float_tensor(HISTORY_STEP_WEIGHT_STORED, &[in_n, out_n], &transpose(&t.data, out_n, in_n)));
        } else {
            g.initializers.push(float_tensor(&t.name, &t.shape, &t.data));
        }
    }

    // Proprioception: the first 51 values (the blocks before "heights").
    let proprio = g.slice(INPUT, 0, acro_obs::PROPRIO_SIZE, "proprio");

    // Heights: [batch, 1054] → image [batch, 1, 34, 31] → two convolutions → 32.
    let (h0, h1) = block("heights");
    let heights = g.slice(INPUT, h0, h1, "heights");
    let image = g.reshape(&heights, &[-1, 1, network::HEIGHT_ROWS as i64, network::HEIGHT_COLS as i64], "heights.image");
    let (_, k1, s1) = network::HEIGHT_CONV1;
    let c1 = g.node("Conv", &[&image, "heights.conv1.weight", "heights.conv1.bias"], "heights.conv1.out", vec![ints("kernel_shape", &[k1 as i64; 2]), ints("strides", &[s1 as i64; 2])]);
    let c1 = g.node("Elu", &[&c1], "heights.conv1.act", vec![]);
    let (_, k2, s2) = network::HEIGHT_CONV2;
    let c2 = g.node("Conv", &[&c1, "heights.conv2.weight", "heights.conv2.bias"], "heights.conv2.out", vec![ints("kernel_shape", &[k2 as i64; 2]), ints("strides", &[s2 as i64; 2])]);
    let c2 = g.node("Elu", &[&c2], "heights.conv2.act", vec![]);
    let flat = g.node("Flatten", &[&c2], "heights.flat", vec![int("axis", 1)]);
    let heights_features = g.gemm_elu(&flat, "heights.linear", true);

    // History: [batch, 510] → [batch, 10, 51] → per step 51 → 30 → conv over time → 20.
    let (r0, r1) = block("history");
    let history = g.slice(INPUT, r0, r1, "history");
    let steps = g.reshape(&history, &[-1, acro_obs::HISTORY_LENGTH as i64, acro_obs::PROPRIO_SIZE as i64], "history.steps");
    let projected = g.node("MatMul", &[&steps, HISTORY_STEP_WEIGHT_STORED], "history.step.matmul", vec![]);
    let projected = g.node("Add", &[&projected, "history.step.bias"], "history.step.out", vec![]);
    let projected = g.node("Elu", &[&projected], "history.step.act", vec![]);
    let channels = g.node("Transpose", &[&projected], "history.channels", vec![ints("perm", &[0, 2, 1])]);
    let (_, kh, sh) = network::HISTORY_CONV;
    let conv = g.node("Conv", &[&channels, "history.conv.weight", "history.conv.bias"], "history.conv.out", vec![ints("kernel_shape", &[kh as i64]), ints("strides", &[sh as i64])]);
    let conv = g.node("Elu", &[&conv], "history.conv.act", vec![]);
    let flat = g.node("Flatten", &[&conv], "history.flat", vec![int("axis", 1)]);
    let history_features = g.gemm_elu(&flat, "history.linear", true);

    // MLP on concat(51 + 32 + 20).
    let mut x = g.node("Concat", &[&proprio, &heights_features, &history_features], "mlp.input", vec![int("axis", 1)]);
    for layer in 0..3 {
        x = g.gemm_elu(&x, &format!("mlp.{layer}"), true);
    }
    let last = g.node("Gemm", &[&x, "mlp.3.weight", "mlp.3.bias"], OUTPUT, vec![int("transB", 1)]);
    debug_assert_eq!(last, OUTPUT);

    let model = ModelProto {
        ir_version: Some(8),
        producer_name: Some("acrobotics".into()),
        producer_version: Some(env!("CARGO_PKG_VERSION").into()),
        doc_string: Some("Acrobotics generalist parkour actor for ANYmal C (SPEC section 5)".into()),
        opset_import: vec![OperatorSetIdProto { domain: Some(String::new()), version: Some(17) }],
        metadata_props: info.to_props().into_iter().map(|(key, value)| StringStringEntryProto { key: Some(key), value: Some(value) }).collect(),
        graph: Some(GraphProto {
            name: Some("acrobotics_actor".into()),
            node: g.nodes,
            initializer: g.initializers,
            input: vec![float_value_info(INPUT, &[None, Some(layout.size as i64)])],
            output: vec![float_value_info(OUTPUT, &[None, Some(network::ACTIONS as i64)])],
            ..Default::default()
        }),
        ..Default::default()
    };
    Ok(model.encode_to_vec())
}

/// Writes the model to `path`.
pub fn save(weights: &ActorWeights, info: &ModelInfo, path: &std::path::Path) -> Result<(), WriteError> {
    let bytes = write_onnx(weights, info)?;
    std::fs::write(path, bytes).map_err(|e| WriteError::Io { path: path.display().to_string(), reason: e.to_string() })
}

/// The metadata of an ONNX file, read without a runtime.
pub fn read_metadata(bytes: &[u8]) -> Result<std::collections::BTreeMap<String, String>, prost::DecodeError> {
    let model = ModelProto::decode(bytes)?;
    Ok(model.metadata_props.into_iter().filter_map(|p| Some((p.key?, p.value.unwrap_or_default()))).collect())
}
