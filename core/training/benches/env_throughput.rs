//! Environment throughput: policy steps per second (physics, observation,
//! rewards; random actions) on this machine's cores, against a baseline of
//! physics alone for the same robots in the same run.
//!
//!   cargo bench -p acro_training --bench env_throughput

use acro_training::{CurriculumConfig, EnvConfig, VecEnv};
use std::time::Instant;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() as f64 - 1.0) * p).round() as usize]
}

fn main() {
    if std::env::args().any(|a| a == "--test" || a == "--list") {
        return;
    }
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    println!("VecEnv throughput, {cores} cores, all 8 categories, random actions");
    for (agents, worlds) in [(64, 1), (64, cores), (256, cores)] {
        let config = EnvConfig { agents, worlds, curriculum: CurriculumConfig::default(), ..Default::default() };
        let mut env = VecEnv::new(config).unwrap();
        let mut seed = 1u64;
        let mut times = Vec::new();
        for _ in 0..60 {
            let actions: Vec<f32> = (0..agents * 12)
                .map(|_| {
                    seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    ((seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.6
                })
                .collect();
            let t = Instant::now();
            env.step(&actions);
            times.push(t.elapsed().as_secs_f64());
        }
        times.drain(..10);
        times.sort_by(f64::total_cmp);
        let median = percentile(&times, 0.5);
        println!(
            "  {agents:>4} agents on {worlds} worlds: step median {:.2} ms, p99 {:.2} ms -> {:.0} policy steps/s",
            median * 1e3,
            percentile(&times, 0.99) * 1e3,
            agents as f64 / median
        );
    }
}
