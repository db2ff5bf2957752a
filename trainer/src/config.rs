//! The trainer's TOML config: the environments, PPO, the network and the
//! run. Unknown keys are errors. Each row of the paper's ablation tables is
//! one config (see configs/).

use acro_training::EnvConfig;
use serde::Deserialize;

#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    pub env: EnvConfig,
    pub ppo: PpoConfig,
    pub network: NetworkConfig,
    pub run: RunConfig,
}

/// rsl_rl / legged_gym defaults (SPEC section 6).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    pub steps_per_env: usize,
    pub epochs: usize,
    pub minibatches: usize,
    pub clip: f64,
    pub gamma: f64,
    pub lambda: f64,
    pub value_loss_coef: f64,
    pub entropy_coef: f64,
    pub learning_rate: f64,
    /// Adapt the learning rate to keep the KL near this (0: fixed rate).
    pub desired_kl: f64,
    pub max_grad_norm: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetworkConfig {
    pub init_std: f64,
    /// Clip the action std at 1.0 (the paper's ablation switches it off).
    pub std_clipping: bool,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    pub iterations: usize,
    /// Iterations on flat ground first (0: no pretraining).
    pub pretrain_iterations: usize,
    pub checkpoint_every: usize,
    /// libtorch threads (0: one per core).
    pub threads: usize,
    pub seed: u64,
    /// Start the actor from this ONNX actor (path from the working
    /// directory) instead of random weights; the critic starts fresh.
    pub init_actor: Option<std::path::PathBuf>,
    /// Iterations at the start of a run that train only the critic (the
    /// actor and std frozen), so that a warm-started actor is not pushed
    /// around by a critic that knows nothing yet.
    pub critic_warmup_iterations: usize,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            steps_per_env: 24,
            epochs: 5,
            minibatches: 4,
            clip: 0.2,
            gamma: 0.99,
            lambda: 0.95,
            value_loss_coef: 1.0,
            entropy_coef: 0.01,
            learning_rate: 1e-3,
            desired_kl: 0.01,
            max_grad_norm: 1.0,
        }
    }
}

impl Default for NetworkConfig {
    fn default() -> Self {
        NetworkConfig { init_std: 1.0, std_clipping: true }
    }
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig { iterations: 1000, pretrain_iterations: 0, checkpoint_every: 10, threads: 0, seed: 1, init_actor: None, critic_warmup_iterations: 0 }
    }
}

impl TrainConfig {
    pub fn from_file(path: &std::path::Path) -> anyhow::Result<TrainConfig> {
        let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
        let config: TrainConfig = toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        config.validate()?;
        Ok(config)
    }

    pub fn validate(&self) -> anyhow::Result<()> {
        self.env.validate().map_err(|e| anyhow::anyhow!(e))?;
        let p = &self.ppo;
        if p.steps_per_env == 0 || p.epochs == 0 || p.minibatches == 0 {
            anyhow::bail!("ppo: steps_per_env, epochs and minibatches must be at least 1");
        }
        if p.minibatches > p.steps_per_env * self.env.agents {
            anyhow::bail!("ppo.minibatches: {} is more than the {} samples per iteration", p.minibatches, p.steps_per_env * self.env.agents);
        }
        for (key, v) in [("clip", p.clip), ("gamma", p.gamma), ("lambda", p.lambda), ("learning_rate", p.learning_rate), ("max_grad_norm", p.max_grad_norm)] {
            if !(v > 0.0 && v.is_finite()) {
                anyhow::bail!("ppo.{key}: {v} must be positive");
            }
        }
        if !(self.network.init_std > 0.0) {
            anyhow::bail!("network.init_std must be positive");
        }
        if self.run.checkpoint_every == 0 {
            anyhow::bail!("run.checkpoint_every must be at least 1");
        }
        Ok(())
    }
}
