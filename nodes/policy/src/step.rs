//! One control step of the policy, without DDS: the newest inputs
//! ([`SensorSet`], taken in by [`SensorSet::apply`]) and the step's own state
//! ([`PolicyCore`]: acro_policy's act step, fed from the sensor set). The periodic node runs
//! the core on its real-time thread and the sensor set on the DDS side; the
//! lock-step node and the bag saturation report run both on one thread
//! ([`PolicyState`]). Every path takes inputs and acts through these.

use crate::inputs::{Inputs, Stamped};
use acro_msgs::acrobotics_msgs::FootContacts;
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::geometry_msgs::{PoseArray, Twist};
use acro_msgs::grid_map_msgs::GridMap;
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::{Imu, JointState};
use acro_obs::GridHeightsRef;
use acro_policy::{PolicyRuntime, PolicyStep, RuntimeError};
use acro_robot_io::{Refused, feet_by_name, grid_from_message, joints_by_name};
use std::sync::Arc;

/// One message of any input.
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

/// The newest value of every input: what one control step reads. Cheap to
/// clone (the elevation map and the goals are shared), as the real-time
/// handoff clones it once per arrival on the DDS side.
#[derive(Debug, Clone, Default)]
pub struct SensorSet {
    pub inputs: Inputs,
    pub velocity_command: f64,
    /// The course's goals; `goals_generation` counts goal messages, so that
    /// the step restarts its progress on a new course.
    pub goals: Arc<Vec<[f64; 3]>>,
    pub goals_generation: u64,
}

impl SensorSet {
    pub fn new(velocity_command: f64) -> SensorSet {
        SensorSet { velocity_command, ..Default::default() }
    }

    /// One arrival taken in, or why the message is refused (the caller counts it).
    pub fn apply(&mut self, now: Time, arrival: Arrival) -> Result<(), Refused> {
        match arrival {
            Arrival::JointStates(m) => self.inputs.joint_states = Some(Stamped { value: joints_by_name(&m)?, arrived: now, stamp: m.header.stamp }),
            Arrival::Imu(m) => {
                let o = m.orientation;
                if ![o.x, o.y, o.z, o.w, m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z].iter().all(|v| v.is_finite()) {
                    return Err(Refused::Invalid("has non-finite values".into()));
                }
                let stamp = m.header.stamp;
                self.inputs.imu = Some(Stamped { value: m, arrived: now, stamp });
            }
            Arrival::Odometry(m) => {
                let stamp = m.header.stamp;
                self.inputs.odometry = Some(Stamped { value: m, arrived: now, stamp });
            }
            Arrival::FootContacts(m) => self.inputs.foot_contacts = Some(Stamped { value: feet_by_name(&m)?, arrived: now, stamp: m.header.stamp }),
            Arrival::ElevationMap(m) => {
                let grid = grid_from_message(&m)?;
                let shape = |g: &acro_terrain::grid_map::ElevationGrid| (g.rows, g.cols, g.resolution);
                let new_shape = self.inputs.elevation_map.as_ref().is_none_or(|old| shape(&old.value) != shape(&grid));
                if new_shape && !acro_terrain::grid_map::covers_scan(grid.length_x(), grid.length_y()) {
                    // Training reads the terrain everywhere; here the points off the map read as flat.
                    tracing::warn!(
                        "the elevation map ({:.2} × {:.2} m) does not hold the height scan, which reaches {:.2} m from the base: its far points read as flat ground (publish a map of at least {:.2} m)",
                        grid.length_x(),
                        grid.length_y(),
                        acro_terrain::scan::scan_reach(),
                        2.0 * acro_terrain::scan::scan_reach()
                    );
                }
                self.inputs.elevation_map = Some(Stamped { value: Arc::new(grid), arrived: now, stamp: m.header.stamp });
            }
            Arrival::CmdVel(m) => {
                // Outside the trained range the policy was never taught what to
                // do: refused (counted, the previous command stays), not clamped,
                // since a clamp would turn a 0 ("stop") into walking at 0.4 m/s.
                let [lo, hi] = acro_obs::TRAINED_COMMAND_RANGE;
                if !m.linear.x.is_finite() {
                    return Err(Refused::Invalid("has a non-finite speed".into()));
                } else if !(lo..=hi).contains(&m.linear.x) {
                    return Err(Refused::Invalid(format!("asks for {} m/s, outside the trained range [{lo}, {hi}] m/s (to stop the robot, disarm the bridge)", m.linear.x)));
                }
                self.velocity_command = m.linear.x;
            }
            Arrival::Goals(m) => {
                self.goals = Arc::new(m.poses.iter().map(|p| [p.position.x, p.position.y, p.position.z]).collect());
                self.goals_generation += 1;
            }
        }
        Ok(())
    }
}

