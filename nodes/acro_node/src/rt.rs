//! Real-time control loops, as ros2_control's controller manager runs its
//! own: a dedicated OS thread on SCHED_FIFO (priority 50 by default), the
//! process's memory locked, and wake-ups on absolute CLOCK_MONOTONIC
//! deadlines (clock_nanosleep with TIMER_ABSTIME), so a late tick never
//! shifts the next one. Where the permission is missing the loop runs at
//! normal scheduling and says, once, how to grant it.
//!
//! The loop body talks to the DDS threads only through handoffs that never
//! block it: [`latest`] (a triple buffer) for the newest value either way,
//! and a thread wake-up (an atomic and a futex, no lock) for the thread that
//! publishes what the loop wrote.
//!
//! Written on `libc` directly: the scheduling crates (thread-priority) cover
//! the policy change but not mlockall, clock_nanosleep or reading the policy
//! back, and these four calls are the whole of it.

use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

/// How a node's control loop asks to be scheduled (the nodes' `thread_priority`
/// and `lock_memory` keys and ROS parameters).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RealtimeConfig {
    /// SCHED_FIFO priority of the loop's thread, 1 to 99; 0 asks for normal scheduling.
    pub thread_priority: u8,
    /// mlockall(MCL_CURRENT | MCL_FUTURE): no page of the process is paged out under the loop.
    pub lock_memory: bool,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        RealtimeConfig { thread_priority: 50, lock_memory: true }
    }
}

/// A `thread_priority` SCHED_FIFO cannot take.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("thread_priority {0} is outside 0..=99 (SCHED_FIFO priorities are 1 to 99; 0 is normal scheduling)")]
pub struct BadPriority(pub u8);

impl RealtimeConfig {
    pub fn validate(&self) -> Result<(), BadPriority> {
        if self.thread_priority > 99 {
            return Err(BadPriority(self.thread_priority));
        }
        Ok(())
    }
}

/// What the loop's thread got: said in the log and on the node's status topic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RealtimeReport {
    /// "SCHED_FIFO 50", or "SCHED_OTHER" where real-time scheduling was not asked for or refused.
    pub scheduling: String,
    pub memory_locked: bool,
    /// Why the loop runs without what it asked for, and the fix; None when it got all of it.
    pub warning: Option<String>,
}

impl RealtimeReport {
    pub fn is_realtime(&self) -> bool {
        self.scheduling.starts_with("SCHED_FIFO")
    }
}

const FIX: &str = "grant it with rtprio and memlock limits (/etc/security/limits.conf: `@realtime - rtprio 98` and `@realtime - memlock unlimited`, \
or `ulimit -r 98 -l unlimited`), or run the container with `--cap-add=sys_nice --ulimit rtprio=98 --ulimit memlock=-1`";

/// The calling thread's scheduling policy and priority, read back from the kernel.
pub fn current_scheduling() -> (i32, i32) {
    // Thread id 0 is the calling thread.
    thread_scheduling(0).unwrap_or((libc::SCHED_OTHER, 0))
}

/// A thread's scheduling policy by its kernel thread id (another process's too).
pub fn thread_scheduling(tid: i32) -> std::io::Result<(i32, i32)> {
    // SAFETY: as above, for a given thread id; a bad id returns -1 (checked).
    unsafe {
        let policy = libc::sched_getscheduler(tid);
        if policy < 0 {
            return Err(std::io::Error::last_os_error());
        }
        let mut param: libc::sched_param = std::mem::zeroed();
        libc::sched_getparam(tid, &mut param);
        Ok((policy, param.sched_priority))
    }
}

pub fn policy_name(policy: i32) -> &'static str {
    match policy {
        libc::SCHED_FIFO => "SCHED_FIFO",
        libc::SCHED_RR => "SCHED_RR",
        libc::SCHED_OTHER => "SCHED_OTHER",
        libc::SCHED_BATCH => "SCHED_BATCH",
        libc::SCHED_IDLE => "SCHED_IDLE",
        _ => "unknown",
    }
}

