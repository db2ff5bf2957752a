//! acro-train: PPO on the paper's curriculum (SPEC section 6), on the
//! physics core and the shared observation builder, exporting the actor to
//! ONNX through the shared writer with the policy node's metadata.
//!
//!   acro-train train --config trainer/configs/cpu_small.toml --run runs/cpu_small
//!   acro-train train --run runs/cpu_small --resume          (continues where it stopped)
//!   acro-train export --run runs/cpu_small -o policy_models/cpu_small.onnx
//!   acro-train skills --run runs/cpu_small                 (success per category and level)
//!   acro-train speeds --run runs/cpu_small                 (speed tracking on flat ground)
//!   acro-train compare-skills --run runs/a --run runs/b -o results/skills   (runs side by side)
//!   acro-train config trainer/configs/paper/no_torques.toml   (what a config resolves to)
//!   acro-train progress --run runs/paper_cpu              (the course learning curve, scripts/campaign)
//!   acro-train bench

use acro_train::{TrainState, config, ppo};
use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use config::TrainConfig;
use ppo::{Ppo, Rollout};
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{Device, Kind, Tensor, nn};

#[derive(Parser)]
#[command(name = "acro-train", about = "PPO trainer for the Acrobotics generalist parkour policy")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train (or continue with --resume) in a run directory.
    Train {
        #[arg(long)]
        config: Option<PathBuf>,
        #[arg(long)]
        run: PathBuf,
        /// Continue from the run's last checkpoint (its config.toml is used).
        #[arg(long)]
        resume: bool,
        /// Stop after this many iterations in this invocation (the run's total is in the config).
        #[arg(long)]
        max_iterations: Option<usize>,
    },
    /// Check a config and print it with what it extends merged in (keys not shown take their defaults).
    Config { config: PathBuf },
    /// Write the run's actor as ONNX (with the policy node's metadata).
    Export {
        #[arg(long)]
        run: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Speed tracking on flat ground: measured forward speed per commanded speed (table, CSV, PNG).
    Speeds {
        #[arg(long)]
        run: PathBuf,
        /// Commanded speeds [m/s].
        #[arg(long, num_args = 1.., default_values_t = [0.4, 0.5, 0.6, 0.7, 0.8])]
        commands: Vec<f64>,
        /// Episodes per command.
        #[arg(long, default_value_t = 8)]
        episodes: usize,
        /// Draw the actions as training does (mean + std·N(0, 1); needs the checkpoint) instead of the mean.
        #[arg(long)]
        sampled: bool,
        /// Physics engine: rapier (the trainer's) or mujoco (sim-to-sim); files get a `_mujoco` suffix.
        #[arg(long, default_value = "rapier")]
        engine: acro_physics::Engine,
    },
    /// The skills evaluation: success rate per terrain category against level (table, CSV, PNG).
    Skills {
        #[arg(long)]
        run: PathBuf,
        /// Episodes per (category, level).
        #[arg(long, default_value_t = 2)]
        episodes: usize,
        /// Every this many levels (1: all 20).
        #[arg(long, default_value_t = 2)]
        level_step: u32,
        /// Commanded speed [m/s].
        #[arg(long, default_value_t = 0.6)]
        speed: f64,
        /// Physics engine: rapier (the trainer's) or mujoco (sim-to-sim); files get a `_mujoco` suffix.
        #[arg(long, default_value = "rapier")]
        engine: acro_physics::Engine,
    },
    /// Several runs' skills side by side (from each run's skills.csv): table, CSV, PNG.
    CompareSkills {
        /// Two or more run directories that `skills` has evaluated.
        #[arg(long = "run", required = true, num_args = 1..)]
        runs: Vec<PathBuf>,
        /// Where the comparison goes.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// The course learning curve: every evaluated snapshot in <run>/progress/ with its log row (progress.csv, progress.png).
    Progress {
        #[arg(long)]
        run: PathBuf,
    },
    /// Environment throughput (with batched inference) and update throughput.
    Bench {
        #[arg(long, default_value_t = 256)]
        agents: usize,
        /// Rounds: each collects one rollout and runs every update variant once, alternating.
        #[arg(long, default_value_t = 3)]
        rounds: usize,
        /// Add the bf16 rows even on a CPU without native bf16.
        #[arg(long)]
        bf16: bool,
    },
}

fn threads(config: &TrainConfig) {
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    tch::set_num_threads(if config.run.threads == 0 { cores as i32 } else { config.run.threads as i32 });
}

/// Writes `bytes` to `path` atomically (a stop at any moment leaves the old file or the new one).
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot replace {}", path.display()))?;
    Ok(())
}

