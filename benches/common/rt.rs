//! What the real-time benches share: a CPU load on every core, a loop
//! measured on acro_node's real-time thread, and its figures.

#![allow(dead_code, reason = "each bench uses the part it needs")]

use acro_node::{RealtimeConfig, RealtimeReport, RtLoop, RtTick};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A child process killed when dropped.
pub struct Child(std::process::Child);

impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `acro <args>` in `domain`, quiet.
pub fn spawn(domain: u16, args: &[&str]) -> Child {
    let command = std::process::Command::new(env!("CARGO_BIN_EXE_acro")).env("ROS_DOMAIN_ID", domain.to_string()).env("ACRO_LOG", "error").args(args).stdout(std::process::Stdio::null()).spawn();
    Child(command.expect("acro starts"))
}

/// |period − nominal| between consecutive stamps [µs], stamps in ns.
pub fn period_errors(stamps: &[i64], nominal_us: f64) -> Vec<f64> {
    stamps.windows(2).map(|w| ((w[1] - w[0]) as f64 * 1e-3 - nominal_us).abs()).collect()
}

/// A busy thread per core at normal priority (arithmetic and small
/// allocations), until dropped: the load a robot's other processes put on it.
pub struct Load {
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Load {
    pub fn start() -> Load {
        let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(2);
        let stop = Arc::new(AtomicBool::new(false));
        let threads = (0..cores)
            .map(|k| {
                let stop = stop.clone();
                std::thread::Builder::new()
                    .name(format!("load-{k}"))
                    .spawn(move || {
                        let mut x = 1.0f64 + k as f64;
                        while !stop.load(Ordering::Relaxed) {
                            for _ in 0..10_000 {
                                x = (x * 1.000_001).sin() + 1.5;
                            }
                            std::hint::black_box(vec![x; 64]);
                        }
                    })
                    .expect("load thread")
            })
            .collect();
        Load { stop, threads }
    }

    pub fn cores(&self) -> usize {
        self.threads.len()
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// p50, p99 and max of a sample [µs].
#[derive(Debug, Clone, Copy)]
pub struct Figures {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
    pub n: usize,
}

impl Figures {
    pub fn of(mut us: Vec<f64>) -> Figures {
        assert!(!us.is_empty(), "no samples");
        us.sort_by(f64::total_cmp);
        Figures { p50: us[us.len() / 2], p99: us[(us.len() - 1) * 99 / 100], max: us[us.len() - 1], n: us.len() }
    }

    pub fn row(&self, what: &str) -> String {
        format!("{what:<58} p50 {:>8.0} us   p99 {:>8.0} us   max {:>8.0} us   ({})", self.p50, self.p99, self.max, self.n)
    }
}

/// A loop measured on the real-time thread: each tick's lateness, and the
/// drift: how far the last tick is from the first plus n periods, on the
/// process's monotonic clock.
pub struct Measured {
    pub lateness: Figures,
    pub report: RealtimeReport,
    pub drift_us: f64,
}

/// Runs `body` once per `period` on an [`RtLoop`] for `duration`, recording
/// each tick's lateness into a vector reserved up front (no allocation in the loop).
pub fn measure_loop(name: &str, period: Duration, config: RealtimeConfig, duration: Duration, mut body: impl FnMut(RtTick) + Send + 'static) -> Measured {
    let ticks = (duration.as_nanos() / period.as_nanos()) as usize;
    let samples = Arc::new(Mutex::new(Vec::new()));
    let recorder = samples.clone();
    let mut local: Vec<f64> = Vec::with_capacity(ticks);
    let mut first: Option<(Instant, u64)> = None;
    let drift = Arc::new(Mutex::new(None));
    let drift_out = drift.clone();
    let rt = RtLoop::spawn(name, period, config, move |tick| {
        let now = Instant::now();
        body(tick);
        let (t0, i0) = *first.get_or_insert((now, tick.index));
        local.push(tick.lateness.as_secs_f64() * 1e6);
        let done = local.len() >= ticks;
        if done {
            let expected = period.as_secs_f64() * (tick.index - i0) as f64;
            *drift_out.lock().unwrap() = Some(((now - t0).as_secs_f64() - expected) * 1e6);
            *recorder.lock().unwrap() = std::mem::take(&mut local);
        }
        !done
    })
    .expect("real-time loop");
    let report = rt.report.clone();
    rt.join();
    let drift_us = drift.lock().unwrap().expect("the loop ran to the end");
    let lateness = Figures::of(std::mem::take(&mut *samples.lock().unwrap()));
    Measured { lateness, report, drift_us }
}

/// The calling thread at SCHED_FIFO `priority` until dropped, then back to
/// normal scheduling. For a part's receiving loop: `block_on` polls it on the
/// calling thread, which at normal scheduling beside the load put the load's
/// time slices (milliseconds) into the instrument. Raise it only around the
/// loop: threads and processes started meanwhile inherit the policy, and
/// the load's busy threads at SCHED_FIFO would starve the machine.
pub struct FifoWhileMeasuring;

impl FifoWhileMeasuring {
    pub fn raise(priority: u8) -> FifoWhileMeasuring {
        acro_node::rt::make_current_thread_realtime(&RealtimeConfig { thread_priority: priority, lock_memory: false });
        FifoWhileMeasuring
    }
}

impl Drop for FifoWhileMeasuring {
    fn drop(&mut self) {
        let param = libc::sched_param { sched_priority: 0 };
        // SAFETY: the calling thread, back to SCHED_OTHER; param outlives the call.
        unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_OTHER, &param) };
    }
}

/// A tokio runtime whose workers run at SCHED_FIFO `priority`: the bench's
/// own DDS side (feeding and receiving), so that the load delays the node
/// under test and not the instrument, as a robot's driver would run.
pub fn realtime_runtime(priority: u8) -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .on_thread_start(move || {
            acro_node::rt::make_current_thread_realtime(&RealtimeConfig { thread_priority: priority, lock_memory: false });
        })
        .build()
        .expect("runtime")
}

/// Whether the bench part `name` runs: BENCH_PARTS, a comma list (default: all).
pub fn part(name: &str) -> bool {
    std::env::var("BENCH_PARTS").map(|parts| parts.split(',').any(|p| p.trim() == name)).unwrap_or(true)
}

/// The schedulings the loop parts compare: SCHED_FIFO 50 and normal; BENCH_SCHEDULING=fifo keeps the first only.
pub fn schedulings() -> Vec<(&'static str, RealtimeConfig)> {
    let all = vec![("SCHED_FIFO 50", RealtimeConfig { thread_priority: 50, lock_memory: true }), ("normal scheduling", RealtimeConfig { thread_priority: 0, lock_memory: false })];
    match std::env::var("BENCH_SCHEDULING").as_deref() {
        Ok("fifo") => all.into_iter().take(1).collect(),
        _ => all,
    }
}

/// Seconds per measured loop: BENCH_SECONDS (default 20); 600 checks the 10-minute drift.
pub fn seconds() -> u64 {
    std::env::var("BENCH_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(20)
}
