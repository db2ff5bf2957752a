//! The node: physics steps paced by the wall clock (realtime), by target
//! messages (lockstep) or not at all (fast); state out after each step at
//! each stream's rate; targets in by name.

use crate::config::{Divisors, Mode, SimDriverConfig};
use crate::messages;
use crate::targets::{ResolvedTargets, TargetReport, resolve_targets};
use acro_msgs::acrobotics_msgs::FootContacts;
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::geometry_msgs::PoseArray;
use acro_msgs::grid_map_msgs::GridMap;
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::rosgraph_msgs::Clock;
use acro_msgs::sensor_msgs::{Imu as ImuMsg, JointState};
use acro_msgs::std_msgs::{Float64MultiArray, StringMsg};
use acro_msgs::tf2_msgs::TFMessage;
use acro_node::{AcroNode, Events, NodeSettings, Pub, QosPreset, Sub};
use acro_physics::imu::Imu;
use acro_physics::{ImuNoise, PhysicsEngine, RobotStart, SimConfig, build_engine};
use acro_robot::{DEFAULT_JOINT_POSITIONS, PHYSICS_DT, RobotModel, SPAWN_HEIGHT};
use acro_robot_io::topics;
use acro_terrain::Terrain;
use acro_terrain::course::CourseFile;
use acro_terrain::grid_map::ElevationGrid;
use acro_terrain::lanes::build_lane;
use anyhow::{Context, Result};
use std::time::Duration;

pub mod realtime;
use realtime::run_realtime;

/// What the robot stands on: a training lane or a course.
#[derive(Debug, Clone)]
pub struct Arena {
    pub description: String,
    pub terrain: Terrain,
    /// Ground point under the base at the start.
    pub start: [f64; 3],
    pub goals: Vec<[f64; 3]>,
}

impl Arena {
    pub fn from_config(config: &SimDriverConfig, seed: u64) -> Result<Arena> {
        if let Some(path) = &config.course {
            let course = CourseFile::from_file(path)?.build()?;
            return Ok(Arena { description: format!("course {} ({} m)", course.name, course.length), terrain: course.terrain, start: course.start, goals: course.goals });
        }
        let lane = build_lane(config.category()?, config.terrain.level, seed);
        Ok(Arena { description: format!("{} level {} (D = {:.3})", lane.category.name(), lane.level, lane.difficulty), terrain: lane.terrain, start: lane.start, goals: lane.goals })
    }
}

/// A world's parts for a seed, built apart from the world (the real-time
/// loop's resets are built on the DDS side and swapped in).
pub struct Rebuilt {
    arena: Arena,
    sim: Box<dyn PhysicsEngine>,
    imu: Imu,
    realism: Option<Realism>,
    seed: u64,
}

impl Rebuilt {
    pub fn new(config: &SimDriverConfig, model: &RobotModel, seed: u64) -> Result<Rebuilt> {
        World::build(config, model, seed)
    }
}

/// The simulated world: physics, IMU model, arena, and target bookkeeping.
pub struct World {
    config: SimDriverConfig,
    pub model: RobotModel,
    pub sim: Box<dyn PhysicsEngine>,
    imu: Imu,
    /// What the robot senses and when its targets act (None: ideal).
    realism: Option<Realism>,
    pub arena: Arena,
    pub seed: u64,
    pub steps: u64,
    targets: [f64; 12],
    last_target_time: Option<f64>,
    /// The time the world before the last reset had reached \[ns\].
    time_before_reset: Option<i64>,
}

