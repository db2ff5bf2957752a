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

use acro_train::memory::{enable_huge_page_tensors, kernel_offers_huge_pages, set_huge_pages};
use acro_train::net::HeightsLayout;
use acro_train::runner::{CollectTimes, Runner, collect, write_atomic};
use acro_train::{config, ppo};
use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use config::TrainConfig;
use ppo::Ppo;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{Device, Tensor, nn};

#[derive(Parser)]
#[command(name = "acro-train", about = "PPO trainer for the Acrobotics generalist parkour policy")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Where a whole iteration's time goes, part by part, in a run's own
    /// setting (a scratch copy of the run; the run is not touched).
    Profile {
        #[arg(long)]
        run: PathBuf,
        /// Iterations measured.
        #[arg(long, default_value_t = 2)]
        iterations: usize,
        /// Iterations run first and not measured.
        #[arg(long, default_value_t = 1)]
        warmup: usize,
    },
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
        /// With --resume: replace the checkpoint's actor with this exported
        /// one (ONNX) and keep the rest of the checkpoint (critic, std,
        /// curriculum, counters). Forks a run from a picked snapshot whose
        /// weights were not kept; write the copied run's new config.toml
        /// first (acro-train config NEW.toml > RUN/config.toml).
        #[arg(long, requires = "resume")]
        actor: Option<PathBuf>,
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

fn export(vs: &nn::VarStore, config: &TrainConfig, path: &Path) -> Result<()> {
    write_atomic(path, &acro_train::export_bytes(vs, &config.env.mask)?)
}

fn train(config_path: Option<PathBuf>, run: PathBuf, resume: bool, max_iterations: Option<usize>, actor: Option<PathBuf>) -> Result<()> {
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
    let mut runner = Runner::open(config, &run, resume)?;
    if let Some(path) = &actor {
        acro_train::net::load_actor_file(&runner.vs, path).context("--actor")?;
        tracing::info!("actor replaced by {} (critic, std and curriculum from the checkpoint at {})", path.display(), runner.state.iteration);
    }
    let total = runner.config.run.iterations;
    let stop_at = max_iterations.map(|m| (runner.state.iteration + m).min(total)).unwrap_or(total);
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(indicatif::ProgressStyle::with_template("{bar:30} it {pos}/{len} {msg} (eta {eta})").expect("template"));
    bar.set_position(runner.state.iteration as u64);
    let interrupted = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    {
        // SIGINT / SIGTERM: finish the iteration, checkpoint, stop.
        let flag = interrupted.clone();
        ctrlc::set_handler(move || flag.store(true, std::sync::atomic::Ordering::SeqCst)).context("cannot install the signal handler")?;
    }
    while runner.state.iteration < stop_at && !interrupted.load(std::sync::atomic::Ordering::SeqCst) {
        let (_, summary) = runner.iteration(stop_at)?;
        bar.set_position(runner.state.iteration as u64);
        bar.set_message(summary);
    }
    runner.checkpoint()?;
    bar.finish();
    let state = &runner.state;
    println!(
        "{}: iteration {} of {total}, {} steps, {:.0} s; checkpoint, log.csv, curves.png and policy.onnx in {}",
        run.display(),
        state.iteration,
        state.total_steps,
        state.elapsed_s,
        run.display()
    );
    runner.vs.freeze();
    Ok(())
}

/// One way of running the PPO update, a row of the bench, with the
/// collection setting (an index into the bench's collections) its
/// iteration pairs it with.
struct UpdateVariant {
    name: &'static str,
    precision: acro_train::autocast::Precision,
    epochs: usize,
    minibatches: usize,
    layout: HeightsLayout,
    /// Huge pages under libtorch's big tensors (memory.rs).
    huge_pages: bool,
    collection: usize,
}

/// One way of collecting: the height layout, huge pages, and how many
/// physics worlds the agents are split into (stepped by one thread a core).
struct Collection {
    name: &'static str,
    layout: HeightsLayout,
    huge_pages: bool,
    worlds: usize,
    engine: acro_physics::Engine,
}

/// The campaign's path before the height layout and huge pages (to iteration 2890).
const BEFORE: (HeightsLayout, bool) = (HeightsLayout::Nchw, false);
/// Today's.
const TODAY: (HeightsLayout, bool) = (HeightsLayout::ChannelsLast, true);
/// The fast path's worlds (issue 47's profile: rapier per robot is about
/// twice as fast at 64 robots a world as at 512).
const FAST_WORLDS: usize = 16;

