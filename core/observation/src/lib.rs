//! The policy input, built one way for everyone (SPEC section 5): the
//! trainer and the policy node call [`ObservationBuilder::build`], and the
//! exported model carries [`Layout`] so a node can refuse a model built for
//! another input.

#![warn(missing_docs)]

pub mod goals;
pub mod heights;
pub mod layout;

pub use goals::GoalTracker;
pub use heights::{GridHeights, GridHeightsRef};
pub use layout::{Block, Layout, UnknownBlock};

use acro_terrain::scan::{HeightSource, scan_each};
use std::collections::VecDeque;

/// Values in one proprioception block (SPEC section 5).
pub const PROPRIO_SIZE: usize = 51;
/// Past proprioception blocks in the observation, newest first.
pub const HISTORY_LENGTH: usize = 10;
/// Commanded speeds the policies are trained on [m/s] (the paper's range);
/// the policy node refuses a `/cmd_vel` outside it.
pub const TRAINED_COMMAND_RANGE: [f64; 2] = [0.4, 0.8];
/// The whole observation: proprioception, the height scan, the history.
pub const OBS_SIZE: usize = PROPRIO_SIZE + acro_terrain::scan::SCAN_POINTS + PROPRIO_SIZE * HISTORY_LENGTH;

/// What the robot knows about itself at one control step.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RobotInput {
    /// (x, y, z, w), base in the world/odom frame.
    pub base_orientation: [f64; 4],
    /// Base position in the world/odom frame \[m\].
    pub base_position: [f64; 3],
    /// In the base frame.
    pub base_linear_velocity: [f64; 3],
    /// In the base frame \[rad/s\].
    pub base_angular_velocity: [f64; 3],
    /// In `acro_robot::JOINT_NAMES` order.
    pub joint_positions: [f64; 12],
    /// Same order \[rad/s\].
    pub joint_velocities: [f64; 12],
    /// In `acro_robot::FOOT_NAMES` order.
    pub foot_contacts: [bool; 4],
    /// Commanded forward speed [m/s].
    pub velocity_command: f64,
}

/// Roll, pitch, yaw of a quaternion (x, y, z, w).
pub fn roll_pitch_yaw([x, y, z, w]: [f64; 4]) -> [f64; 3] {
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [roll, pitch, yaw]
}

/// `a` wrapped into (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let wrapped = (a + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI;
    if wrapped <= -std::f64::consts::PI { wrapped + two_pi } else { wrapped }
}

/// Builds observation vectors step after step, keeping the history and the
/// previous action.
#[derive(Debug, Clone)]
pub struct ObservationBuilder {
    layout: Layout,
    /// The layout's masked blocks (checked where the layout was made or read:
    /// `Layout::masked_ranges`; a name it does not know is not masked here).
    masked: Vec<std::ops::Range<usize>>,
    history: VecDeque<[f32; PROPRIO_SIZE]>,
    previous_action: [f64; 12],
}

impl ObservationBuilder {
    /// A builder for `layout`, with an empty history and a zero previous action.
    pub fn new(layout: Layout) -> ObservationBuilder {
        let masked = layout.masked.iter().filter_map(|name| layout.block(name)).map(Block::range).collect();
        ObservationBuilder { layout, masked, history: VecDeque::with_capacity(HISTORY_LENGTH), previous_action: [0.0; 12] }
    }

    /// The layout it builds.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Forget the history and the previous action (new episode).
    pub fn reset(&mut self) {
        self.history.clear();
        self.previous_action = [0.0; 12];
    }

    /// The action the policy produced for the last observation (raw, before scaling).
    pub fn set_previous_action(&mut self, action: [f64; 12]) {
        self.previous_action = action;
    }

    /// The 51 scaled proprioceptive values, in the paper's order.
    pub fn proprioception(&self, robot: &RobotInput, goals: &GoalTracker) -> [f32; PROPRIO_SIZE] {
        let l = &self.layout;
        let mut out = [0f32; PROPRIO_SIZE];
        let [roll, pitch, yaw] = roll_pitch_yaw(robot.base_orientation);
        let headings = goals.heading_errors(robot.base_position, yaw);
        let default = acro_robot::DEFAULT_JOINT_POSITIONS;
        let mut put = |name: &str, values: &[f64]| {
            let block = l.block(name).unwrap_or_else(|| panic!("layout lacks block {name}"));
            for (i, v) in values.iter().enumerate() {
                out[block.offset + i] = (v * block.scale).clamp(-l.clip, l.clip) as f32;
            }
        };
        put("base_lin_vel", &robot.base_linear_velocity);
        put("base_ang_vel", &robot.base_angular_velocity);
        put("roll_pitch", &[roll, pitch]);
        put("heading", &headings);
        put("velocity_command", &[robot.velocity_command]);
        // Arrays, not vectors: the policy's real-time step allocates nothing here.
        let offsets: [f64; 12] = std::array::from_fn(|i| robot.joint_positions[i] - default[i]);
        put("joint_pos", &offsets);
        put("joint_vel", &robot.joint_velocities);
        put("previous_action", &self.previous_action);
        let contacts: [f64; 4] = robot.foot_contacts.map(|c| if c { 1.0 } else { 0.0 });
        put("foot_contacts", &contacts);
        for range in self.masked.iter().filter(|r| r.end <= PROPRIO_SIZE) {
            out[range.clone()].fill(0.0);
        }
        out
    }

    /// One full observation (OBS_SIZE values); shifts the history by one step.
    pub fn build<S: HeightSource + ?Sized>(&mut self, robot: &RobotInput, goals: &GoalTracker, heights: &S) -> Vec<f32> {
        let mut obs = vec![0f32; self.layout.size];
        self.build_into(robot, goals, heights, &mut obs);
        obs
    }

    /// `build`, written into `obs` (layout.size values): the trainer's rows
    /// of the batch, without a vector per agent per step.
    pub fn build_into<S: HeightSource + ?Sized>(&mut self, robot: &RobotInput, goals: &GoalTracker, heights: &S, obs: &mut [f32]) {
        let l = &self.layout;
        assert_eq!(obs.len(), l.size, "observation row: {} values for a layout of {}", obs.len(), l.size);
        obs.fill(0.0);
        let proprio = self.proprioception(robot, goals);
        obs[..PROPRIO_SIZE].copy_from_slice(&proprio);
        let [_, _, yaw] = roll_pitch_yaw(robot.base_orientation);
        let block = l.block("heights").expect("layout has heights");
        scan_each(heights, robot.base_position, yaw, |k, h| obs[block.offset + k] = l.height_value_scaled(h, block.scale) as f32);
        // History: the previous 10 proprioception vectors, oldest first; at
        // the start of an episode it is filled with the current one.
        if self.history.is_empty() {
            self.history.extend(std::iter::repeat_n(proprio, HISTORY_LENGTH));
        }
        let history = l.block("history").expect("layout has history");
        for (k, past) in self.history.iter().enumerate() {
            obs[history.offset + k * PROPRIO_SIZE..history.offset + (k + 1) * PROPRIO_SIZE].copy_from_slice(past);
        }
        self.history.pop_front();
        self.history.push_back(proprio);
        for range in &self.masked {
            obs[range.clone()].fill(0.0);
        }
    }
}

#[cfg(test)]
mod tests;