impl World {
    /// The robot description's URDF text, as `/robot_description` carries it.
    pub fn urdf(config: &SimDriverConfig) -> Result<String> {
        match &config.robot {
            Some(path) => std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display())),
            None => Ok(acro_robot::ANYMAL_C_URDF.to_string()),
        }
    }

    pub fn new(config: &SimDriverConfig, seed: u64) -> Result<World> {
        let model = match &config.robot {
            Some(path) => RobotModel::from_file(path)?,
            None => RobotModel::anymal_c(),
        };
        let Rebuilt { arena, sim, imu, realism, seed } = World::build(config, &model, seed)?;
        Ok(World { config: config.clone(), model, sim, imu, realism, arena, seed, steps: 0, targets: DEFAULT_JOINT_POSITIONS, last_target_time: None, time_before_reset: None })
    }

    /// The arena, the robot at its start pose, the IMU model and the realism for `seed`.
    fn build(config: &SimDriverConfig, model: &RobotModel, seed: u64) -> Result<Rebuilt> {
        let arena = Arena::from_config(config, seed)?;
        let sim_config = SimConfig { backend: config.backend, actuator: config.actuator, ..Default::default() };
        let start = [arena.start[0], arena.start[1], arena.start[2] + SPAWN_HEIGHT];
        let sim = build_engine(config.engine, model, &arena.terrain, sim_config, &[RobotStart { base_position: start, yaw: 0.0, joint_positions: DEFAULT_JOINT_POSITIONS }])?;
        let n = &config.imu_noise;
        let imu = Imu::new(ImuNoise { gyro_std: n.gyro_std, accel_std: n.accel_std, gyro_bias: n.gyro_bias, accel_bias: n.accel_bias }, seed);
        let realism = config.realism_profile()?.map(|profile| Realism::new(&profile, config, &arena.terrain, seed));
        Ok(Rebuilt { arena, sim, imu, realism, seed })
    }

    /// Back to the start pose on a lane rebuilt from `seed`.
    pub fn reset(&mut self, seed: u64) -> Result<()> {
        let mut rebuilt = Rebuilt::new(&self.config, &self.model, seed)?;
        self.install(&mut rebuilt);
        Ok(())
    }

    /// Puts the rebuilt arena, engine and IMU in place, the robot at its
    /// start pose; `rebuilt` gets the old ones. Allocates and frees nothing,
    /// so that the real-time thread can take a reset built elsewhere.
    pub fn install(&mut self, rebuilt: &mut Rebuilt) {
        std::mem::swap(&mut self.arena, &mut rebuilt.arena);
        std::mem::swap(&mut self.sim, &mut rebuilt.sim);
        std::mem::swap(&mut self.imu, &mut rebuilt.imu);
        std::mem::swap(&mut self.realism, &mut rebuilt.realism);
        std::mem::swap(&mut self.seed, &mut rebuilt.seed);
        self.time_before_reset = Some(self.time().to_nanos());
        self.steps = 0;
        self.targets = DEFAULT_JOINT_POSITIONS;
        self.last_target_time = None;
    }

    /// Whether targets stamped `stamp` answer a state of the world before
    /// the last reset: one that world had reached and this one has not. An
    /// unstamped (0) or wall-clock stamp is not such an answer.
    pub fn answers_the_world_before_reset(&self, stamp: Time) -> bool {
        let stamp = stamp.to_nanos();
        self.time_before_reset.is_some_and(|end| stamp > self.time().to_nanos() && stamp <= end)
    }

    /// The settings the world was built with.
    pub fn config(&self) -> &SimDriverConfig {
        &self.config
    }

    pub fn time(&self) -> Time {
        Time::from_nanos((self.steps as i64) * (PHYSICS_DT * 1e9).round() as i64)
    }

    pub fn set_targets_from(&mut self, message: &JointState) -> TargetReport {
        let (resolved, report) = resolve_targets(message);
        self.apply_targets(&resolved);
        report
    }

    /// Takes the targets a message named; they are fresh from now on.
    pub fn apply_targets(&mut self, resolved: &ResolvedTargets) {
        if resolved.apply(&mut self.targets) > 0 {
            self.last_target_time = Some(self.sim.time());
        }
    }

    /// One physics step; without a fresh target the robot holds its default pose.
    pub fn step(&mut self) {
        let fresh = self.last_target_time.is_some_and(|t| self.sim.time() - t <= self.config.target_timeout + 1e-9);
        let wanted = if fresh { self.targets } else { DEFAULT_JOINT_POSITIONS };
        // A delayed robot acts on what was wanted `delay` physics steps ago.
        let acting = match self.realism.as_mut() {
            Some(realism) if realism.delay.steps() > 0 => {
                realism.delay.push(self.steps, wanted);
                realism.delay.at(self.steps)
            }
            _ => wanted,
        };
        self.sim.set_targets(acting);
        self.sim.step();
        self.steps += 1;
    }
}

/// The sim's realism profile at work: what the robot reads of itself, its
/// elevation map, and the delay of its targets.
pub struct Realism {
    perception: acro_realism::Perception,
    /// The arena's shapes bucketed for the map's ray casts (a scan asks
    /// thousands of heights).
    heights: acro_terrain::HeightIndex,
    mapper: Option<acro_realism::ElevationMapper>,
    delay: acro_realism::DelayLine,
}

/// The true base pose and twist (base frame), for `/ground_truth/odometry`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundTruth {
    pub position: [f64; 3],
    pub orientation: [f64; 4],
    pub linear_velocity: [f64; 3],
    pub angular_velocity: [f64; 3],
}

