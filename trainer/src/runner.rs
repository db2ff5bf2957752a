//! The on-policy runner, shaped like rsl_rl's `OnPolicyRunner`: a run
//! directory with its config and checkpoint, and one [`Runner::iteration`]
//! at a time: collect a rollout ([`collect`]), update (PPO computes the
//! returns), log, checkpoint. `acro-train train` drives it; `acro-train
//! bench` collects with the same [`collect`].

use crate::config::TrainConfig;
use crate::net::ActorCritic;
use crate::ppo::{Ppo, Rollout, Transition, UpdateStats};
use crate::{TrainState, log::TrainLog};
use acro_terrain::lanes::Category;
use acro_training::VecEnv;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{Device, Kind, Tensor, nn};

/// Where the time of one collection went, per policy step of all agents \[s\].
#[derive(Debug, Default)]
pub struct CollectTimes {
    pub inference: Vec<f64>,
    pub env_step: Vec<f64>,
    /// The step's answer into tensors and the rollout (rsl_rl's storage).
    pub storage: Vec<f64>,
    /// The env steps' thread time by part, summed over steps and threads.
    pub env_parts: acro_training::StepTimes,
    /// The process's CPU time (all threads) in inference, env steps and storage, summed.
    pub cpu: [f64; 3],
}

/// One rollout of `steps` policy steps of every agent from `obs` (left at the
/// observation after the last step), and the episodes that ended in it as
/// (return, length in s). Each step goes into the rollout through
/// [`Ppo::process_env_step`], which bootstraps time-outs.
pub fn collect(env: &mut VecEnv, ac: &ActorCritic, ppo: &Ppo, obs: &mut Tensor, steps: usize, mut times: Option<&mut CollectTimes>) -> Result<(Rollout, Vec<(f64, f64)>)> {
    let device = obs.device();
    let agents = env.agents() as i64;
    let on = |t: Tensor| t.to_device(device);
    let flags = |v: &[bool]| on(Tensor::from_slice(&v.iter().map(|b| *b as u8 as f32).collect::<Vec<_>>()));
    let mut rollout = Rollout::new();
    let mut episodes = Vec::new();
    let timed = times.is_some();
    let cpu = || if timed { crate::process_cpu_seconds() } else { 0.0 };
    for _ in 0..steps {
        let started = Instant::now();
        let cpu_started = cpu();
        let (action, log_prob, value, mean) = ac.act(obs);
        let flat: Vec<f32> = Vec::try_from(&action.to_kind(Kind::Float).view([-1]).to_device(Device::Cpu))?;
        let inferred = Instant::now();
        let cpu_inferred = cpu();
        let step = env.step(&flat);
        let stepped = Instant::now();
        let cpu_stepped = cpu();
        if let Some(times) = times.as_deref_mut() {
            times.inference.push((inferred - started).as_secs_f64());
            times.env_step.push((stepped - inferred).as_secs_f64());
            times.env_parts += step.times;
            times.cpu[0] += cpu_inferred - cpu_started;
            times.cpu[1] += cpu_stepped - cpu_inferred;
        }
        let next = on(Tensor::from_slice(&step.observations).view([agents, -1]));
        let transition = Transition {
            observation: std::mem::replace(obs, next),
            action,
            log_prob,
            value,
            mean,
            reward: on(Tensor::from_slice(&step.rewards)),
            done: flags(&step.dones),
            timeout: flags(&step.timeouts),
        };
        ppo.process_env_step(&mut rollout, transition);
        episodes.extend(step.episodes.iter().map(|e| (e.episode_return, e.length)));
        let cpu_stored = cpu();
        if let Some(times) = times.as_deref_mut() {
            times.storage.push(stepped.elapsed().as_secs_f64());
            times.cpu[2] += cpu_stored - cpu_stepped;
        }
    }
    Ok((rollout, episodes))
}

/// A training run: its directory, environments, network, PPO and log.
pub struct Runner {
    pub run: PathBuf,
    pub config: TrainConfig,
    pub env: VecEnv,
    pub vs: nn::VarStore,
    pub ac: ActorCritic,
    pub ppo: Ppo,
    pub state: TrainState,
    log: TrainLog,
    obs: Tensor,
    /// Collection times, kept when set (`acro-train profile`; the update's are `ppo.times`).
    pub collect_times: Option<CollectTimes>,
}