/// A whole training iteration at `agents` agents: collection (physics,
/// observation, rewards, batched actor + critic inference) and the PPO
/// update. The first row is the path issue 18 measured (fp32, rsl_rl's 5
/// epochs × 4 minibatches, NCHW, 4 KB pages), the second the campaign's up
/// to iteration 2890 (3 epochs), the third today's path (the speed-ups are
/// against it), then the fast path's levers one at a time and together,
/// alternating in one run. Collection alternates between its settings too.
fn bench(agents: usize, rounds: usize, bf16: bool) -> Result<()> {
    use acro_train::autocast::Precision;
    let config = TrainConfig { env: acro_training::EnvConfig { agents, worlds: 2, ..Default::default() }, ..Default::default() };
    threads(&config);
    use acro_physics::Engine::{Mujoco, Rapier};
    let collection = |name, (layout, huge_pages): (HeightsLayout, bool), worlds, engine| Collection { name, layout, huge_pages, worlds, engine };
    let collections = [
        collection("before (NCHW, 4 KB pages, 2 worlds)", BEFORE, 2, Rapier),
        collection("today (channels-last, huge pages, 2 worlds)", TODAY, 2, Rapier),
        collection("8 worlds", TODAY, 8, Rapier),
        collection("16 worlds (fast path)", TODAY, FAST_WORLDS, Rapier),
        collection("32 worlds", TODAY, 32, Rapier),
        collection("16 worlds, MuJoCo", TODAY, FAST_WORLDS, Mujoco),
    ];
    let (before, today, fast, mujoco) = (0, 1, 3, 5);
    // One environment per world count, each with its own observation.
    let mut envs = Vec::new();
    for c in &collections {
        let mut env = acro_training::VecEnv::new(acro_training::EnvConfig { worlds: c.worlds, engine: c.engine, ..config.env.clone() }).map_err(|e| anyhow::anyhow!(e))?;
        let obs = Tensor::from_slice(&env.observe()).view([agents as i64, -1]);
        envs.push((env, obs));
    }
    let vs = nn::VarStore::new(Device::Cpu);
    let mut ac = acro_train::model(&vs, &config);
    let steps = config.ppo.steps_per_env;
    let samples = (agents * steps) as f64;
    let row = |name, precision, epochs, minibatches, (layout, huge_pages): (HeightsLayout, bool), collection| UpdateVariant { name, precision, epochs, minibatches, layout, huge_pages, collection };
    let mut variants = vec![
        row("fp32, 5x4, NCHW, 4 KB pages (issue 18 found)", Precision::Fp32, 5, 4, BEFORE, before),
        row("fp32, 3x4, NCHW, 4 KB pages (to it. 2890)", Precision::Fp32, 3, 4, BEFORE, before),
        row("fp32, 3x4, channels-last, huge, 2 worlds (today)", Precision::Fp32, 3, 4, TODAY, today),
        row("fp32, 3x4, channels-last, huge, 16 worlds", Precision::Fp32, 3, 4, TODAY, fast),
        row("fp32, 2x4, channels-last, huge, 16 worlds", Precision::Fp32, 2, 4, TODAY, fast),
    ];
    // bf16 only where the CPU computes it: on AVX2 alone libtorch emulates
    // it and a 1024-agent bf16 update takes minutes.
    if acro_train::autocast::cpu_has_native_bf16() || bf16 {
        variants.extend([
            row("bf16, 3x4, channels-last, huge, 2 worlds", Precision::Bf16, 3, 4, TODAY, today),
            row("bf16, 3x4, channels-last, huge, 16 worlds (fast)", Precision::Bf16, 3, 4, TODAY, fast),
            row("bf16, 3x4, channels-last, huge, 16 worlds, MuJoCo", Precision::Bf16, 3, 4, TODAY, mujoco),
        ]);
    } else {
        println!("(no bf16 rows: this CPU has no AVX512-BF16; --bf16 adds them anyway)");
    }
    if !kernel_offers_huge_pages() {
        println!("(transparent huge pages are off in this kernel: the huge-page rows run on 4 KB pages too)");
    }
    let mut times: Vec<CollectTimes> = collections.iter().map(|_| CollectTimes::default()).collect();
    let mut rollout_times: Vec<Vec<f64>> = collections.iter().map(|_| Vec::new()).collect();
    // Collection needs PPO only for its time-out bootstrap (γ).
    let collector_ppo = Ppo::new(&vs, config.ppo.clone(), config.ppo.learning_rate, config.env.clip_actions)?;
    let mut update_times: Vec<Vec<f64>> = vec![Vec::new(); variants.len()];
    let mut kls: Vec<Vec<f64>> = vec![Vec::new(); variants.len()];
    let bar = indicatif::ProgressBar::new((rounds * (collections.len() + variants.len())) as u64);
    for _ in 0..rounds {
        // Collection of one rollout each way, as `train` collects it; the update rows use today's.
        let mut rollout = None;
        let mut last = None;
        for (k, c) in collections.iter().enumerate() {
            set_huge_pages(c.huge_pages);
            ac.set_heights_layout(c.layout);
            let (env, obs) = &mut envs[k];
            let started = Instant::now();
            let collected = collect(env, &ac, &collector_ppo, obs, steps, Some(&mut times[k]))?.0;
            rollout_times[k].push(started.elapsed().as_secs_f64());
            if k == today {
                rollout = Some(collected);
                last = Some(tch::no_grad(|| ac.value(obs)));
            }
            bar.inc(1);
        }
        let (rollout, last) = (rollout.expect("today's collection"), last.expect("today's collection"));
        for (k, variant) in variants.iter().enumerate() {
            // Each variant updates a copy of the same network from the same rollout.
            let mut copy = nn::VarStore::new(Device::Cpu);
            let mut model = acro_train::model(&copy, &config);
            copy.copy(&vs)?;
            model.set_heights_layout(variant.layout);
            set_huge_pages(variant.huge_pages);
            let ppo_config = acro_train::config::PpoConfig { precision: variant.precision, epochs: variant.epochs, minibatches: variant.minibatches, ..config.ppo.clone() };
            let mut ppo = Ppo::new(&copy, ppo_config, 1e-3, config.env.clip_actions)?;
            let t = Instant::now();
            let stats = ppo.update(&model, &rollout, &last, false);
            update_times[k].push(t.elapsed().as_secs_f64());
            kls[k].push(stats.kl);
            bar.inc(1);
        }
    }
    set_huge_pages(true);
    bar.finish_and_clear();
    let percentile = |v: &[f64], p: f64| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * p).round() as usize]
    };
    let collects: Vec<f64> = rollout_times.iter().map(|t| percentile(t, 0.5)).collect();
    println!(
        "acro-train bench: {agents} agents x {steps} steps = {samples} samples per iteration, {} libtorch threads, {rounds} rounds, OMP_WAIT_POLICY={}",
        tch::get_num_threads(),
        std::env::var("OMP_WAIT_POLICY").unwrap_or_default()
    );
    for (k, c) in collections.iter().enumerate() {
        println!("collection {}, per policy step of all agents:", c.name);
        let parts = &times[k].env_parts;
        let n = times[k].env_step.len().max(1) as f64;
        println!(
            "  env step (physics, observation, rewards)  median {:8.2} ms  p99 {:8.2} ms   (thread time per step: physics {:.1} ms, observation {:.1} ms, rest {:.1} ms)",
            percentile(&times[k].env_step, 0.5) * 1e3,
            percentile(&times[k].env_step, 0.99) * 1e3,
            parts.physics / n * 1e3,
            parts.observation / n * 1e3,
            (parts.total() - parts.physics - parts.observation) / n * 1e3
        );
        println!("  batched inference (actor + critic)         median {:8.2} ms  p99 {:8.2} ms", percentile(&times[k].inference, 0.5) * 1e3, percentile(&times[k].inference, 0.99) * 1e3);
        println!("  one rollout                                median {:8.2} s   p99 {:8.2} s  -> {:.0} policy steps/s", collects[k], percentile(&rollout_times[k], 0.99), samples / collects[k]);
    }
    println!("whole iteration (the collection of its settings, median, + the update), against today's row:");
    println!("  {:<50} {:>9} {:>9} {:>10} {:>12} {:>8} {:>10} {:>12}", "update", "median s", "p99 s", "samples/s", "iteration s", "it. s/s", "speed-up", "5k its [h]");
    let baseline = collects[today] + percentile(&update_times[2], 0.5);
    for (k, variant) in variants.iter().enumerate() {
        let update = percentile(&update_times[k], 0.5);
        let iteration = collects[variant.collection] + update;
        println!(
            "  {:<50} {:>9.2} {:>9.2} {:>10.0} {:>12.2} {:>8.0} {:>9.2}x {:>12.1}   (KL {:.4})",
            variant.name,
            update,
            percentile(&update_times[k], 0.99),
            samples * variant.epochs as f64 / update,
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
    // Before any thread starts and before libtorch allocates (memory.rs).
    acro_train::memory::passive_openmp_threads();
    enable_huge_page_tensors();
    tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::try_from_env("ACRO_LOG").unwrap_or_else(|_| "info".into())).with_writer(std::io::stderr).init();
    if !kernel_offers_huge_pages() {
        tracing::warn!("transparent huge pages are off in this kernel: libtorch's big tensors page-fault per 4 KB and the PPO update runs slower");
    }
    match Cli::parse().command {
        Command::Train { config, run, resume, max_iterations, actor } => train(config, run, resume, max_iterations, actor),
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
        Command::Profile { run, iterations, warmup } => acro_train::profile::profile(&run, iterations, warmup),
        Command::Skills { run, episodes, level_step, speed, engine } => acro_train::skills::evaluate(&run, episodes, level_step, speed, engine),
        Command::CompareSkills { runs, output } => acro_train::skills_compare::compare(&runs, &output),
        Command::Speeds { run, commands, episodes, sampled, engine } => acro_train::speeds::evaluate(&run, &commands, episodes, sampled, engine).map(|_| ()),
    }
}