impl Realism {
    fn new(profile: &acro_realism::RealismProfile, config: &SimDriverConfig, terrain: &Terrain, seed: u64) -> Realism {
        let e = &config.elevation_map;
        Realism {
            perception: acro_realism::Perception::new(profile, seed),
            heights: acro_terrain::HeightIndex::new(terrain),
            mapper: profile.elevation_map.as_ref().map(|m| acro_realism::ElevationMapper::new(m, e.length, e.resolution, seed)),
            delay: acro_realism::DelayLine::new(profile.delay_steps(PHYSICS_DT), DEFAULT_JOINT_POSITIONS),
        }
    }

    /// Turns the true `state` into what the robot reads (joint encoders,
    /// IMU, odometry); gives back the truth.
    fn sense(&mut self, state: &mut acro_physics::RobotState) -> GroundTruth {
        let truth = GroundTruth { position: state.base_position, orientation: state.base_orientation, linear_velocity: state.base_linear_velocity, angular_velocity: state.base_angular_velocity };
        let seen = self.perception.sense(&state.robot_input(0.0));
        state.base_position = seen.base_position;
        state.base_orientation = seen.base_orientation;
        state.base_linear_velocity = seen.base_linear_velocity;
        state.base_angular_velocity = seen.base_angular_velocity;
        state.joint_positions = seen.joint_positions;
        state.joint_velocities = seen.joint_velocities;
        truth
    }

    /// The elevation map the robot holds, into `map`: its ray-cast map, or
    /// the exact terrain where its odometry puts it.
    fn map_into(&mut self, terrain: &Terrain, time: f64, true_yaw: f64, e: &crate::config::ElevationMapConfig, map: &mut ElevationGrid) {
        let pose = self.perception.pose();
        match self.mapper.as_mut() {
            Some(mapper) => map.clone_from(mapper.update(&self.heights, time, true_yaw, &pose)),
            None => map.resample(&acro_realism::InEstimatedFrame { terrain, pose }, [pose.estimated[0], pose.estimated[1]], e.length, e.resolution),
        }
    }
}

struct Outputs {
    /// The robot's description: the links of /tf.
    model: RobotModel,
    /// Hardware mode: (robot names, model joint per slot).
    hardware: Option<(Vec<String>, Vec<usize>)>,
    clock: Pub<Clock>,
    joint_states: Pub<JointState>,
    imu: Pub<ImuMsg>,
    odometry: Pub<Odometry>,
    foot_contacts: Pub<FootContacts>,
    foot_contact_points: Pub<PoseArray>,
    elevation_map: Pub<GridMap>,
    tf: Pub<TFMessage>,
    /// Under a realism profile: the true pose beside the estimate.
    ground_truth: Option<Pub<Odometry>>,
    divisors: Divisors,
}

impl Outputs {
    fn new(node: &mut AcroNode, model: RobotModel, divisors: Divisors, hardware: Option<(Vec<String>, Vec<usize>)>, ground_truth: bool) -> Result<Outputs> {
        Ok(Outputs {
            model,
            hardware,
            clock: node.publisher_for(&topics::CLOCK)?,
            joint_states: node.publisher_for(&topics::JOINT_STATES)?,
            imu: node.publisher_for(&topics::IMU)?,
            odometry: node.publisher_for(&topics::ODOMETRY)?,
            foot_contacts: node.publisher_for(&topics::FOOT_CONTACTS)?,
            foot_contact_points: node.publisher_for(&topics::FOOT_CONTACT_POINTS)?,
            elevation_map: node.publisher_for(&topics::ELEVATION_MAP)?,
            tf: node.publisher_for(&topics::TF)?,
            ground_truth: if ground_truth { Some(node.publisher_for(&topics::GROUND_TRUTH_ODOMETRY)?) } else { None },
            divisors,
        })
    }

    /// Messages published per topic, for the stop report.
    fn counts(&self) -> String {
        let counts = [
            (self.clock.resolved(), self.clock.published()),
            (self.joint_states.resolved(), self.joint_states.published()),
            (self.imu.resolved(), self.imu.published()),
            (self.odometry.resolved(), self.odometry.published()),
            (self.foot_contacts.resolved(), self.foot_contacts.published()),
            (self.foot_contact_points.resolved(), self.foot_contact_points.published()),
            (self.elevation_map.resolved(), self.elevation_map.published()),
            (self.tf.resolved(), self.tf.published()),
        ];
        let truth = self.ground_truth.iter().map(|p| format!(" {}={}", p.resolved(), p.published())).collect::<String>();
        counts.iter().map(|(t, n)| format!("{t}={n}")).collect::<Vec<_>>().join(" ") + &truth
    }

    /// Everything due after the world's latest step (all of it at step 0).
    fn publish(&self, world: &mut World, force_all: bool) {
        self.publish_frame(&world.frame(&self.divisors, force_all));
    }

