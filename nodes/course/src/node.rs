//! The course node's loop: reset, goals and speed out, samples in, events
//! and scores out, reports on disk.

use crate::aligned::Aligned;
use crate::config::CourseConfig;
use crate::record::RunRecord;
use crate::report::{progress_bar, report, run_line};
use acro_msgs::acrobotics_msgs::{BarkourScore, CourseEvent, FootContacts};
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::geometry_msgs::{Point, Pose, PoseArray, Quaternion, Twist, Vector3};
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::JointState;
use acro_msgs::std_msgs::{Header, StringMsg};
use acro_node::{AcroNode, NodeSettings, Pub, Sub};
use acro_robot_io::topics;
use acro_scoring::evaluation::{self, EvaluationSummary};
use acro_scoring::{Event, RunMetrics, RunScorer, Sample, ScoringConfig};
use acro_terrain::course::{Course, CourseFile};
use anyhow::Result;
use rand::{Rng, SeedableRng};
use std::time::{Duration, Instant};

struct Io {
    goals: Pub<PoseArray>,
    cmd_vel: Pub<Twist>,
    events: Pub<CourseEvent>,
    score: Pub<BarkourScore>,
    reset: Pub<StringMsg>,
    odometry: Sub<Odometry>,
    feet: Sub<FootContacts>,
    joints: Sub<JointState>,
}

fn goals_message(course: &Course) -> PoseArray {
    PoseArray { header: Header::new(Time::ZERO, "odom"), poses: course.goals.iter().map(|g| Pose { position: Point { x: g[0], y: g[1], z: g[2] }, orientation: Quaternion::default() }).collect() }
}

fn event_message(run: u32, event: &Event, stamp: Time, position: [f64; 3]) -> CourseEvent {
    let (kind, time, obstacle, gate, detail) = match event {
        Event::Start { time } => (CourseEvent::START, *time, String::new(), 0, String::new()),
        Event::GatePassed { time, gate, obstacle } => (CourseEvent::GATE_PASSED, *time, obstacle.clone(), *gate as u32, String::new()),
        Event::ObstacleCompleted { time, obstacle } => (CourseEvent::OBSTACLE_COMPLETED, *time, obstacle.clone(), 0, String::new()),
        Event::ObstacleFailed { time, obstacle } => (CourseEvent::OBSTACLE_FAILED, *time, obstacle.clone(), 0, String::new()),
        Event::Trip { time, detail, .. } => (CourseEvent::TRIP, *time, String::new(), 0, detail.clone()),
        Event::Finish { time } => (CourseEvent::FINISH, *time, String::new(), 0, String::new()),
        Event::Fall { time, detail } => (CourseEvent::TRIP, *time, String::new(), 0, format!("fall: {detail}")),
        Event::Timeout { time } => (CourseEvent::TIMEOUT, *time, String::new(), 0, String::new()),
    };
    CourseEvent { header: Header::new(stamp, "odom"), kind, run_index: run, obstacle, gate_index: gate, run_time: time, position: Point { x: position[0], y: position[1], z: position[2] }, detail }
}

fn score_message(run: u32, seed: u64, m: &RunMetrics, stamp: Time) -> BarkourScore {
    BarkourScore {
        header: Header::new(stamp, "odom"),
        run_index: run,
        seed,
        completed: m.completed,
        score: m.score,
        run_time: m.run_time,
        expected_time: m.expected_time,
        commanded_speed: m.commanded_speed,
        gates_passed: m.gates_passed as u32,
        gates_total: m.gates_total as u32,
        obstacles_completed: m.obstacles_completed as u32,
        obstacles_failed: m.obstacles_failed as u32,
        trips: m.trips as u32,
        penalties: m.penalties as u32,
        mean_torque_squared: m.mean_torque_squared,
        trajectory_length: m.trajectory_length,
        obstacle_names: m.obstacle_progress.iter().map(|(n, _)| n.clone()).collect(),
        obstacle_progress: m.obstacle_progress.iter().map(|(_, p)| *p).collect(),
    }
}

/// Asks the sim to restart with `seed`; returns its first odometry after the
/// restart (the run's first sample: it is scored, not dropped).
async fn reset_sim(io: &Io, seed: u64, input_timeout: f64) -> Result<Odometry> {
    let deadline = Instant::now() + Duration::from_secs_f64(input_timeout);
    let mut last_request = Instant::now() - Duration::from_secs(10);
    loop {
        if last_request.elapsed() > Duration::from_secs(1) {
            io.reset.publish(StringMsg { data: seed.to_string() });
            last_request = Instant::now();
        }
        // What was published before the reset took effect is skipped here:
        // the restarted clock reads at most 50 ms on the first samples.
        match tokio::time::timeout(Duration::from_millis(100), io.odometry.recv()).await {
            Ok((odometry, _)) if odometry.header.stamp.to_nanos() <= 50_000_000 && last_request.elapsed() < Duration::from_secs(1) => return Ok(odometry),
            _ if Instant::now() > deadline => anyhow::bail!("the sim did not restart after /sim/reset within {input_timeout} s (is `acro sim` running?)"),
            _ => {}
        }
    }
}

