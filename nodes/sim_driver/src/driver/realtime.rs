//! Realtime mode: the physics steps on a real-time thread (SCHED_FIFO,
//! absolute deadlines). The DDS side reads the messages, resolves targets
//! and builds resets, and hands the stepping thread only what it can take
//! without allocating: plain targets and a ready-made world. The stepping
//! thread fills recycled frames, which a publishing thread turns into
//! messages and gives back. Channels are std's bounded (lock-free array)
//! ones; nothing on the tick waits on a lock.

use super::{Frame, Inputs, Outputs, Rebuilt, SimEvent, World, controller_targets, note_target_report, reset_seed};
use crate::config::{Divisors, SimDriverConfig};
use crate::targets::{ResolvedTargets, resolve_targets};
use acro_robot::PHYSICS_DT;
use anyhow::Result;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::time::Duration;

/// Frames in circulation between the stepping and publishing threads: how
/// far (in 5 ms steps) publishing may fall behind before frames are dropped.
pub const FRAME_POOL: usize = 128;

/// What the DDS side hands the stepping thread.
pub enum Command {
    Targets(ResolvedTargets),
    /// A world built for the reset's seed: the thread swaps it in and sends
    /// the old one back to be freed elsewhere.
    Reset(Box<Rebuilt>),
}

/// The stepping thread's side.
pub struct Stepper {
    divisors: Divisors,
    commands: Receiver<Command>,
    frames: SyncSender<Frame>,
    spare_frames: Receiver<Frame>,
    retired: SyncSender<Box<Rebuilt>>,
    frames_dropped: Arc<AtomicU64>,
}

/// The other ends: the DDS side sends commands, the publisher takes frames,
/// gives them back, and frees the worlds that resets replaced.
pub struct StepperPorts {
    pub commands: SyncSender<Command>,
    pub frames: Receiver<Frame>,
    pub spare_frames: SyncSender<Frame>,
    pub retired: Receiver<Box<Rebuilt>>,
    pub frames_dropped: Arc<AtomicU64>,
}

impl Stepper {
    /// A stepper for `world` with [`FRAME_POOL`] frames grown to its size.
    pub fn new(world: &World, divisors: Divisors) -> (Stepper, StepperPorts) {
        let (commands_tx, commands) = sync_channel(256);
        let (frames, frames_rx) = sync_channel(FRAME_POOL);
        let (spare_tx, spare_frames) = sync_channel(FRAME_POOL);
        let (retired, retired_rx) = sync_channel(8);
        for _ in 0..FRAME_POOL {
            spare_tx.try_send(Frame::for_world(world)).expect("the pool fits its channel");
        }
        let frames_dropped = Arc::new(AtomicU64::new(0));
        let stepper = Stepper { divisors, commands, frames, spare_frames, retired, frames_dropped: frames_dropped.clone() };
        (stepper, StepperPorts { commands: commands_tx, frames: frames_rx, spare_frames: spare_tx, retired: retired_rx, frames_dropped })
    }

    /// One tick: the commands that came, one physics step, its frame out.
    /// Allocates and frees nothing once the world's buffers have grown
    /// (`tests/realtime_allocations.rs`).
    pub fn tick(&mut self, world: &mut World) {
        while let Ok(command) = self.commands.try_recv() {
            match command {
                Command::Targets(targets) => world.apply_targets(&targets),
                Command::Reset(mut rebuilt) => {
                    world.install(&mut rebuilt);
                    // The channel is full only under a storm of resets; then
                    // this one's old world is freed here.
                    let _ = self.retired.try_send(rebuilt);
                    self.emit(world, true);
                }
            }
        }
        world.step();
        self.emit(world, false);
    }

