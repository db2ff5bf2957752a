//! `acro eval`: the evaluation in one process, without DDS — physics core,
//! observation builder, ONNX policy and scoring core, as fast as the machine
//! allows. It feeds the policy exactly what the lock-step DDS path feeds it
//! (the sim's state, the elevation map sampled into the sim's default 3 m /
//! 4 cm grid),
//! and scores every physics step as the course node scores every /odometry,
//! so for one seed both give the same metrics (tested).

use crate::config::CourseConfig;
use crate::record::RunRecord;
use crate::report::{progress_bar, report, run_line};
use acro_model::ModelInfo;
use acro_obs::GridHeightsRef;
use acro_physics::mujoco::render::RobotPose;
use acro_physics::{Engine, RobotStart, SimConfig, build_engine};
use acro_policy::{PolicyRuntime, PolicyStep};
use acro_realism::{DelayLine, ElevationMapper, InEstimatedFrame, Perception, RealismProfile};
use acro_robot::{DECIMATION, DEFAULT_JOINT_POSITIONS, RobotModel, SPAWN_HEIGHT};
use acro_scoring::evaluation::EvaluationSummary;
use acro_scoring::{RunScorer, Sample, ScoringConfig};
use acro_terrain::course::{Course, CourseFile};
use acro_terrain::grid_map::ElevationGrid;
use anyhow::Result;
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};

use acro_terrain::grid_map::{ROBOT_MAP_LENGTH, ROBOT_MAP_RESOLUTION};

/// How `acro eval` runs: on which engine, and whether it films run 0.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalOptions {
    pub engine: Engine,
    /// Run 0 as a GIF (and an MP4 with ffmpeg) in the output folder.
    pub render: bool,
    /// Side of the robot-centred elevation map \[m\] (4 cm cells, as the sim's).
    pub map_length: f64,
    /// Which engine computes the network (the policy node's `inference`).
    pub inference: acro_policy::Inference,
    /// The sim's actuator model (the sim driver's `actuator`).
    pub actuator: acro_physics::ActuatorModel,
    /// What the robot senses and when its targets act (ideal by default).
    pub realism: RealismProfile,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            engine: Engine::default(),
            render: false,
            map_length: ROBOT_MAP_LENGTH,
            inference: acro_policy::Inference::Auto,
            actuator: acro_physics::ActuatorModel::Pd,
            realism: RealismProfile::default(),
        }
    }
}

/// Which run: its index, seed and commanded speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSpec {
    pub run: u32,
    pub seed: u64,
    pub speed: f64,
}

/// One run, in process; with `poses`, the robot's pose at every control period.
/// The policy reads what the realism profile lets it sense; the scorer
/// judges the true state.
pub fn run_once(course: &Course, runtime: &mut PolicyRuntime, config: &CourseConfig, options: &EvalOptions, spec: RunSpec, mut poses: Option<&mut Vec<RobotPose>>) -> Result<RunRecord> {
    let RunSpec { run, seed, speed } = spec;
    let start = RobotStart { base_position: [course.start[0], course.start[1], course.start[2] + SPAWN_HEIGHT], yaw: 0.0, joint_positions: DEFAULT_JOINT_POSITIONS };
    let mut sim = build_engine(options.engine, &RobotModel::anymal_c(), &course.terrain, SimConfig { actuator: options.actuator, ..SimConfig::default() }, &[start])?;
    let scoring = ScoringConfig { timeout_factor: config.timeout_factor, ..Default::default() };
    let mut scorer = RunScorer::starting_at(course.clone(), speed, scoring, 0.0);
    // The act step of the DDS policy node, fed from the sim's state.
    let mut step = PolicyStep::new(runtime);
    step.set_goals(course.goals.clone());
    let realism = &options.realism;
    let mut perception = Perception::new(realism, seed);
    let heights = acro_terrain::HeightIndex::new(&course.terrain);
    let mut mapper = realism.elevation_map.as_ref().map(|m| ElevationMapper::new(m, options.map_length, ROBOT_MAP_RESOLUTION, seed));
    let mut delay = DelayLine::new(realism.delay_steps(acro_robot::PHYSICS_DT), DEFAULT_JOINT_POSITIONS);
    let mut exact = ElevationGrid { center: [0.0; 2], resolution: ROBOT_MAP_RESOLUTION, rows: 0, cols: 0, data: Vec::new() };
    let mut steps: u64 = 0;
    while !scorer.finished() {
        let state = sim.state();
        if let Some(poses) = poses.as_deref_mut() {
            poses.push(RobotPose::from(&state));
        }
        let robot = perception.sense(&state.robot_input(speed));
        let pose = perception.pose();
        let grid = match mapper.as_mut() {
            Some(mapper) => mapper.update(&heights, steps as f64 * acro_robot::PHYSICS_DT, state.roll_pitch_yaw()[2], &pose),
            None => {
                // The exact terrain around the base, where the odometry puts it.
                exact.resample(&InEstimatedFrame { terrain: &course.terrain, pose }, [pose.estimated[0], pose.estimated[1]], options.map_length, ROBOT_MAP_RESOLUTION);
                &exact
            }
        };
        let targets = step.act(&robot, &GridHeightsRef(grid))?;
        delay.push(steps, targets);
        if delay.steps() == 0 {
            sim.set_targets(targets);
        }
        for _ in 0..DECIMATION {
            if delay.steps() > 0 {
                sim.set_targets(delay.at(steps));
            }
            sim.step();
            steps += 1;
            let s = sim.state();
            let [roll, pitch, _] = acro_obs::roll_pitch_yaw(s.base_orientation);
            scorer.update(Sample {
                time: steps as f64 * acro_robot::PHYSICS_DT,
                base_position: s.base_position,
                roll,
                pitch,
                body_contacts: s.body_contacts.iter().map(|name| name.to_string()).collect(),
                joint_torques: s.joint_torques.to_vec(),
            });
            if scorer.finished() {
                break;
            }
        }
    }
    Ok(RunRecord { run, seed, metrics: scorer.metrics(), events: scorer.events.clone(), trajectory: scorer.trajectory.clone() })
}

