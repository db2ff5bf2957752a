//! One run of the course node as a pure step: [`CourseRun::step`] takes one
//! event (a message, a tick, the shutdown) and says what to publish and
//! whether the run is over. The node's loop only moves messages between DDS
//! and this step; the tests below drive it without DDS.

use crate::aligned::Aligned;
use crate::record::RunRecord;
use acro_msgs::acrobotics_msgs::{BarkourScore, CourseEvent, FootContacts};
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::geometry_msgs::{Point, Pose, PoseArray, Quaternion, Twist, Vector3};
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::JointState;
use acro_msgs::std_msgs::{Header, StringMsg};
use acro_scoring::{Event, RunMetrics, RunScorer, Sample, ScoringConfig};
use acro_terrain::course::Course;
use std::time::{Duration, Instant};

/// What the course node's loop hears.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant, reason = "one message at a time, moved straight into the step: boxing it would allocate per message")]
pub enum CourseInput {
    Odometry(Odometry),
    FootContacts(FootContacts),
    JointState(JointState),
    /// A wall-clock tick: the step's timers (re-sent requests, time-outs) run on it.
    Tick,
    Shutdown,
}

/// What the step asks the loop to publish.
#[derive(Debug, Clone, PartialEq)]
pub enum CourseOutput {
    Reset(StringMsg),
    Goals(PoseArray),
    CmdVel(Twist),
    Event(CourseEvent),
    Score(BarkourScore),
}

/// Why a run ended without a score.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RunFailed {
    #[error("the sim did not restart after /sim/reset within {0} s (is `acro sim` running?)")]
    SimDidNotRestart(f64),
    #[error("run {run}: no /odometry for {timeout} s")]
    NoOdometry { run: u32, timeout: f64 },
    #[error("interrupted during run {0}")]
    Interrupted(u32),
}

/// The run's settings: which run, its seed and speed, and the node's limits.
#[derive(Debug, Clone)]
pub struct RunPlan {
    pub run: u32,
    pub seed: u64,
    pub speed: f64,
    pub timeout_factor: f64,
    /// Wall time without /odometry (or without a restart) before giving up \[s\].
    pub input_timeout: f64,
}

/// How often a request is re-sent: the reset until the sim restarts, the
/// speed so that a policy that starts late still hears it.
const RESET_EVERY: Duration = Duration::from_secs(1);
const CMD_VEL_EVERY: Duration = Duration::from_millis(500);
/// The restarted clock reads at most this on the first samples after a reset.
const RESTARTED_STAMP_NS: i64 = 50_000_000;

enum Phase {
    /// Waiting for the sim to restart: since when, and the last request.
    Resetting {
        since: Instant,
        last_request: Instant,
    },
    Running {
        scorer: Box<RunScorer>,
        last_command: Instant,
        last_input: Instant,
        /// The newest odometry stamp of the run \[ns\].
        last_stamp: i64,
    },
    Over,
}

/// One run: reset the sim, score its samples, publish the score.
pub struct CourseRun {
    course: Course,
    plan: RunPlan,
    phase: Phase,
    feet: Aligned<Vec<String>>,
    joints: Aligned<Vec<f64>>,
}

impl CourseRun {
    /// Starts the run at `now`: the first reset request goes into `out`.
    pub fn start(course: Course, plan: RunPlan, now: Instant, out: &mut Vec<CourseOutput>) -> CourseRun {
        // The run's goals and speed before the reset: a lock-step policy
        // acts on the restarted sim's first state at once, before the restart
        // reaches this node, and would take that step at the last run's speed
        // or, in the first run, with no goals (`acro eval` runs every step
        // with the run's own).
        out.push(CourseOutput::Goals(goals_message(&course)));
        out.push(cmd_vel(plan.speed));
        out.push(CourseOutput::Reset(StringMsg { data: plan.seed.to_string() }));
        CourseRun { course, plan, phase: Phase::Resetting { since: now, last_request: now }, feet: Aligned::default(), joints: Aligned::default() }
    }