    fn publish_frame(&self, frame: &Frame) {
        let (stamp, state) = (frame.stamp, &frame.state);
        self.clock.publish(Clock { clock: stamp });
        if frame.joint_states {
            let ours = messages::joint_state(state, stamp);
            self.joint_states.publish(match &self.hardware {
                None => ours,
                Some((names, order)) => JointState {
                    header: ours.header.clone(),
                    name: names.clone(),
                    position: order.iter().map(|&i| ours.position[i]).collect(),
                    velocity: order.iter().map(|&i| ours.velocity[i]).collect(),
                    effort: order.iter().map(|&i| ours.effort[i]).collect(),
                },
            });
        }
        if let Some(reading) = &frame.imu {
            self.imu.publish(messages::imu(reading, stamp));
        }
        // Odometry last of the 200 Hz streams: a consumer that acts on it
        // (the course node) has the same step's contacts and torques already.
        if frame.foot_contacts {
            self.foot_contacts.publish(messages::foot_contacts(state, stamp));
            self.foot_contact_points.publish(messages::foot_contact_points(state, stamp));
        }
        if frame.odometry {
            self.odometry.publish(messages::odometry(state, stamp));
            if let (Some(publisher), Some(truth)) = (&self.ground_truth, &frame.ground_truth) {
                publisher.publish(messages::ground_truth_odometry(truth, stamp));
            }
        }
        if frame.tf {
            self.tf.publish(messages::tf(state, &self.model, stamp));
        }
        if let Some(grid) = &frame.elevation_map {
            self.elevation_map.publish(acro_robot_io::grid_to_message(grid, stamp, messages::ODOM_FRAME));
        }
    }
}

/// What one step makes public: the state, and which streams are due. Built
/// by the stepping loop (the IMU's noise and the map's sampling need the
/// world), turned into messages by whoever publishes.
#[derive(Default)]
pub struct Frame {
    stamp: Time,
    state: acro_physics::RobotState,
    joint_states: bool,
    imu: Option<acro_physics::imu::ImuReading>,
    foot_contacts: bool,
    odometry: bool,
    tf: bool,
    elevation_map: Option<ElevationGrid>,
    /// The true base pose and twist, where a realism profile makes the
    /// state above what the robot reads.
    ground_truth: Option<GroundTruth>,
    /// The map's buffer while no map is due, kept for reuse.
    spare_map: Option<ElevationGrid>,
}

impl Frame {
    /// A frame whose buffers are grown for `world`: filling it
    /// ([`World::frame_into`]) allocates nothing.
    pub fn for_world(world: &World) -> Frame {
        let e = &world.config.elevation_map;
        let map = ElevationGrid::sample(&acro_terrain::Terrain::flat(), [0.0, 0.0], e.length, e.resolution);
        let mut state = acro_physics::RobotState::default();
        state.body_contacts.reserve(world.model.urdf.links.iter().map(|link| link.collision.len()).sum());
        Frame { spare_map: Some(map), state, ..Default::default() }
    }

    pub fn state(&self) -> &acro_physics::RobotState {
        &self.state
    }

    pub fn elevation_map(&self) -> Option<&ElevationGrid> {
        self.elevation_map.as_ref()
    }
}

impl World {
    fn frame(&mut self, d: &Divisors, force_all: bool) -> Frame {
        let mut frame = Frame::default();
        self.frame_into(d, force_all, &mut frame);
        frame
    }

    /// What the latest step makes public, written into `frame` and reusing
    /// its buffers (the state's contact list, the map).
    pub fn frame_into(&mut self, d: &Divisors, force_all: bool, frame: &mut Frame) {
        let due = |divisor: u64| force_all || self.steps.is_multiple_of(divisor);
        self.sim.robot_state_into(0, &mut frame.state);
        frame.ground_truth = self.realism.as_mut().map(|realism| realism.sense(&mut frame.state));
        frame.imu = due(d.imu).then(|| self.imu.read(&frame.state));
        let map = frame.elevation_map.take().or_else(|| frame.spare_map.take());
        if due(d.elevation_map) {
            let (e, p) = (&self.config.elevation_map, frame.state.base_position);
            let mut map = map.unwrap_or_else(|| ElevationGrid { center: [0.0; 2], resolution: e.resolution, rows: 0, cols: 0, data: Vec::new() });
            match self.realism.as_mut() {
                None => map.resample(&self.arena.terrain, [p[0], p[1]], e.length, e.resolution),
                Some(realism) => {
                    // The sensors sit on the true base; the state above is what the robot reads.
                    let true_yaw = frame.ground_truth.map(|t| acro_obs::roll_pitch_yaw(t.orientation)[2]).unwrap_or_default();
                    realism.map_into(&self.arena.terrain, self.steps as f64 * PHYSICS_DT, true_yaw, e, &mut map)
                }
            }
            frame.elevation_map = Some(map);
        } else {
            frame.spare_map = map;
        }
        (frame.stamp, frame.joint_states, frame.foot_contacts, frame.odometry, frame.tf) = (self.time(), due(d.joint_states), due(d.foot_contacts), due(d.odometry), due(d.tf));
    }
}

