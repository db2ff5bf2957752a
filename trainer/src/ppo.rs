//! PPO as rsl_rl does it for legged_gym: rollouts of `steps_per_env`
//! steps, GAE, clipped surrogate, clipped value loss, entropy bonus,
//! adaptive learning rate on the KL, gradient clipping.

use crate::autocast;
use crate::config::PpoConfig;
use crate::net::ActorCritic;
use tch::{Kind, Tensor, nn, nn::OptimizerConfig};

/// One iteration's samples, [steps, agents, ...].
pub struct Rollout {
    pub observations: Vec<Tensor>,
    pub actions: Vec<Tensor>,
    pub log_probs: Vec<Tensor>,
    pub values: Vec<Tensor>,
    pub means: Vec<Tensor>,
    pub rewards: Vec<Tensor>,
    pub dones: Vec<Tensor>,
}

impl Default for Rollout {
    fn default() -> Self {
        Rollout::new()
    }
}

impl Rollout {
    pub fn new() -> Rollout {
        Rollout { observations: Vec::new(), actions: Vec::new(), log_probs: Vec::new(), values: Vec::new(), means: Vec::new(), rewards: Vec::new(), dones: Vec::new() }
    }

    /// One step of every agent, appended (its reward as given: time-outs are
    /// bootstrapped by [`Ppo::process_env_step`], which calls this).
    pub fn push(&mut self, t: Transition) {
        self.observations.push(t.observation);
        self.actions.push(t.action);
        self.log_probs.push(t.log_prob);
        self.values.push(t.value);
        self.means.push(t.mean);
        self.rewards.push(t.reward);
        self.dones.push(t.done);
    }

    /// Policy steps held.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }
}

/// One policy step of every agent, [agents, ...] each: what the actor saw
/// and did, the critic's value, and what the environment answered (`done`:
/// the episode ended; `timeout`: it ended by running out of time).
pub struct Transition {
    pub observation: Tensor,
    pub action: Tensor,
    pub log_prob: Tensor,
    pub value: Tensor,
    pub mean: Tensor,
    pub reward: Tensor,
    pub done: Tensor,
    pub timeout: Tensor,
}

#[derive(Debug, Clone, Default)]
pub struct UpdateStats {
    pub value_loss: f64,
    pub surrogate_loss: f64,
    pub entropy: f64,
    pub kl: f64,
    pub learning_rate: f64,
    /// The action-bound penalty (before its weight), mean over minibatches.
    pub bound_loss: f64,
    /// Share of the rollout's mean action values beyond the action clip.
    pub beyond_clip: f64,
}

pub struct Ppo {
    pub config: PpoConfig,
    pub optimizer: nn::Optimizer,
    pub learning_rate: f64,
    /// The environment's action clip (`env.clip_actions`), for the bound penalty.
    pub action_clip: f64,
    /// Where each update's time goes, summed, when set (`acro-train profile`).
    pub times: Option<UpdateTimes>,
}

/// Wall time of the updates by part \[s\], summed (libtorch runs each op
/// to its end on the CPU, so a clock between ops splits it exactly).
#[derive(Debug, Clone, Default)]
pub struct UpdateTimes {
    /// GAE, the rollout flattened into one batch, advantage normalisation.
    pub prepare: f64,
    /// Minibatch gathers (index_select of observations and the rest).
    pub gather: f64,
    /// Actor and critic forward (under autocast) and the log-probabilities.
    pub forward: f64,
    /// The KL estimate and the learning-rate adaptation.
    pub kl: f64,
    /// Surrogate, value, entropy and bound losses.
    pub losses: f64,
    pub backward: f64,
    /// zero_grad, gradient-norm clipping, Adam's step, the std projection.
    pub optimizer: f64,
    /// The losses read back as numbers for the log.
    pub statistics: f64,
    /// The process's CPU time over the updates (all threads).
    pub cpu: f64,
}

impl UpdateTimes {
    pub fn total(&self) -> f64 {
        self.prepare + self.gather + self.forward + self.kl + self.losses + self.backward + self.optimizer + self.statistics
    }
}