    /// One event at wall time `now`: what to publish goes into `out`; the
    /// run's record (or why it failed) once it is over, None before.
    pub fn step(&mut self, input: CourseInput, now: Instant, out: &mut Vec<CourseOutput>) -> Option<Result<RunRecord, RunFailed>> {
        let (run, input_timeout) = (self.plan.run, self.plan.input_timeout);
        match input {
            // Kept whatever the phase: a stamp that goes back (the reset) clears what came before.
            CourseInput::FootContacts(f) => self.feet.push(f.header.stamp.to_nanos(), f.body_contacts),
            CourseInput::JointState(j) => self.joints.push(j.header.stamp.to_nanos(), j.effort),
            CourseInput::Shutdown => return self.fail(RunFailed::Interrupted(run), "interrupted", out),
            CourseInput::Tick => {}
            CourseInput::Odometry(odometry) => {
                let stamp = odometry.header.stamp.to_nanos();
                match &self.phase {
                    // What was published before the reset took effect is skipped.
                    Phase::Resetting { last_request, .. } if stamp <= RESTARTED_STAMP_NS && now.duration_since(*last_request) < RESET_EVERY => self.begin(now, out),
                    // The world went back to its start after the run began:
                    // the run began on the first steps of the world before
                    // the reset (a lock-step sim and policy already running
                    // when the reset went out, their first 50 ms alike by
                    // stamp to the restart's). Scoring starts again on the
                    // restarted world, whose samples were otherwise dropped
                    // as repeats until they passed the old world's time.
                    Phase::Running { last_stamp, .. } if stamp <= RESTARTED_STAMP_NS && stamp < *last_stamp => {
                        tracing::debug!("run {run}: the sim restarted at {:.3} s after the run began: scoring from its restart", *last_stamp as f64 * 1e-9);
                        self.phase = self.running_phase(now);
                    }
                    _ => {}
                }
                if let Phase::Running { last_input, last_stamp, .. } = &mut self.phase {
                    *last_input = now;
                    *last_stamp = stamp;
                    if let Some(done) = self.score(&odometry, out) {
                        return Some(Ok(done));
                    }
                }
            }
        }
        match &mut self.phase {
            Phase::Resetting { since, last_request } => {
                if now.duration_since(*since).as_secs_f64() > input_timeout {
                    self.phase = Phase::Over;
                    return Some(Err(RunFailed::SimDidNotRestart(input_timeout)));
                }
                if now.duration_since(*last_request) >= RESET_EVERY {
                    // With the speed again: the first may have gone out before
                    // the policy's reader was matched, as the first reset did.
                    out.push(cmd_vel(self.plan.speed));
                    out.push(CourseOutput::Reset(StringMsg { data: self.plan.seed.to_string() }));
                    *last_request = now;
                }
            }
            Phase::Running { last_command, last_input, .. } => {
                if now.duration_since(*last_input).as_secs_f64() > input_timeout {
                    return self.fail(RunFailed::NoOdometry { run, timeout: input_timeout }, "no /odometry: the sim stopped", out);
                }
                if now.duration_since(*last_command) >= CMD_VEL_EVERY {
                    *last_command = now;
                    out.push(cmd_vel(self.plan.speed));
                }
            }
            Phase::Over => {}
        }
        None
    }

    /// The sim restarted: the run starts at sim time 0.
    fn begin(&mut self, now: Instant, out: &mut Vec<CourseOutput>) {
        out.push(CourseOutput::Event(event_message(self.plan.run, &Event::Start { time: 0.0 }, Time::ZERO, self.course.start)));
        out.push(cmd_vel(self.plan.speed));
        self.phase = self.running_phase(now);
    }

