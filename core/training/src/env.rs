//! Vectorised training environments on the physics core: agents spread
//! over one physics world per core, every world holding the whole terrain
//! grid (8 categories × 20 levels of 18 m × 4 m lanes, as legged_gym lays
//! out its terrain), agents moved between lanes by the curriculum at
//! episode ends. Observations come from `acro_obs::ObservationBuilder`,
//! the builder the policy node uses.

use crate::ConfigError;
use crate::curriculum::{Curriculum, CurriculumConfig, LevelChange};
use crate::rewards::{self, RewardConfig, StepData};
use acro_obs::{GoalTracker, Layout, ObservationBuilder};
use acro_physics::{Engine, PhysicsEngine, RobotStart, SimConfig, build_engine};
use acro_robot::{ACTION_SCALE, DECIMATION, DEFAULT_JOINT_POSITIONS, RobotModel, SPAWN_HEIGHT};
use acro_terrain::lanes::{Category, LANE_WIDTH, LEVELS, Lane, LaneOptions, build_lane_with, difficulty};
use acro_terrain::scan::HeightSource;
use acro_terrain::{HeightIndex, Terrain};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::sync::Arc;

/// Lane spacing in the grid [m]: levels along x, categories along y.
const TILE_X: f64 = 20.0;
const TILE_Y: f64 = 5.0;

/// The `[env]` section: agents, episodes, commands, domain randomisation, noise, rewards, curriculum.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// Robots trained side by side.
    pub agents: usize,
    /// Physics worlds the agents are split into (0: one per core). More,
    /// smaller worlds step faster per robot: rapier's broad phase and
    /// solver at 512 robots a world cost twice what they do at 64
    /// (trainer/README.md, "Profile").
    pub worlds: usize,
    /// Threads that step the worlds, each taking its share of them (0: one
    /// per core).
    pub threads: usize,
    /// Longest episode \[s\].
    pub episode_length: f64,
    /// The first episode of each agent, after the environments are built,
    /// ends at a random share of `episode_length` (rsl_rl's
    /// `init_at_random_ep_len`). Without it every agent starts at once, and
    /// a trainer resumed from a checkpoint has all its agents time out and
    /// reset together for the rest of the run: returns and episode lengths
    /// then swing in waves. The curriculum leaves a shortened episode's
    /// level as it was.
    pub random_first_episodes: bool,
    /// Commanded speeds are drawn from this range \[m/s\].
    pub command_range: [f64; 2],
    /// Roll beyond this ends an episode \[rad\].
    pub max_roll: f64,
    /// Pitch beyond this ends an episode \[rad\].
    pub max_pitch: f64,
    /// Actions are clipped to ±this before scaling.
    pub clip_actions: f64,
    /// Seeds the terrain, the curriculum and every random draw.
    pub seed: u64,
    /// Friction, mass and push randomisation.
    pub domain: DomainConfig,
    /// Observation noise.
    pub noise: NoiseConfig,
    /// Observation blocks replaced by zeros (the paper's ablations):
    /// base_lin_vel, base_ang_vel, roll_pitch, heading, velocity_command,
    /// joint_pos, joint_vel, previous_action, foot_contacts, heights, history.
    pub mask: Vec<String>,
    /// The reward weights.
    pub rewards: RewardConfig,
    /// The terrain curriculum.
    pub curriculum: CurriculumConfig,
    /// How the lanes are shaped beyond category and level.
    pub lanes: LaneOptions,
    /// The physics engine: rapier trains; the evaluations may check a
    /// policy on MuJoCo as well (sim-to-sim).
    pub engine: Engine,
    /// What turns a target into a torque: `pd` (the ideal PD, the
    /// default) or `anydrive_lstm` (legged_gym's ANYdrive actuator network,
    /// which legged_gym's ANYmal C trains with), the sim driver's option.
    pub actuator: acro_physics::ActuatorModel,
    /// What the robot senses and when its targets act (`acro_realism`'s
    /// profile, the one `acro eval --realism` and the sim driver take;
    /// absent sections are ideal). Each episode draws its own IMU biases
    /// and odometry drifts, and a target delay from 0 to the profile's.
    pub realism: acro_realism::RealismProfile,
}

