//! The policy node: inputs in, observation built by `acro_obs`, actions
//! from the model, joint targets out; silent (and saying why) when an input
//! is stale, so the bridge's watchdog can act.

use crate::config::PolicyConfig;
use crate::inputs::REQUIRED;
pub use crate::step::{Arrival, PolicyCore, PolicyState, SensorSet};
use acro_model::ModelInfo;
use acro_msgs::acrobotics_msgs::{FootContacts, PolicyStatus};
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::geometry_msgs::{PoseArray, Twist};
use acro_msgs::grid_map_msgs::GridMap;
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::{Imu, JointState};
use acro_msgs::std_msgs::Header;
use acro_node::rt::{LoopCounters, RealtimeReport};
use acro_node::{AcroNode, Delivered, Events, NodeSettings, Pub, QosPreset, Rate, RtLoop, Sub, SubscriptionStats};
use acro_policy::PolicyRuntime;
use acro_robot::JOINT_NAMES;
use acro_robot_io::topics;
use anyhow::Result;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

struct Subscriptions {
    joint_states: Sub<JointState>,
    imu: Sub<Imu>,
    odometry: Sub<Odometry>,
    foot_contacts: Sub<FootContacts>,
    elevation_map: Sub<GridMap>,
    cmd_vel: Sub<Twist>,
    /// /course/goals twice: a transient-local reader gets a latched
    /// publisher's goals even when it joins late, and a volatile one matches
    /// a publisher with ROS 2's default QoS (volatile), which a
    /// transient-local reader never matches. A latched publisher's sample
    /// reaches both: the second copy (same writer, same sequence number) is skipped.
    goals: Sub<PoseArray>,
    goals_volatile: Sub<PoseArray>,
    last_goals_sample: std::cell::Cell<Option<(ros2_client::Gid, i64)>>,
}

impl Subscriptions {
    /// A goals sample not taken yet (None for the second copy of one).
    fn fresh_goals(&self, (message, info): (PoseArray, ros2_client::MessageInfo)) -> Option<PoseArray> {
        let id = (info.publisher_gid(), info.sequence_number());
        (self.last_goals_sample.replace(Some(id)) != Some(id)).then_some(message)
    }

    /// Every input as one event stream: the one list of the node's inputs.
    fn events(&self) -> Events<'_, Arrival> {
        Events::new()
            .input(&self.joint_states, |m, _| Some(Arrival::JointStates(m)))
            .input(&self.imu, |m, _| Some(Arrival::Imu(m)))
            .input(&self.odometry, |m, _| Some(Arrival::Odometry(m)))
            .input(&self.foot_contacts, |m, _| Some(Arrival::FootContacts(m)))
            .input(&self.elevation_map, |m, _| Some(Arrival::ElevationMap(m)))
            .input(&self.cmd_vel, |m, _| Some(Arrival::CmdVel(m)))
            .input(&self.goals, |m, info| self.fresh_goals((m, info)).map(Arrival::Goals))
            .input(&self.goals_volatile, |m, info| self.fresh_goals((m, info)).map(Arrival::Goals))
    }
}

/// One arrival from DDS: applied, or refused on its own subscription (counted, logged).
fn apply(sensors: &mut SensorSet, now: Time, delivered: Delivered<'_, Arrival>) {
    if let Err(reason) = sensors.apply(now, delivered.event) {
        delivered.from.refuse(&reason);
    }
}

/// Everything waiting, without blocking.
fn drain(events: &mut Events<'_, Arrival>, sensors: &mut SensorSet, now: Time) {
    while let Some(delivered) = events.try_next() {
        apply(sensors, now, delivered);
    }
}

fn targets_message(targets: &[f64; 12], stamp: Time) -> JointState {
    JointState { header: Header::new(stamp, ""), name: JOINT_NAMES.iter().map(|s| s.to_string()).collect(), position: targets.to_vec(), ..Default::default() }
}

/// What one tick of the loop did, for the publisher and the status topic.
/// The real-time loop writes it in place into a triple buffer's back
/// buffer, so every field is written every tick and strings keep their capacity.
#[derive(Debug, Clone, Default)]
pub struct StepReport {
    /// Targets of this tick and their stamp; None when the node is silent.
    pub targets: Option<([f64; 12], Time)>,
    pub tick: u64,
    /// Why there are no targets (empty when there are).
    pub inactive_reason: String,
    pub input_ages: [f64; 5],
    pub steps: u64,
    pub skipped_stale: u64,
    pub nonfinite_actions: u64,
    pub inference_time: Duration,
    pub lateness: Duration,
}

