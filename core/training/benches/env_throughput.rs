//! Environment throughput: policy steps per second (physics, observation,
//! rewards; random actions as a fresh policy samples them) on this machine's cores, against a baseline of
//! physics alone (the same robots, the same threads, the same control step of
//! DECIMATION physics steps, flat ground) in the same run, with the default
//! collision settings and with the earlier ones (cylinders, self-contacts,
//! CCD; see `SimConfig`) to show what they cost.
//!
//!   cargo bench -p acro_training --bench env_throughput

use acro_physics::{RobotStart, SimConfig, Simulation};
use acro_robot::{ACTION_SCALE, DECIMATION, DEFAULT_JOINT_POSITIONS, RobotModel};
use acro_terrain::Terrain;
use acro_training::{CurriculumConfig, EnvConfig, VecEnv};
use std::time::Instant;

const STEPS: usize = 60;
const WARM_UP: usize = 10;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() as f64 - 1.0) * p).round() as usize]
}

/// Actions as a freshly initialised policy samples them: N(0, 1) per joint
/// (init_std 1.0 around a mean near zero), which is what training steps.
struct Actions(u64);

impl Actions {
    fn uniform(&mut self) -> f32 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32 + 0.5) / (1u64 << 24) as f32
    }

    fn next(&mut self, agents: usize) -> Vec<f32> {
        // Box-Muller.
        (0..agents * 12).map(|_| (-2.0 * self.uniform().ln()).sqrt() * (std::f32::consts::TAU * self.uniform()).cos()).collect()
    }
}

/// Median and p99 of a control step in seconds.
fn summarise(mut times: Vec<f64>) -> (f64, f64) {
    times.drain(..WARM_UP);
    times.sort_by(f64::total_cmp);
    (percentile(&times, 0.5), percentile(&times, 0.99))
}

fn environment(agents: usize, worlds: usize) -> (f64, f64) {
    environment_with(agents, worlds, acro_realism::RealismProfile::default())
}

fn environment_with(agents: usize, worlds: usize, realism: acro_realism::RealismProfile) -> (f64, f64) {
    let config = EnvConfig { agents, worlds, curriculum: CurriculumConfig::default(), realism, ..Default::default() };
    let mut env = VecEnv::new(config).unwrap();
    let mut actions = Actions(1);
    let times = (0..STEPS)
        .map(|_| {
            let a = actions.next(agents);
            let t = Instant::now();
            env.step(&a);
            t.elapsed().as_secs_f64()
        })
        .collect();
    summarise(times)
}

/// Physics alone: one simulation per world, each on its own thread, stepped
/// DECIMATION times per control step towards random targets.
fn physics_only(agents: usize, worlds: usize, config: &SimConfig) -> (f64, f64) {
    let model = RobotModel::anymal_c();
    let mut sims: Vec<Simulation> = (0..worlds)
        .map(|w| {
            let n = agents / worlds + usize::from(w < agents % worlds);
            let starts: Vec<RobotStart> = (0..n).map(|k| RobotStart { base_position: [k as f64 * 2.0, 0.0, 0.62], yaw: 0.0, joint_positions: DEFAULT_JOINT_POSITIONS }).collect();
            Simulation::new_many(&model, &Terrain::flat(), config.clone(), &starts).unwrap()
        })
        .collect();
    let mut actions = Actions(1);
    let times = (0..STEPS)
        .map(|_| {
            let a = actions.next(agents);
            let t = Instant::now();
            std::thread::scope(|scope| {
                let mut first = 0;
                for sim in &mut sims {
                    let n = sim.robot_count();
                    let mine = &a[first * 12..(first + n) * 12];
                    first += n;
                    scope.spawn(move || {
                        for k in 0..n {
                            sim.set_robot_targets(k, std::array::from_fn(|i| DEFAULT_JOINT_POSITIONS[i] + ACTION_SCALE * mine[k * 12 + i] as f64));
                        }
                        for _ in 0..DECIMATION {
                            sim.step();
                        }
                    });
                }
            });
            t.elapsed().as_secs_f64()
        })
        .collect();
    summarise(times)
}

fn main() {
    if std::env::args().any(|a| a == "--test" || a == "--list") {
        return;
    }
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    if std::env::args().any(|a| a == "realism") {
        // `-- realism`: the realism profile's cost, against the ideal env in the same process.
        println!("VecEnv with a realism profile, 64 agents on {cores} worlds (median, p99 of a control step)");
        let full = acro_realism::RealismProfile::full();
        let no_map = acro_realism::RealismProfile { elevation_map: None, ..full.clone() };
        for (name, profile) in [("ideal", acro_realism::RealismProfile::default()), ("full but the exact map", no_map), ("full (ray-cast map)", full)] {
            let (median, p99) = environment_with(64, cores, profile);
            println!("  {name:<24} median {:.2} ms, p99 {:.2} ms", median * 1e3, p99 * 1e3);
        }
        return;
    }
    println!("VecEnv throughput, {cores} cores, all 8 categories, actions N(0, 1); baseline: physics alone, flat");
    for (agents, worlds) in [(64, 1), (64, cores), (256, cores)] {
        let (median, p99) = environment(agents, worlds);
        let (physics_median, physics_p99) = physics_only(agents, worlds, &SimConfig::default());
        let earlier = SimConfig { self_collisions: true, capsules_for_cylinders: false, ccd: true, ..Default::default() };
        let (earlier_median, earlier_p99) = physics_only(agents, worlds, &earlier);
        println!(
            "  {agents:>4} agents on {worlds} worlds: step median {:.2} ms, p99 {:.2} ms -> {:.0} policy steps/s | physics alone median {:.2} ms, p99 {:.2} ms ({:.0} % of the step) | with cylinders, self-contacts, CCD median {:.2} ms, p99 {:.2} ms",
            median * 1e3,
            p99 * 1e3,
            agents as f64 / median,
            physics_median * 1e3,
            physics_p99 * 1e3,
            100.0 * physics_median / median,
            earlier_median * 1e3,
            earlier_p99 * 1e3,
        );
    }
}
