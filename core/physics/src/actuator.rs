//! What turns a joint's target into its torque, on both engines: the ideal
//! PD of the trained policies' contract, or legged_gym's ANYdrive actuator
//! network (`robots/anymal_c/actuator_net/`), an LSTM fit to the real
//! series-elastic actuators' data, per joint at the physics rate.
//!
//! The network is evaluated here, not by ONNX Runtime, for the reason the
//! policy's portable engine exists: ONNX Runtime's kernels differ by CPU in
//! the last bits, and a lock-step run has to stay the same run on every
//! machine. It is 2 × 8 LSTM units and one output: plain loops with f64
//! sums in one fixed order and `libm`'s `exp` and `tanh`. The weights are
//! read from the ONNX file (the one `robots/tools/convert_actuator_net.py`
//! writes and `tests/actuator_net.rs` holds to the TorchScript original).

use acro_model::onnx::{GraphProto, ModelProto, TensorProto, tensor_proto::DataType};
use prost::Message;
use serde::{Deserialize, Serialize};

/// The actuator model of every joint.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActuatorModel {
    /// τ = clamp(Kp (q* − q) − Kd q̇, ±effort): the policies' contract.
    #[default]
    Pd,
    /// legged_gym's ANYdrive LSTM (`use_actuator_network = True`), its
    /// output clamped to the joint's effort limit.
    AnydriveLstm,
}

impl std::str::FromStr for ActuatorModel {
    type Err = String;
    fn from_str(s: &str) -> Result<ActuatorModel, String> {
        match s {
            "pd" => Ok(ActuatorModel::Pd),
            "anydrive_lstm" => Ok(ActuatorModel::AnydriveLstm),
            other => Err(format!("unknown actuator '{other}' (pd or anydrive_lstm)")),
        }
    }
}

impl std::fmt::Display for ActuatorModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ActuatorModel::Pd => "pd",
            ActuatorModel::AnydriveLstm => "anydrive_lstm",
        })
    }
}

/// The ONNX file, built in: the sim needs no path to find it.
const ANYDRIVE_ONNX: &[u8] = include_bytes!("../../../robots/anymal_c/actuator_net/anydrive_v3_lstm.onnx");

/// Units per LSTM layer.
const HIDDEN: usize = 8;
/// Gates per unit.
const GATES: usize = 4 * HIDDEN;

/// Why the network's file could not be read.
#[derive(Debug, thiserror::Error)]
#[error("actuator network: {0}")]
pub struct ActuatorNetError(String);

/// One ONNX LSTM layer (gate order i, o, f, c as ONNX stores them).
#[derive(Debug, Clone, PartialEq)]
struct LstmLayer {
    inputs: usize,
    /// [4H, inputs]
    w: Vec<f32>,
    /// [4H, H]
    r: Vec<f32>,
    /// W's bias plus R's bias, [4H].
    b: Vec<f32>,
}

/// The ANYdrive network's weights.
#[derive(Debug, Clone, PartialEq)]
pub struct AnydriveNet {
    in_scale: [f32; 2],
    out_scale: f32,
    layers: [LstmLayer; 2],
    linear_w: [f32; HIDDEN],
    linear_b: f32,
}

/// One joint's LSTM state: hidden and cell, per layer.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JointState {
    h: [[f32; HIDDEN]; 2],
    c: [[f32; HIDDEN]; 2],
}

fn floats(t: &TensorProto) -> Result<Vec<f32>, ActuatorNetError> {
    if t.data_type != Some(DataType::Float as i32) {
        return Err(ActuatorNetError(format!("{} is not float32", t.name.as_deref().unwrap_or("?"))));
    }
    if !t.float_data.is_empty() {
        return Ok(t.float_data.clone());
    }
    let raw = t.raw_data.as_deref().unwrap_or_default();
    Ok(raw.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect())
}

fn initializer<'a>(graph: &'a GraphProto, name: &str) -> Result<&'a TensorProto, ActuatorNetError> {
    graph.initializer.iter().find(|t| t.name.as_deref() == Some(name)).ok_or_else(|| ActuatorNetError(format!("no initializer {name}")))
}

fn sized(values: Vec<f32>, len: usize, what: &str) -> Result<Vec<f32>, ActuatorNetError> {
    if values.len() == len { Ok(values) } else { Err(ActuatorNetError(format!("{what} has {} values, not {len}", values.len()))) }
}