/// `[env.lanes]` refused unless its tables, ramps, boards and goals fit the lane.
fn validate_lanes(lanes: &LaneOptions) -> Result<(), ConfigError> {
    // A goal must stay inside the lane, 0.3 m from its edge.
    let most = LANE_WIDTH / 2.0 - 0.3;
    let offsets = format!("an offset is 0 to {most} m, the near end first");
    within("env.lanes.step_table_widths", lanes.step_table_widths, 0.5, LANE_WIDTH, &format!("a table is 0.5 m to the lane's {LANE_WIDTH} m wide, the narrow end first"))?;
    needs("env.lanes.step_table_exit_offsets", lanes.step_table_exit_offsets, lanes.step_table_widths, "there are no tables: set step_table_widths too")?;
    within("env.lanes.step_table_exit_offsets", lanes.step_table_exit_offsets, 0.0, most, &offsets)?;
    within("env.lanes.slope_ramp_widths", lanes.slope_ramp_widths, 0.5, LANE_WIDTH, &format!("a ramp is 0.5 m to the lane's {LANE_WIDTH} m wide, the narrow end first"))?;
    needs("env.lanes.slope_entry_offsets", lanes.slope_entry_offsets, lanes.slope_ramp_widths, "every ramp spans the lane: set slope_ramp_widths too")?;
    within("env.lanes.slope_entry_offsets", lanes.slope_entry_offsets, 0.0, most, &offsets)?;
    // Nearer than 0.5 m the front feet (0.35 m ahead of the base) stand at the
    // platform's edge; farther than 1.6 m the hind legs leave the lane's start.
    within("env.lanes.step_start_distances", lanes.step_start_distances, 0.5, 1.6, "the base starts 0.5 to 1.6 m before the first platform, the near end first")?;
    within("env.lanes.gap_broad_jump_heights", lanes.gap_broad_jump_heights, 0.1, 0.5, "a board is 0.1 to 0.5 m high, the low end first")?;
    // Closer than 0.5 m the robot (about 1 m long) cannot turn between two poles.
    within("env.lanes.weave_pole_spacings", lanes.weave_pole_spacings, 0.5, 3.0, "poles are 0.5 to 3.0 m apart, the near end first")?;
    // Past 0.35 m the robot (about 0.5 m wide) clears the pole; the hardest
    // level's poles stand 0.67 m off the line, and its goals must stay in `most`.
    let outermost = most - difficulty(Category::WeavePoles, LEVELS - 1);
    within("env.lanes.weave_goal_offsets", lanes.weave_goal_offsets, 0.35, outermost, &format!("a goal lies 0.35 to {outermost:.2} m outside its pole, the near end first"))
}

/// `range`, where set, refused unless `low <= range[0] <= range[1] <= high`.
fn within(key: &str, range: Option<[f64; 2]>, low: f64, high: f64, rule: &str) -> Result<(), ConfigError> {
    match range {
        Some([a, b]) if !(low <= a && a <= b && b <= high) => Err(ConfigError::new(key, format!("[{a}, {b}]: {rule}"))),
        _ => Ok(()),
    }
}

/// `option`, where set, refused unless the option it builds on is set too.
fn needs(key: &str, option: Option<[f64; 2]>, base: Option<[f64; 2]>, reason: &str) -> Result<(), ConfigError> {
    if option.is_some() && base.is_none() { Err(ConfigError::new(key, reason)) } else { Ok(()) }
}

/// Ranges from legged_gym's ANYmal C configuration.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DomainConfig {
    /// Ground friction is drawn from this range.
    pub friction: [f64; 2],
    /// Mass added to the base is drawn from this range \[kg\].
    pub added_mass: [f64; 2],
    /// Seconds between pushes (0: none) and the largest push [m/s].
    pub push_interval: f64,
    /// The largest push \[m/s\] (a random base velocity change).
    pub max_push_velocity: f64,
}

/// legged_gym's observation noise (standard deviations before scaling).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// Multiplies every entry (0: no noise).
    pub level: f64,
    /// Noise on the base's linear velocity \[m/s\].
    pub linear_velocity: f64,
    /// Noise on its angular velocity \[rad/s\].
    pub angular_velocity: f64,
    /// Noise on joint positions \[rad\].
    pub joint_position: f64,
    /// Noise on joint velocities \[rad/s\].
    pub joint_velocity: f64,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            agents: 64,
            worlds: 0,
            threads: 0,
            episode_length: 20.0,
            random_first_episodes: false,
            command_range: acro_obs::TRAINED_COMMAND_RANGE,
            max_roll: 1.0,
            max_pitch: 1.0,
            clip_actions: acro_robot::ACTION_CLIP,
            seed: 1,
            domain: DomainConfig::default(),
            noise: NoiseConfig::default(),
            mask: Vec::new(),
            rewards: RewardConfig::default(),
            curriculum: CurriculumConfig::default(),
            lanes: LaneOptions::default(),
            engine: Engine::Rapier,
            actuator: acro_physics::ActuatorModel::Pd,
            realism: acro_realism::RealismProfile::default(),
        }
    }
}

impl Default for DomainConfig {
    fn default() -> Self {
        DomainConfig { friction: [0.5, 1.25], added_mass: [-5.0, 5.0], push_interval: 15.0, max_push_velocity: 1.0 }
    }
}

impl Default for NoiseConfig {
    fn default() -> Self {
        NoiseConfig { level: 1.0, linear_velocity: 0.1, angular_velocity: 0.2, joint_position: 0.01, joint_velocity: 1.5 }
    }
}

/// Why the environments cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// A config value was refused.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The physics engine could not build the worlds.
    #[error("physics: {0}")]
    Physics(#[from] acro_physics::SimError),
}

