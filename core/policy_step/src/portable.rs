//! The Acrobotics actor computed in plain Rust, with one fixed order of
//! every sum and a portable `exp`, so that its actions are the same bits on
//! every x86-64 CPU (and any other IEEE-754 machine).
//!
//! Written by hand because no maintained runtime gives that: ONNX Runtime's
//! MLAS, tract and candle's `gemm` all pick their matrix kernels by the
//! CPU's instruction set at run time (AVX2, AVX-512, AMX), and each kernel
//! adds in its own order. Measured on this network (issue 53): ONNX
//! Runtime's AVX2 and AVX-512 kernels give targets up to 2.9e-6 rad apart on
//! the same observations, and in a closed-loop course run that grows into
//! another run (score 0.29 against 0.09 on the demo's run). Here every dot
//! product adds its terms in eight interleaved f64 lanes and then the lanes
//! in one order: Rust never reassociates nor fuses float arithmetic, so
//! the compiler may vectorise the lanes but cannot change a result.
//!
//! Only the graph that `acro_model::write_onnx` writes is run here; the
//! loader checks that a file holds exactly that graph
//! (`acro_model::read_standard_actor`).

use acro_model::network::{self, ActorWeights, HEIGHT_COLS, HEIGHT_ROWS};
use acro_model::{ModelInfo, Tensor};

/// Eight lanes: wide enough for the compiler to vectorise, fixed by the source.
const LANES: usize = 8;

/// Σ w_i x_i, the terms added in a fixed order (lane i mod 8, then lanes 0..8).
fn dot(w: &[f32], x: &[f32]) -> f64 {
    debug_assert_eq!(w.len(), x.len());
    let mut lanes = [0.0f64; LANES];
    let mut wc = w.chunks_exact(LANES);
    let mut xc = x.chunks_exact(LANES);
    for (w8, x8) in (&mut wc).zip(&mut xc) {
        for k in 0..LANES {
            lanes[k] += w8[k] as f64 * x8[k] as f64;
        }
    }
    for (k, (wi, xi)) in wc.remainder().iter().zip(xc.remainder()).enumerate() {
        lanes[k] += *wi as f64 * *xi as f64;
    }
    let mut sum = 0.0;
    for lane in lanes {
        sum += lane;
    }
    sum
}

/// ONNX's Elu with alpha 1: x for x > 0, else exp(x) − 1, with the `libm`
/// crate's `expm1` (a port of musl's: the same bits everywhere, where the
/// system's libm may pick another code path by CPU).
fn elu(x: f32) -> f32 {
    if x > 0.0 { x } else { libm::expm1(x as f64) as f32 }
}

/// A linear layer, weights [out, in] row-major (Gemm with transB).
struct Linear {
    weight: Vec<f32>,
    bias: Vec<f32>,
    inputs: usize,
}

impl Linear {
    fn new(weight: &Tensor, bias: &Tensor) -> Linear {
        Linear { weight: weight.data.clone(), bias: bias.data.clone(), inputs: weight.shape[1] }
    }

    fn outputs(&self) -> usize {
        self.bias.len()
    }

    /// Output `o` before the activation: W_o · x + b_o.
    fn unit(&self, o: usize, x: &[f32]) -> f32 {
        (dot(&self.weight[o * self.inputs..(o + 1) * self.inputs], x) + self.bias[o] as f64) as f32
    }

    /// y = W x + b, then Elu where `activate`.
    fn apply(&self, x: &[f32], y: &mut [f32], activate: bool) {
        for (o, out) in y.iter_mut().enumerate() {
            let v = self.unit(o, x);
            *out = if activate { elu(v) } else { v };
        }
    }
}

/// A valid (unpadded) 2-D convolution with a square kernel, one image.
struct Conv2d {
    /// [out channels, in channels · k · k]: each row the patch's order.
    kernel: Linear,
    channels_in: usize,
    size: usize,
    stride: usize,
}

impl Conv2d {
    /// `input` is [channels_in, rows, cols]; `output` [channels_out, out rows, out cols].
    fn apply(&self, input: &[f32], rows: usize, cols: usize, patch: &mut Vec<f32>, output: &mut [f32]) {
        let (k, s) = (self.size, self.stride);
        let (out_rows, out_cols) = (network::conv_out(rows, k, s), network::conv_out(cols, k, s));
        let plane = out_rows * out_cols;
        for i in 0..out_rows {
            for j in 0..out_cols {
                patch.clear();
                for c in 0..self.channels_in {
                    for ki in 0..k {
                        let row = &input[c * rows * cols + (i * s + ki) * cols + j * s..][..k];
                        patch.extend_from_slice(row);
                    }
                }
                for o in 0..self.kernel.outputs() {
                    output[o * plane + i * out_cols + j] = elu(self.kernel.unit(o, patch));
                }
            }
        }
    }
}