impl AnydriveNet {
    /// The built-in network (`robots/anymal_c/actuator_net/anydrive_v3_lstm.onnx`),
    /// read once per process and shared: a trainer builds a robot per agent.
    pub fn builtin() -> Result<std::sync::Arc<AnydriveNet>, ActuatorNetError> {
        static BUILTIN: std::sync::OnceLock<Result<std::sync::Arc<AnydriveNet>, String>> = std::sync::OnceLock::new();
        BUILTIN.get_or_init(|| AnydriveNet::from_onnx(ANYDRIVE_ONNX).map(std::sync::Arc::new).map_err(|e| e.0)).clone().map_err(ActuatorNetError)
    }

    /// Reads the graph that `convert_actuator_net.py` writes: scale, two
    /// LSTM nodes, MatMul + Add, scale.
    pub fn from_onnx(bytes: &[u8]) -> Result<AnydriveNet, ActuatorNetError> {
        let model = ModelProto::decode(bytes).map_err(|e| ActuatorNetError(format!("not ONNX: {e}")))?;
        let graph = model.graph.ok_or_else(|| ActuatorNetError("no graph".into()))?;
        let lstms: Vec<_> = graph.node.iter().filter(|n| n.op_type.as_deref() == Some("LSTM")).collect();
        if lstms.len() != 2 {
            return Err(ActuatorNetError(format!("{} LSTM nodes, the ANYdrive network has 2", lstms.len())));
        }
        let mut layers = Vec::new();
        for (k, node) in lstms.iter().enumerate() {
            // Default activations (sigmoid, tanh, tanh), forward, no peepholes, hidden 8.
            for a in &node.attribute {
                match a.name.as_deref() {
                    Some("hidden_size") if a.i == Some(HIDDEN as i64) => {}
                    other => return Err(ActuatorNetError(format!("LSTM {k} has attribute {other:?}, which this runner does not take"))),
                }
            }
            if node.input.len() > 7 && !node.input[7].is_empty() {
                return Err(ActuatorNetError(format!("LSTM {k} has peepholes")));
            }
            let inputs = if k == 0 { 2 } else { HIDDEN };
            let w = sized(floats(initializer(&graph, &node.input[1])?)?, GATES * inputs, "W")?;
            let r = sized(floats(initializer(&graph, &node.input[2])?)?, GATES * HIDDEN, "R")?;
            let bias = sized(floats(initializer(&graph, &node.input[3])?)?, 2 * GATES, "B")?;
            let b = (0..GATES).map(|g| bias[g] + bias[GATES + g]).collect();
            layers.push(LstmLayer { inputs, w, r, b });
        }
        let matmul = graph.node.iter().find(|n| n.op_type.as_deref() == Some("MatMul")).ok_or_else(|| ActuatorNetError("no MatMul".into()))?;
        let linear_w = sized(floats(initializer(&graph, &matmul.input[1])?)?, HIDDEN, "the linear weight")?;
        let in_scale = sized(floats(initializer(&graph, "in_scale")?)?, 2, "in_scale")?;
        let out_scale = sized(floats(initializer(&graph, "out_scale")?)?, 1, "out_scale")?;
        let linear_b = sized(floats(initializer(&graph, "linear.bias")?)?, 1, "linear.bias")?;
        let [l0, l1]: [LstmLayer; 2] = layers.try_into().map_err(|_| ActuatorNetError("two layers".into()))?;
        Ok(AnydriveNet { in_scale: [in_scale[0], in_scale[1]], out_scale: out_scale[0], layers: [l0, l1], linear_w: std::array::from_fn(|i| linear_w[i]), linear_b: linear_b[0] })
    }