impl EnvConfig {
    /// Refuses a config no training could run with; the key is named.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.agents == 0 {
            return Err(ConfigError::new("env.agents", "must be at least 1"));
        }
        if !(self.episode_length > 0.0) || !(0.0 < self.command_range[0] && self.command_range[0] <= self.command_range[1]) {
            return Err(ConfigError::new("env.episode_length, env.command_range", "the length must be positive and the range an increasing pair of speeds"));
        }
        let d = &self.domain;
        if d.friction[0] > d.friction[1] || d.friction[0] <= 0.0 || d.added_mass[0] > d.added_mass[1] || d.push_interval < 0.0 || d.max_push_velocity < 0.0 {
            return Err(ConfigError::new("env.domain", "ranges must be increasing, friction positive, push settings not negative"));
        }
        Layout::standard().with_masked(&self.mask).map_err(|e| ConfigError::new("env.mask", e.to_string()))?;
        self.rewards.validate()?;
        self.realism.validate().map_err(|e| ConfigError::new("env.realism", e.to_string()))?;
        validate_lanes(&self.lanes)?;
        self.curriculum.validate()
    }

    fn world_count(&self) -> usize {
        let worlds = if self.worlds == 0 { cores() } else { self.worlds };
        worlds.clamp(1, self.agents)
    }

    fn thread_count(&self) -> usize {
        let threads = if self.threads == 0 { cores() } else { self.threads };
        threads.clamp(1, self.world_count())
    }
}

fn cores() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}

/// One lane of the grid with its place in the world.
struct Tile {
    lane: Lane,
    offset: [f64; 2],
    /// The lane's shapes bucketed for the height scan (same heights).
    heights: HeightIndex,
}

/// The lane's own terrain, seen at its place in the grid: the few shapes
/// near each scan point instead of the whole grid's.
struct TileHeights<'a>(&'a Tile);

impl HeightSource for TileHeights<'_> {
    fn height(&self, x: f64, y: f64) -> Option<f64> {
        Some(self.0.heights.height_at(x - self.0.offset[0], y - self.0.offset[1]))
    }
}

fn grid(seed: u64, options: &LaneOptions) -> Vec<Tile> {
    let mut tiles = Vec::with_capacity(Category::ALL.len() * LEVELS as usize);
    for (c, category) in Category::ALL.iter().enumerate() {
        for level in 0..LEVELS {
            let lane = build_lane_with(*category, level, seed, options);
            let heights = HeightIndex::new(&lane.terrain);
            tiles.push(Tile { lane, offset: [level as f64 * TILE_X, c as f64 * TILE_Y], heights });
        }
    }
    tiles
}

fn tile_index(category: Category, level: u32) -> usize {
    Category::ALL.iter().position(|c| *c == category).expect("a category") * LEVELS as usize + level as usize
}

fn grid_terrain(tiles: &[Tile]) -> Terrain {
    let mut shapes = Vec::new();
    for tile in tiles {
        for shape in &tile.lane.terrain.shapes {
            shapes.push(shape.translated(tile.offset[0], tile.offset[1]));
        }
    }
    Terrain { shapes }
}

/// What an agent carries between steps of an episode.
struct Agent {
    tile: usize,
    goals: GoalTracker,
    command: f64,
    time: f64,
    /// This episode ends at this time \[s\] (the episode length, or less
    /// for a shortened first episode).
    time_limit: f64,
    start: [f64; 3],
    previous_actions: [f64; 12],
    previous_velocities: [f64; 12],
    previous_torques: [f64; 12],
    air_time: [f64; 4],
    next_push: f64,
    episode_return: f64,
    /// Its sensing and target delay, where the profile is not ideal.
    sensing: Option<Box<Sensing>>,
}

/// One episode's realism: what the agent senses, its map, its delay line.
struct Sensing {
    perception: acro_realism::Perception,
    mapper: Option<acro_realism::ElevationMapper>,
    delay: acro_realism::DelayLine,
    /// Physics steps since the episode began (the delay line's clock).
    physics_steps: u64,
}

impl Sensing {
    fn new(profile: &acro_realism::RealismProfile, seed: u64, delay_steps: usize) -> Sensing {
        let map_length = acro_terrain::grid_map::ROBOT_MAP_LENGTH;
        Sensing {
            perception: acro_realism::Perception::new(profile, seed),
            mapper: profile.elevation_map.as_ref().map(|m| acro_realism::ElevationMapper::new(m, map_length, acro_terrain::grid_map::ROBOT_MAP_RESOLUTION, seed)),
            delay: acro_realism::DelayLine::new(delay_steps, DEFAULT_JOINT_POSITIONS),
            physics_steps: 0,
        }
    }

    /// A new episode: new draws, an empty map, the delay line emptied.
    fn reset(&mut self, seed: u64, delay_steps: usize) {
        self.perception.reset(seed);
        if let Some(mapper) = self.mapper.as_mut() {
            mapper.reset(seed);
        }
        self.delay = acro_realism::DelayLine::new(delay_steps, DEFAULT_JOINT_POSITIONS);
        self.physics_steps = 0;
    }
}

impl Agent {
    /// An agent at the start of an episode.
    fn new(tile: usize, goals: GoalTracker, command: f64, start: [f64; 3], next_push: f64, time_limit: f64) -> Agent {
        Agent {
            tile,
            goals,
            command,
            time: 0.0,
            time_limit,
            start,
            previous_actions: [0.0; 12],
            previous_velocities: [0.0; 12],
            previous_torques: [0.0; 12],
            air_time: [0.0; 4],
            next_push,
            episode_return: 0.0,
            sensing: None,
        }
    }
}