/// The actor with its weights and every intermediate buffer, allocated once:
/// an inference allocates nothing.
pub struct PortableActor {
    proprio: std::ops::Range<usize>,
    heights: std::ops::Range<usize>,
    history: std::ops::Range<usize>,
    conv1: Conv2d,
    conv2: Conv2d,
    heights_linear: Linear,
    history_step: Linear,
    history_conv: Conv2d,
    history_linear: Linear,
    mlp: [Linear; 4],
    buffers: Buffers,
}

#[derive(Default)]
struct Buffers {
    patch: Vec<f32>,
    conv1: Vec<f32>,
    conv2: Vec<f32>,
    history_steps: Vec<f32>,
    history_channels: Vec<f32>,
    history_conv: Vec<f32>,
    mlp_input: Vec<f32>,
    hidden: [Vec<f32>; 3],
    actions: Vec<f32>,
}

impl PortableActor {
    /// The network of `weights` reading the blocks of `info.layout`.
    pub fn new(weights: &ActorWeights, info: &ModelInfo) -> Result<PortableActor, String> {
        let get = |name: &str| weights.get(name).ok_or_else(|| format!("the weights lack {name}"));
        let linear = |layer: &str| -> Result<Linear, String> { Ok(Linear::new(get(&format!("{layer}.weight"))?, get(&format!("{layer}.bias"))?)) };
        let block = |name: &str| info.layout.block(name).map(|b| b.offset..b.offset + b.size).ok_or_else(|| format!("the layout has no {name} block"));
        let conv = |layer: &str, (_, size, stride): (usize, usize, usize)| -> Result<Conv2d, String> {
            let w = get(&format!("{layer}.weight"))?;
            let flat = Tensor { name: w.name.clone(), shape: vec![w.shape[0], w.shape[1..].iter().product()], data: w.data.clone() };
            Ok(Conv2d { kernel: Linear::new(&flat, get(&format!("{layer}.bias"))?), channels_in: w.shape[1], size, stride })
        };
        let (h1, h2) = (network::H1, network::H2);
        let history_steps = acro_obs::HISTORY_LENGTH;
        let buffers = Buffers {
            // The largest patch of the three convolutions.
            patch: Vec::with_capacity(
                [network::HEIGHT_CONV1.1.pow(2), network::HEIGHT_CONV1.0 * network::HEIGHT_CONV2.1.pow(2), network::HISTORY_STEP_FEATURES * network::HISTORY_CONV.1].into_iter().max().unwrap_or(0),
            ),
            conv1: vec![0.0; network::HEIGHT_CONV1.0 * h1.0 * h1.1],
            conv2: vec![0.0; network::HEIGHT_FLAT],
            history_steps: vec![0.0; history_steps * network::HISTORY_STEP_FEATURES],
            history_channels: vec![0.0; history_steps * network::HISTORY_STEP_FEATURES],
            history_conv: vec![0.0; network::HISTORY_FLAT],
            mlp_input: vec![0.0; network::MLP_INPUT],
            hidden: network::MLP_HIDDEN.map(|n| vec![0.0; n]),
            actions: vec![0.0; network::ACTIONS],
        };
        debug_assert_eq!(network::HEIGHT_CONV2.0 * h2.0 * h2.1, network::HEIGHT_FLAT);
        Ok(PortableActor {
            proprio: 0..acro_obs::PROPRIO_SIZE,
            heights: block("heights")?,
            history: block("history")?,
            conv1: conv("heights.conv1", network::HEIGHT_CONV1)?,
            conv2: conv("heights.conv2", network::HEIGHT_CONV2)?,
            heights_linear: linear("heights.linear")?,
            history_step: linear("history.step")?,
            history_conv: conv("history.conv", network::HISTORY_CONV)?,
            history_linear: linear("history.linear")?,
            mlp: [linear("mlp.0")?, linear("mlp.1")?, linear("mlp.2")?, linear("mlp.3")?],
            buffers,
        })
    }