    /// One physics step of one joint: the torque [N·m] for (target −
    /// position, velocity), the joint's state carried in `state`.
    pub fn torque(&self, state: &mut JointState, position_error: f64, velocity: f64) -> f64 {
        let x = [(position_error as f32) * self.in_scale[0], (velocity as f32) * self.in_scale[1]];
        let mut input = [0.0f32; HIDDEN];
        input[..2].copy_from_slice(&x);
        for (k, layer) in self.layers.iter().enumerate() {
            let (h, c) = (&mut state.h[k], &mut state.c[k]);
            let mut gates = [0.0f32; GATES];
            for (g, gate) in gates.iter_mut().enumerate() {
                let mut sum = layer.b[g] as f64;
                for i in 0..layer.inputs {
                    sum += layer.w[g * layer.inputs + i] as f64 * input[i] as f64;
                }
                for j in 0..HIDDEN {
                    sum += layer.r[g * HIDDEN + j] as f64 * h[j] as f64;
                }
                *gate = sum as f32;
            }
            for u in 0..HIDDEN {
                let (i, o, f, z) = (sigmoid(gates[u]), sigmoid(gates[HIDDEN + u]), sigmoid(gates[2 * HIDDEN + u]), tanh(gates[3 * HIDDEN + u]));
                c[u] = f * c[u] + i * z;
                h[u] = o * tanh(c[u]);
            }
            input = *h;
        }
        let mut sum = self.linear_b as f64;
        for (w, h) in self.linear_w.iter().zip(&state.h[1]) {
            sum += *w as f64 * *h as f64;
        }
        (self.out_scale * sum as f32) as f64
    }
}

fn sigmoid(x: f32) -> f32 {
    (1.0 / (1.0 + libm::exp(-(x as f64)))) as f32
}

fn tanh(x: f32) -> f32 {
    libm::tanh(x as f64) as f32
}

/// Every joint's actuator of one robot.
#[derive(Debug, Clone)]
pub enum Actuators {
    /// The ideal PD.
    Pd {
        /// Stiffness per joint \[N·m/rad\].
        kp: [f64; 12],
        /// Damping per joint \[N·m·s/rad\].
        kd: [f64; 12],
    },
    /// The ANYdrive network, with each joint's state.
    AnydriveLstm {
        /// The weights (shared by every joint).
        net: std::sync::Arc<AnydriveNet>,
        /// Per joint (boxed: 1.5 kB, where the PD holds two numbers).
        states: Box<[JointState; 12]>,
        /// Per joint: `Some(kd)` while the joint is commanded kp 0 (a
        /// drive's damping mode, which the network was not fit on: the
        /// torque is then −kd·q̇), `None` under the network.
        damping: [Option<f64>; 12],
    },
}

impl Actuators {
    /// The actuators of `model` with the PD gains `kp`, `kd`.
    pub fn new(model: ActuatorModel, kp: f64, kd: f64) -> Result<Actuators, ActuatorNetError> {
        Ok(match model {
            ActuatorModel::Pd => Actuators::Pd { kp: [kp; 12], kd: [kd; 12] },
            ActuatorModel::AnydriveLstm => Actuators::AnydriveLstm { net: AnydriveNet::builtin()?, states: Box::new([JointState::default(); 12]), damping: [None; 12] },
        })
    }

    /// The gains a joint-level command asks for (a robot interface that
    /// carries kp and kd, as `acrobotics_msgs/JointPdCommand` does). The
    /// PD takes them as they are. The network has its gains built in: it
    /// keeps them, except that kp 0 puts the joint in damping (−kd·q̇).
    /// Gains that are negative or not finite are ignored, joint by joint.
    pub fn set_gains(&mut self, kp: [f64; 12], kd: [f64; 12]) {
        let usable = |v: f64| v.is_finite() && v >= 0.0;
        for i in (0..12).filter(|&i| usable(kp[i]) && usable(kd[i])) {
            match self {
                Actuators::Pd { kp: p, kd: d } => (p[i], d[i]) = (kp[i], kd[i]),
                Actuators::AnydriveLstm { damping, .. } => damping[i] = (kp[i] == 0.0).then_some(kd[i]),
            }
        }
    }

    /// A reset (legged_gym zeroes the network's state with the episode).
    pub fn reset(&mut self) {
        if let Actuators::AnydriveLstm { states, .. } = self {
            **states = [JointState::default(); 12];
        }
    }