/// A finished episode, for the log.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// The agent's index.
    pub agent: usize,
    /// The lane's category.
    pub category: Category,
    /// The lane's level during the episode.
    pub level: u32,
    /// Its length \[s\].
    pub length: f64,
    /// Sum of its rewards.
    pub episode_return: f64,
    /// Distance covered toward the goals \[m\].
    pub distance: f64,
    /// The distance the promotion rule counts (`curriculum.progress`:
    /// along x, or along the goals' path) \[m\].
    pub progress: f64,
    /// Ended by the time limit or the last goal, not by a fall.
    pub timeout: bool,
    /// Reached the lane's last goal.
    pub finished: bool,
    /// What it did to the agent's level.
    pub change: LevelChange,
}

impl Episode {
    /// Ended by a fall (not by time or the last goal).
    pub fn is_fall(&self) -> bool {
        !self.timeout && !self.finished
    }
}

/// The result of one control step of every agent.
#[derive(Debug, Clone, Default)]
pub struct StepResult {
    /// agents × OBS_SIZE, row-major: the next observation (the first of a
    /// new episode where one ended).
    pub observations: Vec<f32>,
    /// Each agent's reward for the step.
    pub rewards: Vec<f32>,
    /// Each agent's episode ended this step.
    pub dones: Vec<bool>,
    /// Ended by the time limit (bootstrapped in GAE), not by a failure.
    pub timeouts: Vec<bool>,
    /// The episodes that ended this step.
    pub episodes: Vec<Episode>,
    /// Where the step's thread time went, summed over the worlds.
    pub times: StepTimes,
}

/// Thread time of one step by part \[s\], summed over the worlds (the
/// threads step their worlds one after another; `acro-train profile`
/// prints them).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepTimes {
    /// The actions to targets (clip, gate, delay line).
    pub targets: f64,
    /// The physics substeps, actuator models included, and reading each
    /// robot's state (joints, contacts) after them.
    pub physics: f64,
    /// Observations: sensing, the map, the height scan, the builder.
    pub observation: f64,
    /// Rewards, terminations, pushes and the curriculum's bookkeeping.
    pub rewards: f64,
    /// Episode resets (the new start pose and its randomisation).
    pub resets: f64,
}

impl std::ops::AddAssign for StepTimes {
    fn add_assign(&mut self, o: StepTimes) {
        self.targets += o.targets;
        self.physics += o.physics;
        self.observation += o.observation;
        self.rewards += o.rewards;
        self.resets += o.resets;
    }
}

/// Lap timer: `lap(part)` adds the time since the last lap to `part` (the
/// env step's parts here, the PPO update's in the trainer).
pub struct LapClock(std::time::Instant);

impl LapClock {
    /// Starts the first lap now.
    pub fn start() -> LapClock {
        LapClock(std::time::Instant::now())
    }

    /// Ends the lap into `part`, when there is one to time (no clock read otherwise).
    pub fn lap(&mut self, part: Option<&mut f64>) {
        if let Some(part) = part {
            let now = std::time::Instant::now();
            *part += (now - self.0).as_secs_f64();
            self.0 = now;
        }
    }
}

impl StepTimes {
    /// All parts together.
    pub fn total(&self) -> f64 {
        self.targets + self.physics + self.observation + self.rewards + self.resets
    }
}

struct World {
    sim: Box<dyn PhysicsEngine>,
    agents: Vec<Agent>,
    /// One observation builder per agent (its history lives across steps).
    builders: Vec<ObservationBuilder>,
    /// Global index of this world's first agent.
    first: usize,
    curriculum: Curriculum,
    rng: ChaCha8Rng,
}

/// Every agent's environment, stepped together: physics worlds on parallel threads, observations, rewards, resets and the curriculum.
pub struct VecEnv {
    config: EnvConfig,
    tiles: Arc<Vec<Tile>>,
    worlds: Vec<World>,
    layout: Layout,
    pretraining: bool,
}