struct Inputs {
    /// /joint_targets (not in hardware mode: a robot takes its controller's commands).
    targets: Option<Sub<JointState>>,
    /// Hardware mode: the forward position controller's commands.
    controller: Option<(Sub<Float64MultiArray>, Vec<usize>)>,
    reset: Sub<StringMsg>,
}

/// What the sim's DDS side hears.
enum SimEvent {
    Targets(JointState),
    Controller(Float64MultiArray),
    Reset(StringMsg),
    Tick,
    /// Lock-step: nothing came for a while (nobody is driving).
    Idle,
    Shutdown,
}

impl Inputs {
    /// The inputs this mode has, merged into one stream; `tick` wakes the
    /// loop that often to check the end.
    fn events(&self, tick: Duration) -> Events<'_, SimEvent> {
        let mut events = Events::new();
        if let Some(targets) = &self.targets {
            events = events.input(targets, |m, _| Some(SimEvent::Targets(m)));
        }
        if let Some((controller, _)) = &self.controller {
            events = events.input(controller, |m, _| Some(SimEvent::Controller(m)));
        }
        events.input(&self.reset, |m, _| Some(SimEvent::Reset(m))).every(tick, || SimEvent::Tick).on_shutdown(SimEvent::Shutdown)
    }

    /// Lock-step's inputs: targets step the world, resets restart it, and
    /// after `silence` with neither the sim says again where it is, for
    /// late joiners.
    fn lockstep_events(&self, silence: Duration) -> Events<'_, SimEvent> {
        let targets = self.targets.as_ref().expect("lock-step has /joint_targets");
        Events::new().input(targets, |m, _| Some(SimEvent::Targets(m))).input(&self.reset, |m, _| Some(SimEvent::Reset(m))).when_idle(silence, || SimEvent::Idle).on_shutdown(SimEvent::Shutdown)
    }
}

/// A forward controller command as targets by our names.
fn controller_targets(message: &Float64MultiArray, order: &[usize]) -> Result<JointState, String> {
    if message.data.len() != order.len() {
        return Err(format!("has {} values for {} joints", message.data.len(), order.len()));
    }
    Ok(JointState { name: order.iter().map(|&i| acro_robot::JOINT_NAMES[i].to_string()).collect(), position: message.data.clone(), ..Default::default() })
}

/// Target values clamped into the joint limits (reported at the end).
static CLIPPED_TARGETS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
/// Lock-step targets skipped because they answered a state from before a reset.
static STALE_TARGETS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

fn handle_target(world: &mut World, stats: &acro_node::SubscriptionStats, message: &JointState) {
    let report = world.set_targets_from(message);
    note_target_report(stats, &report);
}

/// Counts and logs what was wrong with a target message.
fn note_target_report(stats: &acro_node::SubscriptionStats, report: &TargetReport) {
    if report.clipped_values > 0 {
        CLIPPED_TARGETS.fetch_add(report.clipped_values as u64, std::sync::atomic::Ordering::Relaxed);
    }
    if !report.unknown_names.is_empty() || report.rejected_values > 0 {
        stats.note_dropped();
        let dropped = stats.snapshot().dropped;
        if dropped.is_power_of_two() {
            tracing::warn!("/joint_targets: ignored unknown joints {:?} and {} bad values ({dropped} such messages so far)", report.unknown_names, report.rejected_values);
        }
    }
}

/// Whether the loop goes on after a step.
#[derive(Debug, PartialEq, Eq)]
enum Flow {
    Continue,
    Stop,
}

