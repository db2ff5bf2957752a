//! The policy node: inputs in, observation built by `acro_obs`, actions
//! from the model, joint targets out; silent (and saying why) when an input
//! is stale, so the bridge's watchdog can act.

use crate::config::PolicyConfig;
use crate::inputs::{Inputs, REQUIRED, Stamped, feet_by_name, grid_from_message, joints_by_name};
use crate::runtime::PolicyRuntime;
use acro_model::ModelInfo;
use acro_msgs::acrobotics_msgs::{FootContacts, PolicyStatus};
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::geometry_msgs::{PoseArray, Twist};
use acro_msgs::grid_map_msgs::GridMap;
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::{Imu, JointState};
use acro_msgs::std_msgs::Header;
use acro_node::{AcroNode, NodeSettings, Pub, QosPreset, Rate, Sub};
use acro_obs::{GoalTracker, GridHeights, ObservationBuilder};
use acro_robot::JOINT_NAMES;
use anyhow::Result;
use std::time::{Duration, Instant};

struct Subscriptions {
    joint_states: Sub<JointState>,
    imu: Sub<Imu>,
    odometry: Sub<Odometry>,
    foot_contacts: Sub<FootContacts>,
    elevation_map: Sub<GridMap>,
    cmd_vel: Sub<Twist>,
    goals: Sub<PoseArray>,
}

pub struct PolicyState {
    pub runtime: PolicyRuntime,
    pub builder: ObservationBuilder,
    pub goals: GoalTracker,
    pub inputs: Inputs,
    pub velocity_command: f64,
    pub steps: u64,
    pub skipped_stale: u64,
    /// Inferences whose actions were not finite (no target published).
    pub nonfinite_actions: u64,
    pub last_inference: Duration,
    pub inactive_reason: String,
}

impl PolicyState {
    pub fn new(runtime: PolicyRuntime, velocity_command: f64) -> PolicyState {
        let layout = runtime.info.layout.clone();
        PolicyState {
            runtime,
            builder: ObservationBuilder::new(layout),
            goals: GoalTracker::default(),
            inputs: Inputs::default(),
            velocity_command,
            steps: 0,
            skipped_stale: 0,
            nonfinite_actions: 0,
            last_inference: Duration::ZERO,
            inactive_reason: "starting".into(),
        }
    }

    /// One control step: observation → actions → targets.
    pub fn act(&mut self) -> Result<[f64; 12]> {
        let robot = self.inputs.robot(self.velocity_command).ok_or_else(|| anyhow::anyhow!("inputs incomplete"))?;
        self.goals.update(robot.base_position);
        let grid = self.inputs.elevation_map.as_ref().map(|s| GridHeights { grid: s.value.clone() }).ok_or_else(|| anyhow::anyhow!("no elevation map"))?;
        let obs = self.builder.build(&robot, &self.goals, &grid);
        let started = Instant::now();
        let actions = match self.runtime.act(&obs) {
            Err(e @ crate::runtime::RuntimeError::NonFinite { .. }) => {
                self.nonfinite_actions += 1;
                return Err(e.into());
            }
            other => other?,
        };
        self.last_inference = started.elapsed();
        self.builder.set_previous_action(actions);
        self.steps += 1;
        Ok(self.runtime.targets(&actions))
    }
}

/// One message of any input, applied to the state.
#[allow(clippy::large_enum_variant, reason = "one message at a time, moved straight into the state: boxing it would allocate per message")]
pub enum Arrival {
    JointStates(JointState),
    Imu(Imu),
    Odometry(Odometry),
    FootContacts(FootContacts),
    ElevationMap(GridMap),
    CmdVel(Twist),
    Goals(PoseArray),
}

/// One arrival applied to the state, or why the message is refused: the live
/// node and the offline bag path (`saturation`) take inputs the same way.
impl PolicyState {
    pub fn apply(&mut self, now: Time, arrival: Arrival) -> Result<(), String> {
        let state = self;
        match arrival {
            Arrival::JointStates(m) => match joints_by_name(&m) {
                Ok(v) => state.inputs.joint_states = Some(Stamped { value: v, arrived: now, stamp: m.header.stamp }),
                Err(reason) => return Err(reason),
            },
            Arrival::Imu(m) => {
                let o = m.orientation;
                if [o.x, o.y, o.z, o.w, m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z].iter().all(|v| v.is_finite()) {
                    let stamp = m.header.stamp;
                    state.inputs.imu = Some(Stamped { value: m, arrived: now, stamp });
                } else {
                    return Err("has non-finite values".into());
                }
            }
            Arrival::Odometry(m) => {
                let stamp = m.header.stamp;
                state.inputs.odometry = Some(Stamped { value: m, arrived: now, stamp });
            }
            Arrival::FootContacts(m) => match feet_by_name(&m) {
                Ok(v) => state.inputs.foot_contacts = Some(Stamped { value: v, arrived: now, stamp: m.header.stamp }),
                Err(reason) => return Err(reason),
            },
            Arrival::ElevationMap(m) => match grid_from_message(&m) {
                Ok(grid) => state.inputs.elevation_map = Some(Stamped { value: grid, arrived: now, stamp: m.header.stamp }),
                Err(reason) => return Err(reason),
            },
            Arrival::CmdVel(m) => {
                // Outside the trained range the policy was never taught what to
                // do: refused (counted, the previous command stays), not clamped,
                // since a clamp would turn a 0 ("stop") into walking at 0.4 m/s.
                let [lo, hi] = acro_obs::TRAINED_COMMAND_RANGE;
                if !m.linear.x.is_finite() {
                    return Err("has a non-finite speed".into());
                } else if !(lo..=hi).contains(&m.linear.x) {
                    return Err(format!("asks for {} m/s, outside the trained range [{lo}, {hi}] m/s (to stop the robot, disarm the bridge)", m.linear.x));
                } else {
                    state.velocity_command = m.linear.x;
                }
            }
            Arrival::Goals(m) => state.goals = GoalTracker::new(m.poses.iter().map(|p| [p.position.x, p.position.y, p.position.z]).collect()),
        }
        Ok(())
    }
}