impl VecEnv {
    /// Builds the worlds and puts every agent on its lane.
    pub fn new(config: EnvConfig) -> Result<VecEnv, EnvError> {
        config.validate()?;
        let model = RobotModel::anymal_c();
        let tiles = Arc::new(grid(config.seed, &config.lanes));
        let terrain = grid_terrain(&tiles);
        // The masked blocks travel in the layout: the builders zero them, and
        // the exported model carries them to whoever runs it.
        let layout = Layout::standard().with_masked(&config.mask).map_err(|e| ConfigError::new("env.mask", e.to_string()))?;
        let count = config.world_count();
        let mut worlds = Vec::with_capacity(count);
        let mut first = 0;
        for w in 0..count {
            let n = config.agents / count + usize::from(w < config.agents % count);
            let curriculum = Curriculum::new(config.curriculum.clone(), n, config.seed ^ ((w as u64 + 1) * 0x9E37))?;
            let starts: Vec<RobotStart> = (0..n)
                .map(|k| {
                    let (category, level, _) = curriculum.lane(k);
                    let tile = &tiles[tile_index(category, level)];
                    RobotStart { base_position: start_of(tile), yaw: 0.0, joint_positions: DEFAULT_JOINT_POSITIONS }
                })
                .collect();
            let sim = build_engine(config.engine, &model, &terrain, SimConfig { actuator: config.actuator, ..SimConfig::default() }, &starts)?;
            // Placeholders: every agent is reset onto its lane below.
            let agents = (0..n).map(|_| Agent::new(tile_index(Category::Flat, 0), GoalTracker::default(), 0.6, [0.0; 3], f64::INFINITY, f64::INFINITY)).collect();
            let builders = (0..n).map(|_| ObservationBuilder::new(layout.clone())).collect();
            worlds.push(World { sim, agents, builders, first, curriculum, rng: ChaCha8Rng::seed_from_u64(config.seed.wrapping_mul(31).wrapping_add(w as u64)) });
            first += n;
        }
        let mut env = VecEnv { config, tiles, worlds, layout, pretraining: false };
        for w in 0..env.worlds.len() {
            for k in 0..env.worlds[w].agents.len() {
                env.reset_agent(w, k);
            }
        }
        if env.config.random_first_episodes {
            let length = env.config.episode_length;
            for world in &mut env.worlds {
                // At least one control step, so that no episode is empty.
                let control_dt = world.sim.config().dt * DECIMATION as f64;
                for agent in &mut world.agents {
                    agent.time_limit = world.rng.random_range(0.0..length).max(control_dt);
                }
            }
        }
        Ok(env)
    }

    /// Agents in all.
    pub fn agents(&self) -> usize {
        self.config.agents
    }

    /// How many worlds the agents are split into.
    pub fn worlds(&self) -> usize {
        self.worlds.len()
    }

    /// How many threads step them.
    pub fn threads(&self) -> usize {
        self.config.thread_count()
    }

    /// The observation layout (with the masked blocks).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The config it was built from.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// Pretraining: every agent on flat ground (curriculum levels kept).
    pub fn set_pretraining(&mut self, on: bool) {
        self.pretraining = on;
        for world in &mut self.worlds {
            world.curriculum.set_pretraining(on);
        }
    }

    /// Whether every agent is on flat ground for pretraining.
    pub fn pretraining(&self) -> bool {
        self.pretraining
    }

    /// The lane agents on `category` at `level` train on.
    pub fn lane(&self, category: Category, level: u32) -> &Lane {
        &self.tiles[tile_index(category, level)].lane
    }

    /// Every agent's curriculum level, in agent order (saved in checkpoints).
    pub fn levels(&self) -> Vec<u32> {
        self.worlds.iter().flat_map(|w| w.curriculum.agents().iter().map(|(_, l)| *l)).collect()
    }

    /// Every agent's curriculum category, in agent order (saved in checkpoints beside the levels).
    pub fn categories(&self) -> Vec<Category> {
        self.worlds.iter().flat_map(|w| w.curriculum.agents().iter().map(|(c, _)| *c)).collect()
    }

    /// Restores the levels saved by `levels`, whose agents had `categories`
    /// (`None`: a checkpoint from before `curriculum.weights`, whose agents
    /// were spread evenly over this config's categories). Each agent takes the
    /// next saved level of its own category, so a changed mix keeps every
    /// category's levels; a category new to the mix keeps its initial levels.
    /// They take effect at each agent's next episode.
    pub fn set_levels(&mut self, levels: &[u32], categories: Option<&[Category]>) -> Result<(), EnvError> {
        let saved = match categories {
            Some(categories) => categories.to_vec(),
            None => {
                let mut even = Vec::new();
                for world in &self.worlds {
                    even.extend(self.config.curriculum.assign_evenly(world.agents.len())?);
                }
                even
            }
        };
        let mut pools: BTreeMap<Category, Vec<u32>> = BTreeMap::new();
        for (category, level) in saved.iter().zip(levels) {
            pools.entry(*category).or_default().push(*level);
        }
        let mut taken: BTreeMap<Category, usize> = BTreeMap::new();
        for world in &mut self.worlds {
            for k in 0..world.agents.len() {
                let category = world.curriculum.agents()[k].0;
                if let Some(pool) = pools.get(&category) {
                    let next = taken.entry(category).or_default();
                    // More agents than were saved for this category: cycle its levels.
                    world.curriculum.set_level(k, pool[*next % pool.len()]);
                    *next += 1;
                }
            }
        }
        Ok(())
    }

    /// Evaluation: agent k on lanes\[k\] (cycled), fixed there, every episode
    /// restarted now.
    pub fn fix_lanes(&mut self, lanes: &[(Category, u32)]) {
        let mut index = 0;
        for w in 0..self.worlds.len() {
            for k in 0..self.worlds[w].agents.len() {
                let (category, level) = lanes[index % lanes.len()];
                self.worlds[w].curriculum.fix_lane(k, category, level);
                index += 1;
                self.reset_agent(w, k);
            }
        }
    }