/// One tick of the periodic loop: targets from the newest sensor set unless
/// an input is stale. The real-time thread and the sim-time loop both run it.
pub fn periodic_step(core: &mut PolicyCore, sensors: &SensorSet, now: Time, max_input_age: f64, report: &mut StepReport) {
    use std::fmt::Write;
    report.targets = None;
    report.input_ages = sensors.inputs.ages(now);
    if sensors.inputs.write_stale_reason(now, max_input_age, &mut report.inactive_reason) {
        core.skipped_stale += 1;
    } else {
        match core.act(sensors) {
            Ok(targets) => report.targets = Some((targets, now)),
            Err(e) => {
                let _ = write!(report.inactive_reason, "{e}");
            }
        }
    }
    report.steps = core.step.steps;
    report.skipped_stale = core.skipped_stale;
    report.nonfinite_actions = core.step.nonfinite_actions;
    report.inference_time = core.step.last_inference;
}

/// Per subscription: (topic, malformed, refused), in topic order.
type InputCounts = Vec<(String, u64, u64)>;

fn input_counts(counters: &[(String, Arc<SubscriptionStats>)]) -> InputCounts {
    counters
        .iter()
        .map(|(topic, s)| {
            let s = s.snapshot();
            (topic.clone(), s.malformed, s.dropped)
        })
        .collect()
}

/// How the loop runs, for the status topic.
struct LoopInfo {
    scheduling: String,
    memory_locked: bool,
    counters: Arc<LoopCounters>,
}

/// The model as the status topic names it.
struct ModelName {
    path: String,
    format_version: u32,
}

impl ModelName {
    fn of(runtime: &PolicyRuntime) -> ModelName {
        ModelName { path: runtime.path.display().to_string(), format_version: runtime.info.format_version }
    }
}

fn status(model: &ModelName, report: &StepReport, now: Time, loop_info: &LoopInfo, counts: &InputCounts) -> PolicyStatus {
    let (malformed, refused) = counts.iter().fold((0, 0), |(m, r), (_, a, b)| (m + a, r + b));
    PolicyStatus {
        header: Header::new(now, ""),
        model: model.path.clone(),
        model_format_version: model.format_version,
        active: report.inactive_reason.is_empty(),
        inactive_reason: report.inactive_reason.clone(),
        inference_time_us: report.inference_time.as_secs_f64() * 1e6,
        period_error_us: report.lateness.as_secs_f64() * 1e6,
        input_names: REQUIRED.iter().map(|s| s.to_string()).collect(),
        input_ages: report.input_ages.iter().map(|a| if a.is_finite() { *a } else { -1.0 }).collect(),
        steps: report.steps,
        skipped_stale: report.skipped_stale,
        malformed_messages: malformed,
        nonfinite_actions: report.nonfinite_actions,
        refused_messages: refused,
        counted_inputs: counts.iter().map(|(t, _, _)| t.clone()).collect(),
        input_malformed: counts.iter().map(|(_, m, _)| *m).collect(),
        input_refused: counts.iter().map(|(_, _, r)| *r).collect(),
        loop_scheduling: loop_info.scheduling.clone(),
        memory_locked: loop_info.memory_locked,
        period_error_max_us: loop_info.counters.take_max_lateness().as_secs_f64() * 1e6,
        deadlines_missed: loop_info.counters.skipped.load(Ordering::Relaxed),
    }
}

/// Says a change between publishing and silent once, in the log.
fn log_change(was: &str, now: &str) {
    if was != now {
        if now.is_empty() {
            tracing::info!("publishing targets");
        } else if !was.starts_with(now.split(' ').next().unwrap_or("")) || was.is_empty() {
            tracing::warn!("not publishing targets: {now}");
        }
    }
}