    /// One physics step's torques, each finite and within ±`effort[i]`.
    pub fn torques(&mut self, targets: &[f64; 12], q: &[f64; 12], qd: &[f64; 12], effort: impl Fn(usize) -> f64) -> [f64; 12] {
        let mut out = [0.0; 12];
        for i in 0..12 {
            let tau = match self {
                Actuators::Pd { kp, kd } => kp[i] * (targets[i] - q[i]) - kd[i] * qd[i],
                Actuators::AnydriveLstm { damping, net, states } => match damping[i] {
                    Some(kd) => -kd * qd[i],
                    None => {
                        // A non-finite input would stay in the state for good: it reads as none.
                        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
                        net.torque(&mut states[i], finite(targets[i] - q[i]), finite(qd[i]))
                    }
                },
            };
            // A NaN from a diverged state applies no torque rather than an undefined one.
            out[i] = if tau.is_finite() { tau.clamp(-effort(i), effort(i)) } else { 0.0 };
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_builtin_network_reads_and_gives_torques_in_range() {
        let net = AnydriveNet::builtin().unwrap();
        assert_eq!(net.in_scale, [2.0, 0.25]);
        assert_eq!(net.out_scale, 20.0);
        let mut state = JointState::default();
        // A held position error: the network pushes toward the target, with the error's sign.
        let mut tau = 0.0;
        for _ in 0..50 {
            tau = net.torque(&mut state, 0.1, 0.0);
        }
        let mut opposite = JointState::default();
        let mut tau_opposite = 0.0;
        for _ in 0..50 {
            tau_opposite = net.torque(&mut opposite, -0.1, 0.0);
        }
        assert!(tau > 1.0 && tau_opposite < -1.0, "{tau} {tau_opposite}");
        assert_ne!(state, JointState::default(), "the state carries");
    }

    #[test]
    fn torques_are_clamped_and_finite_whatever_the_input() {
        for model in [ActuatorModel::Pd, ActuatorModel::AnydriveLstm] {
            let mut actuators = Actuators::new(model, 80.0, 2.0).unwrap();
            let targets = [f64::NAN, 100.0, -100.0, 0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
            for _ in 0..5 {
                let tau = actuators.torques(&targets, &[0.0; 12], &[50.0; 12], |_| 80.0);
                assert!(tau.iter().all(|t| t.is_finite() && t.abs() <= 80.0), "{model:?}: {tau:?}");
            }
        }
    }

    #[test]
    fn pd_is_the_contracts_law() {
        let mut pd = Actuators::new(ActuatorModel::Pd, 80.0, 2.0).unwrap();
        let mut q = [0.0; 12];
        q[3] = 0.1;
        let tau = pd.torques(&[0.2; 12], &q, &[1.0; 12], |_| 80.0);
        assert_eq!(tau[3], 80.0 * 0.1 - 2.0);
        assert_eq!(tau[0], 80.0 * 0.2 - 2.0);
    }

    #[test]
    fn commanded_gains_reach_the_pd_and_kp_zero_damps_the_network() {
        let mut pd = Actuators::new(ActuatorModel::Pd, 80.0, 2.0).unwrap();
        let (mut kp, mut kd) = ([0.0; 12], [4.0; 12]);
        kp[1] = f64::NAN; // ignored: joint 1 keeps 80 / 2
        kd[2] = -1.0; // ignored too
        pd.set_gains(kp, kd);
        let tau = pd.torques(&[0.5; 12], &[0.0; 12], &[1.0; 12], |_| 80.0);
        assert_eq!(tau[0], -4.0, "kp 0: damping only");
        assert_eq!(tau[1], 80.0 * 0.5 - 2.0);
        assert_eq!(tau[2], 80.0 * 0.5 - 2.0);
        let mut net = Actuators::new(ActuatorModel::AnydriveLstm, 80.0, 2.0).unwrap();
        net.set_gains([0.0; 12], [4.0; 12]);
        let tau = net.torques(&[0.5; 12], &[0.0; 12], &[1.0; 12], |_| 80.0);
        assert!(tau.iter().all(|t| *t == -4.0), "{tau:?}");
        net.set_gains([80.0; 12], [2.0; 12]);
        let tau = net.torques(&[0.5; 12], &[0.0; 12], &[0.0; 12], |_| 80.0);
        assert!(tau[0] > 0.0, "back under the network, pushing toward the target: {tau:?}");
    }

    #[test]
    fn a_graph_with_other_nodes_is_refused() {
        assert!(AnydriveNet::from_onnx(b"not onnx").is_err());
        let empty = ModelProto { graph: Some(GraphProto::default()), ..Default::default() }.encode_to_vec();
        assert!(AnydriveNet::from_onnx(&empty).unwrap_err().to_string().contains("0 LSTM nodes"));
    }
}