/// The run keeps its config: the file itself (with its comments), or,
/// where it extends another, the merged keys, so that `--resume` needs
/// nothing outside the run.
fn save_config(path: &Path, saved: &Path) -> Result<()> {
    let text = std::fs::read_to_string(path)?;
    if !text.parse::<toml::Table>()?.contains_key("extends") {
        return write_atomic(saved, text.as_bytes());
    }
    let resolved = toml::to_string(&acro_train::config::resolve(path)?)?;
    write_atomic(saved, format!("# {} with what it extends merged in (acro-train config {0})\n\n{resolved}", path.display()).as_bytes())
}

fn save_checkpoint(run: &Path, vs: &nn::VarStore, state: &TrainState, config: &TrainConfig) -> Result<()> {
    let tmp = run.join("weights.ot.tmp");
    vs.save(&tmp)?;
    std::fs::rename(&tmp, run.join("weights.ot"))?;
    write_atomic(&run.join("state.json"), serde_json::to_string_pretty(state)?.as_bytes())?;
    export(vs, config, &run.join("policy.onnx"))
}

fn export(vs: &nn::VarStore, config: &TrainConfig, path: &Path) -> Result<()> {
    write_atomic(path, &acro_train::export_bytes(vs, &config.env.mask)?)
}

fn train(config_path: Option<PathBuf>, run: PathBuf, resume: bool, max_iterations: Option<usize>) -> Result<()> {
    std::fs::create_dir_all(&run).with_context(|| format!("cannot create {}", run.display()))?;
    let saved_config = run.join("config.toml");
    let config = match (&config_path, resume) {
        (_, true) => TrainConfig::from_file(&saved_config).with_context(|| format!("--resume needs {}", saved_config.display()))?,
        (Some(path), false) => {
            let config = TrainConfig::from_file(path)?;
            save_config(path, &saved_config)?;
            config
        }
        (None, false) => anyhow::bail!("name a --config, or --resume a run"),
    };
    threads(&config);
    tch::manual_seed(config.run.seed as i64);
    tracing::info!("PPO update precision: {:?} (ppo.precision = {:?}; native bf16 on this CPU: {})", config.ppo.precision.resolve(), config.ppo.precision, acro_train::autocast::cpu_has_native_bf16());
    let mut env = acro_training::VecEnv::new(config.env.clone()).map_err(|e| anyhow::anyhow!(e))?;
    let device = config.run.device.resolve()?;
    tracing::info!("networks and PPO update on {device:?} (run.device = {:?}); environments on the CPU", config.run.device);
    let mut vs = nn::VarStore::new(device);
    let ac = acro_train::model(&vs, &config);
    let mut state = TrainState { iteration: 0, total_steps: 0, learning_rate: config.ppo.learning_rate, elapsed_s: 0.0, levels: Vec::new(), recent_episodes: Default::default() };
    if resume {
        vs.load(run.join("weights.ot")).context("loading the checkpoint's weights")?;
        ac.project_std();
        state = serde_json::from_str(&std::fs::read_to_string(run.join("state.json"))?)?;
        env.set_levels(&state.levels);
        tracing::info!("resumed {} at iteration {} ({} steps)", run.display(), state.iteration, state.total_steps);
    } else if let Some(path) = &config.run.init_actor {
        acro_train::net::load_actor_file(&vs, path).context("run.init_actor")?;
        tracing::info!("actor initialised from {}", path.display());
    }
    let mut ppo = Ppo::new(&vs, config.ppo.clone(), state.learning_rate, config.env.clip_actions)?;
    let mut log = acro_train::log::TrainLog::open(&run, resume, state.iteration)?;
    let agents = env.agents();
    let total = config.run.iterations;
    let stop_at = max_iterations.map(|m| (state.iteration + m).min(total)).unwrap_or(total);
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(indicatif::ProgressStyle::with_template("{bar:30} it {pos}/{len} {msg} (eta {eta})").expect("template"));
    bar.set_position(state.iteration as u64);
    // Host data onto the networks' device (a no-op on the CPU).
    let on = |t: Tensor| t.to_device(device);
    let mut obs = on(Tensor::from_slice(&env.observe()).view([agents as i64, -1]));
    let interrupted = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    {
        // SIGINT / SIGTERM: finish the iteration, checkpoint, stop.
        let flag = interrupted.clone();
        ctrlc::set_handler(move || flag.store(true, std::sync::atomic::Ordering::SeqCst)).context("cannot install the signal handler")?;
    }
    while state.iteration < stop_at && !interrupted.load(std::sync::atomic::Ordering::SeqCst) {
        let started = Instant::now();
        env.set_pretraining(state.iteration < config.run.pretrain_iterations);
        let mut rollout = Rollout::new();
        for _ in 0..config.ppo.steps_per_env {
            let (actions, log_prob, value, mean) = ac.act(&obs);
            let flat: Vec<f32> = Vec::try_from(&actions.to_kind(Kind::Float).view([-1]).to_device(Device::Cpu))?;
            let step = env.step(&flat);
            let next = on(Tensor::from_slice(&step.observations).view([agents as i64, -1]));
            let mut rewards = on(Tensor::from_slice(&step.rewards));
            // Timeouts are not failures: bootstrap with the value (rsl_rl).
            let timeouts = on(Tensor::from_slice(&step.timeouts.iter().map(|t| *t as u8 as f32).collect::<Vec<_>>()));
            rewards += &value * &timeouts * config.ppo.gamma;
            let dones = on(Tensor::from_slice(&step.dones.iter().map(|d| *d as u8 as f32).collect::<Vec<_>>()));
            rollout.observations.push(obs);
            rollout.actions.push(actions);
            rollout.log_probs.push(log_prob);
            rollout.values.push(value);
            rollout.means.push(mean);
            rollout.rewards.push(rewards);
            rollout.dones.push(dones);
            for e in step.episodes {
                state.recent_episodes.push_back((e.episode_return, e.length));
                if state.recent_episodes.len() > acro_train::EPISODE_WINDOW {
                    state.recent_episodes.pop_front();
                }
            }
            obs = next;
        }
        let collected = started.elapsed().as_secs_f64();
        let last_value = tch::no_grad(|| ac.value(&obs));
        let update_started = Instant::now();
        let stats = ppo.update(&ac, &rollout, &last_value, state.iteration < config.run.critic_warmup_iterations);
        let updated = update_started.elapsed().as_secs_f64();
        state.iteration += 1;
        let steps = (agents * config.ppo.steps_per_env) as u64;
        state.total_steps += steps;
        state.learning_rate = ppo.learning_rate;
        state.elapsed_s += started.elapsed().as_secs_f64();
        let row = acro_train::log::Row::new(&state, &env, &stats, steps as f64 / collected, steps as f64 * config.ppo.epochs as f64 / updated, ac.sigma().mean(Kind::Float).double_value(&[]));
        bar.set_position(state.iteration as u64);
        bar.set_message(row.summary());
        log.append(&row)?;
        if state.iteration.is_multiple_of(config.run.checkpoint_every) || state.iteration == stop_at {
            state.levels = env.levels();
            save_checkpoint(&run, &vs, &state, &config)?;
            log.plot(&run)?;
        }
    }
    state.levels = env.levels();
    save_checkpoint(&run, &vs, &state, &config)?;
    log.plot(&run)?;
    bar.finish();
    println!(
        "{}: iteration {} of {total}, {} steps, {:.0} s; checkpoint, log.csv, curves.png and policy.onnx in {}",
        run.display(),
        state.iteration,
        state.total_steps,
        state.elapsed_s,
        run.display()
    );
    vs.freeze();
    Ok(())
}

