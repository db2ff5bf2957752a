//! The trainer as a library (its tests and the `acro-train` binary use it):
//! config, the tch actor-critic, PPO, the log, and the ONNX export through
//! the shared writer.

pub mod autocast;
pub mod config;
pub mod log;
pub mod memory;
pub mod net;
pub mod ppo;
pub mod profile;
pub mod progress;
pub mod runner;
pub mod skills;
pub mod skills_compare;
pub mod speeds;

/// What a checkpoint holds besides the weights.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct TrainState {
    pub iteration: usize,
    pub total_steps: u64,
    pub learning_rate: f64,
    pub elapsed_s: f64,
    pub levels: Vec<u32>,
    /// Every agent's curriculum category beside its level, so that a resume
    /// with other `curriculum.weights` gives each category its own levels back
    /// (absent in older checkpoints: their agents were spread evenly).
    #[serde(default)]
    pub categories: Vec<String>,
    /// The log's window of the last episodes, (return, length in s), so that
    /// a resumed run's curves go on where they stopped instead of dropping
    /// to zero while the window refills (absent in older checkpoints).
    #[serde(default)]
    pub recent_episodes: std::collections::VecDeque<(f64, f64)>,
}

/// CPU time this process has used, all threads, user + system \[s\].
pub fn process_cpu_seconds() -> f64 {
    // SAFETY: getrusage writes the struct it is given and nothing else.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) } != 0 {
        return 0.0;
    }
    let seconds = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    seconds(usage.ru_utime) + seconds(usage.ru_stime)
}

/// How many finished episodes the log's mean return and length cover.
pub const EPISODE_WINDOW: usize = 200;

/// The network a config describes, its variables in `vs`.
pub fn model(vs: &tch::nn::VarStore, config: &config::TrainConfig) -> net::ActorCritic {
    net::ActorCritic::new(vs, &acro_obs::Layout::standard(), config.network.init_std, config.network.std_clipping.then_some(1.0))
}

/// A run directory's config and its last checkpoint's network.
pub fn load_run(run: &std::path::Path) -> anyhow::Result<(config::TrainConfig, tch::nn::VarStore, net::ActorCritic)> {
    use anyhow::Context;
    let config = config::TrainConfig::from_file(&run.join("config.toml"))?;
    let mut vs = tch::nn::VarStore::new(tch::Device::Cpu);
    let ac = model(&vs, &config);
    let checkpoint = run.join("weights.ot");
    if checkpoint.exists() {
        vs.load(&checkpoint).with_context(|| format!("loading {}", checkpoint.display()))?;
    } else {
        // A shipped model directory holds the exported actor, not the
        // checkpoint: the evaluations only need the actor.
        net::load_actor_file(&vs, &run.join("policy.onnx")).with_context(|| format!("{} has no weights.ot, and its policy.onnx", run.display()))?;
    }
    Ok((config, vs, ac))
}

/// The actor of `vs` as an ONNX model with the policy node's metadata;
/// `masked`: the observation blocks it was trained with as zeros
/// (`env.mask`), which whoever runs it must zero too.
pub fn export_bytes(vs: &tch::nn::VarStore, masked: &[String]) -> anyhow::Result<Vec<u8>> {
    let weights = net::actor_weights(vs);
    let mut info = acro_model::ModelInfo::standard();
    info.layout = info.layout.with_masked(masked).map_err(|e| anyhow::anyhow!("env.mask: {e}"))?;
    Ok(acro_model::write_onnx(&weights, &info)?)
}
