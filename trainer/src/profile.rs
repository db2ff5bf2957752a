//! `acro-train profile`: where one whole iteration's time goes, in the
//! run's own setting. It runs a copy of the run (its config and checkpoint,
//! in a scratch folder: the run itself is not touched) for a few
//! iterations with the clocks of [`crate::runner::CollectTimes`] and
//! [`crate::ppo::UpdateTimes`] on, and prints each part's wall time per
//! iteration, its share, and the process's CPU time against what the
//! cores could give (the rest is idle). `perf record` around it gives the
//! functions inside each part (trainer/README.md, "Profile").

use crate::ppo::UpdateTimes;
use crate::runner::{CollectTimes, Runner};
use anyhow::{Context as _, Result};
use std::path::Path;
use std::time::Instant;

/// One line of the table: a part, its wall seconds and (top-level parts) its CPU seconds.
struct Part {
    name: String,
    wall: f64,
    cpu: Option<f64>,
    depth: usize,
}

fn copy_run(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to)?;
    for file in ["config.toml", "weights.ot", "state.json", "log.csv"] {
        let source = from.join(file);
        if source.exists() {
            std::fs::copy(&source, to.join(file)).with_context(|| format!("copying {}", source.display()))?;
        }
    }
    Ok(())
}

pub fn profile(run: &Path, iterations: usize, warmup: usize) -> Result<()> {
    anyhow::ensure!(iterations > 0, "--iterations must be at least 1");
    let scratch = std::env::temp_dir().join(format!("acro-train-profile-{}", std::process::id()));
    copy_run(run, &scratch)?;
    let config = crate::config::TrainConfig::from_file(&scratch.join("config.toml"))?;
    let mut runner = Runner::open(config, &scratch, true)?;
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1) as f64;
    let (worlds, threads) = (runner.env.worlds(), runner.env.threads() as f64);
    let bar = indicatif::ProgressBar::new((warmup + iterations) as u64);
    for _ in 0..warmup {
        runner.iteration(usize::MAX)?;
        bar.inc(1);
    }
    runner.collect_times = Some(CollectTimes::default());
    runner.ppo.times = Some(UpdateTimes::default());
    let (started, cpu_started) = (Instant::now(), crate::process_cpu_seconds());
    for _ in 0..iterations {
        runner.iteration(usize::MAX)?;
        bar.inc(1);
    }
    let (total, total_cpu) = (started.elapsed().as_secs_f64(), crate::process_cpu_seconds() - cpu_started);
    bar.finish_and_clear();
    let c = runner.collect_times.take().unwrap_or_default();
    let u = runner.ppo.times.take().unwrap_or_default();
    let n = iterations as f64;
    let sum = |v: &[f64]| v.iter().sum::<f64>();
    let (inference, env_step, storage) = (sum(&c.inference), sum(&c.env_step), sum(&c.storage));
    let parts_thread = c.env_parts.total();
    let idle_thread = (env_step * threads - parts_thread).max(0.0);
    let update = u.total();
    let rest = total - inference - env_step - storage - update;
    let rest_cpu = total_cpu - c.cpu.iter().sum::<f64>() - u.cpu;
    // Each env part's thread time, shown as wall time: a share of the step's wall time.
    let env_wall = |thread: f64| if parts_thread + idle_thread > 0.0 { env_step * thread / (parts_thread + idle_thread) } else { 0.0 };
    let part = |name: &str, wall: f64, cpu: Option<f64>, depth: usize| Part { name: name.to_string(), wall, cpu, depth };
    let table = [
        part("collection: batched inference (actor + critic)", inference, Some(c.cpu[0]), 0),
        part(&format!("collection: env step ({worlds} worlds on {threads} threads)"), env_step, Some(c.cpu[1]), 0),
        part("actions to targets (clip, gate, delay line)", env_wall(c.env_parts.targets), None, 1),
        part("physics substeps + actuator model + state read", env_wall(c.env_parts.physics), None, 1),
        part("observation (sensing, map, height scan, builder)", env_wall(c.env_parts.observation), None, 1),
        part("rewards and terminations", env_wall(c.env_parts.rewards), None, 1),
        part("episode resets", env_wall(c.env_parts.resets), None, 1),
        part("threads idle (waiting for the slower thread)", env_wall(idle_thread), None, 1),
        part("collection: rollout storage (tensors, GAE bootstrap)", storage, Some(c.cpu[2]), 0),
        part(&format!("update ({} epochs x {} minibatches)", runner.config.ppo.epochs, runner.config.ppo.minibatches), update, Some(u.cpu), 0),
        part("GAE, batch flattening, normalisation", u.prepare, None, 1),
        part("minibatch gathers", u.gather, None, 1),
        part("forward (actor + critic, autocast)", u.forward, None, 1),
        part("KL and learning rate", u.kl, None, 1),
        part("losses", u.losses, None, 1),
        part("backward", u.backward, None, 1),
        part("optimizer (clip, Adam, std projection)", u.optimizer, None, 1),
        part("statistics read back", u.statistics, None, 1),
        part("the rest (bootstrap value, log, checkpoint)", rest, Some(rest_cpu), 0),
    ];
    let samples = (runner.env.agents() * runner.config.ppo.steps_per_env) as f64;
    println!(
        "acro-train profile: {} ({} agents x {} steps), {iterations} iterations after {warmup} warm-up, {cores} cores, {} libtorch threads, update precision {:?} (bf16 native: {}), OMP_WAIT_POLICY={}",
        run.display(),
        runner.env.agents(),
        runner.config.ppo.steps_per_env,
        tch::get_num_threads(),
        runner.config.ppo.precision,
        crate::autocast::cpu_has_native_bf16(),
        std::env::var("OMP_WAIT_POLICY").unwrap_or_default()
    );
    println!("whole iteration: {:.2} s ({:.0} samples/s); CPU busy {:.0} % of {cores} cores", total / n, samples * n / total, 100.0 * total_cpu / (total * cores));
    println!("  {:<58} {:>9} {:>7} {:>10} {:>9}", "part", "s / it.", "share", "ms / 100", "CPU busy");
    for p in &table {
        let name = format!("{}{}", "  ".repeat(p.depth), p.name);
        let busy = p.cpu.map(|cpu| format!("{:.0} %", 100.0 * cpu / (p.wall * cores).max(1e-9))).unwrap_or_default();
        // The share in "ms of every 100 ms" is the percentage itself.
        println!("  {:<58} {:>9.3} {:>6.1}% {:>10.1} {:>9}", name, p.wall / n, 100.0 * p.wall / total, 100.0 * p.wall / total, busy);
    }
    let _ = std::fs::remove_dir_all(&scratch);
    Ok(())
}
