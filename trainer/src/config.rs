//! The trainer's TOML config: the environments, PPO, the network and the
//! run. Unknown keys are errors. A config may start from another with
//! `extends = "other.toml"` (relative to its own folder) and change a few
//! keys: each row of the paper's ablation tables is one file of
//! configs/paper/ that extends its base model.

use acro_training::EnvConfig;
use serde::Deserialize;
use std::path::{Path, PathBuf};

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
    /// fp32, or bf16 autocast for the update's forward and backward passes.
    pub precision: crate::autocast::Precision,
    /// Weight of a penalty on the actor's mean beyond the action clip,
    /// Σ relu(|μ| − clip)² per sample (rl_games' bounds loss). Past the clip
    /// the sampled noise is clipped away, so the environment sees the same
    /// action whatever the sample and that joint learns nothing; the penalty
    /// pulls the mean back to where exploration acts. 0: off. It does not
    /// change what an action means, so the exported model is unchanged.
    pub action_bound_coef: f64,
    /// Measure the adaptive learning rate's KL between the means clamped to
    /// the action clip, as the environment sees the policy. A mean pulled
    /// from 5 to 4 past a clip of 1.2 changes no action, but the plain KL
    /// reads it as a large step and cuts the rate for the whole network.
    pub kl_clipped_means: bool,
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
    /// Where the networks and the PPO update run: "auto" (a CUDA GPU where
    /// libtorch sees one, else the CPU), "cpu" or "cuda". The environments
    /// always step on the CPU.
    pub device: TrainDevice,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TrainDevice {
    #[default]
    Auto,
    Cpu,
    Cuda,
}

impl TrainDevice {
    pub fn resolve(self) -> anyhow::Result<tch::Device> {
        match self {
            TrainDevice::Auto => Ok(tch::Device::cuda_if_available()),
            TrainDevice::Cpu => Ok(tch::Device::Cpu),
            TrainDevice::Cuda if tch::Cuda::is_available() => Ok(tch::Device::Cuda(0)),
            TrainDevice::Cuda => anyhow::bail!("run.device = \"cuda\", but libtorch sees no CUDA device"),
        }
    }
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
            precision: crate::autocast::Precision::Fp32,
            action_bound_coef: 0.0,
            kl_clipped_means: false,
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
        RunConfig { iterations: 1000, pretrain_iterations: 0, checkpoint_every: 10, threads: 0, seed: 1, init_actor: None, critic_warmup_iterations: 0, device: TrainDevice::Auto }
    }
}