/// One arrival from DDS: applied, or refused on its own subscription (counted, logged).
fn apply(subs: &Subscriptions, state: &mut PolicyState, now: Time, arrival: Arrival) {
    let refuse: &dyn Fn(&str) = match &arrival {
        Arrival::JointStates(_) => &|r| subs.joint_states.refuse(r),
        Arrival::Imu(_) => &|r| subs.imu.refuse(r),
        Arrival::Odometry(_) => &|r| subs.odometry.refuse(r),
        Arrival::FootContacts(_) => &|r| subs.foot_contacts.refuse(r),
        Arrival::ElevationMap(_) => &|r| subs.elevation_map.refuse(r),
        Arrival::CmdVel(_) => &|r| subs.cmd_vel.refuse(r),
        Arrival::Goals(_) => &|r| subs.goals.refuse(r),
    };
    if let Err(reason) = state.apply(now, arrival) {
        refuse(&reason);
    }
}

/// Everything waiting, without blocking.
fn drain(subs: &Subscriptions, state: &mut PolicyState, now: Time) {
    while let Some((m, _)) = subs.joint_states.try_recv() {
        apply(subs, state, now, Arrival::JointStates(m));
    }
    while let Some((m, _)) = subs.imu.try_recv() {
        apply(subs, state, now, Arrival::Imu(m));
    }
    while let Some((m, _)) = subs.odometry.try_recv() {
        apply(subs, state, now, Arrival::Odometry(m));
    }
    while let Some((m, _)) = subs.foot_contacts.try_recv() {
        apply(subs, state, now, Arrival::FootContacts(m));
    }
    while let Some((m, _)) = subs.elevation_map.try_recv() {
        apply(subs, state, now, Arrival::ElevationMap(m));
    }
    while let Some((m, _)) = subs.cmd_vel.try_recv() {
        apply(subs, state, now, Arrival::CmdVel(m));
    }
    while let Some((m, _)) = subs.goals.try_recv() {
        apply(subs, state, now, Arrival::Goals(m));
    }
}

/// Waits for the next message of any input (lock-step: act on arrival, not on a poll).
async fn next_arrival(subs: &Subscriptions) -> Arrival {
    tokio::select! {
        (m, _) = subs.joint_states.recv() => Arrival::JointStates(m),
        (m, _) = subs.imu.recv() => Arrival::Imu(m),
        (m, _) = subs.odometry.recv() => Arrival::Odometry(m),
        (m, _) = subs.foot_contacts.recv() => Arrival::FootContacts(m),
        (m, _) = subs.elevation_map.recv() => Arrival::ElevationMap(m),
        (m, _) = subs.cmd_vel.recv() => Arrival::CmdVel(m),
        (m, _) = subs.goals.recv() => Arrival::Goals(m),
    }
}

fn targets_message(targets: &[f64; 12], stamp: Time) -> JointState {
    JointState { header: Header::new(stamp, ""), name: JOINT_NAMES.iter().map(|s| s.to_string()).collect(), position: targets.to_vec(), ..Default::default() }
}

/// Per subscription: (topic, malformed, refused), in topic order.
type InputCounts = Vec<(String, u64, u64)>;

fn status(state: &PolicyState, now: Time, period_error: Duration, counts: &InputCounts) -> PolicyStatus {
    let (malformed, refused) = counts.iter().fold((0, 0), |(m, r), (_, a, b)| (m + a, r + b));
    PolicyStatus {
        header: Header::new(now, ""),
        model: state.runtime.path.display().to_string(),
        model_format_version: state.runtime.info.format_version,
        active: state.inactive_reason.is_empty(),
        inactive_reason: state.inactive_reason.clone(),
        inference_time_us: state.last_inference.as_secs_f64() * 1e6,
        period_error_us: period_error.as_secs_f64() * 1e6,
        input_names: REQUIRED.iter().map(|s| s.to_string()).collect(),
        input_ages: state.inputs.ages(now).iter().map(|a| if a.is_finite() { *a } else { -1.0 }).collect(),
        steps: state.steps,
        skipped_stale: state.skipped_stale,
        malformed_messages: malformed,
        nonfinite_actions: state.nonfinite_actions,
        refused_messages: refused,
        counted_inputs: counts.iter().map(|(t, _, _)| t.clone()).collect(),
        input_malformed: counts.iter().map(|(_, m, _)| *m).collect(),
        input_refused: counts.iter().map(|(_, _, r)| *r).collect(),
    }
}