/// Puts the calling thread on SCHED_FIFO at `priority`.
fn set_fifo(priority: u8) -> Result<(), std::io::Error> {
    let param = libc::sched_param { sched_priority: priority as i32 };
    // SAFETY: pthread_self is the calling thread; param outlives the call.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 { Ok(()) } else { Err(std::io::Error::from_raw_os_error(rc)) }
}

/// Locks the process's memory, now and to come, once per process.
fn lock_memory() -> Result<(), std::io::Error> {
    static LOCKED: AtomicBool = AtomicBool::new(false);
    if LOCKED.load(Ordering::Acquire) {
        return Ok(());
    }
    // SAFETY: mlockall takes flags only.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        keep_heap_in_place();
        LOCKED.store(true, Ordering::Release);
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Tells glibc's malloc never to give heap memory back to the kernel (trim)
/// and never to map a large block on its own (mmap). With memory locked,
/// either would turn a later allocation on a loop's path into system calls
/// and page faults: ONNX Runtime's run and rapier's step still allocate
/// inside a tick. This keeps those allocations on heap pages that are
/// already mapped and locked, as ROS 2's rttest (`lock_and_prefault_dynamic`)
/// does for its real-time demos. The cost is a heap that stays at its peak.
fn keep_heap_in_place() {
    #[cfg(target_env = "gnu")]
    // SAFETY: mallopt takes two integers; a refused option returns 0 and changes nothing.
    unsafe {
        libc::mallopt(libc::M_TRIM_THRESHOLD, -1);
        libc::mallopt(libc::M_MMAP_MAX, 0);
    }
}

/// Asks for what `config` says on the calling thread; falls back and says why.
pub fn make_current_thread_realtime(config: &RealtimeConfig) -> RealtimeReport {
    let mut problems = Vec::new();
    let memory_locked = if config.lock_memory {
        match lock_memory() {
            Ok(()) => true,
            Err(e) => {
                problems.push(format!("memory not locked (mlockall: {e})"));
                false
            }
        }
    } else {
        false
    };
    if config.thread_priority > 0
        && let Err(e) = set_fifo(config.thread_priority)
    {
        problems.push(format!("SCHED_FIFO {} refused ({e}): the loop runs at normal scheduling", config.thread_priority));
    }
    let (policy, priority) = current_scheduling();
    let scheduling = if policy == libc::SCHED_FIFO { format!("SCHED_FIFO {priority}") } else { policy_name(policy).to_string() };
    let warning = (!problems.is_empty()).then(|| format!("{}; {FIX}", problems.join("; ")));
    RealtimeReport { scheduling, memory_locked, warning }
}

/// Runs `f` with the calling thread on SCHED_FIFO at `priority` (0: as it
/// is), then puts the thread back. Threads that `f` starts inherit the
/// policy: creating a node inside puts the DDS threads (RustDDS's event loop,
/// which sends every sample a writer writes, and its discovery) on real-time
/// scheduling below the control loop, as `chrt -f` does for a whole ROS 2
/// process. Without the permission, `f` runs as it would have.
pub fn spawning_threads_at<T>(priority: u8, f: impl FnOnce() -> T) -> T {
    if priority == 0 {
        return f();
    }
    let before = current_scheduling();
    let raised = set_fifo(priority).is_ok();
    let out = f();
    if raised {
        let param = libc::sched_param { sched_priority: before.1 };
        // SAFETY: as in set_fifo; back to the policy the thread had.
        unsafe { libc::pthread_setschedparam(libc::pthread_self(), before.0, &param) };
    }
    out
}

/// The priority of a node's DDS threads for a loop at `loop_priority`: ten
/// below it (at least 1), so that the loop preempts them and they preempt
/// everything at normal scheduling.
pub fn dds_priority(loop_priority: u8) -> u8 {
    if loop_priority == 0 { 0 } else { loop_priority.saturating_sub(10).max(1) }
}

fn monotonic_ns() -> i64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: ts is a valid out-pointer.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec * 1_000_000_000 + ts.tv_nsec
}

