//! `acro`: the one user-facing binary. Each subcommand is a node or tool
//! from the crates under `nodes/`; this file only parses the command line
//! and hands over.

use acrobotics::node_kinds;
use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(name = "acro", version, about = "Acrobotics: ANYmal C parkour stack on ROS 2")]
struct Cli {
    /// DDS domain (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, global = true)]
    domain_id: Option<u16>,
    /// Node name (default: the node's own, e.g. sim_driver; `acro_cli_<pid>` for tools).
    #[arg(long, global = true)]
    node_name: Option<String>,
    /// Namespace of the node and of relative topic names.
    #[arg(long, global = true, default_value = "/")]
    namespace: String,
    /// A node parameter, NAME:=VALUE (VALUE as TOML: 80.0, true, 'text', [1, 2]).
    #[arg(short = 'p', long = "param", global = true, value_name = "NAME:=VALUE")]
    params: Vec<String>,
    /// Follow /clock instead of the wall clock.
    #[arg(long, global = true)]
    use_sim_time: bool,
    /// Remap a topic, FROM:=TO (as ROS 2's `-r`).
    #[arg(long = "remap", global = true, value_name = "FROM:=TO")]
    remaps: Vec<String>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Inspect and publish topics (list, echo, hz, info, pub, relay, types).
    #[command(subcommand)]
    Topic(ros_tools::topic::TopicCommand),
    /// MCAP bags: record, play, info, recover, check-replay.
    #[command(subcommand)]
    Bag(bag_tools::BagCommand),
    /// Start the nodes of a launch file (launch_configs/*.toml).
    Launch { file: std::path::PathBuf },
    /// The simulated ANYmal C driver node.
    Sim(SimArgs),
    /// The policy node: the ONNX actor at 50 Hz.
    Policy(PolicyArgs),
    /// The course node: runs and scores the Barkour course (--runs N: an evaluation).
    Course(CourseArgs),
    /// The robot bridge: policy targets through the safety layer to a robot's command interface.
    Bridge(BridgeArgs),
    /// The course evaluation in one process, without DDS (fast; same metrics as acro course).
    Eval(EvalArgs),
    /// A video of a recorded run: the robot on its course from a chase camera (GIF, and MP4 with ffmpeg).
    Render(RenderArgs),
    /// A live view in Foxglove: every topic over the Foxglove WebSocket, with the course as a 3D scene.
    View(ViewArgs),
    /// Write and inspect policy models (ONNX).
    #[command(subcommand)]
    Model(policy_node::tools::ModelCommand),
    /// Read a node's parameters (list, get).
    #[command(subcommand)]
    Param(ros_tools::param::ParamCommand),
}