    /// The network's raw actions for one observation (the graph's `actions`).
    pub fn infer(&mut self, obs: &[f32]) -> [f64; 12] {
        let b = &mut self.buffers;
        // Heights: [1, 34, 31] → conv 5×5/2 → Elu → conv 3×3/2 → Elu → flatten → linear → Elu.
        let (h1, p) = (network::H1, acro_obs::PROPRIO_SIZE);
        self.conv1.apply(&obs[self.heights.clone()], HEIGHT_ROWS, HEIGHT_COLS, &mut b.patch, &mut b.conv1);
        self.conv2.apply(&b.conv1, h1.0, h1.1, &mut b.patch, &mut b.conv2);
        let (proprio_part, rest) = b.mlp_input.split_at_mut(p);
        let (heights_part, history_part) = rest.split_at_mut(network::HEIGHT_FEATURES);
        self.heights_linear.apply(&b.conv2, heights_part, true);
        // History: [10, 51] → per step linear → Elu → [30, 10] → conv over time k 4/2 → Elu → flatten → linear → Elu.
        let history = &obs[self.history.clone()];
        let (steps, features) = (acro_obs::HISTORY_LENGTH, network::HISTORY_STEP_FEATURES);
        for t in 0..steps {
            self.history_step.apply(&history[t * p..(t + 1) * p], &mut b.history_steps[t * features..(t + 1) * features], true);
        }
        for t in 0..steps {
            for f in 0..features {
                b.history_channels[f * steps + t] = b.history_steps[t * features + f];
            }
        }
        conv_over_time(&self.history_conv, &b.history_channels, steps, &mut b.patch, &mut b.history_conv);
        self.history_linear.apply(&b.history_conv, history_part, true);
        proprio_part.copy_from_slice(&obs[self.proprio.clone()]);
        // MLP 103 → 512 → 256 → 128 (Elu) → 12.
        let [h0, h1, h2] = &mut b.hidden;
        self.mlp[0].apply(&b.mlp_input, h0, true);
        self.mlp[1].apply(h0, h1, true);
        self.mlp[2].apply(h1, h2, true);
        self.mlp[3].apply(h2, &mut b.actions, false);
        std::array::from_fn(|i| b.actions[i] as f64)
    }
}

/// The 1-D convolution over time: `input` [channels, steps], kernel [out, channels · k].
fn conv_over_time(conv: &Conv2d, input: &[f32], steps: usize, patch: &mut Vec<f32>, output: &mut [f32]) {
    let (k, s) = (conv.size, conv.stride);
    let out_steps = network::conv_out(steps, k, s);
    for t in 0..out_steps {
        patch.clear();
        for c in 0..conv.channels_in {
            patch.extend_from_slice(&input[c * steps + t * s..][..k]);
        }
        for o in 0..conv.kernel.outputs() {
            output[o * out_steps + t] = elu(conv.kernel.unit(o, patch));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_adds_in_its_fixed_order() {
        // 1e16 + 1 − 1e16 in lane order: lane 0 holds 1e16 and −1e16 (terms 0
        // and 8), lane 1 holds the 1: the sum is exactly 1.
        let mut w = vec![0.0f32; 9];
        let x = vec![1.0f32; 9];
        w[0] = 1e16;
        w[8] = -1e16;
        w[1] = 1.0;
        assert_eq!(dot(&w, &x), 1.0);
        assert_eq!(dot(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]), 32.0);
    }

    #[test]
    fn elu_is_onnx_elu() {
        assert_eq!(elu(2.5), 2.5);
        assert_eq!(elu(0.0), 0.0);
        assert!((elu(-1.0) - (-0.632_120_56)).abs() < 1e-7);
        assert!((elu(-30.0) + 1.0).abs() < 1e-7);
    }

    #[test]
    fn zero_weights_give_the_last_bias() {
        let mut weights = ActorWeights::random(1);
        for t in &mut weights.tensors {
            if t.name.starts_with("mlp.3.") {
                t.data.iter_mut().for_each(|v| *v = 0.0);
            }
            if t.name == "mlp.3.bias" {
                t.data[5] = 0.25;
            }
        }
        let info = ModelInfo::standard();
        let mut actor = PortableActor::new(&weights, &info).unwrap();
        let actions = actor.infer(&vec![0.3; info.layout.size]);
        assert_eq!(actions[5], 0.25);
        assert!(actions.iter().enumerate().all(|(i, a)| i == 5 || *a == 0.0));
    }
}