/// Sleeps until CLOCK_MONOTONIC reads `deadline_ns` (absolute: no drift).
fn sleep_until_ns(deadline_ns: i64) {
    let ts = libc::timespec { tv_sec: deadline_ns / 1_000_000_000, tv_nsec: deadline_ns % 1_000_000_000 };
    // SAFETY: ts is valid; EINTR resumes to the same absolute deadline.
    while unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) } == libc::EINTR {}
}

/// One wake-up of a real-time loop.
#[derive(Debug, Clone, Copy)]
pub struct RtTick {
    /// Index of the deadline this tick serves (1 for the first).
    pub index: u64,
    /// How late the thread woke after its deadline.
    pub lateness: Duration,
    /// Deadlines skipped because the body overran them (not served in a burst).
    pub skipped: u64,
}

/// Counters a real-time loop keeps for the status topic, readable from any thread.
#[derive(Debug, Default)]
pub struct LoopCounters {
    pub ticks: AtomicU64,
    pub skipped: AtomicU64,
    /// Largest lateness since the last `take_max_lateness` [ns].
    max_lateness_ns: AtomicU64,
}

impl LoopCounters {
    fn record(&self, tick: &RtTick) {
        self.ticks.fetch_add(1, Ordering::Relaxed);
        self.skipped.fetch_add(tick.skipped, Ordering::Relaxed);
        self.max_lateness_ns.fetch_max(tick.lateness.as_nanos() as u64, Ordering::Relaxed);
    }

    /// The largest lateness since the previous call, and reset.
    pub fn take_max_lateness(&self) -> Duration {
        Duration::from_nanos(self.max_lateness_ns.swap(0, Ordering::Relaxed))
    }
}

/// A running real-time loop: its thread, its report, and the stop flag.
pub struct RtLoop {
    pub report: RealtimeReport,
    pub counters: Arc<LoopCounters>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl RtLoop {
    /// Starts `body` on its own thread named `name`, once per `period` on
    /// absolute deadlines (the first one period from now), until [`RtLoop::stop`]
    /// or `body` returns false. Returns once the thread has its scheduling,
    /// so the caller can log the report.
    pub fn spawn<F>(name: &str, period: Duration, config: RealtimeConfig, mut body: F) -> std::io::Result<RtLoop>
    where
        F: FnMut(RtTick) -> bool + Send + 'static,
    {
        assert!(!period.is_zero(), "a real-time loop needs a non-zero period");
        let stop = Arc::new(AtomicBool::new(false));
        let counters = Arc::new(LoopCounters::default());
        let (report_tx, report_rx) = std::sync::mpsc::sync_channel(1);
        let (thread_stop, thread_counters) = (stop.clone(), counters.clone());
        let period_ns = period.as_nanos() as i64;
        let thread = std::thread::Builder::new().name(name.into()).spawn(move || {
            let _ = report_tx.send(make_current_thread_realtime(&config));
            let start = monotonic_ns();
            let mut index: i64 = 0;
            while !thread_stop.load(Ordering::Acquire) {
                index += 1;
                let mut deadline = start + period_ns * index;
                let mut skipped = 0;
                let now = monotonic_ns();
                if now > deadline + period_ns {
                    skipped = (now - deadline) / period_ns;
                    index += skipped;
                    deadline = start + period_ns * index;
                }
                sleep_until_ns(deadline);
                let tick = RtTick { index: index as u64, lateness: Duration::from_nanos((monotonic_ns() - deadline).max(0) as u64), skipped: skipped as u64 };
                thread_counters.record(&tick);
                if !body(tick) {
                    break;
                }
            }
        })?;
        let report = report_rx.recv().map_err(|_| std::io::Error::other("the real-time thread ended before it started"))?;
        Ok(RtLoop { report, counters, stop, thread: Some(thread) })
    }

    /// Says the report in the log: info when real-time, one warning with the fix when not.
    pub fn log(&self, what: &str) {
        match &self.report.warning {
            None => tracing::info!("{what}: real-time thread ({}, memory locked: {})", self.report.scheduling, self.report.memory_locked),
            Some(w) => tracing::warn!("{what}: {w}"),
        }
    }

    /// Waits for the loop to end by itself (its body returned false).
    pub fn join(mut self) {
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }

    /// Stops the loop after its current tick and waits for the thread.
    pub fn stop(mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for RtLoop {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
    }
}

/// Starts the thread that publishes what a real-time loop writes, named
/// `name`, one priority below the loop's `config` (normal scheduling when the
/// loop asks for it), and returns it with the [`Wake`] the loop calls after
/// each tick. `body` gets the same wake-up to wait on.
pub fn spawn_publisher<T: Send + 'static>(name: &str, config: RealtimeConfig, body: impl FnOnce(Wake) -> T + Send + 'static) -> std::io::Result<(std::thread::JoinHandle<T>, Wake)> {
    let (wake_tx, wake_rx) = std::sync::mpsc::sync_channel(1);
    let thread = std::thread::Builder::new().name(name.into()).spawn(move || {
        let wake = Wake::for_current_thread();
        let _ = wake_tx.send(wake.clone());
        let below = config.thread_priority.saturating_sub(1).max(u8::from(config.thread_priority > 0));
        make_current_thread_realtime(&RealtimeConfig { thread_priority: below, lock_memory: false });
        body(wake)
    })?;
    let wake = wake_rx.recv().map_err(|_| std::io::Error::other(format!("{name} ended at start")))?;
    Ok((thread, wake))
}

/// The newest value from one thread to another, never blocking either: a
/// triple buffer (the `triple_buffer` crate). The writer's old values are
/// dropped on the writer's side, so a real-time reader frees nothing.
pub fn latest<T: Clone + Send>(initial: T) -> (triple_buffer::Input<T>, triple_buffer::Output<T>) {
    triple_buffer::triple_buffer(&initial)
}

/// Wakes a publishing thread from a real-time loop without a lock: the loop
/// calls [`Wake::wake`] (an atomic flag and, if the thread sleeps, a futex
/// wake), the thread waits in [`Wake::wait`].
#[derive(Clone)]
pub struct Wake {
    pending: Arc<AtomicBool>,
    thread: std::thread::Thread,
}

impl Wake {
    /// A wake-up for the calling thread (the one that will wait).
    pub fn for_current_thread() -> Wake {
        Wake { pending: Arc::new(AtomicBool::new(false)), thread: std::thread::current() }
    }

