//! Scoring the adapted Barkour course (SPEC section 7, paper section 3).
//!
//! Gates are passed in order, as in Barkour's `score_barkour.py`: a gate
//! counts when the base path crosses its segment or comes within 0.02 m of
//! it (above the gate's minimum base height, for tables). An obstacle is
//! completed when all its gates are passed, failed when the robot moves on
//! past it without them. A trip is a body other than a foot touching the
//! ground, or roll/pitch past a limit, counted once per event.
//!
//!   R = 1.0 − 0.01 · |t_run − E(t_command)| − 0.1 · penalties,  E = length / v_cmd
//!
//! and R = 0 for a run that does not complete.

#![warn(missing_docs)]

pub mod evaluation;
pub mod geometry;

use acro_terrain::course::Course;
use serde::Serialize;

/// One sample of the run (at any rate; the sim's 200 Hz is typical).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Sample {
    /// Time of the sample \[s\] (sim time).
    pub time: f64,
    /// The base's position in the world \[m\].
    pub base_position: [f64; 3],
    /// The base's roll \[rad\].
    pub roll: f64,
    /// The base's pitch \[rad\].
    pub pitch: f64,
    /// Names of non-foot bodies touching the ground now.
    pub body_contacts: Vec<String>,
    /// Joint torques now (for Σ τ²), any order.
    pub joint_torques: Vec<f64>,
}

/// What happened during a run, as the run report lists it. Times are seconds since the start.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Event {
    /// The run's clock started.
    Start {
        /// Seconds since the start.
        time: f64,
    },
    /// A gate was passed, in order.
    GatePassed {
        /// Seconds since the start.
        time: f64,
        /// Its index in the course's gate list.
        gate: usize,
        /// The obstacle it belongs to.
        obstacle: String,
    },
    /// Every gate of an obstacle was passed.
    ObstacleCompleted {
        /// Seconds since the start.
        time: f64,
        /// The obstacle.
        obstacle: String,
    },
    /// The robot moved on past an obstacle without its gates.
    ObstacleFailed {
        /// Seconds since the start.
        time: f64,
        /// The obstacle.
        obstacle: String,
    },
    /// A body other than a foot touched the ground, or the base tilted past the trip limit.
    Trip {
        /// Seconds since the start.
        time: f64,
        /// The bodies or the tilt that caused it.
        detail: String,
        /// Where the base was \[m\].
        position: [f64; 3],
    },
    /// The last gate was passed: the run is complete.
    Finish {
        /// Seconds since the start.
        time: f64,
    },
    /// The base tilted past the fall limit: the run ends.
    Fall {
        /// Seconds since the start.
        time: f64,
        /// Roll and pitch at the fall.
        detail: String,
    },
    /// The run took longer than the timeout factor times E(t_command).
    Timeout {
        /// Seconds since the start.
        time: f64,
    },
}

/// The thresholds of gates, trips, falls and timeouts (Barkour's where it has one).
#[derive(Debug, Clone, PartialEq)]
pub struct ScoringConfig {
    /// Gate tolerance (Barkour: 0.02 m).
    pub gate_tolerance: f64,
    /// Roll or pitch beyond this is a trip \[rad\].
    pub tilt_trip: f64,
    /// Roll or pitch beyond this is a fall: the run ends \[rad\].
    pub tilt_fall: f64,
    /// A trip ends after this long without its cause \[s\].
    pub trip_cooldown: f64,
    /// The run times out after this multiple of E(t_command).
    pub timeout_factor: f64,
    /// An obstacle is failed once the base is this far past its last gate \[m\].
    pub fail_margin: f64,
}

impl Default for ScoringConfig {
    fn default() -> Self {
        ScoringConfig { gate_tolerance: 0.02, tilt_trip: 0.8, tilt_fall: 1.3, trip_cooldown: 0.3, timeout_factor: 2.5, fail_margin: 0.5 }
    }
}

/// What score_barkour's metrics dictionary reports, and the paper's extras.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunMetrics {
    /// Whether the last gate was passed.
    pub completed: bool,
    /// The Barkour score R, 0 for a run that does not complete.
    pub score: f64,
    /// Seconds from the start to the end of the run.
    pub run_time: f64,
    /// E(t_command): the course length over the commanded speed \[s\].
    pub expected_time: f64,
    /// |t_run − E(t_command)| \[s\].
    pub excess_time: f64,
    /// The commanded forward speed \[m/s\].
    pub commanded_speed: f64,
    /// Gates passed, in order.
    pub gates_passed: usize,
    /// Gates on the course.
    pub gates_total: usize,
    /// Obstacles with every gate passed.
    pub obstacles_completed: usize,
    /// Obstacles left behind without their gates.
    pub obstacles_failed: usize,
    /// Trip events.
    pub trips: usize,
    /// Trips plus failed obstacles: each costs 0.1 of the score.
    pub penalties: usize,
    /// Per obstacle, in course order: fraction of its gates passed.
    pub obstacle_progress: Vec<(String, f64)>,
    /// Mean over the run of Σ_joints τ² [N² m²] (the paper's torque metric).
    pub mean_torque_squared: f64,
    /// Length of the base's path \[m\].
    pub trajectory_length: f64,
    /// Why the run ended: "finished", "fell: …", "timeout after … s", "left the course past the last obstacle", "running", or what aborted it.
    pub end_reason: String,
}