pub async fn run(config: PolicyConfig, settings: NodeSettings) -> Result<()> {
    config.validate()?;
    let runtime = PolicyRuntime::load_with(&config.model, &ModelInfo::standard(), config.inference)?;
    tracing::info!("policy: {} ({} mode, inputs older than {} s stop the targets; the {:?} engine computes it)", config.model.display(), config.mode, config.max_input_age, runtime.engine());
    // A real-time loop gets real-time DDS threads (below it); sim-paced loops keep normal ones.
    let realtime_loop = !config.lockstep() && !settings.use_sim_time;
    let dds_priority = if realtime_loop { acro_node::rt::dds_priority(config.thread_priority) } else { 0 };
    let mut node = acro_node::rt::spawning_threads_at(dds_priority, || AcroNode::new(settings))?;
    let subs = Subscriptions {
        joint_states: node.subscribe_to(&topics::JOINT_STATES)?,
        imu: node.subscribe_to(&topics::IMU)?,
        odometry: node.subscribe_to(&topics::ODOMETRY)?,
        foot_contacts: node.subscribe_to(&topics::FOOT_CONTACTS)?,
        elevation_map: node.subscribe_to(&topics::ELEVATION_MAP)?,
        cmd_vel: node.subscribe_to(&topics::CMD_VEL)?,
        goals: node.subscribe_to(&topics::COURSE_GOALS)?,
        goals_volatile: node.subscribe(topics::COURSE_GOALS.name, QosPreset::Default)?,
        last_goals_sample: Default::default(),
    };
    let publishers = Publishers { targets: node.publisher_for(&topics::JOINT_TARGETS)?, status: node.publisher_for(&topics::POLICY_STATUS)? };
    if !runtime.info.layout.masked.is_empty() {
        // An input ablation's model: it was trained with these inputs as zeros.
        tracing::info!("policy: the model takes {:?} as zeros", runtime.info.layout.masked);
    }
    let counters = node.subscription_counters();
    let publishers = if config.lockstep() || node.clock().is_sim() {
        run_on_one_thread(&config, &node, &subs, publishers, runtime, &counters).await
    } else {
        run_realtime(&config, &node, &subs, publishers, runtime, counters).await?
    };
    tracing::info!("policy stopped; inputs {:?}", node.subscription_stats());
    drop(subs);
    drop(publishers);
    node.close().await;
    Ok(())
}

struct Publishers {
    targets: Pub<JointState>,
    status: Pub<PolicyStatus>,
}

/// Lock-step (act on each complete sensor set) and sim-time loops: the
/// sim's clock paces them, so they need no real-time thread.
async fn run_on_one_thread(config: &PolicyConfig, node: &AcroNode, subs: &Subscriptions, publishers: Publishers, runtime: PolicyRuntime, counters: &[(String, Arc<SubscriptionStats>)]) -> Publishers {
    let mut state = PolicyState::new(runtime, config.velocity_command);
    let period = Duration::from_secs_f64(state.core.runtime().info.control_period);
    let loop_info = LoopInfo { scheduling: "SCHED_OTHER (sim-paced)".into(), memory_locked: false, counters: Arc::default() };
    let mut rate = Rate::new(node.clock(), period);
    let mut report = StepReport { inactive_reason: "starting".into(), ..Default::default() };
    let mut last_status = Instant::now() - Duration::from_secs(10);
    let mut last_trigger: Option<i64> = None;
    let period_ns = (state.core.runtime().info.control_period * 1e9).round() as i64;
    let mut events = subs.events();
    loop {
        let was = report.inactive_reason.clone();
        if config.lockstep() {
            tokio::select! {
                delivered = events.next() => apply(&mut state.sensors, node.now(), delivered),
                _ = tokio::time::sleep(Duration::from_secs(1)) => {}
                _ = acro_node::shutdown_signal() => break,
            }
            let now = node.now();
            drain(&mut events, &mut state.sensors, now);
            // Act as soon as a complete sensor set for a control period is in.
            if let Some(stamp) = state.sensors.inputs.complete_set(period_ns, last_trigger) {
                report.input_ages = state.sensors.inputs.ages(now);
                report.inactive_reason.clear();
                match state.act() {
                    Ok(targets) => {
                        publishers.targets.publish(targets_message(&targets, stamp));
                        last_trigger = Some(stamp.to_nanos());
                    }
                    Err(e) => report.inactive_reason = e.to_string(),
                }
                report.steps = state.core.step.steps;
                report.nonfinite_actions = state.core.step.nonfinite_actions;
                report.inference_time = state.core.step.last_inference;
            }
        } else {
            tokio::select! {
                tick = rate.tick() => report.lateness = tick.lateness,
                _ = acro_node::shutdown_signal() => break,
            }
            let now = node.now();
            drain(&mut events, &mut state.sensors, now);
            periodic_step(&mut state.core, &state.sensors, now, config.max_input_age, &mut report);
            if let Some((targets, stamp)) = &report.targets {
                publishers.targets.publish(targets_message(targets, *stamp));
            }
        }
        log_change(&was, &report.inactive_reason);
        if last_status.elapsed() >= Duration::from_secs(1) || was.is_empty() != report.inactive_reason.is_empty() {
            publishers.status.publish(status(&ModelName::of(state.core.runtime()), &report, node.now(), &loop_info, &input_counts(counters)));
            last_status = Instant::now();
        }
    }
    tracing::info!("{} steps ({} skipped on stale inputs), {} sim restarts", state.core.step.steps, state.core.skipped_stale, state.core.restarts);
    publishers
}