impl Ppo {
    pub fn new(vs: &nn::VarStore, config: PpoConfig, learning_rate: f64, action_clip: f64) -> anyhow::Result<Ppo> {
        let optimizer = nn::Adam::default().build(vs, learning_rate)?;
        Ok(Ppo { config, optimizer, learning_rate, action_clip, times: None })
    }

    /// rsl_rl's `process_env_step`: a time-out is no failure, so its reward
    /// is bootstrapped with the value (+ γ·V(s) where the episode timed out),
    /// then the step goes into the rollout.
    pub fn process_env_step(&self, rollout: &mut Rollout, mut t: Transition) {
        t.reward += &t.value * &t.timeout * self.config.gamma;
        rollout.push(t);
    }

    /// Σ over actions of relu(|μ| − clip)², mean over samples.
    pub fn bound_loss(&self, mean: &Tensor) -> Tensor {
        (mean.abs() - self.action_clip).relu().pow_tensor_scalar(2).sum_dim_intlist(-1, false, Kind::Float).mean(Kind::Float)
    }

    /// Generalised advantage estimates and returns, [steps, agents].
    pub fn advantages(&self, rollout: &Rollout, last_value: &Tensor) -> (Tensor, Tensor) {
        let (gamma, lambda) = (self.config.gamma, self.config.lambda);
        let steps = rollout.rewards.len();
        let mut advantage = last_value.zeros_like();
        let mut advantages: Vec<Tensor> = (0..steps).map(|_| last_value.zeros_like()).collect();
        for t in (0..steps).rev() {
            let next_value = if t + 1 < steps { rollout.values[t + 1].shallow_clone() } else { last_value.shallow_clone() };
            let not_done = 1.0 - &rollout.dones[t];
            let delta = &rollout.rewards[t] + &next_value * gamma * &not_done - &rollout.values[t];
            advantage = delta + advantage * gamma * lambda * &not_done;
            advantages[t] = advantage.shallow_clone();
        }
        let advantages = Tensor::stack(&advantages, 0);
        let returns = &advantages + Tensor::stack(&rollout.values, 0);
        (advantages, returns)
    }