#[derive(Debug, Clone, PartialEq, Eq)]
enum ObstacleState {
    Open,
    Completed,
    Failed,
}

/// Scores one run, sample by sample.
pub struct RunScorer {
    course: Course,
    config: ScoringConfig,
    commanded_speed: f64,
    next_gate: usize,
    obstacle_state: Vec<ObstacleState>,
    gate_passed: Vec<bool>,
    start_time: Option<f64>,
    last: Option<Sample>,
    trips: usize,
    trip_active_until: Option<f64>,
    torque_sum: f64,
    torque_samples: usize,
    trajectory_length: f64,
    end: Option<(f64, String, bool)>,
    /// The base's path, one point per sample that moved.
    pub trajectory: Vec<[f64; 3]>,
    /// Everything that happened, in order.
    pub events: Vec<Event>,
}

impl RunScorer {
    /// A run whose clock starts at its first sample.
    pub fn new(course: Course, commanded_speed: f64, config: ScoringConfig) -> RunScorer {
        let gates = course.gates.len();
        let obstacles = course.obstacle_names.len();
        RunScorer {
            course,
            config,
            commanded_speed,
            next_gate: 0,
            obstacle_state: vec![ObstacleState::Open; obstacles],
            gate_passed: vec![false; gates],
            start_time: None,
            last: None,
            trips: 0,
            trip_active_until: None,
            torque_sum: 0.0,
            torque_samples: 0,
            trajectory_length: 0.0,
            end: None,
            trajectory: Vec::new(),
            events: Vec::new(),
        }
    }

    /// A run whose clock starts at `start_time` (e.g. sim time 0 after a
    /// reset), whatever the first sample's time; earlier or repeated samples
    /// are ignored.
    pub fn starting_at(course: Course, commanded_speed: f64, config: ScoringConfig, start_time: f64) -> RunScorer {
        let mut scorer = RunScorer::new(course, commanded_speed, config);
        scorer.start_time = Some(start_time);
        scorer.events.push(Event::Start { time: 0.0 });
        scorer
    }

    /// The course being scored.
    pub fn course(&self) -> &Course {
        &self.course
    }

    /// E(t_command): the course length over the commanded speed \[s\].
    pub fn expected_time(&self) -> f64 {
        self.course.length / self.commanded_speed
    }

    /// Whether the run has ended (finish, fall or timeout).
    pub fn finished(&self) -> bool {
        self.end.is_some()
    }

    fn obstacle_index(&self, name: &str) -> usize {
        self.course.obstacle_names.iter().position(|n| n == name).expect("gate of a known obstacle")
    }

    fn elapsed(&self, time: f64) -> f64 {
        time - self.start_time.unwrap_or(time)
    }