/// Why a step gave no targets.
#[derive(Debug, thiserror::Error)]
pub enum StepError {
    #[error("inputs incomplete")]
    Incomplete,
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
}

/// The act step fed from a sensor set, and the count of ticks the node
/// skipped on stale inputs.
pub struct PolicyCore {
    pub step: PolicyStep<PolicyRuntime>,
    goals_generation: u64,
    /// Ticks without targets because an input was stale.
    pub skipped_stale: u64,
    /// The odometry stamp of the last step: one earlier than it is a sim restart.
    last_stamp: Option<i64>,
    /// Sim restarts seen (the odometry's stamp went back).
    pub restarts: u64,
}

impl PolicyCore {
    pub fn new(runtime: PolicyRuntime) -> PolicyCore {
        PolicyCore { step: PolicyStep::new(runtime), goals_generation: 0, skipped_stale: 0, last_stamp: None, restarts: 0 }
    }

    /// One control step on the newest inputs: observation → actions → targets.
    pub fn act(&mut self, sensors: &SensorSet) -> Result<[f64; 12], StepError> {
        let robot = sensors.inputs.robot(sensors.velocity_command).ok_or(StepError::Incomplete)?;
        let grid = sensors.inputs.elevation_map.as_ref().ok_or(StepError::Incomplete)?;
        if sensors.goals_generation != self.goals_generation {
            // A new course (rare): the one allocation of a step.
            self.step.set_goals(sensors.goals.to_vec());
            self.goals_generation = sensors.goals_generation;
        }
        let stamp = sensors.inputs.odometry.as_ref().map(|o| o.stamp.to_nanos());
        if let (Some(now), Some(before)) = (stamp, self.last_stamp)
            && now < before
        {
            // The sim was reset (`/sim/reset`, a bag played again): a new
            // episode, which `acro eval` starts with a fresh step. Carrying
            // the last run's history and action into it made the live
            // evaluation's runs after the first differ from `acro eval`'s.
            self.step.restart();
            self.restarts += 1;
            tracing::info!("the odometry's stamp went back ({:.3} s to {:.3} s): a sim restart, the history starts again", before as f64 * 1e-9, now as f64 * 1e-9);
        }
        self.last_stamp = stamp;
        Ok(self.step.act(&robot, &GridHeightsRef(&grid.value))?)
    }

    pub fn runtime(&self) -> &PolicyRuntime {
        &self.step.actor
    }
}

/// Both halves on one thread: the lock-step node, sim-time loops and the
/// bag saturation report.
pub struct PolicyState {
    pub core: PolicyCore,
    pub sensors: SensorSet,
}

impl PolicyState {
    pub fn new(runtime: PolicyRuntime, velocity_command: f64) -> PolicyState {
        PolicyState { core: PolicyCore::new(runtime), sensors: SensorSet::new(velocity_command) }
    }

    pub fn apply(&mut self, now: Time, arrival: Arrival) -> Result<(), Refused> {
        self.sensors.apply(now, arrival)
    }

    pub fn act(&mut self) -> Result<[f64; 12], StepError> {
        self.core.act(&self.sensors)
    }
}