impl TrainConfig {
    pub fn from_file(path: &Path) -> anyhow::Result<TrainConfig> {
        let config = parse(resolve(path)?).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        config.validate().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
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
        if !(p.action_bound_coef >= 0.0 && p.action_bound_coef.is_finite()) {
            anyhow::bail!("ppo.action_bound_coef: {} must be 0 or positive", p.action_bound_coef);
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

/// How deep `extends` may chain (a guard against runaway chains; cycles
/// are refused by name before this).
const MAX_EXTENDS_DEPTH: usize = 16;

/// The config at `path` with its `extends` chain merged in, the file's own
/// keys over its base's (tables key by key, anything else replaced), as
/// one TOML table without `extends`. Each file is checked on its own for
/// unknown keys, so the error names the file that has the typo.
pub fn resolve(path: &Path) -> anyhow::Result<toml::Table> {
    resolve_chain(path, &mut Vec::new())
}

fn resolve_chain(path: &Path, chain: &mut Vec<PathBuf>) -> anyhow::Result<toml::Table> {
    let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
    let mut table: toml::Table = text.parse().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let base = match table.remove("extends") {
        None => None,
        Some(toml::Value::String(base)) => Some(path.parent().unwrap_or(Path::new(".")).join(base)),
        Some(other) => anyhow::bail!("{}: extends must be a file name (a string), not {}", path.display(), other.type_str()),
    };
    parse(table.clone()).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let Some(base) = base else { return Ok(table) };
    // Compare canonical paths, so that "./a.toml" and "a.toml" are one file.
    let me = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
    chain.push(me);
    let base_id = base.canonicalize().unwrap_or_else(|_| base.clone());
    if chain.contains(&base_id) {
        let names: Vec<String> = chain.iter().map(|p| p.display().to_string()).collect();
        anyhow::bail!("{}: extends {} again (the chain: {})", path.display(), base.display(), names.join(" -> "));
    }
    if chain.len() > MAX_EXTENDS_DEPTH {
        anyhow::bail!("{}: more than {MAX_EXTENDS_DEPTH} configs deep in extends", path.display());
    }
    let mut merged = resolve_chain(&base, chain).map_err(|e| anyhow::anyhow!("{e} (extended by {})", path.display()))?;
    chain.pop();
    merge(&mut merged, table);
    Ok(merged)
}

fn parse(table: toml::Table) -> Result<TrainConfig, toml::de::Error> {
    toml::Value::Table(table).try_into()
}

/// `over`'s keys onto `base`: tables merge key by key, other values replace.
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

#[cfg(test)]
mod device_tests {
    use super::*;

    #[test]
    fn the_device_is_an_enum_and_auto_falls_back_to_the_cpu() {
        let config: TrainConfig = toml::from_str("[run]\ndevice = \"cpu\"").unwrap();
        assert_eq!(config.run.device.resolve().unwrap(), tch::Device::Cpu);
        let err = toml::from_str::<TrainConfig>("[run]\ndevice = \"gpu\"").unwrap_err().to_string();
        assert!(err.contains("gpu") && err.contains("cuda"), "{err}");
        let auto = TrainDevice::Auto.resolve().unwrap();
        assert_eq!(auto == tch::Device::Cpu, !tch::Cuda::is_available());
        assert_eq!(TrainDevice::Cuda.resolve().is_ok(), tch::Cuda::is_available());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn paper() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper")
    }

    /// Every leaf of a table as "a.b.c" -> value.
    fn leaves(table: &toml::Table, prefix: &str, out: &mut BTreeMap<String, toml::Value>) {
        for (key, value) in table {
            let path = if prefix.is_empty() { key.clone() } else { format!("{prefix}.{key}") };
            match value {
                toml::Value::Table(t) => leaves(t, &path, out),
                v => {
                    out.insert(path, v.clone());
                }
            }
        }
    }

    fn flat(path: &Path) -> BTreeMap<String, toml::Value> {
        let mut out = BTreeMap::new();
        leaves(&resolve(path).unwrap(), "", &mut out);
        out
    }

    #[test]
    fn each_row_of_the_papers_ablation_tables_is_its_base_with_one_thing_changed() {
        let base = TrainConfig::from_file(&paper().join("base.toml")).unwrap();
        assert_eq!((base.env.agents, base.run.iterations, base.run.pretrain_iterations, base.network.std_clipping), (1024, 5000, 1000, true));
        let base_leaves = flat(&paper().join("base.toml"));
        let rewards = base.env.rewards.weights();
        let mut rows: Vec<(String, String, toml::Value)> = Vec::new();
        for block in ["base_lin_vel", "base_ang_vel", "roll_pitch", "joint_pos", "joint_vel", "previous_action", "foot_contacts", "history"] {
            rows.push((format!("mask_{block}"), "env.mask".into(), toml::Value::Array(vec![block.into()])));
        }
        for term in ["base_angular_velocity", "joint_acceleration", "collision", "action_rate", "torque_variation", "torques", "dof_error", "stumbling", "trotting", "all_feet_in_air", "feet_air_time"]
        {
            let weight = rewards.iter().find(|(name, _)| *name == term).unwrap_or_else(|| panic!("no reward term {term}")).1;
            assert_ne!(weight, 0.0, "the base model uses {term}, or dropping it ablates nothing");
            rows.push((format!("no_{term}"), format!("env.rewards.{term}"), toml::Value::Float(0.0)));
        }
        rows.push(("no_std_clipping".into(), "network.std_clipping".into(), false.into()));
        rows.push(("no_pretraining".into(), "run.pretrain_iterations".into(), 0.into()));
        rows.push(("batch_512".into(), "env.agents".into(), 512.into()));
        rows.push(("base_20k".into(), "run.iterations".into(), 20000.into()));
        assert_eq!(rows.len(), 8 + 11 + 3 + 1, "Tables 3, 2 and 4 and Table 1's 20k model");

        for (name, key, value) in &rows {
            let path = paper().join(format!("{name}.toml"));
            TrainConfig::from_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
            let mut row = flat(&path);
            assert_eq!(row.get(key), Some(value), "{name}: {key}");
            row.remove(key);
            let mut others = base_leaves.clone();
            others.remove(key);
            assert_eq!(row, others, "{name} changes only {key}");
        }
        let mut files: Vec<String> = std::fs::read_dir(paper()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        files.sort();
        let mut expected: Vec<String> = rows.iter().map(|(name, _, _)| format!("{name}.toml")).chain(["base.toml".to_string()]).collect();
        expected.sort();
        assert_eq!(files, expected, "every file of configs/paper is a row checked here");
    }

    #[test]
    fn every_shipped_config_loads() {
        let mut dirs = vec![Path::new(env!("CARGO_MANIFEST_DIR")).join("configs"), Path::new(env!("CARGO_MANIFEST_DIR")).join("../policy_models")];
        let mut checked = 0;
        while let Some(dir) = dirs.pop() {
            for entry in std::fs::read_dir(&dir).unwrap() {
                let path = entry.unwrap().path();
                if path.is_dir() {
                    dirs.push(path);
                } else if path.extension().is_some_and(|e| e == "toml") {
                    TrainConfig::from_file(&path).unwrap_or_else(|e| panic!("{e:#}"));
                    checked += 1;
                }
            }
        }
        assert!(checked >= 27, "{checked} configs");
    }

    #[test]
    fn extends_merges_key_by_key_and_refuses_cycles_and_missing_files_by_name() {
        let dir = std::env::temp_dir().join(format!("acro_config_extends_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        std::fs::write(dir.join("a.toml"), "[env]\nagents = 16\nworlds = 2\n[env.rewards]\ntorques = -2.0\n").unwrap();
        std::fs::write(dir.join("sub/b.toml"), "extends = \"../a.toml\"\n[env]\nagents = 32\n[run]\nseed = 9\n").unwrap();
        let b = TrainConfig::from_file(&dir.join("sub/b.toml")).unwrap();
        assert_eq!((b.env.agents, b.env.worlds, b.env.rewards.torques, b.run.seed), (32, 2, -2.0, 9));

        std::fs::write(dir.join("c.toml"), "extends = \"d.toml\"\n").unwrap();
        std::fs::write(dir.join("d.toml"), "extends = \"./c.toml\"\n").unwrap();
        let err = TrainConfig::from_file(&dir.join("c.toml")).unwrap_err().to_string();
        assert!(err.contains("again") && err.contains("c.toml"), "{err}");

        std::fs::write(dir.join("e.toml"), "extends = \"nowhere.toml\"\n").unwrap();
        let err = TrainConfig::from_file(&dir.join("e.toml")).unwrap_err().to_string();
        assert!(err.contains("nowhere.toml") && err.contains("extended by"), "{err}");

        std::fs::write(dir.join("f.toml"), "extends = 3\n").unwrap();
        let err = TrainConfig::from_file(&dir.join("f.toml")).unwrap_err().to_string();
        assert!(err.contains("extends must be a file name"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