    /// Feeds one sample; returns the events it caused.
    pub fn update(&mut self, sample: Sample) -> Vec<Event> {
        let mut events = Vec::new();
        if self.end.is_some() {
            return events;
        }
        let t = sample.time;
        if self.last.as_ref().is_some_and(|last| t <= last.time) || self.start_time.is_some_and(|start| t < start) {
            return events; // a repeat (a lock-step sim re-announcing) or from before the start
        }
        if self.start_time.is_none() {
            self.start_time = Some(t);
            events.push(Event::Start { time: 0.0 });
        }
        let run_time = self.elapsed(t);
        if !sample.joint_torques.is_empty() {
            self.torque_sum += sample.joint_torques.iter().map(|tau| tau * tau).sum::<f64>();
            self.torque_samples += 1;
        }
        if let Some(last) = &self.last {
            let d: f64 = (0..3).map(|i| (sample.base_position[i] - last.base_position[i]).powi(2)).sum::<f64>().sqrt();
            self.trajectory_length += d;
            // Gates in order: a crossing of the segment, or passing within tolerance.
            while let Some(gate) = self.course.gates.get(self.next_gate) {
                let crossed = geometry::segments_cross(last.base_position, sample.base_position, gate.a, gate.b)
                    || geometry::distance_to_segment(sample.base_position, gate.a, gate.b) <= self.config.gate_tolerance;
                if crossed && sample.base_position[2] >= gate.min_base_height {
                    let obstacle = gate.obstacle.clone();
                    self.gate_passed[self.next_gate] = true;
                    events.push(Event::GatePassed { time: run_time, gate: self.next_gate, obstacle: obstacle.clone() });
                    self.next_gate += 1;
                    let last_of_obstacle = self.course.gates.get(self.next_gate).is_none_or(|g| g.obstacle != obstacle);
                    if last_of_obstacle {
                        let k = self.obstacle_index(&obstacle);
                        if self.obstacle_state[k] == ObstacleState::Open {
                            self.obstacle_state[k] = ObstacleState::Completed;
                            events.push(Event::ObstacleCompleted { time: run_time, obstacle });
                        }
                    }
                } else {
                    break;
                }
            }
        }
        // Moving on past an obstacle without its gates fails it; its remaining gates are skipped.
        while let Some(gate) = self.course.gates.get(self.next_gate) {
            let obstacle = gate.obstacle.clone();
            let last_gate_x = self.course.gates.iter().filter(|g| g.obstacle == obstacle).map(|g| g.center()[0]).fold(f64::MIN, f64::max);
            if sample.base_position[0] > last_gate_x + self.config.fail_margin {
                let k = self.obstacle_index(&obstacle);
                self.obstacle_state[k] = ObstacleState::Failed;
                events.push(Event::ObstacleFailed { time: run_time, obstacle: obstacle.clone() });
                while self.course.gates.get(self.next_gate).is_some_and(|g| g.obstacle == obstacle) {
                    self.next_gate += 1;
                }
            } else {
                break;
            }
        }
        // Trips: a non-foot contact or too much tilt, once per event.
        let tilt = sample.roll.abs().max(sample.pitch.abs());
        let cause = if !sample.body_contacts.is_empty() {
            Some(format!("{} touched the ground", sample.body_contacts.join(", ")))
        } else if tilt > self.config.tilt_trip {
            Some(format!("tilt {tilt:.2} rad"))
        } else {
            None
        };
        if let Some(detail) = cause {
            if self.trip_active_until.is_none_or(|until| t > until) {
                self.trips += 1;
                events.push(Event::Trip { time: run_time, detail, position: sample.base_position });
            }
            self.trip_active_until = Some(t + self.config.trip_cooldown);
        }
        // The end: finish (every gate dealt with, the last passed), fall, or timeout.
        if tilt > self.config.tilt_fall {
            let detail = format!("roll {:.2} / pitch {:.2} rad", sample.roll, sample.pitch);
            events.push(Event::Fall { time: run_time, detail: detail.clone() });
            self.end = Some((run_time, format!("fell: {detail}"), false));
        } else if self.next_gate >= self.course.gates.len() {
            let completed = self.gate_passed.last().copied().unwrap_or(false);
            events.push(Event::Finish { time: run_time });
            self.end = Some((run_time, if completed { "finished".into() } else { "left the course past the last obstacle".into() }, completed));
        } else if run_time > self.config.timeout_factor * self.expected_time() {
            events.push(Event::Timeout { time: run_time });
            self.end = Some((run_time, format!("timeout after {run_time:.1} s"), false));
        }
        self.trajectory.push(sample.base_position);
        self.last = Some(sample);
        self.events.extend(events.iter().cloned());
        events
    }

    /// Ends the run now if it has not ended (e.g. the evaluation stopped it).
    pub fn abort(&mut self, reason: &str) {
        if self.end.is_none() {
            let t = self.last.as_ref().map(|s| self.elapsed(s.time)).unwrap_or(0.0);
            self.end = Some((t, reason.to_string(), false));
        }
    }

    /// The run's figures so far; final once [`RunScorer::finished`].
    pub fn metrics(&self) -> RunMetrics {
        let (run_time, end_reason, completed) = self.end.clone().unwrap_or((self.last.as_ref().map(|s| self.elapsed(s.time)).unwrap_or(0.0), "running".into(), false));
        let failed = self.obstacle_state.iter().filter(|s| **s == ObstacleState::Failed).count();
        let penalties = self.trips + failed;
        let expected = self.expected_time();
        let score = if completed { (1.0 - 0.01 * (run_time - expected).abs() - 0.1 * penalties as f64).max(0.0) } else { 0.0 };
        let obstacle_progress = self
            .course
            .obstacle_names
            .iter()
            .map(|name| {
                let gates: Vec<usize> = (0..self.course.gates.len()).filter(|i| &self.course.gates[*i].obstacle == name).collect();
                let passed = gates.iter().filter(|i| self.gate_passed[**i]).count();
                (name.clone(), if gates.is_empty() { 0.0 } else { passed as f64 / gates.len() as f64 })
            })
            .collect();
        RunMetrics {
            completed,
            score,
            run_time,
            expected_time: expected,
            excess_time: run_time - expected,
            commanded_speed: self.commanded_speed,
            gates_passed: self.gate_passed.iter().filter(|p| **p).count(),
            gates_total: self.course.gates.len(),
            obstacles_completed: self.obstacle_state.iter().filter(|s| **s == ObstacleState::Completed).count(),
            obstacles_failed: failed,
            trips: self.trips,
            penalties,
            obstacle_progress,
            mean_torque_squared: if self.torque_samples > 0 { self.torque_sum / self.torque_samples as f64 } else { 0.0 },
            trajectory_length: self.trajectory_length,
            end_reason,
        }
    }
}

#[cfg(test)]
mod tests;