    pub fn wake(&self) {
        self.pending.store(true, Ordering::Release);
        self.thread.unpark();
    }

    /// Waits for a wake-up, at most `timeout`; true if one came.
    pub fn wait(&self, timeout: Duration) -> bool {
        if !self.pending.swap(false, Ordering::AcqRel) {
            std::thread::park_timeout(timeout);
            return self.pending.swap(false, Ordering::AcqRel);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    /// After the heap is told to stay in place, an 8 MB block comes from the
    /// heap, not from a mapping of its own (glibc maps blocks over 128 KB).
    #[cfg(target_env = "gnu")]
    #[test]
    fn a_large_allocation_maps_nothing_once_the_heap_stays_in_place() {
        // SAFETY: mallinfo2 only reads malloc's counters.
        let mapped_blocks = || unsafe { libc::mallinfo2() }.hblks;
        keep_heap_in_place();
        let before = mapped_blocks();
        let block = std::hint::black_box(vec![1u8; 8 << 20]);
        assert_eq!(mapped_blocks(), before, "the 8 MB block has a mapping of its own");
        drop(block);
    }

    #[test]
    fn loop_keeps_absolute_deadlines_and_reports_its_scheduling() {
        let stamps = Arc::new(Mutex::new(Vec::new()));
        let seen = stamps.clone();
        let config = RealtimeConfig { thread_priority: 50, lock_memory: false };
        let rt = RtLoop::spawn("rt-test", Duration::from_millis(5), config, move |tick| {
            seen.lock().unwrap().push((tick.index, std::time::Instant::now(), current_scheduling()));
            tick.index < 40
        })
        .unwrap();
        let report = rt.report.clone();
        let counters = rt.counters.clone();
        rt.join();
        let stamps = stamps.lock().unwrap();
        // A tick that found its deadline past is skipped and counted, not
        // run late (a loaded machine skips some even under SCHED_FIFO).
        let (first, last) = (stamps[0], *stamps.last().unwrap());
        assert!((40..45).contains(&last.0), "the loop ends on the first tick from 40 on: {}", last.0);
        assert!(stamps.windows(2).all(|w| w[1].0 > w[0].0), "tick indices only grow");
        assert_eq!(stamps.len() as u64 + counters.skipped.load(std::sync::atomic::Ordering::Relaxed), last.0, "every tick run or counted as skipped");
        // Absolute deadlines: tick n is 5 (n - 1) ms after tick 1, whatever the scheduling.
        let (span, expected) = (last.1 - first.1, Duration::from_millis(5 * (last.0 - first.0)));
        assert!(span + Duration::from_millis(5) >= expected && span < expected + Duration::from_millis(200), "{} ticks of 5 ms spanned {span:?}", last.0 - first.0);
        // What the thread reports is what the kernel says it has.
        let (policy, priority) = stamps[0].2;
        if report.is_realtime() {
            assert_eq!((policy, priority), (libc::SCHED_FIFO, 50));
            assert_eq!(report.scheduling, "SCHED_FIFO 50");
            assert!(report.warning.is_none());
        } else {
            assert_eq!(policy, libc::SCHED_OTHER);
            assert!(report.warning.as_deref().is_some_and(|w| w.contains("rtprio")), "{report:?}");
        }
    }

    #[test]
    fn priority_zero_asks_for_normal_scheduling() {
        let config = RealtimeConfig { thread_priority: 0, lock_memory: false };
        let rt = RtLoop::spawn("rt-normal", Duration::from_millis(1), config, |tick| tick.index < 3).unwrap();
        assert_eq!(rt.report, RealtimeReport { scheduling: "SCHED_OTHER".into(), memory_locked: false, warning: None });
        rt.stop();
    }

    #[test]
    fn threads_started_inside_inherit_the_priority_and_the_caller_gets_its_own_back() {
        let before = current_scheduling();
        let inner = spawning_threads_at(40, || std::thread::spawn(current_scheduling).join().unwrap());
        assert_eq!(current_scheduling(), before);
        if make_current_thread_realtime(&RealtimeConfig { thread_priority: 0, lock_memory: false }).warning.is_none() && inner.0 == libc::SCHED_FIFO {
            assert_eq!(inner, (libc::SCHED_FIFO, 40));
        } else {
            assert_eq!(inner, before, "without the permission nothing changes");
        }
        assert_eq!(dds_priority(50), 40);
        assert_eq!(dds_priority(5), 1);
        assert_eq!(dds_priority(0), 0);
    }

    #[test]
    fn priorities_above_99_are_refused() {
        assert!(RealtimeConfig { thread_priority: 100, lock_memory: true }.validate().unwrap_err().to_string().contains("0..=99"));
        assert!(RealtimeConfig::default().validate().is_ok());
    }

    #[test]
    fn overrun_deadlines_are_skipped_and_counted() {
        let config = RealtimeConfig { thread_priority: 0, lock_memory: false };
        let rt = RtLoop::spawn("rt-overrun", Duration::from_millis(2), config, |tick| {
            if tick.index == 2 {
                std::thread::sleep(Duration::from_millis(9));
            }
            tick.index < 10
        })
        .unwrap();
        let counters = rt.counters.clone();
        rt.join();
        assert!(counters.skipped.load(Ordering::Relaxed) >= 3, "a 9 ms overrun of a 2 ms loop skips deadlines");
    }

    #[test]
    fn latest_hands_over_the_newest_value() {
        let (mut input, mut output) = latest(0u32);
        input.write(1);
        input.write(2);
        assert_eq!(*output.read(), 2);
        assert!(!output.updated());
    }

    #[test]
    fn wake_reaches_a_waiting_thread() {
        let (tx, rx) = std::sync::mpsc::channel();
        let waiter = std::thread::spawn(move || {
            let wake = Wake::for_current_thread();
            tx.send(wake.clone()).unwrap();
            wake.wait(Duration::from_secs(5))
        });
        rx.recv().unwrap().wake();
        assert!(waiter.join().unwrap());
    }
}