/// The terrain a run is on: the course, or one training lane.
#[derive(Debug, Clone, clap::Args)]
struct TerrainArgs {
    /// The course the run is on.
    #[arg(long, default_value = "launch_configs/courses/barkour_adapted.toml")]
    course: std::path::PathBuf,
    /// A training lane instead of the course: its category (with --level and --seed).
    #[arg(long)]
    terrain: Option<String>,
    #[arg(long, default_value_t = 0)]
    level: u32,
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

impl TerrainArgs {
    fn build(&self) -> Result<acro_terrain::Terrain> {
        Ok(match &self.terrain {
            Some(name) => {
                let category = acro_terrain::lanes::Category::parse(name).with_context(|| format!("unknown terrain {name:?}"))?;
                acro_terrain::lanes::build_lane(category, self.level, self.seed).terrain
            }
            None => acro_terrain::course::CourseFile::from_file(&self.course)?.build()?.terrain,
        })
    }
}

#[derive(Debug, Clone, clap::Args)]
struct RenderArgs {
    /// An MCAP bag with /odometry and /joint_states (acro bag record).
    #[arg(long)]
    bag: std::path::PathBuf,
    #[command(flatten)]
    terrain: TerrainArgs,
    /// Output path without extension: `<output>.gif` (and `<output>.mp4`).
    #[arg(short, long)]
    output: std::path::PathBuf,
}

#[derive(Debug, Clone, clap::Args)]
struct ViewArgs {
    /// The address the Foxglove WebSocket server listens on.
    #[arg(long, default_value = "127.0.0.1")]
    host: String,
    /// Its port (0: any free one, printed at start).
    #[arg(long, default_value_t = 8765)]
    port: u16,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    #[command(flatten)]
    terrain: TerrainArgs,
}

impl RenderArgs {
    fn run(&self) -> Result<()> {
        let terrain = self.terrain.build()?;
        let bag = bag_tools::bag_file::BagContents::read(&self.bag)?;
        let messages = bag.messages.iter().map(|m| (bag.topic(m), m.data.as_slice()));
        let (poses, rate) = course_node::video::poses_from_messages(messages)?;
        let frames = course_node::video::resample(&poses, rate);
        let files = course_node::video::render(&terrain, &frames, &self.output)?;
        println!("{} frames of {} poses at {rate:.0} Hz: wrote {}", frames.len(), poses.len(), files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(" and "));
        Ok(())
    }
}

#[derive(Debug, Clone, clap::Args)]
struct PolicyArgs {
    /// The policy section as a TOML file; flags override it.
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// The ONNX model.
    #[arg(long)]
    model: Option<std::path::PathBuf>,
    /// periodic (50 Hz) or lockstep (once per sensor set).
    #[arg(long)]
    mode: Option<policy_node::config::PolicyMode>,
    /// Inputs older than this (s) stop the targets.
    #[arg(long)]
    max_input_age: Option<f64>,
}

impl PolicyArgs {
    fn config(&self) -> Result<policy_node::PolicyConfig> {
        let mut config = match &self.config {
            Some(path) => acro_node::config::load::<policy_node::PolicyConfig>(path)?,
            None => policy_node::PolicyConfig::default(),
        };
        if let Some(m) = &self.model {
            config.model = m.clone();
        }
        if let Some(m) = self.mode {
            config.mode = m;
        }
        if let Some(a) = self.max_input_age {
            config.max_input_age = a;
        }
        config.validate()?;
        Ok(config)
    }
}

#[derive(Debug, Clone, clap::Args)]
struct BridgeArgs {
    /// The bridge section as a TOML file (see launch_configs/robot.toml).
    #[arg(long)]
    config: Option<std::path::PathBuf>,
}

#[derive(Debug, Clone, clap::Args)]
struct CourseArgs {
    /// The course section as a TOML file; flags override it.
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// The course file (the sim must run the same one).
    #[arg(long)]
    course: Option<std::path::PathBuf>,
    #[arg(long)]
    runs: Option<u32>,
    #[arg(long)]
    seed: Option<u64>,
    /// Fixed commanded speed [m/s]; by default drawn from [0.4, 0.8] per run.
    #[arg(long)]
    speed: Option<f64>,
    #[arg(long)]
    timeout_factor: Option<f64>,
    #[arg(long)]
    output_dir: Option<std::path::PathBuf>,
    #[arg(long)]
    label: Option<String>,
    /// An earlier evaluation's summary.json of the same model, printed under the table.
    #[arg(long)]
    reference: Option<std::path::PathBuf>,
    /// Judge the runs on odometry (default) or ground_truth (the sim's
    /// /ground_truth/odometry, under a realism profile).
    #[arg(long)]
    scoring_odometry: Option<course_node::config::ScoringOdometry>,
}

impl CourseArgs {
    fn config(&self) -> Result<course_node::CourseConfig> {
        let mut config = match &self.config {
            Some(path) => acro_node::config::load::<course_node::CourseConfig>(path)?,
            None => course_node::CourseConfig::default(),
        };
        if let Some(c) = &self.course {
            config.course = c.clone();
        }
        if let Some(r) = self.runs {
            config.runs = r;
        }
        if let Some(s) = self.seed {
            config.seed = s;
        }
        if let Some(v) = self.speed {
            config.commanded_speed = v;
        }
        if let Some(t) = self.timeout_factor {
            config.timeout_factor = t;
        }
        if let Some(d) = &self.output_dir {
            config.output_dir = d.clone();
        }
        if let Some(l) = &self.label {
            config.label = l.clone();
        }
        if let Some(r) = &self.reference {
            config.reference = Some(r.clone());
        }
        if let Some(o) = self.scoring_odometry {
            config.scoring_odometry = o;
        }
        config.validate()?;
        Ok(config)
    }
}

#[derive(Debug, Clone, clap::Args)]
struct EvalArgs {
    /// The ONNX model to evaluate; several (`--model a.onnx b.onnx`, or the
    /// flag repeated) run the same runs each and give one table row per model.
    #[arg(long, required = true, num_args = 1..)]
    model: Vec<std::path::PathBuf>,
    /// Physics engine: rapier (default) or mujoco (sim-to-sim).
    #[arg(long, default_value = "rapier")]
    engine: acro_physics::Engine,
    /// Film run 0 from a chase camera: run_0.gif (and run_0.mp4 with ffmpeg) in the output folder.
    #[arg(long)]
    render: bool,
    /// Side of the robot-centred elevation map the policy reads (m), as the
    /// sim's `elevation_map.length` (default: the sim's 3 m). A map smaller
    /// than the height scan's reach (2.79 m) leaves its front corners unknown.
    #[arg(long, default_value_t = acro_terrain::grid_map::ROBOT_MAP_LENGTH)]
    map_length: f64,
    /// Which engine computes the network: auto (portable for the Acrobotics
    /// actor's graph: the same runs on every CPU), portable or onnxruntime.
    #[arg(long, default_value = "auto")]
    inference: acro_policy::Inference,
    /// Actuator model of the sim: pd (default) or anydrive_lstm (legged_gym's
    /// ANYdrive network). With --realism: that one alone (default: both).
    #[arg(long)]
    actuator: Option<acro_physics::ActuatorModel>,
    /// What the robot senses and when its targets act: ideal, full,
    /// joint_encoders, imu, odometry, elevation_map, delay, or a TOML file
    /// (acro_realism::RealismProfile). Runs the readiness report: the runs
    /// under each of the profile's perturbations alone and all together,
    /// with the PD and the actuator network, one table row per condition.
    #[arg(long)]
    realism: Option<String>,
    /// With --realism: only these of its conditions (ideal, a perturbation's name, all).
    #[arg(long, num_args = 1.., requires = "realism")]
    condition: Vec<String>,
    #[command(flatten)]
    course: CourseArgs,
}

#[derive(Debug, Clone, clap::Args)]
struct SimArgs {
    /// The sim section as a TOML file (see launch_configs/); flags override it.
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// flat, steps, boxes, stairs, gaps, inclined_boxes, slopes, weave_poles.
    #[arg(long)]
    terrain: Option<String>,
    #[arg(long)]
    level: Option<u32>,
    /// A course file, e.g. launch_configs/courses/barkour_adapted.toml (replaces --terrain).
    #[arg(long)]
    course: Option<std::path::PathBuf>,
    #[arg(long)]
    seed: Option<u64>,
    /// realtime, lockstep or fast.
    #[arg(long)]
    mode: Option<sim_driver::config::Mode>,
    /// rapier's joints: impulse or multibody.
    #[arg(long)]
    backend: Option<acro_physics::JointBackend>,
    /// Physics engine: rapier (default) or mujoco (sim-to-sim).
    #[arg(long)]
    engine: Option<acro_physics::Engine>,
    /// Actuator model: pd (default) or anydrive_lstm (legged_gym's ANYdrive network).
    #[arg(long)]
    actuator: Option<acro_physics::ActuatorModel>,
    /// Realism profile: what the robot senses and when its targets act
    /// (ideal, full, joint_encoders, imu, odometry, elevation_map, delay, or
    /// a TOML file); the true pose goes to /ground_truth/odometry.
    #[arg(long)]
    realism: Option<String>,
    /// Stop after this much sim time (s).
    #[arg(long)]
    duration: Option<f64>,
    #[arg(long)]
    real_time_factor: Option<f64>,
}

impl SimArgs {
    fn config(&self) -> Result<sim_driver::SimDriverConfig> {
        let mut config = match &self.config {
            Some(path) => acro_node::config::load::<sim_driver::SimDriverConfig>(path)?,
            None => sim_driver::SimDriverConfig::default(),
        };
        if let Some(t) = &self.terrain {
            config.terrain.category = t.clone();
        }
        if let Some(l) = self.level {
            config.terrain.level = l;
        }
        if let Some(c) = &self.course {
            config.course = Some(c.clone());
        }
        if let Some(s) = self.seed {
            config.seed = s;
        }
        if let Some(m) = self.mode {
            config.mode = m;
        }
        if let Some(b) = self.backend {
            config.backend = b;
        }
        if let Some(a) = self.actuator {
            config.actuator = a;
        }
        if let Some(r) = &self.realism {
            config.realism = Some(r.clone());
        }
        if let Some(e) = self.engine {
            config.engine = e;
        }
        if let Some(d) = self.duration {
            config.duration = d;
        }
        if let Some(r) = self.real_time_factor {
            config.real_time_factor = r;
        }
        config.validate()?;
        Ok(config)
    }
}

fn node_settings(cli: &Cli, default_name: &str) -> Result<acro_node::NodeSettings> {
    let mut settings = acro_node::NodeSettings::new(cli.node_name.as_deref().unwrap_or(default_name));
    settings.namespace = cli.namespace.clone();
    settings.domain_id = cli.domain_id;
    settings.use_sim_time = cli.use_sim_time;
    settings.params = parse_params(&cli.params)?;
    for remap in &cli.remaps {
        let (from, to) = remap.split_once(":=").ok_or_else(|| anyhow::anyhow!("remap '{remap}' is not FROM:=TO"))?;
        settings.remaps.push((from.to_string(), to.to_string()));
    }
    Ok(settings)
}

/// `name:=value` → a parameter; values parse as TOML, else as a string.
fn parse_params(args: &[String]) -> Result<acro_node::Params> {
    let mut table = toml::Table::new();
    for arg in args {
        let Some((name, value)) = arg.split_once(":=") else {
            anyhow::bail!("parameter '{arg}' is not NAME:=VALUE");
        };
        let value = toml::from_str::<toml::Table>(&format!("v = {value}")).ok().and_then(|mut t| t.remove("v")).unwrap_or_else(|| toml::Value::String(value.to_string()));
        table.insert(name.to_string(), value);
    }
    Ok(acro_node::Params::from_toml(&table)?)
}

/// A node's parameters are its config's keys, typed: `-p` (or a launch
/// file's `params`) overrides them, and an unknown name or a wrong type is
/// refused at start; the node serves every one of them to `ros2 param`.
fn typed<C: serde::Serialize + serde::de::DeserializeOwned>(config: C, mut settings: acro_node::NodeSettings) -> Result<(C, acro_node::NodeSettings)> {
    let (config, declared) = acro_node::params::apply_to_config(&config, &settings.params).map_err(|e| anyhow::anyhow!("{e} (a node's parameters are the keys of its config section)"))?;
    settings.params = declared;
    Ok((config, settings))
}

fn tool_node(cli: &Cli) -> Result<acro_node::AcroNode> {
    let settings = node_settings(cli, &format!("acro_cli_{}", std::process::id()))?;
    Ok(acro_node::AcroNode::new(settings)?)
}

/// An error is one paragraph: the cause chain on one line ("error: a: b: c").
/// The backtrace only when asked for: ACRO_BACKTRACE=1, or RUST_BACKTRACE
/// set (to anything but 0) by a user who wants Rust's own.
fn main() -> std::process::ExitCode {
    if std::env::var("ACRO_BACKTRACE").is_ok_and(|v| v == "1") {
        // SAFETY: the first statement of main, before any thread exists.
        unsafe { std::env::set_var("RUST_LIB_BACKTRACE", "1") };
    }
    let runtime = match tokio::runtime::Runtime::new() {
        Ok(runtime) => runtime,
        Err(e) => {
            eprintln!("error: cannot start the async runtime: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    match runtime.block_on(run()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            let wanted = |name: &str| std::env::var(name).is_ok_and(|v| !v.is_empty() && v != "0");
            if wanted("ACRO_BACKTRACE") || wanted("RUST_BACKTRACE") {
                eprintln!("{}", e.backtrace());
            }
            std::process::ExitCode::FAILURE
        }
    }
}

async fn run() -> Result<()> {
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    // stderr as before, and every line on /rosout as well (rqt_console, ros2 topic echo /rosout).
    tracing_subscriber::registry()
        .with(tracing_subscriber::EnvFilter::try_from_env("ACRO_LOG").unwrap_or_else(|_| "info,rustdds=warn,ros2_client=warn,ros2_client::distributions=error".into()))
        .with(tracing_subscriber::fmt::layer().with_writer(std::io::stderr))
        .with(acro_node::RosoutLayer)
        .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Topic(ref command) => {
            let mut node = tool_node(&cli)?;
            let result = ros_tools::topic::run(command.clone(), &mut node).await;
            node.close().await;
            result
        }
        Command::Launch { ref file } => {
            let launch = launcher::LaunchFile::from_file(file, &node_kinds())?;
            let interrupted = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
            let flag = interrupted.clone();
            tokio::spawn(async move {
                acro_node::shutdown_signal().await;
                flag.store(true, std::sync::atomic::Ordering::SeqCst);
            });
            let acro = std::env::current_exe()?;
            let code = tokio::task::spawn_blocking(move || launcher::launch(&launch, &acro, interrupted)).await??;
            std::process::exit(code);
        }
        Command::Sim(ref args) => {
            let (config, settings) = typed(args.config()?, node_settings(&cli, "sim_driver")?)?;
            sim_driver::run(config, settings).await
        }
        Command::Policy(ref args) => {
            let (config, settings) = typed(args.config()?, node_settings(&cli, "policy")?)?;
            policy_node::node::run(config, settings).await
        }
        Command::Model(ref command) => policy_node::tools::model_command(command),
        Command::Bridge(ref args) => {
            let config = match &args.config {
                Some(path) => acro_node::config::load::<bridge_node::BridgeConfig>(path)?,
                None => bridge_node::BridgeConfig::default(),
            };
            let (config, settings) = typed(config, node_settings(&cli, "bridge")?)?;
            bridge_node::node::run(config, settings).await
        }
        Command::Render(ref args) => args.run(),
        Command::Eval(ref args) => {
            let config = args.course.config()?;
            let options = course_node::eval::EvalOptions {
                engine: args.engine,
                render: args.render,
                map_length: args.map_length,
                inference: args.inference,
                actuator: args.actuator.unwrap_or_default(),
                realism: acro_realism::RealismProfile::default(),
            };
            match (args.model.as_slice(), &args.realism) {
                ([model], Some(realism)) => {
                    let profile = acro_realism::RealismProfile::load(realism)?;
                    let actuators = match args.actuator {
                        Some(actuator) => vec![actuator],
                        None => vec![acro_physics::ActuatorModel::Pd, acro_physics::ActuatorModel::AnydriveLstm],
                    };
                    course_node::readiness::report(&config, model, &options, &profile, &actuators, &args.condition).map(|_| ())
                }
                (_, Some(_)) => anyhow::bail!("--realism reports on one model; give --model once"),
                ([model], None) => course_node::eval::evaluate(&config, model, &options).map(|_| ()),
                (models, None) => course_node::eval::compare(&config, models, &options).map(|_| ()),
            }
        }
        Command::Course(ref args) => {
            let (config, settings) = typed(args.config()?, node_settings(&cli, "course")?)?;
            course_node::node::run(config, settings).await.map(|_| ())
        }
        Command::Bag(ref command) => {
            if let Some(result) = bag_tools::run_offline(command) {
                return result;
            }
            let mut node = tool_node(&cli)?;
            let result = bag_tools::run(command.clone(), &mut node).await;
            node.close().await;
            result
        }
        Command::View(ref args) => {
            let duration = args
                .duration
                .map(|d| if d.is_finite() && d > 0.0 { Ok(std::time::Duration::from_secs_f64(d)) } else { Err(anyhow::anyhow!("--duration must be a positive number of seconds, not {d}")) })
                .transpose()?;
            let options = viewer_node::ViewOptions { host: args.host.clone(), port: args.port, duration, terrain: args.terrain.build()? };
            let mut node = tool_node(&cli)?;
            let result = viewer_node::view(&mut node, options).await;
            node.close().await;
            result
        }
        Command::Param(ref command) => {
            let mut node = tool_node(&cli)?;
            let result = ros_tools::param::run(command.clone(), &mut node).await;
            node.close().await;
            result
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Cli;
    use clap::CommandFactory;

    /// Clap's own consistency checks over every subcommand (e.g. a global
    /// short flag clashing with a subcommand's).
    #[test]
    fn command_line_is_consistent() {
        Cli::command().debug_assert();
    }
}