    /// Mean level per category over all agents.
    pub fn mean_levels(&self) -> Vec<(Category, f64)> {
        let mut sums: Vec<(Category, f64, usize)> = Vec::new();
        for world in &self.worlds {
            for (category, level) in world.curriculum.agents() {
                match sums.iter_mut().find(|(c, _, _)| c == category) {
                    Some(entry) => {
                        entry.1 += *level as f64;
                        entry.2 += 1;
                    }
                    None => sums.push((*category, *level as f64, 1)),
                }
            }
        }
        // In the config's order (the log's columns), not the agents' first appearance.
        let order = self.config.curriculum.parsed_categories().unwrap_or_default();
        sums.sort_by_key(|(c, _, _)| order.iter().position(|o| o == c));
        sums.into_iter().map(|(c, s, n)| (c, s / n as f64)).collect()
    }

    fn reset_agent(&mut self, w: usize, k: usize) {
        reset_in_world(&mut self.worlds[w], k, &self.tiles, &self.config);
    }

    /// Every agent's current observation (agents × OBS_SIZE), e.g. at the start.
    pub fn observe(&mut self) -> Vec<f32> {
        let size = self.layout.size;
        let mut out = vec![0f32; self.config.agents * size];
        let (tiles, config) = (&self.tiles, &self.config);
        for world in &mut self.worlds {
            for k in 0..world.agents.len() {
                let row = &mut out[(world.first + k) * size..(world.first + k + 1) * size];
                observe_agent(world, k, tiles, config, row, false);
            }
        }
        out
    }