/// The periodic wall-time loop on its real-time thread. The DDS side takes
/// messages in and hands the newest sensor set over through a triple
/// buffer; the loop hands each tick's report to a publishing thread the same
/// way and wakes it. Neither side ever waits for the other.
async fn run_realtime(
    config: &PolicyConfig,
    node: &AcroNode,
    subs: &Subscriptions,
    publishers: Publishers,
    runtime: PolicyRuntime,
    counters: Vec<(String, Arc<SubscriptionStats>)>,
) -> Result<Publishers> {
    let period = Duration::from_secs_f64(runtime.info.control_period);
    let realtime = config.realtime();
    let mut sensors = SensorSet::new(config.velocity_command);
    let (mut sensors_in, mut sensors_out) = acro_node::rt::latest(sensors.clone());
    let (mut reports_in, mut reports_out) = acro_node::rt::latest(StepReport { inactive_reason: String::with_capacity(256), ..Default::default() });
    let model = ModelName::of(&runtime);
    let stop = Arc::new(AtomicBool::new(false));
    // The publishing thread, just below the loop: targets as soon as the loop
    // wrote them, status once a second and on change.
    let publisher_stop = stop.clone();
    let loop_setup = Arc::new(std::sync::OnceLock::<(RealtimeReport, Arc<LoopCounters>)>::new());
    let publisher_setup = loop_setup.clone();
    let (publisher, wake) = acro_node::rt::spawn_publisher("policy-out", realtime, move |wake| {
        let mut was = String::from("starting");
        let mut last_status = Instant::now() - Duration::from_secs(10);
        let mut last_tick = 0;
        while !publisher_stop.load(Ordering::Acquire) {
            wake.wait(Duration::from_millis(100));
            reports_out.update();
            let report = reports_out.output_buffer_mut();
            if report.tick == last_tick {
                continue;
            }
            last_tick = report.tick;
            if let Some((targets, stamp)) = &report.targets {
                publishers.targets.publish(targets_message(targets, *stamp));
            }
            log_change(&was, &report.inactive_reason);
            let changed = was.is_empty() != report.inactive_reason.is_empty();
            was.clone_from(&report.inactive_reason);
            if (last_status.elapsed() >= Duration::from_secs(1) || changed)
                && let Some((rt, ticks)) = publisher_setup.get()
            {
                let loop_info = LoopInfo { scheduling: rt.scheduling.clone(), memory_locked: rt.memory_locked, counters: ticks.clone() };
                publishers.status.publish(status(&model, report, acro_node::clock::wall_now(), &loop_info, &input_counts(&counters)));
                last_status = Instant::now();
            }
        }
        publishers
    })?;
    let mut core = PolicyCore::new(runtime);
    let max_input_age = config.max_input_age;
    let rt = RtLoop::spawn("policy-rt", period, realtime, move |tick| {
        let sensors = sensors_out.read();
        let report = reports_in.input_buffer_mut();
        periodic_step(&mut core, sensors, acro_node::clock::wall_now(), max_input_age, report);
        report.tick = tick.index;
        report.lateness = tick.lateness;
        reports_in.publish();
        wake.wake();
        true
    })?;
    rt.log("policy loop");
    let _ = loop_setup.set((rt.report.clone(), rt.counters.clone()));
    let mut events = subs.events();
    loop {
        tokio::select! {
            delivered = events.next() => {
                let now = node.now();
                apply(&mut sensors, now, delivered);
                drain(&mut events, &mut sensors, now);
                sensors_in.write(sensors.clone());
            }
            _ = acro_node::shutdown_signal() => break,
        }
    }
    rt.stop();
    stop.store(true, Ordering::Release);
    publisher.join().map_err(|_| anyhow::anyhow!("the publishing thread panicked"))
}
