//! Physics benchmark (prints figures; not a timed test).
//!
//! µs per robot-step for 1 robot and for 64 robots (one world per robot, or
//! many robots per world), on one thread and on both cores, on flat ground and on stairs, for both
//! rapier joint backends and for our MuJoCo engine (the same URDF and
//! terrain through the one PhysicsEngine interface, each robot its own
//! model); beside them, in the same run, the standing step of Python
//! MuJoCo (PyPI `mujoco`, the Menagerie model) as a baseline and a ratio;
//! and the accuracy difference between the rapier backends.
//!
//!   cargo bench -p acro_physics --bench physics_step
//!   cargo bench -p acro_physics --bench physics_step -- actuator   # the actuator models alone

use acro_physics::{Engine, JointBackend, PhysicsEngine, RobotStart, SimConfig, Simulation, build_engine};
use acro_robot::{DEFAULT_JOINT_POSITIONS, RobotModel};
use acro_terrain::Terrain;
use acro_terrain::lanes::{Category, build_lane};
use std::time::Instant;

/// `robots` robots side by side (0.8 m apart across the lane) in one world, settled.
fn make_world(engine: Engine, backend: JointBackend, terrain: &Terrain, x: f64, robots: usize) -> Box<dyn PhysicsEngine> {
    let starts: Vec<RobotStart> = (0..robots)
        .map(|k| {
            let y = (k as f64 - robots as f64 / 2.0) * 0.8;
            RobotStart { base_position: [x, y, terrain.height_at(x, y) + 0.6], yaw: 0.0, joint_positions: DEFAULT_JOINT_POSITIONS }
        })
        .collect();
    let mut sim = build_engine(engine, &RobotModel::anymal_c(), terrain, SimConfig { backend, ..Default::default() }, &starts).unwrap();
    for _ in 0..200 {
        sim.step(); // settle: measure standing, not falling
    }
    sim
}

fn make(backend: JointBackend, terrain: &Terrain, x: f64) -> Simulation {
    let start = RobotStart { base_position: [x, 0.0, terrain.height_at(x, 0.0) + 0.6], yaw: 0.0, joint_positions: DEFAULT_JOINT_POSITIONS };
    let mut sim = Simulation::new_many(&RobotModel::anymal_c(), terrain, SimConfig { backend, ..Default::default() }, &[start]).unwrap();
    for _ in 0..200 {
        sim.step();
    }
    sim
}

/// Median and p99 of µs per robot-step over batches of `steps` steps.
fn measure(sims: &mut [Box<dyn PhysicsEngine>], threads: usize, batches: usize, steps: usize) -> (f64, f64) {
    let robots: usize = sims.iter().map(|s| s.robot_count()).sum();
    let mut samples = Vec::with_capacity(batches);
    for _ in 0..batches {
        let start = Instant::now();
        let chunk = sims.len().div_ceil(threads);
        std::thread::scope(|scope| {
            for group in sims.chunks_mut(chunk) {
                scope.spawn(move || {
                    for _ in 0..steps {
                        for sim in group.iter_mut() {
                            sim.step();
                        }
                    }
                });
            }
        });
        samples.push(start.elapsed().as_secs_f64() * 1e6 / (steps * robots) as f64);
    }
    samples.sort_by(f64::total_cmp);
    (samples[samples.len() / 2], samples[(samples.len() - 1) * 99 / 100])
}

fn mujoco_baseline() -> Option<(f64, f64)> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let python = root.join(".venv/bin/python");
    let scene = root.join("../shared/robots/anymal_c/mujoco/scene_nomesh.xml");
    let out = std::process::Command::new(python).arg(root.join("tests/peers/mujoco_step.py")).arg(&scene).output().ok()?;
    if !out.status.success() {
        eprintln!("mujoco baseline failed: {}", String::from_utf8_lossy(&out.stderr));
        return None;
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).ok()?;
    Some((v["median_us"].as_f64()?, v["p99_us"].as_f64()?))
}

/// Same targets on both backends: how far apart do the trajectories drift?
fn backend_difference() -> (f64, f64, f64) {
    let terrain = Terrain::flat();
    let mut impulse = make(JointBackend::Impulse, &terrain, 0.0);
    let mut multibody = make(JointBackend::Multibody, &terrain, 0.0);
    let (mut sum_sq, mut worst_q, mut worst_z) = (0.0, 0.0f64, 0.0f64);
    let steps = 1000;
    for k in 0..steps {
        let mut targets = DEFAULT_JOINT_POSITIONS;
        let phase = k as f64 * 0.005 * 2.0 * std::f64::consts::PI; // 1 Hz
        for leg in 0..4 {
            targets[leg * 3 + 1] += 0.2 * phase.sin();
            targets[leg * 3 + 2] -= 0.3 * phase.sin();
        }
        impulse.set_targets(targets);
        multibody.set_targets(targets);
        impulse.step();
        multibody.step();
        let (a, b) = (impulse.state(), multibody.state());
        for j in 0..12 {
            let d = a.joint_positions[j] - b.joint_positions[j];
            sum_sq += d * d;
            worst_q = worst_q.max(d.abs());
        }
        worst_z = worst_z.max((a.base_position[2] - b.base_position[2]).abs());
    }
    ((sum_sq / (steps * 12) as f64).sqrt(), worst_q, worst_z)
}

