//! The actor and critic of SPEC section 5 in tch, with the variable names
//! of `acro_model::ActorWeights` (under `actor.` and `critic.`), so that
//! the actor exports through the shared ONNX writer unchanged.

use acro_model::network::{self as shape, ActorWeights, Tensor as NamedTensor};
use acro_obs::{HISTORY_LENGTH, Layout, PROPRIO_SIZE};
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

/// How the height convolutions lay out their images in memory. The maths
/// and the weights are the same either way; only the speed differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeightsLayout {
    /// [N, C, H, W], libtorch's default.
    Nchw,
    /// [N, H, W, C] strides under the same [N, C, H, W] shape. oneDNN's
    /// convolutions take their fast path for it on this CPU: one tower's
    /// two height convolutions, forward and backward at a 6144-sample
    /// minibatch, 434 → 183 ms (trainer/README.md, "Throughput").
    ChannelsLast,
}

/// One tower: heights CNN → 32, history (per-step linear, 1-D CNN) → 20,
/// MLP 512-256-128 (ELU) on concat(51 + 32 + 20) → `outputs`.
pub struct Tower {
    conv1: nn::Conv2D,
    conv2: nn::Conv2D,
    heights_linear: nn::Linear,
    step: nn::Linear,
    history_conv: nn::Conv1D,
    history_linear: nn::Linear,
    mlp: Vec<nn::Linear>,
    heights: (i64, i64),
    history: (i64, i64),
    /// The height images' memory layout; [`ActorCritic::set_heights_layout`] sets both towers'.
    heights_layout: HeightsLayout,
}

impl Tower {
    pub fn new(p: &nn::Path, layout: &Layout, outputs: i64) -> Tower {
        let h = p / "heights";
        let r = p / "history";
        let m = p / "mlp";
        let conv = |stride| nn::ConvConfig { stride, ..Default::default() };
        let (c1, k1, s1) = shape::HEIGHT_CONV1;
        let (c2, k2, s2) = shape::HEIGHT_CONV2;
        let (ch, kh, sh) = shape::HISTORY_CONV;
        let block = |name: &str| layout.block(name).map(|b| (b.offset as i64, b.size as i64)).expect("standard layout");
        let mut mlp = Vec::new();
        let widths = [shape::MLP_INPUT, shape::MLP_HIDDEN[0], shape::MLP_HIDDEN[1], shape::MLP_HIDDEN[2]];
        for layer in 0..3 {
            mlp.push(nn::linear(&m / layer.to_string(), widths[layer] as i64, widths[layer + 1] as i64, Default::default()));
        }
        // rsl_rl's small last layer keeps the first actions near zero.
        let last = nn::LinearConfig { ws_init: nn::Init::Uniform { lo: -0.01, up: 0.01 }, ..Default::default() };
        mlp.push(nn::linear(&m / "3", shape::MLP_HIDDEN[2] as i64, outputs, last));
        Tower {
            conv1: nn::conv2d(&h / "conv1", 1, c1 as i64, k1 as i64, conv(s1 as i64)),
            conv2: nn::conv2d(&h / "conv2", c1 as i64, c2 as i64, k2 as i64, conv(s2 as i64)),
            heights_linear: nn::linear(&h / "linear", shape::HEIGHT_FLAT as i64, shape::HEIGHT_FEATURES as i64, Default::default()),
            step: nn::linear(&r / "step", PROPRIO_SIZE as i64, shape::HISTORY_STEP_FEATURES as i64, Default::default()),
            history_conv: nn::conv1d(&r / "conv", shape::HISTORY_STEP_FEATURES as i64, ch as i64, kh as i64, nn::ConvConfig { stride: sh as i64, ..Default::default() }),
            history_linear: nn::linear(&r / "linear", shape::HISTORY_FLAT as i64, shape::HISTORY_FEATURES as i64, Default::default()),
            mlp,
            heights: block("heights"),
            history: block("history"),
            heights_layout: HeightsLayout::ChannelsLast,
        }
    }

    /// The height scan of each observation as a [N, 1, rows, cols] image in this tower's layout.
    fn heights_image(&self, obs: &Tensor) -> Tensor {
        let heights = obs.narrow(1, self.heights.0, self.heights.1).view([-1, 1, shape::HEIGHT_ROWS as i64, shape::HEIGHT_COLS as i64]);
        match self.heights_layout {
            HeightsLayout::Nchw => heights,
            // tch has no memory-format argument: permuting to NHWC, making
            // that contiguous and permuting back gives the channels-last
            // strides that libtorch recognises. The convolution's output
            // keeps them, and so does the ELU, so the second convolution
            // runs channels-last too.
            HeightsLayout::ChannelsLast => heights.permute([0, 2, 3, 1]).contiguous().permute([0, 3, 1, 2]),
        }
    }