/// Every configured run of `model` on `engine`; reports as `acro course` writes them.
pub fn evaluate(config: &CourseConfig, model: &Path, options: &EvalOptions) -> Result<(Vec<RunRecord>, EvaluationSummary)> {
    let mut runtime = PolicyRuntime::load_with(model, &ModelInfo::standard(), options.inference)?;
    evaluate_loaded(config, &mut runtime, options)
}

/// `evaluate` with the model already loaded.
pub(crate) fn evaluate_loaded(config: &CourseConfig, runtime: &mut PolicyRuntime, options: &EvalOptions) -> Result<(Vec<RunRecord>, EvaluationSummary)> {
    config.validate()?;
    if !(options.map_length.is_finite() && options.map_length >= ROBOT_MAP_RESOLUTION) {
        anyhow::bail!("map length {} m makes no map (4 cm cells)", options.map_length);
    }
    if !acro_terrain::grid_map::covers_scan(options.map_length, options.map_length) {
        tracing::warn!(
            "a {} m elevation map does not hold the policy's height scan (it reaches {:.2} m from the base): the points beyond it read as flat ground",
            options.map_length,
            acro_terrain::scan::scan_reach()
        );
    }
    let course = CourseFile::from_file(&config.course)?.build()?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(config.seed);
    let progress = progress_bar(config.runs, "eval");
    let mut records = Vec::new();
    for run in 0..config.runs {
        let seed = config.seed + run as u64;
        // Same draw as the course node, so the same seed gives the same speeds.
        let speed = if config.commanded_speed > 0.0 { config.commanded_speed } else { rng.random_range(0.4..=0.8) };
        let mut poses = Vec::new();
        let filmed = options.render && run == 0;
        let record = run_once(&course, runtime, config, options, RunSpec { run, seed, speed }, filmed.then_some(&mut poses))?;
        if filmed {
            std::fs::create_dir_all(&config.output_dir)?;
            let rate = 1.0 / acro_robot::CONTROL_PERIOD;
            let files = progress.suspend(|| crate::video::render(&course.terrain, &crate::video::resample(&poses, rate), &config.output_dir.join("run_0")))?;
            progress.suspend(|| println!("wrote {}", files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(" and ")));
        }
        progress.suspend(|| println!("{}", run_line(&record)));
        records.push(record);
        progress.inc(1);
    }
    progress.finish_and_clear();
    let summary = report(&course, &records, config)?;
    Ok((records, summary))
}

/// A row label per model: the file's stem, or its folder's name for the
/// usual `<run>/policy.onnx`; made unique with a suffix where two agree.
pub fn model_labels(models: &[PathBuf]) -> Vec<String> {
    let name = |p: &Path| {
        let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "model".into());
        match p.parent().and_then(|d| d.file_name()) {
            Some(dir) if stem == "policy" => dir.to_string_lossy().into_owned(),
            _ => stem,
        }
    };
    let mut labels: Vec<String> = Vec::new();
    for model in models {
        let base = name(model);
        let mut label = base.clone();
        let mut k = 2;
        while labels.contains(&label) {
            label = format!("{base}_{k}");
            k += 1;
        }
        labels.push(label);
    }
    labels
}

/// Several models on the same runs (the same seeds, so the same commanded
/// speeds): each one's reports in `output_dir/<label>/`, then the paper's
/// table with a row per model, `comparison.csv` and `comparison.png` in
/// `output_dir`. Every model is loaded (and refused, naming it) before the
/// first run.
pub fn compare(config: &CourseConfig, models: &[PathBuf], options: &EvalOptions) -> Result<Vec<(String, EvaluationSummary)>> {
    use anyhow::Context;
    let mut runtimes =
        models.iter().map(|model| PolicyRuntime::load_with(model, &ModelInfo::standard(), options.inference).with_context(|| format!("model {}", model.display()))).collect::<Result<Vec<_>>>()?;
    let mut rows = Vec::new();
    for ((model, runtime), label) in models.iter().zip(&mut runtimes).zip(model_labels(models)) {
        println!("== {label}: {}", model.display());
        let config = CourseConfig { label: label.clone(), output_dir: config.output_dir.join(&label), ..config.clone() };
        let (_, summary) = evaluate_loaded(&config, runtime, options)?;
        rows.push((label, summary));
    }
    let dir = &config.output_dir;
    println!("{}", acro_scoring::evaluation::comparison_table(&rows));
    std::fs::write(dir.join("comparison.csv"), acro_scoring::evaluation::comparison_csv(&rows)).with_context(|| format!("cannot write in {}", dir.display()))?;
    let png = dir.join("comparison.png");
    match crate::plot::comparison(&rows, &png) {
        Ok(()) => println!("wrote {}, comparison.csv and a folder per model in {}", png.display(), dir.display()),
        Err(e) => tracing::warn!("no plot: {e}"),
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_name_the_run_folder_of_a_policy_onnx_and_never_repeat() {
        let models: Vec<PathBuf> =
            ["runs/mask_history/policy.onnx", "runs/no_torques/policy.onnx", "policy_models/stand_still.onnx", "other/stand_still.onnx", "policy.onnx"].iter().map(PathBuf::from).collect();
        assert_eq!(model_labels(&models), ["mask_history", "no_torques", "stand_still", "stand_still_2", "policy"]);
    }
}