async fn one_run(io: &Io, course: &Course, config: &CourseConfig, run: u32, seed: u64, speed: f64) -> Result<RunRecord> {
    let mut next = Some(reset_sim(io, seed, config.input_timeout).await?);
    let scoring = ScoringConfig { timeout_factor: config.timeout_factor, ..Default::default() };
    // The sim restarts its clock at the reset: the run starts at sim time 0.
    let mut scorer = RunScorer::starting_at(course.clone(), speed, scoring, 0.0);
    io.events.publish(event_message(run, &Event::Start { time: 0.0 }, Time::ZERO, course.start));
    let mut feet: Aligned<Vec<String>> = Aligned::default();
    let mut joints: Aligned<Vec<f64>> = Aligned::default();
    let mut last_command = Instant::now() - Duration::from_secs(10);
    let mut last_input = Instant::now();
    io.goals.publish(goals_message(course));
    while !scorer.finished() {
        if last_command.elapsed() > Duration::from_millis(500) {
            // Repeated, so that a policy that starts late still hears it.
            io.cmd_vel.publish(Twist { linear: Vector3 { x: speed, y: 0.0, z: 0.0 }, angular: Vector3::default() });
            last_command = Instant::now();
        }
        let odometry = match next.take() {
            Some(odometry) => odometry,
            None => tokio::select! {
                (odometry, _) = io.odometry.recv() => odometry,
                _ = tokio::time::sleep(Duration::from_millis(200)) => {
                    if last_input.elapsed().as_secs_f64() > config.input_timeout {
                        scorer.abort("no /odometry: the sim stopped");
                        anyhow::bail!("run {run}: no /odometry for {} s", config.input_timeout);
                    }
                    continue;
                }
                _ = acro_node::shutdown_signal() => {
                    scorer.abort("interrupted");
                    anyhow::bail!("interrupted during run {run}");
                }
            },
        };
        last_input = Instant::now();
        while let Some((f, _)) = io.feet.try_recv() {
            feet.push(f.header.stamp.to_nanos(), f.body_contacts);
        }
        while let Some((j, _)) = io.joints.try_recv() {
            joints.push(j.header.stamp.to_nanos(), j.effort);
        }
        let stamp = odometry.header.stamp.to_nanos();
        // The state at the restart, before any step: the run is scored from
        // its first step on, as `acro eval` scores it.
        if stamp == 0 {
            continue;
        }
        let p = odometry.pose.pose.position;
        let q = odometry.pose.pose.orientation;
        let [roll, pitch, _] = acro_obs::roll_pitch_yaw([q.x, q.y, q.z, q.w]);
        let sample = Sample {
            time: odometry.header.stamp.as_secs_f64(),
            base_position: [p.x, p.y, p.z],
            roll,
            pitch,
            body_contacts: feet.at(stamp).cloned().unwrap_or_default(),
            joint_torques: joints.at(stamp).cloned().unwrap_or_default(),
        };
        for event in scorer.update(sample) {
            if matches!(event, Event::Trip { .. } | Event::ObstacleFailed { .. } | Event::Fall { .. }) {
                tracing::info!("run {run}: {event:?}");
            }
            io.events.publish(event_message(run, &event, odometry.header.stamp, [p.x, p.y, p.z]));
        }
    }
    let metrics = scorer.metrics();
    io.score.publish(score_message(run, seed, &metrics, Time::ZERO));
    Ok(RunRecord { run, seed, metrics, events: scorer.events.clone(), trajectory: scorer.trajectory.clone() })
}

/// Runs the configured runs; returns the records and the summary.
pub async fn run(config: CourseConfig, settings: NodeSettings) -> Result<(Vec<RunRecord>, EvaluationSummary)> {
    config.validate()?;
    let course = CourseFile::from_file(&config.course)?.build()?;
    let mut node = AcroNode::new(settings)?;
    let io = Io {
        goals: node.publisher_for(&topics::COURSE_GOALS)?,
        cmd_vel: node.publisher_for(&topics::CMD_VEL)?,
        events: node.publisher_for(&topics::COURSE_EVENTS)?,
        score: node.publisher_for(&topics::COURSE_SCORE)?,
        reset: node.publisher_for(&topics::SIM_RESET)?,
        odometry: node.subscribe_to(&topics::ODOMETRY)?,
        feet: node.subscribe_to(&topics::FOOT_CONTACTS)?,
        joints: node.subscribe_to(&topics::JOINT_STATES)?,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(config.seed);
    let progress = progress_bar(config.runs, &course.name);
    let mut records = Vec::new();
    let mut failure = None;
    for run in 0..config.runs {
        let seed = config.seed + run as u64;
        let speed = if config.commanded_speed > 0.0 { config.commanded_speed } else { rng.random_range(0.4..=0.8) };
        match one_run(&io, &course, &config, run, seed, speed).await {
            Ok(record) => {
                // Shown above the bar, or plainly when there is no terminal.
                progress.suspend(|| println!("{}", run_line(&record)));
                records.push(record);
            }
            Err(e) => {
                failure = Some(e);
                break;
            }
        }
        progress.inc(1);
    }
    progress.finish_and_clear();
    // Stay a moment so the last (latched) score reaches every subscriber
    // before the writer leaves the graph.
    tokio::time::sleep(Duration::from_secs(1)).await;
    drop(io);
    node.close().await;
    if let Some(e) = failure {
        if !acro_node::shutdown_requested() {
            return Err(e);
        }
        // Ctrl-C is a normal end: report the runs that finished, exit 0.
        tracing::warn!("interrupted after {} of {} runs", records.len(), config.runs);
        if records.is_empty() {
            return Ok((records, evaluation::summarize(&[])));
        }
    }
    let summary = report(&course, &records, &config.label, &config.output_dir)?;
    Ok((records, summary))
}