impl Runner {
    /// A run from `config` in a fresh directory, or (`resume`) the run in
    /// `run` from its checkpoint and its own config.
    pub fn open(config: TrainConfig, run: &Path, resume: bool) -> Result<Runner> {
        let mut env = VecEnv::new(config.env.clone()).map_err(|e| anyhow::anyhow!(e))?;
        let device = config.run.device.resolve()?;
        tracing::info!("networks and PPO update on {device:?} (run.device = {:?}); environments on the CPU", config.run.device);
        let mut vs = nn::VarStore::new(device);
        let ac = crate::model(&vs, &config);
        let mut state =
            TrainState { iteration: 0, total_steps: 0, learning_rate: config.ppo.learning_rate, elapsed_s: 0.0, levels: Vec::new(), categories: Vec::new(), recent_episodes: Default::default() };
        if resume {
            vs.load(run.join("weights.ot")).context("loading the checkpoint's weights")?;
            ac.project_std();
            state = serde_json::from_str(&std::fs::read_to_string(run.join("state.json"))?)?;
            let categories = state.categories.iter().map(|c| Category::parse(c).with_context(|| format!("state.json: unknown category '{c}'"))).collect::<Result<Vec<_>>>()?;
            env.set_levels(&state.levels, (!categories.is_empty()).then_some(categories.as_slice())).map_err(|e| anyhow::anyhow!(e))?;
            tracing::info!("resumed {} at iteration {} ({} steps)", run.display(), state.iteration, state.total_steps);
        } else if let Some(path) = &config.run.init_actor {
            crate::net::load_actor_file(&vs, path).context("run.init_actor")?;
            tracing::info!("actor initialised from {}", path.display());
        }
        let ppo = Ppo::new(&vs, config.ppo.clone(), state.learning_rate, config.env.clip_actions)?;
        let log = TrainLog::open(run, resume, state.iteration)?;
        let obs = Tensor::from_slice(&env.observe()).view([env.agents() as i64, -1]).to_device(device);
        Ok(Runner { run: run.to_path_buf(), config, env, vs, ac, ppo, state, log, obs, collect_times: None })
    }

    /// One iteration: collect, update, log; a checkpoint every
    /// `run.checkpoint_every` iterations and at `stop_at`. Returns the update's
    /// statistics and the log row's one-line summary.
    pub fn iteration(&mut self, stop_at: usize) -> Result<(UpdateStats, String)> {
        let started = Instant::now();
        let config = &self.config;
        self.env.set_pretraining(self.state.iteration < config.run.pretrain_iterations);
        let (rollout, episodes) = collect(&mut self.env, &self.ac, &self.ppo, &mut self.obs, config.ppo.steps_per_env, self.collect_times.as_mut())?;
        for episode in episodes {
            self.state.recent_episodes.push_back(episode);
            if self.state.recent_episodes.len() > crate::EPISODE_WINDOW {
                self.state.recent_episodes.pop_front();
            }
        }
        let collected = started.elapsed().as_secs_f64();
        let last_value = tch::no_grad(|| self.ac.value(&self.obs));
        let update_started = Instant::now();
        let stats = self.ppo.update(&self.ac, &rollout, &last_value, self.state.iteration < config.run.critic_warmup_iterations);
        let updated = update_started.elapsed().as_secs_f64();
        self.state.iteration += 1;
        let steps = (self.env.agents() * config.ppo.steps_per_env) as u64;
        self.state.total_steps += steps;
        self.state.learning_rate = self.ppo.learning_rate;
        self.state.elapsed_s += started.elapsed().as_secs_f64();
        let row =
            crate::log::Row::new(&self.state, &self.env, &stats, steps as f64 / collected, steps as f64 * config.ppo.epochs as f64 / updated, self.ac.sigma().mean(Kind::Float).double_value(&[]));
        self.log.append(&row)?;
        if self.state.iteration.is_multiple_of(config.run.checkpoint_every) || self.state.iteration == stop_at {
            self.checkpoint()?;
        }
        Ok((stats, row.summary()))
    }

    /// Weights, state and the exported actor, each replaced atomically; and the curves.
    pub fn checkpoint(&mut self) -> Result<()> {
        self.state.levels = self.env.levels();
        self.state.categories = self.env.categories().iter().map(|c| c.name().to_string()).collect();
        let tmp = self.run.join("weights.ot.tmp");
        self.vs.save(&tmp)?;
        std::fs::rename(&tmp, self.run.join("weights.ot"))?;
        write_atomic(&self.run.join("state.json"), serde_json::to_string_pretty(&self.state)?.as_bytes())?;
        write_atomic(&self.run.join("policy.onnx"), &crate::export_bytes(&self.vs, &self.config.env.mask)?)?;
        self.log.plot(&self.run)
    }
}

/// Writes `bytes` to `path` atomically (a stop at any moment leaves the old file or the new one).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot replace {}", path.display()))?;
    Ok(())
}