/// Lock-step's step, without DDS: one event's effect on the world, and the
/// frames it makes public, in order (the loop publishes them).
fn lockstep_step(world: &mut World, divisors: &Divisors, target_stats: &acro_node::SubscriptionStats, event: SimEvent, frames: &mut Vec<Frame>) -> Flow {
    match event {
        SimEvent::Targets(message) if world.answers_the_world_before_reset(message.header.stamp) => {
            // Targets for a state this world never had: the policy's answer
            // to the last run's state, in flight when a reset came. Stepping
            // on them would start the run one period behind the policy, so
            // that every step after took the targets of the state before the
            // last (the live evaluation's runs after the first then differed
            // from `acro eval`'s).
            STALE_TARGETS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            tracing::debug!("skipped targets stamped {:.3} s, after the world's {:.3} s (sent before a reset)", message.header.stamp.as_secs_f64(), world.time().as_secs_f64());
        }
        SimEvent::Targets(message) => {
            handle_target(world, target_stats, &message);
            // One policy period. Every stream (the elevation map too) ends it
            // with a message stamped at its end, so that a lock-step consumer
            // has a complete sensor set and acts on the same data every run.
            let decimation = acro_robot::DECIMATION as u64;
            for i in 0..decimation {
                world.step();
                frames.push(world.frame(divisors, i + 1 == decimation));
            }
        }
        SimEvent::Reset(message) => {
            if let Err(e) = handle_reset(world, &message) {
                tracing::warn!("{e:#}");
            }
            frames.push(world.frame(divisors, true));
        }
        // Nobody is driving: say again where we are, for late joiners.
        SimEvent::Idle => frames.push(world.frame(divisors, true)),
        SimEvent::Shutdown => return Flow::Stop,
        SimEvent::Controller(_) | SimEvent::Tick => {}
    }
    Flow::Continue
}

/// `/sim/reset` carries the new seed as text; empty means the next seed.
fn handle_reset(world: &mut World, message: &StringMsg) -> Result<()> {
    let seed = reset_seed(world.seed, message)?;
    world.reset(seed)
}

/// The seed a reset message asks for: its number, or the next one.
fn reset_seed(current: u64, message: &StringMsg) -> Result<u64> {
    let seed = match message.data.trim() {
        "" => current + 1,
        text => text.parse().with_context(|| format!("/sim/reset: '{text}' is not a seed"))?,
    };
    tracing::info!("reset with seed {seed}");
    Ok(seed)
}

pub async fn run(config: SimDriverConfig, settings: NodeSettings) -> Result<()> {
    config.validate()?;
    let mode = config.mode;
    let mut world = World::new(&config, config.seed)?;
    // Realtime mode's DDS threads on real-time scheduling below the stepping thread.
    let dds_priority = if mode == Mode::Realtime { acro_node::rt::dds_priority(config.thread_priority) } else { 0 };
    let mut node = acro_node::rt::spawning_threads_at(dds_priority, || AcroNode::new(settings))?;
    let hardware = match &config.hardware {
        Some(h) => Some((h.joint_names.clone(), h.order()?)),
        None => None,
    };
    let outputs = Outputs::new(&mut node, world.model.clone(), config.divisors()?, hardware.clone(), config.realism_profile()?.is_some())?;
    // Fixed joints' transforms, latched as robot_state_publisher offers them (the shipped model has none).
    let tf_static: Option<Pub<TFMessage>> = match messages::tf_static(&world.model, world.time()) {
        Some(message) => {
            let publisher = node.publisher_for(&topics::TF_STATIC)?;
            publisher.publish(message);
            Some(publisher)
        }
        None => None,
    };
    // The URDF, latched as robot_state_publisher offers it, for RViz and Foxglove.
    let description: Pub<StringMsg> = node.publisher_for(&topics::ROBOT_DESCRIPTION)?;
    description.publish(StringMsg { data: World::urdf(&config)? });
    let controller = match (&config.hardware, &hardware) {
        (Some(h), Some((_, order))) => Some((node.subscribe(&h.command_topic, QosPreset::Command)?, order.clone())),
        _ => None,
    };
    let targets = if controller.is_none() { Some(node.subscribe_to(&topics::JOINT_TARGETS)?) } else { None };
    let inputs = Inputs { targets, controller, reset: node.subscribe_to(&topics::SIM_RESET)? };
    let map = &config.elevation_map;
    if !acro_terrain::grid_map::covers_scan(map.length, map.length) {
        tracing::warn!("elevation_map.length {} m is smaller than a policy's height scan needs ({:.2} m): its far points will read as flat ground", map.length, 2.0 * acro_terrain::scan::scan_reach());
    }
    if let Some(h) = &config.hardware {
        tracing::info!("hardware mode: joint states as {:?}, commands from {}", h.joint_names, h.command_topic);
    }
    tracing::info!(
        "sim: {}, seed {}, {} engine{}, {:?} mode",
        world.arena.description,
        world.seed,
        config.engine,
        if config.engine == acro_physics::Engine::Rapier { format!(" ({} joints)", config.backend) } else { String::new() },
        mode
    );
    outputs.publish(&mut world, true);
    let end_steps = (config.duration > 0.0).then(|| (config.duration / PHYSICS_DT).round() as u64);
    let (outputs, steps, sim_time) =
        if mode == Mode::Realtime { run_realtime(&config, world, &inputs, outputs, end_steps).await? } else { run_on_one_thread(mode, world, &inputs, outputs, end_steps).await };
    let stats = node.subscription_stats();
    tracing::info!("sim stopped at {sim_time:.2} s sim time after {steps} steps; inputs {stats:?}");
    tracing::info!("published {}", outputs.counts());
    tracing::info!("{} target values clamped into the joint limits", CLIPPED_TARGETS.load(std::sync::atomic::Ordering::Relaxed));
    tracing::info!("{} lock-step target messages from before a reset skipped", STALE_TARGETS.load(std::sync::atomic::Ordering::Relaxed));
    // Endpoints leave before the node and its participant.
    drop(outputs);
    drop(inputs);
    drop(description);
    drop(tf_static);
    node.close().await;
    Ok(())
}