fn main() {
    if std::env::args().any(|a| a == "--test" || a == "--list") {
        return;
    }
    // `-- actuator`: only the actuator models' part.
    if std::env::args().skip(1).any(|a| a == "actuator") {
        actuator_cost(&Terrain::flat());
        return;
    }
    let mujoco = mujoco_baseline();
    match mujoco {
        Some((median, p99)) => println!("Python MuJoCo {:<32} median {median:>7.1} us/step   p99 {p99:>7.1}", "standing, 1 thread (baseline)"),
        None => println!("MuJoCo baseline unavailable (run ./scripts/setup.sh)"),
    }
    let stairs = build_lane(Category::Stairs, 10, 1).terrain;
    let flat = Terrain::flat();
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    println!("{:<8} {:<18} {:>6} {:>7} {:<16}   {:>14} {:>10}   ratio to Python MuJoCo", "terrain", "engine", "robots", "threads", "layout", "median us/step", "p99");
    let engines = [(Engine::Rapier, JointBackend::Impulse, "rapier impulse"), (Engine::Rapier, JointBackend::Multibody, "rapier multibody"), (Engine::Mujoco, JointBackend::Impulse, "mujoco (ours)")];
    for (terrain_name, terrain, x) in [("flat", &flat, 0.0), ("stairs", &stairs, 2.9)] {
        for (engine, backend, name) in engines {
            if engine == Engine::Mujoco && acro_physics::mujoco::version().is_err() {
                println!("{terrain_name:<8} {name:<18} unavailable (run ./scripts/setup.sh)");
                continue;
            }
            // (robots, threads, robots per world)
            for (robots, threads, per_world) in [(1, 1, 1), (64, 1, 1), (64, cores, 1), (64, 1, 64), (64, cores, 64 / cores)] {
                let mut sims: Vec<Box<dyn PhysicsEngine>> = (0..robots / per_world).map(|_| make_world(engine, backend, terrain, x, per_world)).collect();
                let (batches, steps) = if robots == 1 { (50, 200) } else { (10, 20) };
                let (median, p99) = measure(&mut sims, threads, batches, steps);
                let ratio = mujoco.map(|(m, _)| format!("{:.2}", median / m)).unwrap_or_else(|| "-".into());
                let layout = if per_world == 1 { "a world each".to_string() } else { format!("{per_world} per world") };
                println!("{terrain_name:<8} {name:<18} {robots:>6} {threads:>7} {layout:<16}   {median:>14.1} {p99:>10.1}   {ratio}");
            }
        }
    }
    let (rms, worst, z) = backend_difference();
    println!("\nimpulse vs multibody, 5 s of 1 Hz leg swings standing: joint RMS difference {rms:.4} rad, worst {worst:.4} rad, worst base height difference {z:.4} m");
    actuator_cost(&flat);
}

/// The actuator model's cost per robot-step: the PD (the baseline) and the
/// ANYdrive network, the whole step of one standing robot on rapier and
/// the 12 joints' torques alone, in the same run.
fn actuator_cost(flat: &Terrain) {
    use acro_physics::{ActuatorModel, Actuators};
    println!("\nactuator model (rapier impulse, 1 robot standing on flat ground, 1 thread):");
    for (model, name) in [(ActuatorModel::Pd, "pd (baseline)"), (ActuatorModel::AnydriveLstm, "anydrive_lstm")] {
        let start = RobotStart { base_position: [0.0, 0.0, 0.6], yaw: 0.0, joint_positions: DEFAULT_JOINT_POSITIONS };
        let config = SimConfig { actuator: model, ..Default::default() };
        let mut sims: Vec<Box<dyn PhysicsEngine>> = vec![build_engine(Engine::Rapier, &RobotModel::anymal_c(), flat, config, &[start]).unwrap()];
        for _ in 0..200 {
            sims[0].step();
        }
        let (median, p99) = measure(&mut sims, 1, 50, 200);
        let mut actuators = Actuators::new(model, acro_robot::KP, acro_robot::KD).unwrap();
        let (mut q, qd) = (DEFAULT_JOINT_POSITIONS, [0.1; 12]);
        let mut samples: Vec<f64> = (0..50)
            .map(|_| {
                let t = Instant::now();
                for k in 0..1000 {
                    q[k % 12] += 1e-4;
                    std::hint::black_box(actuators.torques(&DEFAULT_JOINT_POSITIONS, &q, &qd, |_| 80.0));
                }
                t.elapsed().as_secs_f64() * 1e6 / 1000.0
            })
            .collect();
        samples.sort_by(f64::total_cmp);
        let (t50, t99) = (samples[samples.len() / 2], samples[(samples.len() * 99 / 100).min(samples.len() - 1)]);
        println!("  {name:<16} whole step median {median:>7.1} us   p99 {p99:>7.1}   | 12 torques alone median {t50:>6.2} us   p99 {t99:>6.2}");
    }
}