    /// One control step: `actions` is agents × 12, row-major.
    pub fn step(&mut self, actions: &[f32]) -> StepResult {
        assert_eq!(actions.len(), self.config.agents * 12, "actions: agents x 12 values");
        let size = self.layout.size;
        let agents = self.config.agents;
        let mut result = StepResult {
            observations: vec![0f32; agents * size],
            rewards: vec![0f32; agents],
            dones: vec![false; agents],
            timeouts: vec![false; agents],
            episodes: Vec::new(),
            times: StepTimes::default(),
        };
        let (tiles, config, pretraining) = (&self.tiles, &self.config, self.pretraining);
        let mut obs_rest: &mut [f32] = &mut result.observations;
        let mut rew_rest: &mut [f32] = &mut result.rewards;
        let mut done_rest: &mut [bool] = &mut result.dones;
        let mut timeout_rest: &mut [bool] = &mut result.timeouts;
        let mut episodes: Vec<Vec<Episode>> = Vec::new();
        // Each world with its slices of the batch; then the worlds dealt out
        // to the threads in contiguous groups, each thread stepping its own.
        let threads = config.thread_count();
        let mut groups: Vec<Vec<_>> = (0..threads).map(|_| Vec::new()).collect();
        let per_thread = self.worlds.len().div_ceil(threads);
        for (w, world) in self.worlds.iter_mut().enumerate() {
            let n = world.agents.len();
            let (obs, rest) = std::mem::take(&mut obs_rest).split_at_mut(n * size);
            obs_rest = rest;
            let (rew, rest) = std::mem::take(&mut rew_rest).split_at_mut(n);
            rew_rest = rest;
            let (done, rest) = std::mem::take(&mut done_rest).split_at_mut(n);
            done_rest = rest;
            let (timeout, rest) = std::mem::take(&mut timeout_rest).split_at_mut(n);
            timeout_rest = rest;
            let world_actions = &actions[world.first * 12..(world.first + n) * 12];
            groups[w / per_thread].push((world, world_actions, obs, rew, done, timeout));
        }
        std::thread::scope(|scope| {
            let handles: Vec<_> = groups
                .into_iter()
                .map(|group| {
                    scope.spawn(move || {
                        group
                            .into_iter()
                            .map(|(world, world_actions, obs, rew, done, timeout)| step_world(world, world_actions, tiles, config, pretraining, obs, rew, done, timeout))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            for h in handles {
                for (world_episodes, times) in h.join().expect("a world's step panicked") {
                    episodes.push(world_episodes);
                    result.times += times;
                }
            }
        });
        result.episodes = episodes.into_iter().flatten().collect();
        result
    }
}

fn start_of(tile: &Tile) -> [f64; 3] {
    let s = tile.lane.start;
    [s[0] + tile.offset[0], s[1] + tile.offset[1], s[2] + SPAWN_HEIGHT]
}

fn observe_agent(world: &mut World, k: usize, tiles: &[Tile], config: &EnvConfig, row: &mut [f32], noisy: bool) {
    let state = world.sim.robot_state(k);
    observe_state(world, k, &state, tiles, config, row, noisy);
}

/// The observation of agent `k` in `state` (one builder: acro_obs).
fn observe_state(world: &mut World, k: usize, state: &acro_physics::RobotState, tiles: &[Tile], config: &EnvConfig, row: &mut [f32], noisy: bool) {
    let agent = &mut world.agents[k];
    let truth = state.robot_input(agent.command);
    let mut input = match agent.sensing.as_deref_mut() {
        Some(sensing) => sensing.perception.sense(&truth),
        None => truth,
    };
    let n = &config.noise;
    if noisy && n.level > 0.0 {
        let mut noise = |values: &mut [f64], std: f64| {
            if let Ok(normal) = Normal::new(0.0, std * n.level) {
                for v in values.iter_mut() {
                    *v += normal.sample(&mut world.rng);
                }
            }
        };
        noise(&mut input.base_linear_velocity, n.linear_velocity);
        noise(&mut input.base_angular_velocity, n.angular_velocity);
        noise(&mut input.joint_positions, n.joint_position);
        noise(&mut input.joint_velocities, n.joint_velocity);
    }
    agent.goals.update(state.base_position);
    let terrain = TileHeights(&tiles[agent.tile]);
    match agent.sensing.as_deref_mut() {
        None => world.builders[k].build_into(&input, &agent.goals, &terrain, row),
        Some(sensing) => {
            let pose = sensing.perception.pose();
            match sensing.mapper.as_mut() {
                Some(mapper) => {
                    let grid = mapper.update(&terrain, agent.time, state.roll_pitch_yaw()[2], &pose);
                    world.builders[k].build_into(&input, &agent.goals, &acro_obs::GridHeightsRef(grid), row)
                }
                None => world.builders[k].build_into(&input, &agent.goals, &acro_realism::InEstimatedFrame { terrain: &terrain, pose }, row),
            }
        }
    }
}

#[allow(clippy::too_many_arguments, reason = "one world's step takes its slices of the batch: grouping them would be a struct built and torn down every step")]
fn step_world(
    world: &mut World,
    actions: &[f32],
    tiles: &[Tile],
    config: &EnvConfig,
    pretraining: bool,
    obs: &mut [f32],
    rewards_out: &mut [f32],
    dones: &mut [bool],
    timeouts: &mut [bool],
) -> (Vec<Episode>, StepTimes) {
    let mut times = StepTimes::default();
    let mut clock = LapClock::start();
    let mut lap = |part: &mut f64| clock.lap(Some(part));
    let n = world.agents.len();
    let size = obs.len() / n.max(1);
    let mut clipped = vec![[0f64; 12]; n];
    for k in 0..n {
        for i in 0..12 {
            let a = actions[k * 12 + i] as f64;
            clipped[k][i] = if a.is_finite() { a.clamp(-config.clip_actions, config.clip_actions) } else { 0.0 };
        }
        let wanted: [f64; 12] = std::array::from_fn(|i| DEFAULT_JOINT_POSITIONS[i] + ACTION_SCALE * clipped[k][i]);
        // The gate the sim driver's target input and the policy node use:
        // targets inside the joint limits, as on the robot.
        let (targets, _) = acro_safety::gate(&wanted, &DEFAULT_JOINT_POSITIONS, &acro_safety::robot_joint_limits());
        match world.agents[k].sensing.as_deref_mut() {
            Some(sensing) if sensing.delay.steps() > 0 => sensing.delay.push(sensing.physics_steps, targets),
            _ => world.sim.set_robot_targets(k, targets),
        }
    }
    lap(&mut times.targets);
    let physics_dt = world.sim.config().dt;
    for sub in 0..DECIMATION as u64 {
        // Delayed agents: the targets due at this physics step.
        for k in 0..n {
            if let Some(sensing) = world.agents[k].sensing.as_deref_mut().filter(|s| s.delay.steps() > 0) {
                world.sim.set_robot_targets(k, sensing.delay.at(sensing.physics_steps + sub));
            }
        }
        world.sim.step();
    }
    for agent in &mut world.agents {
        if let Some(sensing) = agent.sensing.as_deref_mut() {
            sensing.physics_steps += DECIMATION as u64;
        }
    }
    lap(&mut times.physics);
    let dt = physics_dt * DECIMATION as f64;
    let mut episodes = Vec::new();
    for k in 0..n {
        let state = world.sim.robot_state(k);
        lap(&mut times.physics);
        let agent = &mut world.agents[k];
        agent.time += dt;
        // Feet air time: counted while in the air, paid on touch-down.
        let mut first_contact = [0.0; 4];
        for f in 0..4 {
            if state.foot_contact[f] {
                if agent.air_time[f] > 0.0 {
                    first_contact[f] = agent.air_time[f];
                }
                agent.air_time[f] = 0.0;
            } else {
                agent.air_time[f] += dt;
            }
        }
        agent.goals.update(state.base_position);
        let goal = agent.goals.goals().get(agent.goals.next_index()).copied().unwrap_or(agent.goals.goals().last().copied().unwrap_or(state.base_position));
        let to_goal = [goal[0] - state.base_position[0], goal[1] - state.base_position[1]];
        let norm = (to_goal[0].powi(2) + to_goal[1].powi(2)).sqrt().max(1e-6);
        let [roll, pitch, yaw] = state.roll_pitch_yaw();
        let gravity = state.world_to_base([0.0, 0.0, -1.0]);
        let data = StepData {
            base_linear_velocity_world: state.base_linear_velocity_world,
            base_linear_velocity: state.base_linear_velocity,
            base_angular_velocity: state.base_angular_velocity,
            projected_gravity: gravity,
            goal_direction: [to_goal[0] / norm, to_goal[1] / norm],
            yaw_error: acro_obs::wrap_angle(to_goal[1].atan2(to_goal[0]) - yaw),
            velocity_command: agent.command,
            joint_positions: state.joint_positions,
            joint_velocities: state.joint_velocities,
            previous_joint_velocities: agent.previous_velocities,
            torques: state.joint_torques,
            previous_torques: agent.previous_torques,
            actions: clipped[k],
            previous_actions: agent.previous_actions,
            foot_contacts: state.foot_contact,
            foot_forces_horizontal: state.foot_force.map(|f| (f[0] * f[0] + f[1] * f[1]).sqrt()),
            foot_forces_vertical: state.foot_force.map(|f| f[2].abs()),
            first_contact_air_time: first_contact,
            collisions: state.body_contacts.iter().filter(|b| b.contains("THIGH") || b.contains("SHANK") || b.contains("KFE")).count(),
            on_flat: tiles[agent.tile].lane.category == Category::Flat,
            dt,
        };
        let reward = rewards::compute(&config.rewards, &data).total;
        agent.episode_return += reward;
        rewards_out[k] = reward as f32;
        agent.previous_actions = clipped[k];
        agent.previous_velocities = state.joint_velocities;
        agent.previous_torques = state.joint_torques;
        // Pushes (legged_gym): a random horizontal velocity change.
        if agent.time >= agent.next_push {
            let v = config.domain.max_push_velocity;
            let push = [world.rng.random_range(-v..=v), world.rng.random_range(-v..=v), 0.0];
            world.sim.push_robot_base(k, push);
            agent.next_push += config.domain.push_interval;
        }
        let fell = state.body_contacts.iter().any(|b| &**b == "base") || roll.abs() > config.max_roll || pitch.abs() > config.max_pitch;
        // Past the lane's last goal the episode is over too (extreme-parkour
        // resets there); like a timeout it is not a failure.
        let finished = agent.goals.finished();
        let timeout = agent.time >= agent.time_limit - 1e-9 || finished;
        let row = &mut obs[k * size..(k + 1) * size];
        if fell || timeout {
            let tile = &tiles[agent.tile];
            let distance = state.base_position[0] - agent.start[0];
            let (category, level) = (tile.lane.category, tile.lane.level);
            let (length, episode_return, command) = (agent.time, agent.episode_return, agent.command);
            // A shortened first episode says nothing about the level: its distance is short by design.
            let shortened = agent.time_limit < config.episode_length;
            let progress = config.curriculum.progress.counted(distance, tile.lane.path_stretch());
            let change = if pretraining || shortened { LevelChange::Stayed } else { world.curriculum.update(k, progress, command) };
            episodes.push(Episode { agent: world.first + k, category, level, length, episode_return, distance, progress, timeout: timeout && !fell, finished: finished && !fell, change });
            dones[k] = true;
            timeouts[k] = timeout && !fell;
            lap(&mut times.rewards);
            reset_in_world(world, k, tiles, config);
            lap(&mut times.resets);
        }
        world.builders[k].set_previous_action(if dones[k] { [0.0; 12] } else { clipped[k] });
        lap(&mut times.rewards);
        if dones[k] {
            observe_agent(world, k, tiles, config, row, true);
        } else {
            observe_state(world, k, &state, tiles, config, row, true);
        }
        lap(&mut times.observation);
    }
    (episodes, times)
}

fn reset_in_world(world: &mut World, k: usize, tiles: &[Tile], config: &EnvConfig) {
    let (category, level, _) = world.curriculum.lane(k);
    let index = tile_index(category, level);
    let tile = &tiles[index];
    let start = start_of(tile);
    let d = &config.domain;
    let friction = world.rng.random_range(d.friction[0]..=d.friction[1]);
    let mass = world.rng.random_range(d.added_mass[0]..=d.added_mass[1]);
    world.sim.set_robot_friction(k, friction);
    world.sim.set_robot_added_mass(k, mass);
    world.sim.reset_robot(k, RobotStart { base_position: start, yaw: 0.0, joint_positions: DEFAULT_JOINT_POSITIONS });
    let c = &config.command_range;
    let command = world.rng.random_range(c[0]..=c[1]);
    let goals = GoalTracker::new(tile.lane.goals.iter().map(|g| [g[0] + tile.offset[0], g[1] + tile.offset[1], g[2]]).collect());
    let next_push = if d.push_interval > 0.0 { d.push_interval } else { f64::INFINITY };
    world.builders[k].reset();
    let sensing = world.agents[k].sensing.take();
    world.agents[k] = Agent::new(index, goals, command, start, next_push, config.episode_length);
    if !config.realism.is_ideal() {
        let most = config.realism.delay_steps(world.sim.config().dt);
        let (delay, seed) = (world.rng.random_range(0..=most), world.rng.random());
        // The map's cells are reused, not allocated again, episode after episode.
        world.agents[k].sensing = Some(match sensing {
            Some(mut old) => {
                old.reset(seed, delay);
                old
            }
            None => Box::new(Sensing::new(&config.realism, seed, delay)),
        });
    }
}