    pub fn forward(&self, obs: &Tensor) -> Tensor {
        let proprio = obs.narrow(1, 0, PROPRIO_SIZE as i64);
        let heights = self.heights_image(obs);
        let h = self.conv1.forward(&heights).elu();
        let h = self.conv2.forward(&h).elu().flatten(1, -1);
        let h = self.heights_linear.forward(&h).elu();
        let history = obs.narrow(1, self.history.0, self.history.1).view([-1, HISTORY_LENGTH as i64, PROPRIO_SIZE as i64]);
        let r = self.step.forward(&history).elu().transpose(1, 2);
        let r = self.history_conv.forward(&r).elu().flatten(1, -1);
        let r = self.history_linear.forward(&r).elu();
        let mut x = Tensor::cat(&[proprio, h, r], 1);
        for (k, layer) in self.mlp.iter().enumerate() {
            x = layer.forward(&x);
            if k + 1 < self.mlp.len() {
                x = x.elu();
            }
        }
        x
    }
}

pub struct ActorCritic {
    pub actor: Tower,
    pub critic: Tower,
    /// One learned standard deviation per action.
    pub std: Tensor,
    pub std_clip: Option<f64>,
}

impl ActorCritic {
    /// Both towers' height images in `layout`.
    pub fn set_heights_layout(&mut self, layout: HeightsLayout) {
        self.actor.heights_layout = layout;
        self.critic.heights_layout = layout;
    }

    pub fn new(vs: &nn::VarStore, layout: &Layout, init_std: f64, std_clip: Option<f64>) -> ActorCritic {
        let root = vs.root();
        ActorCritic {
            actor: Tower::new(&(&root / "actor"), layout, shape::ACTIONS as i64),
            critic: Tower::new(&(&root / "critic"), layout, 1),
            std: root.var("std", &[shape::ACTIONS as i64], nn::Init::Const(init_std)),
            std_clip,
        }
    }

    /// The std as used: clipped at `std_clip` (and kept positive).
    pub fn sigma(&self) -> Tensor {
        match self.std_clip {
            Some(max) => self.std.clamp(1e-3, max),
            None => self.std.clamp_min(1e-3),
        }
    }

    /// Keep the learned std inside its clip after each optimiser step. Clipping
    /// only in `sigma` is not enough: once the entropy bonus pushes the
    /// parameter past the clip, the clamp passes no gradient and the std stays
    /// at the clip for good (our first run sat at 0.99 for 1500 iterations).
    pub fn project_std(&self) {
        let max = self.std_clip.unwrap_or(f64::INFINITY);
        tch::no_grad(|| {
            let _ = self.std.shallow_clone().clamp_(1e-3, max);
        });
    }

    /// Sampled actions with their log-probability, the value and the mean, without gradients.
    pub fn act(&self, obs: &Tensor) -> (Tensor, Tensor, Tensor, Tensor) {
        tch::no_grad(|| {
            let mean = self.actor.forward(obs);
            let actions = &mean + self.sigma() * mean.randn_like();
            let (log_prob, _) = self.log_prob_entropy(&mean, &actions);
            (actions, log_prob, self.value(obs), mean)
        })
    }

    pub fn value(&self, obs: &Tensor) -> Tensor {
        self.critic.forward(obs).squeeze_dim(-1)
    }

    /// log N(a; μ, σ) summed over actions, and the entropy, per sample.
    pub fn log_prob_entropy(&self, mean: &Tensor, actions: &Tensor) -> (Tensor, Tensor) {
        let sigma = self.sigma();
        let var = &sigma * &sigma;
        let log_prob = ((actions - mean).pow_tensor_scalar(2) / (var * -2.0) - sigma.log() - 0.5 * (2.0 * std::f64::consts::PI).ln()).sum_dim_intlist(-1, false, Kind::Float);
        let entropy = (sigma.log() + 0.5 + 0.5 * (2.0 * std::f64::consts::PI).ln()).sum(Kind::Float).expand([mean.size()[0]], false);
        (log_prob, entropy)
    }
}

/// The actor's variables as the ONNX writer takes them.
pub fn actor_weights(vs: &nn::VarStore) -> ActorWeights {
    let vars = vs.variables();
    let tensors = ActorWeights::expected_shapes()
        .into_iter()
        .map(|(name, shape)| {
            let t = vars.get(&format!("actor.{name}")).unwrap_or_else(|| panic!("the actor has {name}"));
            let t = t.to_kind(Kind::Float).to_device(tch::Device::Cpu).contiguous().view([-1]);
            let data: Vec<f32> = Vec::<f32>::try_from(&t).expect("float data");
            NamedTensor { name: name.to_string(), shape, data }
        })
        .collect();
    ActorWeights { tensors }
}

/// Loads the actor of an exported ONNX file into the actor's variables.
pub fn load_actor_file(vs: &nn::VarStore, path: &std::path::Path) -> anyhow::Result<()> {
    use anyhow::Context;
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let weights = acro_model::read_weights(&bytes).with_context(|| format!("reading {}", path.display()))?;
    load_actor(vs, &weights)
}