/// A whole training iteration at `agents` agents: collection (physics,
/// observation, rewards, batched actor + critic inference) and the PPO
/// update, today's path (fp32, 5 epochs × 4 minibatches) as the baseline
/// and the faster variants beside it, alternating in one run.
fn bench(agents: usize, rounds: usize, bf16: bool) -> Result<()> {
    use acro_train::autocast::Precision;
    let config = TrainConfig { env: acro_training::EnvConfig { agents, ..Default::default() }, ..Default::default() };
    threads(&config);
    let mut env = acro_training::VecEnv::new(config.env.clone()).map_err(|e| anyhow::anyhow!(e))?;
    let vs = nn::VarStore::new(Device::Cpu);
    let ac = acro_train::model(&vs, &config);
    let mut obs = Tensor::from_slice(&env.observe()).view([agents as i64, -1]);
    let steps = config.ppo.steps_per_env;
    let samples = (agents * steps) as f64;
    let mut variants = vec![
        ("fp32, 5 epochs x 4 minibatches (today)", Precision::Fp32, 5, 4),
        ("fp32, 3 epochs x 4 minibatches", Precision::Fp32, 3, 4),
        ("fp32, 3 epochs x 2 minibatches", Precision::Fp32, 3, 2),
        ("fp32, 2 epochs x 4 minibatches", Precision::Fp32, 2, 4),
    ];
    // bf16 only where the CPU computes it: on AVX2 alone libtorch emulates
    // it and a 1024-agent bf16 update takes minutes.
    if acro_train::autocast::cpu_has_native_bf16() || bf16 {
        variants.extend([
            ("bf16, 5 epochs x 4 minibatches", Precision::Bf16, 5, 4),
            ("bf16, 3 epochs x 4 minibatches", Precision::Bf16, 3, 4),
            ("bf16, 3 epochs x 2 minibatches", Precision::Bf16, 3, 2),
        ]);
    } else {
        println!("(no bf16 rows: this CPU has no AVX512-BF16; --bf16 adds them anyway)");
    }
    let (mut env_times, mut infer_times, mut rollout_times) = (Vec::new(), Vec::new(), Vec::new());
    let mut update_times: Vec<Vec<f64>> = vec![Vec::new(); variants.len()];
    let mut kls: Vec<Vec<f64>> = vec![Vec::new(); variants.len()];
    let bar = indicatif::ProgressBar::new((rounds * (1 + variants.len())) as u64);
    for _ in 0..rounds {
        // Collection of one rollout, as `train` collects it.
        let started = Instant::now();
        let mut rollout = Rollout::new();
        for _ in 0..steps {
            let t = Instant::now();
            let (actions, log_prob, value, mean) = ac.act(&obs);
            let flat: Vec<f32> = Vec::try_from(&actions.view([-1]))?;
            infer_times.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            let step = env.step(&flat);
            env_times.push(t.elapsed().as_secs_f64());
            rollout.observations.push(obs);
            rollout.actions.push(actions);
            rollout.log_probs.push(log_prob);
            rollout.values.push(value);
            rollout.means.push(mean);
            rollout.rewards.push(Tensor::from_slice(&step.rewards));
            rollout.dones.push(Tensor::from_slice(&step.dones.iter().map(|d| *d as u8 as f32).collect::<Vec<_>>()));
            obs = Tensor::from_slice(&step.observations).view([agents as i64, -1]);
        }
        rollout_times.push(started.elapsed().as_secs_f64());
        bar.inc(1);
        let last = tch::no_grad(|| ac.value(&obs));
        for (k, (_, precision, epochs, minibatches)) in variants.iter().enumerate() {
            // Each variant updates a copy of the same network from the same rollout.
            let mut copy = nn::VarStore::new(Device::Cpu);
            let model = acro_train::model(&copy, &config);
            copy.copy(&vs)?;
            let ppo_config = acro_train::config::PpoConfig { precision: *precision, epochs: *epochs, minibatches: *minibatches, ..config.ppo.clone() };
            let mut ppo = Ppo::new(&copy, ppo_config, 1e-3, config.env.clip_actions)?;
            let t = Instant::now();
            let stats = ppo.update(&model, &rollout, &last, false);
            update_times[k].push(t.elapsed().as_secs_f64());
            kls[k].push(stats.kl);
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let percentile = |v: &[f64], p: f64| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * p).round() as usize]
    };
    let collect = percentile(&rollout_times, 0.5);
    println!("acro-train bench: {agents} agents x {steps} steps = {samples} samples per iteration, {} libtorch threads, {rounds} rounds", tch::get_num_threads());
    println!("collection, per policy step of all agents:");
    println!("  env step (physics, observation, rewards)  median {:8.2} ms  p99 {:8.2} ms", percentile(&env_times, 0.5) * 1e3, percentile(&env_times, 0.99) * 1e3);
    println!("  batched inference (actor + critic)         median {:8.2} ms  p99 {:8.2} ms", percentile(&infer_times, 0.5) * 1e3, percentile(&infer_times, 0.99) * 1e3);
    println!("  one rollout                                median {:8.2} s   p99 {:8.2} s  -> {:.0} policy steps/s", collect, percentile(&rollout_times, 0.99), samples / collect);
    println!("whole iteration (collection median + update), against the first row:");
    println!("  {:<42} {:>9} {:>9} {:>10} {:>12} {:>8} {:>10} {:>12}", "update", "median s", "p99 s", "samples/s", "iteration s", "it. s/s", "speed-up", "5k its [h]");
    let baseline = collect + percentile(&update_times[0], 0.5);
    for (k, (name, _, epochs, _)) in variants.iter().enumerate() {
        let update = percentile(&update_times[k], 0.5);
        let iteration = collect + update;
        println!(
            "  {:<42} {:>9.2} {:>9.2} {:>10.0} {:>12.2} {:>8.0} {:>9.2}x {:>12.1}   (KL {:.4})",
            name,
            update,
            percentile(&update_times[k], 0.99),
            samples * *epochs as f64 / update,
            iteration,
            samples / iteration,
            baseline / iteration,
            iteration * 5000.0 / 3600.0,
            percentile(&kls[k], 0.5)
        );
    }
    Ok(())
}

fn main() -> Result<()> {
    tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::try_from_env("ACRO_LOG").unwrap_or_else(|_| "info".into())).with_writer(std::io::stderr).init();
    match Cli::parse().command {
        Command::Train { config, run, resume, max_iterations } => train(config, run, resume, max_iterations),
        Command::Export { run, output } => {
            let (config, vs, _) = acro_train::load_run(&run)?;
            export(&vs, &config, &output)?;
            println!("wrote {}", output.display());
            Ok(())
        }
        Command::Config { config } => {
            TrainConfig::from_file(&config)?;
            print!("{}", toml::to_string(&acro_train::config::resolve(&config)?)?);
            Ok(())
        }
        Command::Progress { run } => acro_train::progress::write(&run),
        Command::Bench { agents, rounds, bf16 } => bench(agents, rounds, bf16),
        Command::Skills { run, episodes, level_step, speed, engine } => acro_train::skills::evaluate(&run, episodes, level_step, speed, engine),
        Command::CompareSkills { runs, output } => acro_train::skills_compare::compare(&runs, &output),
        Command::Speeds { run, commands, episodes, sampled, engine } => acro_train::speeds::evaluate(&run, &commands, episodes, sampled, engine).map(|_| ()),
    }
}