pub async fn run(config: PolicyConfig, settings: NodeSettings) -> Result<()> {
    config.validate()?;
    let runtime = PolicyRuntime::load(&config.model, &ModelInfo::standard())?;
    tracing::info!("policy: {} ({} mode, inputs older than {} s stop the targets)", config.model.display(), config.mode, config.max_input_age);
    let mut node = AcroNode::new(settings)?;
    let subs = Subscriptions {
        joint_states: node.subscribe("joint_states", QosPreset::SensorData)?,
        imu: node.subscribe("imu", QosPreset::SensorData)?,
        odometry: node.subscribe("odometry", QosPreset::SensorData)?,
        foot_contacts: node.subscribe("foot_contacts", QosPreset::SensorData)?,
        elevation_map: node.subscribe("elevation_map", QosPreset::SensorData)?,
        cmd_vel: node.subscribe("cmd_vel", QosPreset::Command)?,
        goals: node.subscribe("/course/goals", QosPreset::Latched)?,
    };
    let targets_pub: Pub<JointState> = node.publisher("joint_targets", QosPreset::Command)?;
    let status_pub: Pub<PolicyStatus> = node.publisher("/policy/status", QosPreset::Latched)?;
    let layout = runtime.info.layout.clone();
    if !layout.masked.is_empty() {
        // An input ablation's model: it was trained with these inputs as zeros.
        tracing::info!("policy: the model takes {:?} as zeros", layout.masked);
    }
    let mut state = PolicyState::new(runtime, config.velocity_command);
    let period = Duration::from_secs_f64(state.runtime.info.control_period);
    let mut rate = Rate::new(node.clock(), period);
    let mut last_status = Instant::now() - Duration::from_secs(10);
    let mut last_trigger: Option<i64> = None;
    let period_ns = (state.runtime.info.control_period * 1e9).round() as i64;
    // Undecodable samples, and messages decoded but refused (a missing joint, a non-finite or out-of-range value).
    let malformed = |node: &AcroNode| -> InputCounts { node.subscription_stats().iter().map(|(topic, s)| (topic.clone(), s.malformed, s.dropped)).collect() };
    loop {
        let mut lateness = Duration::ZERO;
        if config.lockstep() {
            // Act as soon as a complete sensor set for a control period is in.
            tokio::select! {
                arrival = next_arrival(&subs) => {
                    let now = node.now();
                    apply(&subs, &mut state, now, arrival);
                }
                _ = tokio::time::sleep(Duration::from_secs(1)) => {}
                _ = acro_node::shutdown_signal() => break,
            }
        } else {
            tokio::select! {
                tick = rate.tick() => lateness = tick.lateness,
                _ = acro_node::shutdown_signal() => break,
            }
        }
        let now = node.now();
        drain(&subs, &mut state, now);
        let trigger = if config.lockstep() {
            // Act as soon as a complete sensor set for a control period is in.
            state.inputs.complete_set(period_ns, last_trigger)
        } else {
            Some(now)
        };
        let reason = if config.lockstep() { None } else { state.inputs.stale_reason(now, config.max_input_age) };
        let was_active = state.inactive_reason.is_empty();
        match (reason, trigger) {
            (Some(reason), _) => {
                if state.inactive_reason != reason && !state.inactive_reason.starts_with(reason.split(' ').next().unwrap_or("")) {
                    tracing::warn!("not publishing targets: {reason}");
                }
                state.inactive_reason = reason;
                state.skipped_stale += 1;
            }
            (None, Some(stamp)) => match state.act() {
                Ok(targets) => {
                    targets_pub.publish(targets_message(&targets, stamp));
                    last_trigger = Some(stamp.to_nanos());
                    if !was_active {
                        tracing::info!("publishing targets");
                    }
                    state.inactive_reason.clear();
                }
                Err(e) => {
                    let reason = format!("{e:#}");
                    if reason != state.inactive_reason {
                        tracing::warn!("not publishing targets: {reason}");
                    }
                    state.inactive_reason = reason;
                }
            },
            (None, None) => {}
        }
        if last_status.elapsed() >= Duration::from_secs(1) || was_active != state.inactive_reason.is_empty() {
            status_pub.publish(status(&state, now, lateness, &malformed(&node)));
            last_status = Instant::now();
        }
    }
    tracing::info!("policy stopped after {} steps ({} skipped on stale inputs); inputs {:?}", state.steps, state.skipped_stale, node.subscription_stats());
    drop(subs);
    drop(targets_pub);
    drop(status_pub);
    node.close().await;
    Ok(())
}