    fn emit(&mut self, world: &mut World, force_all: bool) {
        match self.spare_frames.try_recv() {
            Ok(mut frame) => {
                world.frame_into(&self.divisors, force_all, &mut frame);
                // Never full: the channel holds the whole pool.
                let _ = self.frames.try_send(frame);
            }
            Err(_) => {
                self.frames_dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

pub(super) async fn run_realtime(config: &SimDriverConfig, mut world: World, inputs: &Inputs, outputs: Outputs, end_steps: Option<u64>) -> Result<(Outputs, u64, f64)> {
    let (mut stepper, ports) = Stepper::new(&world, config.divisors()?);
    let StepperPorts { commands, frames, spare_frames, retired, frames_dropped } = ports;
    let (finished, steps) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicU64::new(0)));
    let stop = Arc::new(AtomicBool::new(false));
    let publisher_stop = stop.clone();
    let realtime = config.realtime();
    let (publisher, wake) = acro_node::rt::spawn_publisher("sim-out", realtime, move |wake| {
        let (started, mut last_report) = (std::time::Instant::now(), std::time::Instant::now());
        loop {
            let stopping = publisher_stop.load(Ordering::Acquire);
            wake.wait(Duration::from_millis(50));
            while let Ok(frame) = frames.try_recv() {
                outputs.publish_frame(&frame);
                if last_report.elapsed() >= Duration::from_secs(5) {
                    last_report = std::time::Instant::now();
                    let sim_time = frame.stamp.as_secs_f64();
                    tracing::info!("sim time {sim_time:.1} s, real-time factor {:.2}", sim_time / started.elapsed().as_secs_f64());
                }
                let _ = spare_frames.try_send(frame);
            }
            while let Ok(old_world) = retired.try_recv() {
                drop(old_world);
            }
            if stopping {
                break outputs;
            }
        }
    })?;
    let (loop_finished, loop_steps) = (finished.clone(), steps.clone());
    let (model, mut seed) = (world.model.clone(), world.seed);
    let period = Duration::from_secs_f64(PHYSICS_DT / config.real_time_factor);
    let rt = acro_node::RtLoop::spawn("sim-rt", period, realtime, move |_| {
        stepper.tick(&mut world);
        wake.wake();
        loop_steps.store(world.steps, Ordering::Relaxed);
        let done = end_steps.is_some_and(|end| world.steps >= end);
        if done {
            loop_finished.store(true, Ordering::Release);
        }
        !done
    })?;
    rt.log("sim stepping");
    let hand = |command: Command| {
        if commands.try_send(command).is_err() {
            tracing::warn!("the stepping thread is behind: a command was dropped");
        }
    };
    let targets = |stats: &acro_node::SubscriptionStats, message: &acro_msgs::sensor_msgs::JointState| {
        let (resolved, report) = resolve_targets(message);
        note_target_report(stats, &report);
        hand(Command::Targets(resolved));
    };
    let mut events = inputs.events(Duration::from_millis(50));
    while !finished.load(Ordering::Acquire) {
        let delivered = events.next().await;
        match delivered.event {
            SimEvent::Targets(message) => targets(inputs.targets.as_ref().expect("targets come from it").stats(), &message),
            SimEvent::Controller(message) => {
                let (controller, order) = inputs.controller.as_ref().expect("commands come from it");
                match controller_targets(&message, order) {
                    Ok(message) => targets(controller.stats(), &message),
                    Err(reason) => delivered.from.refuse(&reason),
                }
            }
            SimEvent::Reset(message) => match reset_seed(seed, &message).and_then(|next| Rebuilt::new(config, &model, next)) {
                Ok(rebuilt) => {
                    seed = rebuilt.seed;
                    hand(Command::Reset(Box::new(rebuilt)));
                }
                Err(e) => tracing::warn!("{e:#}"),
            },
            SimEvent::Tick | SimEvent::Idle => {}
            SimEvent::Shutdown => break,
        }
    }
    drop(events);
    rt.stop();
    stop.store(true, Ordering::Release);
    let outputs = publisher.join().map_err(|_| anyhow::anyhow!("the publishing thread panicked"))?;
    let dropped = frames_dropped.load(Ordering::Relaxed);
    if dropped > 0 {
        tracing::warn!("{dropped} frames dropped: the publishing thread fell behind the stepping");
    }
    let steps = steps.load(Ordering::Relaxed);
    Ok((outputs, steps, steps as f64 * PHYSICS_DT))
}