/// Copies `weights` (an exported actor) into the actor's variables.
pub fn load_actor(vs: &nn::VarStore, weights: &ActorWeights) -> anyhow::Result<()> {
    let vars = vs.variables();
    for t in &weights.tensors {
        let mut var = vars.get(&format!("actor.{}", t.name)).ok_or_else(|| anyhow::anyhow!("the actor has no variable {}", t.name))?.shallow_clone();
        let shape: Vec<i64> = t.shape.iter().map(|d| *d as i64).collect();
        if var.size() != shape {
            anyhow::bail!("{}: the actor's variable is {:?}, the weights are {:?}", t.name, var.size(), shape);
        }
        tch::no_grad(|| var.copy_(&Tensor::from_slice(&t.data).view(shape.as_slice()).to_device(var.device())));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::nn::OptimizerConfig;

    fn model(init_std: f64) -> (nn::VarStore, ActorCritic) {
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let ac = ActorCritic::new(&vs, &Layout::standard(), init_std, Some(1.0));
        (vs, ac)
    }

    #[test]
    fn a_std_pushed_past_its_clip_is_projected_back_and_still_learns() {
        let (vs, ac) = model(1.0);
        let mut opt = nn::Adam::default().build(&vs, 0.1).unwrap();
        // An entropy bonus alone pushes every std up: past the clip, then back to it.
        for _ in 0..5 {
            let (_, entropy) = ac.log_prob_entropy(&Tensor::zeros([4, 12], (Kind::Float, tch::Device::Cpu)), &Tensor::zeros([4, 12], (Kind::Float, tch::Device::Cpu)));
            opt.zero_grad();
            (-entropy.mean(Kind::Float)).backward();
            opt.step();
            ac.project_std();
        }
        assert!(ac.std.max().double_value(&[]) <= 1.0 + 1e-6);
        // ... and a loss that wants a smaller std can still lower it (Adam's
        // momentum from the push up takes a few steps to turn).
        for _ in 0..20 {
            opt.zero_grad();
            ac.sigma().sum(Kind::Float).backward();
            opt.step();
            ac.project_std();
        }
        assert!(ac.std.max().double_value(&[]) < 0.5, "{}", ac.std.max().double_value(&[]));
    }

    #[test]
    fn both_height_layouts_compute_the_same_outputs_and_gradients() {
        let (vs, mut ac) = model(1.0);
        // Heights that vary across the image, so that a transposed layout would show.
        let obs = Tensor::randn([64, acro_obs::OBS_SIZE as i64], (Kind::Float, tch::Device::Cpu));
        let run = |ac: &ActorCritic| {
            for (_, v) in vs.variables() {
                let mut g = v.grad();
                if g.defined() {
                    let _ = g.zero_();
                }
            }
            let out = Tensor::cat(&[ac.actor.forward(&obs), ac.critic.forward(&obs)], 1);
            (out.square().sum(Kind::Float) * 0.5).backward();
            let grads: Vec<Tensor> =
                ["actor.heights.conv1.weight", "actor.heights.conv2.weight", "critic.heights.conv1.weight", "critic.heights.linear.weight"].iter().map(|n| vs.variables()[*n].grad().copy()).collect();
            (out.detach(), grads)
        };
        // The channels-last image reaches the convolutions as channels-last
        // (channel stride 1), and their outputs stay so: oneDNN's fast path.
        let image = ac.actor.heights_image(&obs);
        assert_eq!(image.stride()[1], 1);
        let first = ac.actor.conv1.forward(&image);
        assert_eq!(first.stride()[1], 1, "conv1's output strides {:?}", first.stride());
        assert_eq!(ac.actor.conv2.forward(&first.elu()).stride()[1], 1);
        ac.set_heights_layout(HeightsLayout::Nchw);
        assert_eq!(ac.actor.heights_image(&obs).stride()[1], (shape::HEIGHT_ROWS * shape::HEIGHT_COLS) as i64);
        let (out_nchw, grads_nchw) = run(&ac);
        ac.set_heights_layout(HeightsLayout::ChannelsLast);
        let (out_last, grads_last) = run(&ac);
        let scale = out_nchw.abs().max().double_value(&[]);
        assert!(scale > 0.0);
        assert!((&out_nchw - &out_last).abs().max().double_value(&[]) <= 1e-5 * scale.max(1.0));
        for (a, b) in grads_nchw.iter().zip(&grads_last) {
            let scale = a.abs().max().double_value(&[]);
            assert!(scale > 0.0, "a gradient that is zero checks nothing");
            assert!((a - b).abs().max().double_value(&[]) <= 1e-4 * scale, "{} vs {}", a.abs().max().double_value(&[]), (a - b).abs().max().double_value(&[]));
        }
    }

    #[test]
    fn an_exported_actor_loads_back_into_a_fresh_model() {
        let weights = ActorWeights::random(3);
        let (vs, _) = model(1.0);
        assert_ne!(actor_weights(&vs), weights);
        load_actor(&vs, &weights).unwrap();
        assert_eq!(actor_weights(&vs), weights);
    }
}
