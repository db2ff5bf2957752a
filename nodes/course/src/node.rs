//! The course node's wiring: its topics, one merged event stream into
//! [`CourseRun::step`] per run (`crate::step`), the reports on disk.

use crate::config::CourseConfig;
use crate::record::RunRecord;
use crate::report::{progress_bar, report, run_line};
use crate::step::{CourseInput, CourseOutput, CourseRun, RunPlan};
use acro_msgs::acrobotics_msgs::{BarkourScore, CourseEvent, FootContacts};
use acro_msgs::geometry_msgs::{PoseArray, Twist};
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::JointState;
use acro_msgs::std_msgs::StringMsg;
use acro_node::{AcroNode, Events, NodeSettings, Pub, Sub};
use acro_robot_io::topics;
use acro_scoring::evaluation::{self, EvaluationSummary};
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

/// How long a run's goals and speed may take to reach every matched reader
/// before its reset goes out anyway.
const ACK_TIMEOUT: Duration = Duration::from_secs(2);
/// Before the first run: the graph counts as settled when what discovery
/// has seen has not changed for this long.
const SETTLED_AFTER: Duration = Duration::from_millis(500);
/// ...and waits at most this long for every policy's speed reader.
const POLICY_WAIT: Duration = Duration::from_secs(3);

impl Io {
    async fn publish(&self, output: CourseOutput) {
        match output {
            CourseOutput::Reset(m) => {
                // The run's goals and speed must be in the policy before the
                // restarted sim's first state is: a lock-step policy acts on
                // that state at once, and DDS orders nothing across writers
                // (a lost sample comes again only on the next heartbeat). A
                // first step at the last run's speed, or at the default one
                // before the first run's speed came, made the live run
                // differ from `acro eval`'s.
                let (goals, speed) = tokio::join!(self.goals.wait_for_acknowledgments(ACK_TIMEOUT), self.cmd_vel.wait_for_acknowledgments(ACK_TIMEOUT));
                for (topic, acknowledged) in [("/course/goals", goals), ("cmd_vel", speed)] {
                    if !acknowledged {
                        tracing::warn!("{topic}: not acknowledged by every reader within {} s; resetting the sim anyway", ACK_TIMEOUT.as_secs_f64());
                    }
                }
                self.reset.publish(m)
            }
            CourseOutput::Goals(m) => self.goals.publish(m),
            CourseOutput::CmdVel(m) => self.cmd_vel.publish(m),
            CourseOutput::Event(m) => self.events.publish(m),
            CourseOutput::Score(m) => self.score.publish(m),
        }
    }

    /// Before the first reset: waits until the sim's reset reader is
    /// discovered, a policy (a /joint_targets publisher) is and every policy
    /// has its speed and goals readers discovered (at most [`POLICY_WAIT`]:
    /// a peer may not read them, or there may be none), and discovery has
    /// settled; at most `timeout` in all. A
    /// volatile speed published before its reader matched is lost, and the
    /// policy would take the first run's first steps at its default speed.
    async fn wait_for_listeners(&self, node: &AcroNode, timeout: Duration) {
        let started = Instant::now();
        let policies_topic = node.resolve(topics::JOINT_TARGETS.name).unwrap_or_else(|_| topics::JOINT_TARGETS.name.to_string());
        let matches = || {
            let policies = node.endpoints(&policies_topic).iter().filter(|e| e.kind == acro_node::graph::EndpointKind::Publisher).count();
            (self.reset.subscription_count(node), self.cmd_vel.subscription_count(node), self.goals.subscription_count(node), policies)
        };
        let (mut last, mut since) = (matches(), Instant::now());
        loop {
            let now = matches();
            if now != last {
                (last, since) = (now, Instant::now());
            }
            let (resets, speeds, goals, policies) = now;
            // At least one policy, unless none shows up within POLICY_WAIT: a
            // policy discovered after the goals went out took them on its
            // late match, after its first sensor sets (a lock-step run that
            // then differed, seen with both processes starting slowly).
            let policies_heard = (policies > 0 && speeds >= policies && goals >= policies) || started.elapsed() >= POLICY_WAIT;
            if resets > 0 && policies_heard && since.elapsed() >= SETTLED_AFTER {
                tracing::info!("listeners: {resets} sim(s), {policies} policy(ies); speed readers {speeds}, goal readers {goals} ({:.2} s)", started.elapsed().as_secs_f64());
                return;
            }
            if started.elapsed() >= timeout || acro_node::shutdown_requested() {
                tracing::warn!("listeners not settled after {:.1} s (reset readers {resets}, speed readers {speeds} of {policies} policies): starting anyway", timeout.as_secs_f64());
                return;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
}

/// One run: this node's events through [`CourseRun::step`], its outputs on
/// the wire. Contacts and joint states come before odometry when both are
/// waiting, so an odometry sample finds those of its own step.
async fn one_run(io: &Io, course: &Course, config: &CourseConfig, run: u32, seed: u64, speed: f64) -> Result<RunRecord> {
    let mut events = Events::new()
        .input(&io.feet, |m, _| Some(CourseInput::FootContacts(m)))
        .input(&io.joints, |m, _| Some(CourseInput::JointState(m)))
        .input(&io.odometry, |m, _| Some(CourseInput::Odometry(m)))
        .every(Duration::from_millis(100), || CourseInput::Tick)
        .on_shutdown(CourseInput::Shutdown);
    let plan = RunPlan { run, seed, speed, timeout_factor: config.timeout_factor, input_timeout: config.input_timeout };
    let mut out = Vec::new();
    let mut course_run = CourseRun::start(course.clone(), plan, Instant::now(), &mut out);
    loop {
        for output in out.drain(..) {
            io.publish(output).await;
        }
        let input = events.next().await.event;
        if let Some(done) = course_run.step(input, Instant::now(), &mut out) {
            for output in out.drain(..) {
                io.publish(output).await;
            }
            return Ok(done?);
        }
    }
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
        odometry: node.subscribe_to(match config.scoring_odometry {
            crate::config::ScoringOdometry::Odometry => &topics::ODOMETRY,
            crate::config::ScoringOdometry::GroundTruth => &topics::GROUND_TRUTH_ODOMETRY,
        })?,
        feet: node.subscribe_to(&topics::FOOT_CONTACTS)?,
        joints: node.subscribe_to(&topics::JOINT_STATES)?,
    };
    io.wait_for_listeners(&node, Duration::from_secs_f64(config.input_timeout)).await;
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
    let summary = report(&course, &records, &config)?;
    Ok((records, summary))
}
