//! The network's shapes and weights.
//!
//! The paper gives the encoders' outputs (32 and 20) but not their inner
//! shape; these are ours, kept cheap because convolutions cost ~10× the MLP
//! on a CPU (NOTES): heights [1, 34, 31] → conv 5×5 stride 2 (8) → [8, 15, 14]
//! → conv 3×3 stride 2 (16) → [16, 7, 6] → linear 672 → 32; history [10, 51]
//! → linear 51 → 30 per step → conv1d k 4 stride 2 (32) over time → [32, 4]
//! → linear 128 → 20. All activations ELU; linear weights are [out, in].

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The height scan as an image: 34 points forward × 31 across (SPEC section 5).
pub const HEIGHT_ROWS: usize = 34;
/// Points across.
pub const HEIGHT_COLS: usize = 31;
/// First height convolution: (channels, kernel, stride).
pub const HEIGHT_CONV1: (usize, usize, usize) = (8, 5, 2); // (channels, kernel, stride)
/// Second height convolution: (channels, kernel, stride).
pub const HEIGHT_CONV2: (usize, usize, usize) = (16, 3, 2);
/// The height encoder's output size.
pub const HEIGHT_FEATURES: usize = 32;
/// Each history step's linear encoding size.
pub const HISTORY_STEP_FEATURES: usize = 30;
/// The history's convolution over time: (channels, kernel, stride).
pub const HISTORY_CONV: (usize, usize, usize) = (32, 4, 2);
/// The history encoder's output size.
pub const HISTORY_FEATURES: usize = 20;
/// The MLP's hidden layers.
pub const MLP_HIDDEN: [usize; 3] = [512, 256, 128];
/// Action outputs (one per joint).
pub const ACTIONS: usize = 12;

/// Output length of a valid (unpadded) convolution.
pub const fn conv_out(size: usize, kernel: usize, stride: usize) -> usize {
    (size - kernel) / stride + 1
}

/// The first height convolution's output (rows, cols).
pub const H1: (usize, usize) = (conv_out(HEIGHT_ROWS, HEIGHT_CONV1.1, HEIGHT_CONV1.2), conv_out(HEIGHT_COLS, HEIGHT_CONV1.1, HEIGHT_CONV1.2));
/// The second's output (rows, cols).
pub const H2: (usize, usize) = (conv_out(H1.0, HEIGHT_CONV2.1, HEIGHT_CONV2.2), conv_out(H1.1, HEIGHT_CONV2.1, HEIGHT_CONV2.2));
/// Inputs to the height encoder's linear layer.
pub const HEIGHT_FLAT: usize = HEIGHT_CONV2.0 * H2.0 * H2.1;
/// History steps after the convolution over time.
pub const HISTORY_STEPS_OUT: usize = conv_out(acro_obs::HISTORY_LENGTH, HISTORY_CONV.1, HISTORY_CONV.2);
/// Inputs to the history encoder's linear layer.
pub const HISTORY_FLAT: usize = HISTORY_CONV.0 * HISTORY_STEPS_OUT;
/// The MLP's input: proprioception plus both encodings.
pub const MLP_INPUT: usize = acro_obs::PROPRIO_SIZE + HEIGHT_FEATURES + HISTORY_FEATURES;

/// A named array with its shape (row-major).
#[derive(Debug, Clone, PartialEq)]
pub struct Tensor {
    /// Its name (the ONNX initializer's, as PyTorch names parameters).
    pub name: String,
    /// Its shape.
    pub shape: Vec<usize>,
    /// Its values, row-major.
    pub data: Vec<f32>,
}

impl Tensor {
    /// A tensor of zeros.
    pub fn zeros(name: &str, shape: &[usize]) -> Tensor {
        Tensor { name: name.into(), shape: shape.to_vec(), data: vec![0.0; shape.iter().product()] }
    }
}

/// Every weight of the actor, by name, in the order the graph uses them.
#[derive(Debug, Clone, PartialEq)]
pub struct ActorWeights {
    /// The tensors, in [`ActorWeights::expected_shapes`] order.
    pub tensors: Vec<Tensor>,
}

impl ActorWeights {
    /// The shapes the graph expects, by name.
    pub fn expected_shapes() -> Vec<(&'static str, Vec<usize>)> {
        let (c1, k1, _) = HEIGHT_CONV1;
        let (c2, k2, _) = HEIGHT_CONV2;
        let (ch, kh, _) = HISTORY_CONV;
        let p = acro_obs::PROPRIO_SIZE;
        vec![
            ("heights.conv1.weight", vec![c1, 1, k1, k1]),
            ("heights.conv1.bias", vec![c1]),
            ("heights.conv2.weight", vec![c2, c1, k2, k2]),
            ("heights.conv2.bias", vec![c2]),
            ("heights.linear.weight", vec![HEIGHT_FEATURES, HEIGHT_FLAT]),
            ("heights.linear.bias", vec![HEIGHT_FEATURES]),
            ("history.step.weight", vec![HISTORY_STEP_FEATURES, p]),
            ("history.step.bias", vec![HISTORY_STEP_FEATURES]),
            ("history.conv.weight", vec![ch, HISTORY_STEP_FEATURES, kh]),
            ("history.conv.bias", vec![ch]),
            ("history.linear.weight", vec![HISTORY_FEATURES, HISTORY_FLAT]),
            ("history.linear.bias", vec![HISTORY_FEATURES]),
            ("mlp.0.weight", vec![MLP_HIDDEN[0], MLP_INPUT]),
            ("mlp.0.bias", vec![MLP_HIDDEN[0]]),
            ("mlp.1.weight", vec![MLP_HIDDEN[1], MLP_HIDDEN[0]]),
            ("mlp.1.bias", vec![MLP_HIDDEN[1]]),
            ("mlp.2.weight", vec![MLP_HIDDEN[2], MLP_HIDDEN[1]]),
            ("mlp.2.bias", vec![MLP_HIDDEN[2]]),
            ("mlp.3.weight", vec![ACTIONS, MLP_HIDDEN[2]]),
            ("mlp.3.bias", vec![ACTIONS]),
        ]
    }

    /// Random weights (fan-in scaled normal), deterministic for a seed.
    pub fn random(seed: u64) -> ActorWeights {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let tensors = Self::expected_shapes()
            .into_iter()
            .map(|(name, shape)| {
                let fan_in: usize = if shape.len() > 1 { shape[1..].iter().product() } else { 1 };
                let std = if name.ends_with("bias") { 0.05 } else { (1.0 / fan_in as f64).sqrt() };
                let normal = Normal::new(0.0, std).expect("finite");
                let data = (0..shape.iter().product::<usize>()).map(|_| normal.sample(&mut rng) as f32).collect();
                Tensor { name: name.into(), shape, data }
            })
            .collect();
        ActorWeights { tensors }
    }

    /// Random encoders and MLP but a zero last layer: every action is 0, so
    /// the robot holds its default pose (the shipped stand_still model).
    pub fn stand_still(seed: u64) -> ActorWeights {
        let mut weights = Self::random(seed);
        for t in &mut weights.tensors {
            if t.name.starts_with("mlp.3.") {
                t.data.iter_mut().for_each(|v| *v = 0.0);
            }
        }
        weights
    }

    /// The tensor with this name.
    pub fn get(&self, name: &str) -> Option<&Tensor> {
        self.tensors.iter().find(|t| t.name == name)
    }

    /// Weights in all (about 250 k).
    pub fn parameter_count(&self) -> usize {
        self.tensors.iter().map(|t| t.data.len()).sum()
    }
}