    /// One PPO update on `rollout`. With `critic_only` the loss is the value
    /// loss alone and the learning rate is not adapted (critic warm-up).
    pub fn update(&mut self, model: &ActorCritic, rollout: &Rollout, last_value: &Tensor, critic_only: bool) -> UpdateStats {
        let mut times = self.times.take();
        let cpu_started = crate::process_cpu_seconds();
        let mut laps = acro_training::LapClock::start();
        let (advantages, returns) = tch::no_grad(|| self.advantages(rollout, last_value));
        let flat = |v: &[Tensor]| Tensor::cat(v, 0);
        let observations = flat(&rollout.observations);
        let actions = flat(&rollout.actions);
        let old_log_probs = flat(&rollout.log_probs);
        let old_values = flat(&rollout.values);
        let old_means = flat(&rollout.means);
        let old_sigma = model.sigma().detach();
        let beyond_clip = old_means.abs().gt(self.action_clip).to_kind(Kind::Float).mean(Kind::Float).double_value(&[]);
        let precision = self.config.precision;
        let advantages = advantages.view([-1]);
        let advantages = (&advantages - advantages.mean(Kind::Float)) / (advantages.std(true) + 1e-8);
        let returns = returns.view([-1]);
        let n = observations.size()[0];
        let batch = n / self.config.minibatches as i64;
        let mut stats = UpdateStats::default();
        let mut updates = 0.0;
        for _ in 0..self.config.epochs {
            let order = Tensor::randperm(n, (Kind::Int64, observations.device()));
            for b in 0..self.config.minibatches as i64 {
                laps.lap(times.as_mut().map(|t| &mut t.prepare));
                let index = order.narrow(0, b * batch, batch);
                let obs = observations.index_select(0, &index);
                let minibatch_actions = actions.index_select(0, &index);
                laps.lap(times.as_mut().map(|t| &mut t.gather));
                // Only the networks run under autocast; everything after is fp32.
                let (mean, value) = autocast::run(precision, || (model.actor.forward(&obs), model.value(&obs)));
                let (mean, value) = (mean.to_kind(Kind::Float), value.to_kind(Kind::Float));
                let (log_prob, entropy) = model.log_prob_entropy(&mean, &minibatch_actions);
                laps.lap(times.as_mut().map(|t| &mut t.forward));
                // KL between the rollout's policy and the current one (adaptive rate).
                if self.config.desired_kl > 0.0 && !critic_only {
                    let kl = tch::no_grad(|| {
                        let sigma = model.sigma();
                        let old_mean = old_means.index_select(0, &index);
                        let (old_mean, mean) = if self.config.kl_clipped_means {
                            (old_mean.clamp(-self.action_clip, self.action_clip), mean.clamp(-self.action_clip, self.action_clip))
                        } else {
                            (old_mean, mean.shallow_clone())
                        };
                        ((&sigma / &old_sigma + 1e-5).log() + (old_sigma.pow_tensor_scalar(2) + (&old_mean - &mean).pow_tensor_scalar(2)) / (sigma.pow_tensor_scalar(2) * 2.0) - 0.5)
                            .sum_dim_intlist(-1, false, Kind::Float)
                            .mean(Kind::Float)
                            .double_value(&[])
                    });
                    if kl > 2.0 * self.config.desired_kl {
                        self.learning_rate = (self.learning_rate / 1.5).max(1e-5);
                    } else if kl < self.config.desired_kl / 2.0 && kl > 0.0 {
                        self.learning_rate = (self.learning_rate * 1.5).min(1e-2);
                    }
                    self.optimizer.set_lr(self.learning_rate);
                    stats.kl += kl;
                }
                laps.lap(times.as_mut().map(|t| &mut t.kl));
                let adv = advantages.index_select(0, &index);
                let ratio = (&log_prob - old_log_probs.index_select(0, &index)).exp();
                let surrogate = -(&adv * &ratio).min_other(&(&adv * ratio.clamp(1.0 - self.config.clip, 1.0 + self.config.clip))).mean(Kind::Float);
                let old_value = old_values.index_select(0, &index);
                let ret = returns.index_select(0, &index);
                let clipped_value = &old_value + (&value - &old_value).clamp(-self.config.clip, self.config.clip);
                let value_loss = (&value - &ret).pow_tensor_scalar(2).max_other(&(&clipped_value - &ret).pow_tensor_scalar(2)).mean(Kind::Float);
                let entropy_mean = entropy.mean(Kind::Float);
                let bound_loss = self.bound_loss(&mean);
                let loss = if critic_only {
                    &value_loss * self.config.value_loss_coef
                } else {
                    &surrogate + &value_loss * self.config.value_loss_coef - &entropy_mean * self.config.entropy_coef + &bound_loss * self.config.action_bound_coef
                };
                self.optimizer.zero_grad();
                laps.lap(times.as_mut().map(|t| &mut t.losses));
                loss.backward();
                laps.lap(times.as_mut().map(|t| &mut t.backward));
                self.optimizer.clip_grad_norm(self.config.max_grad_norm);
                self.optimizer.step();
                model.project_std();
                laps.lap(times.as_mut().map(|t| &mut t.optimizer));
                stats.value_loss += value_loss.double_value(&[]);
                stats.surrogate_loss += surrogate.double_value(&[]);
                stats.entropy += entropy_mean.double_value(&[]);
                stats.bound_loss += bound_loss.double_value(&[]);
                laps.lap(times.as_mut().map(|t| &mut t.statistics));
                updates += 1.0;
            }
        }
        if let Some(t) = times.as_mut() {
            t.cpu += crate::process_cpu_seconds() - cpu_started;
        }
        self.times = times;
        stats.value_loss /= updates;
        stats.surrogate_loss /= updates;
        stats.entropy /= updates;
        stats.kl /= updates;
        stats.bound_loss /= updates;
        stats.beyond_clip = beyond_clip;
        stats.learning_rate = self.learning_rate;
        stats
    }
}