    /// A run scored from sim time 0, with nothing scored yet.
    fn running_phase(&self, now: Instant) -> Phase {
        let scoring = ScoringConfig { timeout_factor: self.plan.timeout_factor, ..Default::default() };
        let scorer = RunScorer::starting_at(self.course.clone(), self.plan.speed, scoring, 0.0);
        Phase::Running { scorer: Box::new(scorer), last_command: now, last_input: now, last_stamp: 0 }
    }

    /// Scores one odometry sample with the contacts and torques of its step;
    /// the record once the run is over.
    fn score(&mut self, odometry: &Odometry, out: &mut Vec<CourseOutput>) -> Option<RunRecord> {
        let Phase::Running { scorer, .. } = &mut self.phase else { return None };
        let stamp = odometry.header.stamp.to_nanos();
        // The state at the restart, before any step: the run is scored from
        // its first step on, as `acro eval` scores it.
        if stamp == 0 {
            return None;
        }
        let p = odometry.pose.pose.position;
        let q = odometry.pose.pose.orientation;
        let [roll, pitch, _] = acro_obs::roll_pitch_yaw([q.x, q.y, q.z, q.w]);
        let sample = Sample {
            time: odometry.header.stamp.as_secs_f64(),
            base_position: [p.x, p.y, p.z],
            roll,
            pitch,
            body_contacts: self.feet.at(stamp).cloned().unwrap_or_default(),
            joint_torques: self.joints.at(stamp).cloned().unwrap_or_default(),
        };
        let run = self.plan.run;
        for event in scorer.update(sample) {
            if matches!(event, Event::Trip { .. } | Event::ObstacleFailed { .. } | Event::Fall { .. }) {
                tracing::info!("run {run}: {event:?}");
            }
            out.push(CourseOutput::Event(event_message(run, &event, odometry.header.stamp, [p.x, p.y, p.z])));
        }
        if !scorer.finished() {
            return None;
        }
        let metrics = scorer.metrics();
        out.push(CourseOutput::Score(score_message(run, self.plan.seed, &metrics, Time::ZERO)));
        let record = RunRecord { run, seed: self.plan.seed, metrics, events: scorer.events.clone(), trajectory: scorer.trajectory.clone() };
        self.phase = Phase::Over;
        Some(record)
    }

    /// The run ends unscored: an ABORTED event says why (a fall is a TRIP
    /// event with a score; this is neither).
    fn fail(&mut self, failure: RunFailed, reason: &str, out: &mut Vec<CourseOutput>) -> Option<Result<RunRecord, RunFailed>> {
        if let Phase::Running { scorer, .. } = &mut self.phase {
            scorer.abort(reason);
            let metrics = scorer.metrics();
            let position = scorer.trajectory.last().copied().unwrap_or_default();
            tracing::warn!("run {} aborted after {:.1} s, unscored: {failure}", self.plan.run, metrics.run_time);
            out.push(CourseOutput::Event(CourseEvent {
                header: Header::new(Time::ZERO, "odom"),
                kind: CourseEvent::ABORTED,
                run_index: self.plan.run,
                run_time: metrics.run_time,
                position: Point { x: position[0], y: position[1], z: position[2] },
                detail: format!("aborted: {failure}"),
                ..Default::default()
            }));
        }
        self.phase = Phase::Over;
        Some(Err(failure))
    }
}

fn cmd_vel(speed: f64) -> CourseOutput {
    CourseOutput::CmdVel(Twist { linear: Vector3 { x: speed, y: 0.0, z: 0.0 }, angular: Vector3::default() })
}

pub fn goals_message(course: &Course) -> PoseArray {
    PoseArray { header: Header::new(Time::ZERO, "odom"), poses: course.goals.iter().map(|g| Pose { position: Point { x: g[0], y: g[1], z: g[2] }, orientation: Quaternion::default() }).collect() }
}

pub fn event_message(run: u32, event: &Event, stamp: Time, position: [f64; 3]) -> CourseEvent {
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

pub fn score_message(run: u32, seed: u64, m: &RunMetrics, stamp: Time) -> BarkourScore {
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

#[cfg(test)]
mod tests;