/// Lock-step and fast modes: messages pace them (or nothing does), so the
/// node's own thread steps and publishes.
async fn run_on_one_thread(mode: Mode, mut world: World, inputs: &Inputs, outputs: Outputs, end_steps: Option<u64>) -> (Outputs, u64, f64) {
    let started = std::time::Instant::now();
    let mut last_report = std::time::Instant::now();
    let mut frames = Vec::with_capacity(acro_robot::DECIMATION as usize);
    // Fast mode drains one merged stream between steps; lock-step waits on
    // its own (targets, resets, 500 ms of silence).
    let mut events = if mode == Mode::Lockstep { inputs.lockstep_events(Duration::from_millis(500)) } else { inputs.events(Duration::from_secs(1)) };
    loop {
        if end_steps.is_some_and(|end| world.steps >= end) || acro_node::shutdown_requested() {
            break;
        }
        match mode {
            Mode::Realtime | Mode::Fast => {
                // Everything waiting, in the stream's order: targets before resets.
                while let Some(delivered) = events.try_next() {
                    match delivered.event {
                        SimEvent::Targets(message) => handle_target(&mut world, inputs.targets.as_ref().expect("targets come from it").stats(), &message),
                        SimEvent::Controller(message) => {
                            let (controller, order) = inputs.controller.as_ref().expect("commands come from it");
                            match controller_targets(&message, order) {
                                Ok(targets) => handle_target(&mut world, controller.stats(), &targets),
                                Err(reason) => delivered.from.refuse(&reason),
                            }
                        }
                        SimEvent::Reset(message) => {
                            if let Err(e) = handle_reset(&mut world, &message) {
                                tracing::warn!("{e:#}");
                            }
                            outputs.publish(&mut world, true);
                        }
                        SimEvent::Tick | SimEvent::Idle | SimEvent::Shutdown => {}
                    }
                }
                world.step();
                outputs.publish(&mut world, false);
                tokio::task::yield_now().await;
            }
            Mode::Lockstep => {
                let event = events.next().await.event;
                let stats = inputs.targets.as_ref().expect("lock-step has /joint_targets").stats();
                let flow = lockstep_step(&mut world, &outputs.divisors, stats, event, &mut frames);
                for frame in frames.drain(..) {
                    outputs.publish_frame(&frame);
                }
                if flow == Flow::Stop {
                    break;
                }
            }
        }
        if mode != Mode::Lockstep && last_report.elapsed() >= Duration::from_secs(5) {
            last_report = std::time::Instant::now();
            let sim_time = world.time().as_secs_f64();
            tracing::info!("sim time {sim_time:.1} s, real-time factor {:.2}", sim_time / started.elapsed().as_secs_f64());
        }
    }
    (outputs, world.steps, world.time().as_secs_f64())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world() -> (World, Divisors) {
        let config = SimDriverConfig::default();
        (World::new(&config, 1).unwrap(), config.divisors().unwrap())
    }

    fn targets(names: &[&str], position: f64) -> SimEvent {
        SimEvent::Targets(JointState { name: names.iter().map(|n| n.to_string()).collect(), position: vec![position; names.len()], ..Default::default() })
    }

    fn complete(frame: &Frame) -> bool {
        frame.joint_states && frame.imu.is_some() && frame.foot_contacts && frame.odometry && frame.tf && frame.elevation_map.is_some()
    }

    #[test]
    fn targets_step_one_policy_period_and_its_last_frame_is_a_complete_sensor_set() {
        let (mut world, divisors) = world();
        let stats = acro_node::SubscriptionStats::default();
        let mut frames = Vec::new();
        let flow = lockstep_step(&mut world, &divisors, &stats, targets(&acro_robot::JOINT_NAMES, 0.1), &mut frames);
        assert_eq!(flow, Flow::Continue);
        let decimation = acro_robot::DECIMATION as usize;
        assert_eq!((world.steps, frames.len()), (decimation as u64, decimation));
        let stamps: Vec<i64> = frames.iter().map(|f| f.stamp.to_nanos()).collect();
        assert_eq!(stamps, (1..=decimation as i64).map(|k| k * 5_000_000).collect::<Vec<_>>(), "one frame per 5 ms physics step");
        assert!(complete(frames.last().unwrap()), "the period ends with every stream");
        assert!(!complete(&frames[0]), "the map (5 Hz) is not due mid-period");
        assert_eq!(world.sim.targets(), [0.1; 12], "the targets drive the joints");
        assert_eq!(stats.snapshot().dropped, 0);
    }

    #[test]
    fn a_silence_or_a_reset_repeats_where_the_world_is_without_a_step() {
        let (mut world, divisors) = world();
        let stats = acro_node::SubscriptionStats::default();
        let mut frames = Vec::new();
        lockstep_step(&mut world, &divisors, &stats, targets(&acro_robot::JOINT_NAMES, 0.0), &mut frames);
        frames.clear();
        assert_eq!(lockstep_step(&mut world, &divisors, &stats, SimEvent::Idle, &mut frames), Flow::Continue);
        assert_eq!((world.steps, frames.len()), (4, 1));
        assert!(complete(&frames[0]) && frames[0].stamp.to_nanos() == 20_000_000, "the last period's end, again");
        frames.clear();
        lockstep_step(&mut world, &divisors, &stats, SimEvent::Reset(StringMsg { data: "7".into() }), &mut frames);
        assert_eq!((world.steps, world.seed, frames.len()), (0, 7, 1));
        assert!(complete(&frames[0]) && frames[0].stamp.to_nanos() == 0, "a restarted world, at time 0");
        frames.clear();
        assert_eq!(lockstep_step(&mut world, &divisors, &stats, SimEvent::Shutdown, &mut frames), Flow::Stop);
        assert!(frames.is_empty());
    }

    #[test]
    fn targets_answering_a_state_from_before_a_reset_do_not_step_the_new_world() {
        let (mut world, divisors) = world();
        let stats = acro_node::SubscriptionStats::default();
        let mut frames = Vec::new();
        for _ in 0..3 {
            lockstep_step(&mut world, &divisors, &stats, targets(&acro_robot::JOINT_NAMES, 0.1), &mut frames);
        }
        lockstep_step(&mut world, &divisors, &stats, SimEvent::Reset(StringMsg { data: "7".into() }), &mut frames);
        frames.clear();
        // The policy's answer to the old world's 60 ms state arrives after the reset.
        let SimEvent::Targets(mut late) = targets(&acro_robot::JOINT_NAMES, 0.3) else { unreachable!() };
        late.header.stamp = Time::from_nanos(60_000_000);
        lockstep_step(&mut world, &divisors, &stats, SimEvent::Targets(late), &mut frames);
        assert_eq!((world.steps, frames.len()), (0, 0), "no step on them");
        // The answer to the restarted state (stamped 0) steps it.
        lockstep_step(&mut world, &divisors, &stats, targets(&acro_robot::JOINT_NAMES, 0.2), &mut frames);
        assert_eq!(world.steps, acro_robot::DECIMATION as u64);
        assert_eq!(world.sim.targets(), [0.2; 12]);
        assert_eq!(stats.snapshot().dropped, 0, "not a malformed message");
        // Targets stamped from a wall clock (an rclpy node's `now()`) step as ever.
        let SimEvent::Targets(mut wall) = targets(&acro_robot::JOINT_NAMES, 0.25) else { unreachable!() };
        wall.header.stamp = Time::from_nanos(1_765_000_000_000_000_000);
        lockstep_step(&mut world, &divisors, &stats, SimEvent::Targets(wall), &mut frames);
        assert_eq!(world.steps, 2 * acro_robot::DECIMATION as u64);
    }

    #[test]
    fn targets_naming_an_unknown_joint_are_counted_on_their_input() {
        let (mut world, divisors) = world();
        let stats = acro_node::SubscriptionStats::default();
        let mut frames = Vec::new();
        lockstep_step(&mut world, &divisors, &stats, targets(&["LF_HAA", "TAIL"], 0.2), &mut frames);
        assert_eq!(stats.snapshot().dropped, 1);
        assert_eq!(world.steps, 4, "the period still runs: the sim is paced by the message");
    }
}
