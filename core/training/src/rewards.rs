//! The reward terms of the paper's ablation table (SPEC section 6), each
//! weighted from the config and switched off by a weight of 0. Weights and
//! shapes follow the extreme-parkour ANYmal C configuration the paper built
//! on (goal-velocity tracking 1.5, yaw tracking 0.5, collision -10, action
//! rate -0.1, torque variation -1e-7, torques -1e-5, joint acceleration
//! -2.5e-7, DOF error -0.04, stumbling -1, trotting 0.001 on flat ground,
//! all feet in the air -10), scaled by the control period as legged_gym does.
//! One term of ours is off in the paper's set: `tracking_command_speed`,
//! legged_gym's exp(-error^2 / sigma) on the speed toward the goal, because
//! the goal-velocity term alone saturates at the command and never asks the
//! robot to slow down to it (a trained actor walked 1.0 m/s at every command).

use serde::Deserialize;

/// How many reward terms there are.
pub const TERMS: usize = 18;
/// [(m/s)^2]: the default width of `tracking_command_speed`: an error of
/// 0.3 m/s keeps 41 % of the term, 0.6 m/s 3 %.
pub const DEFAULT_COMMAND_SPEED_SIGMA: f64 = 0.1;

/// Weights per term (per second: multiplied by the control period).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// The term: progress toward the next goal at the commanded speed: min(v_goal, v_cmd) / v_cmd.
    pub tracking_goal_velocity: f64,
    /// exp(-(v_goal - v_cmd)^2 / command_speed_sigma): punishes too fast as well as too slow.
    pub tracking_command_speed: f64,
    /// [(m/s)^2] The width of `tracking_command_speed` (not a weight): smaller
    /// asks for closer tracking; the pull on a small error grows about as 1/sigma.
    pub command_speed_sigma: f64,
    /// The term: exp(−|yaw error to the next goal|).
    pub tracking_yaw: f64,
    /// The term: vertical base velocity squared.
    pub linear_velocity_z: f64,
    /// The term: roll and pitch rates squared.
    pub base_angular_velocity: f64,
    /// The term: tilt: projected gravity's x and y squared.
    pub orientation: f64,
    /// The term: Σ joint velocity².
    pub joint_velocity: f64,
    /// The term: Σ joint acceleration².
    pub joint_acceleration: f64,
    /// The term: thigh and shank contacts with the terrain.
    pub collision: f64,
    /// The term: the norm of the action change.
    pub action_rate: f64,
    /// The term: Σ torque change².
    pub torque_variation: f64,
    /// The term: Σ torque².
    pub torques: f64,
    /// The term: the hip (HAA) joints' distance from the default pose, squared.
    pub hip_position: f64,
    /// The term: every joint's distance from the default pose, squared.
    pub dof_error: f64,
    /// The term: feet pushing sideways more than 4 × their vertical force.
    pub stumbling: f64,
    /// The term: a trot on flat ground: diagonal pairs in phase, the pairs opposite.
    pub trotting: f64,
    /// The term: no foot on the ground.
    pub all_feet_in_air: f64,
    /// The term: each touchdown's air time less 0.5 s.
    pub feet_air_time: f64,
    /// Clip the step's total at zero (legged_gym's only_positive_rewards).
    pub only_positive: bool,
    /// Keep the collision term out of that clip: the clip is taken on the
    /// other terms, and the collision term is added after it. Clipped, a
    /// contact costs at most the step's positive reward (about 0.1), however
    /// many bodies touch; unclipped, each body costs its full weight × dt.
    pub collision_unclipped: bool,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            tracking_goal_velocity: 1.5,
            tracking_command_speed: 0.0,
            command_speed_sigma: DEFAULT_COMMAND_SPEED_SIGMA,
            tracking_yaw: 0.5,
            linear_velocity_z: -1.0,
            base_angular_velocity: -0.05,
            orientation: -1.0,
            joint_velocity: 0.0,
            joint_acceleration: -2.5e-7,
            collision: -10.0,
            action_rate: -0.1,
            torque_variation: -1.0e-7,
            torques: -1.0e-5,
            hip_position: -0.5,
            dof_error: -0.04,
            stumbling: -1.0,
            trotting: 0.001,
            all_feet_in_air: -10.0,
            feet_air_time: 0.0,
            only_positive: true,
            collision_unclipped: false,
        }
    }
}

impl RewardConfig {
    /// (name, weight) of every term, in [`TERM_TABLE`] order (the CSV log's columns).
    pub fn weights(&self) -> [(&'static str, f64); TERMS] {
        std::array::from_fn(|k| (TERM_TABLE[k].name, (TERM_TABLE[k].weight)(self)))
    }

    /// Refuses a non-finite weight or a non-positive `command_speed_sigma`.
    pub fn validate(&self) -> Result<(), crate::ConfigError> {
        use crate::ConfigError;
        if let Some((name, w)) = self.weights().iter().find(|(_, w)| !w.is_finite()) {
            return Err(ConfigError::new(format!("rewards.{name}"), format!("{w} is not a finite weight")));
        }
        if !(self.command_speed_sigma.is_finite() && self.command_speed_sigma > 0.0) {
            return Err(ConfigError::new("rewards.command_speed_sigma", format!("{} must be a positive number of (m/s)^2", self.command_speed_sigma)));
        }
        Ok(())
    }
}

/// What one control step of one robot gives the reward.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StepData {
    /// Base velocity in the world frame, and in the base frame.
    pub base_linear_velocity_world: [f64; 3],
    /// Base velocity in the base frame \[m/s\].
    pub base_linear_velocity: [f64; 3],
    /// Base angular velocity in the base frame \[rad/s\].
    pub base_angular_velocity: [f64; 3],
    /// Gravity in the base frame, unit (its x, y are the tilt).
    pub projected_gravity: [f64; 3],
    /// Unit vector (world xy) from the base to the next goal, and the yaw error to it.
    pub goal_direction: [f64; 2],
    /// Yaw error to the next goal \[rad\].
    pub yaw_error: f64,
    /// The commanded speed \[m/s\].
    pub velocity_command: f64,
    /// Joint positions \[rad\].
    pub joint_positions: [f64; 12],
    /// Joint velocities \[rad/s\].
    pub joint_velocities: [f64; 12],
    /// Joint velocities a step earlier.
    pub previous_joint_velocities: [f64; 12],
    /// Joint torques \[N·m\].
    pub torques: [f64; 12],
    /// Torques a step earlier.
    pub previous_torques: [f64; 12],
    /// Clipped actions.
    pub actions: [f64; 12],
    /// Actions a step earlier.
    pub previous_actions: [f64; 12],
    /// Feet touching the ground.
    pub foot_contacts: [bool; 4],
    /// Horizontal and vertical contact force per foot \[N\].
    pub foot_forces_horizontal: [f64; 4],
    /// Vertical contact force per foot \[N\].
    pub foot_forces_vertical: [f64; 4],
    /// Air time per foot when it touched down this step \[s\] (0 otherwise).
    pub first_contact_air_time: [f64; 4],
    /// Thigh and shank contacts with the terrain this step.
    pub collisions: usize,
    /// The lane is flat ground (the trotting term applies only there).
    pub on_flat: bool,
    /// The control period \[s\].
    pub dt: f64,
}

/// Each term's contribution (weight applied), and the total.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RewardTerms {
    /// Each term times its weight and dt, in [`TERM_TABLE`] order.
    pub terms: [f64; TERMS],
    /// Their sum (clipped at zero with `only_positive`).
    pub total: f64,
}

fn sum_sq(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum()
}

/// One reward term: its name (the config key and the log column), its
/// weight in the config, and its unweighted value for a step.
pub struct Term {
    /// The config key and the log column.
    pub name: &'static str,
    /// Its weight in a config.
    pub weight: fn(&RewardConfig) -> f64,
    /// Its unweighted value for a step.
    pub value: fn(&StepData, &RewardConfig) -> f64,
}

/// The speed toward the next goal (world xy).
fn speed_toward_goal(d: &StepData) -> f64 {
    d.base_linear_velocity_world[0] * d.goal_direction[0] + d.base_linear_velocity_world[1] * d.goal_direction[1]
}

/// Σ over joints of f(joint)².
fn sum_sq_of(f: impl Fn(usize) -> f64) -> f64 {
    (0..12).map(|i| f(i).powi(2)).sum()
}

/// Every term, in one place: name, weight, function. The order is the log's.
pub const TERM_TABLE: [Term; TERMS] = [
    Term {
        name: "tracking_goal_velocity",
        weight: |c| c.tracking_goal_velocity,
        value: |d, _| {
            let command = d.velocity_command.max(1e-6);
            (speed_toward_goal(d).min(command) / command).max(-1.0)
        },
    },
    Term { name: "tracking_command_speed", weight: |c| c.tracking_command_speed, value: |d, c| (-(speed_toward_goal(d) - d.velocity_command).powi(2) / c.command_speed_sigma).exp() },
    Term { name: "tracking_yaw", weight: |c| c.tracking_yaw, value: |d, _| (-d.yaw_error.abs()).exp() },
    Term { name: "linear_velocity_z", weight: |c| c.linear_velocity_z, value: |d, _| d.base_linear_velocity[2].powi(2) },
    Term { name: "base_angular_velocity", weight: |c| c.base_angular_velocity, value: |d, _| d.base_angular_velocity[0].powi(2) + d.base_angular_velocity[1].powi(2) },
    Term { name: "orientation", weight: |c| c.orientation, value: |d, _| d.projected_gravity[0].powi(2) + d.projected_gravity[1].powi(2) },
    Term { name: "joint_velocity", weight: |c| c.joint_velocity, value: |d, _| sum_sq(&d.joint_velocities) },
    Term { name: "joint_acceleration", weight: |c| c.joint_acceleration, value: |d, _| sum_sq_of(|i| (d.joint_velocities[i] - d.previous_joint_velocities[i]) / d.dt.max(1e-9)) },
    Term { name: "collision", weight: |c| c.collision, value: |d, _| d.collisions as f64 },
    Term { name: "action_rate", weight: |c| c.action_rate, value: |d, _| sum_sq_of(|i| d.actions[i] - d.previous_actions[i]).sqrt() },
    Term { name: "torque_variation", weight: |c| c.torque_variation, value: |d, _| sum_sq_of(|i| d.torques[i] - d.previous_torques[i]) },
    Term { name: "torques", weight: |c| c.torques, value: |d, _| sum_sq(&d.torques) },
    Term { name: "hip_position", weight: |c| c.hip_position, value: |d, _| [0, 3, 6, 9].iter().map(|&i| (d.joint_positions[i] - acro_robot::DEFAULT_JOINT_POSITIONS[i]).powi(2)).sum() },
    Term { name: "dof_error", weight: |c| c.dof_error, value: |d, _| sum_sq_of(|i| d.joint_positions[i] - acro_robot::DEFAULT_JOINT_POSITIONS[i]) },
    Term { name: "stumbling", weight: |c| c.stumbling, value: |d, _| (0..4).filter(|&f| d.foot_forces_horizontal[f] > 4.0 * d.foot_forces_vertical[f].abs()).count() as f64 },
    Term {
        name: "trotting",
        weight: |c| c.trotting,
        value: |d, _| {
            // Trot: diagonal pairs (LF+RH, RF+LH) in the same phase, the pairs in opposite phases.
            let [lf, rf, lh, rh] = d.foot_contacts;
            if d.on_flat { (lf == rh && rf == lh && lf != rf) as u8 as f64 } else { 0.0 }
        },
    },
    Term { name: "all_feet_in_air", weight: |c| c.all_feet_in_air, value: |d, _| d.foot_contacts.iter().all(|c| !c) as u8 as f64 },
    Term { name: "feet_air_time", weight: |c| c.feet_air_time, value: |d, _| d.first_contact_air_time.iter().filter(|t| **t > 0.0).map(|t| t - 0.5).sum() },
];

/// Where the collision term sits in [`TERM_TABLE`].
const COLLISION: usize = 8;

/// The unweighted value of every term, in [`TERM_TABLE`] order.
pub fn raw_terms(d: &StepData, config: &RewardConfig) -> [f64; TERMS] {
    std::array::from_fn(|k| (TERM_TABLE[k].value)(d, config))
}

/// Every term's weighted value for a step, and the total.
pub fn compute(config: &RewardConfig, d: &StepData) -> RewardTerms {
    // A weight of 0 switches a term off without computing it.
    let terms: [f64; TERMS] = std::array::from_fn(|k| {
        let weight = (TERM_TABLE[k].weight)(config);
        if weight == 0.0 { 0.0 } else { weight * (TERM_TABLE[k].value)(d, config) * d.dt }
    });
    let outside_clip = if config.collision_unclipped { terms[COLLISION] } else { 0.0 };
    let sum: f64 = terms.iter().sum::<f64>() - outside_clip;
    RewardTerms { terms, total: if config.only_positive { sum.max(0.0) } else { sum } + outside_clip }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn standing() -> StepData {
        StepData {
            projected_gravity: [0.0, 0.0, -1.0],
            goal_direction: [1.0, 0.0],
            velocity_command: 0.6,
            joint_positions: acro_robot::DEFAULT_JOINT_POSITIONS,
            foot_contacts: [true; 4],
            foot_forces_vertical: [120.0; 4],
            dt: 0.02,
            ..Default::default()
        }
    }

    fn term(name: &str, d: &StepData) -> f64 {
        let k = RewardConfig::default().weights().iter().position(|(n, _)| *n == name).unwrap();
        raw_terms(d, &RewardConfig::default())[k]
    }

    #[test]
    fn each_terms_name_is_the_config_key_of_its_weight() {
        // Every term's weight set to a distinct value under its own name.
        let toml_text: String = TERM_TABLE.iter().enumerate().map(|(k, t)| format!("{} = {}.5\n", t.name, k + 1)).collect();
        let config: RewardConfig = toml::from_str(&toml_text).unwrap();
        for (k, (name, weight)) in config.weights().iter().enumerate() {
            assert_eq!(*weight, k as f64 + 1.5, "{name}");
        }
    }

    #[test]
    fn goal_velocity_tracking_saturates_at_the_command_and_ignores_sideways_motion() {
        let mut d = standing();
        d.base_linear_velocity_world = [0.3, 0.0, 0.0];
        assert!((term("tracking_goal_velocity", &d) - 0.5).abs() < 1e-12);
        d.base_linear_velocity_world = [1.2, 0.0, 0.0];
        assert_eq!(term("tracking_goal_velocity", &d), 1.0, "faster than commanded earns no more");
        d.base_linear_velocity_world = [0.0, 0.6, 0.0];
        assert_eq!(term("tracking_goal_velocity", &d), 0.0);
        d.base_linear_velocity_world = [-5.0, 0.0, 0.0];
        assert_eq!(term("tracking_goal_velocity", &d), -1.0, "bounded below");
    }

    #[test]
    fn command_speed_tracking_peaks_at_the_command_and_falls_off_both_ways() {
        let mut d = standing();
        d.base_linear_velocity_world = [0.6, 0.0, 0.0];
        assert!((term("tracking_command_speed", &d) - 1.0).abs() < 1e-12);
        d.base_linear_velocity_world = [0.9, 0.0, 0.0];
        let fast = term("tracking_command_speed", &d);
        d.base_linear_velocity_world = [0.3, 0.0, 0.0];
        let slow = term("tracking_command_speed", &d);
        assert!((fast - (-0.9f64).exp()).abs() < 1e-12, "{fast}");
        assert!((fast - slow).abs() < 1e-12, "symmetric: {fast} vs {slow}");
        d.base_linear_velocity_world = [1.2, 0.0, 0.0];
        assert!(term("tracking_command_speed", &d) < 0.03, "double the command earns almost nothing");
    }

    #[test]
    fn regularisers_are_zero_at_rest_in_the_default_pose() {
        let d = standing();
        for name in [
            "linear_velocity_z",
            "base_angular_velocity",
            "orientation",
            "joint_acceleration",
            "collision",
            "action_rate",
            "torque_variation",
            "torques",
            "hip_position",
            "dof_error",
            "stumbling",
            "all_feet_in_air",
        ] {
            assert_eq!(term(name, &d), 0.0, "{name}");
        }
        assert_eq!(term("tracking_yaw", &d), 1.0);
    }

    #[test]
    fn each_term_measures_what_its_name_says() {
        let mut d = standing();
        d.actions[0] = 0.3;
        d.actions[1] = 0.4;
        assert!((term("action_rate", &d) - 0.5).abs() < 1e-12);
        d.torques[5] = 10.0;
        d.previous_torques[5] = 7.0;
        assert_eq!(term("torque_variation", &d), 9.0);
        assert_eq!(term("torques", &d), 100.0);
        d.joint_velocities[2] = 1.0;
        assert!((term("joint_acceleration", &d) - 2500.0).abs() < 1e-6, "(1 rad/s / 0.02 s)^2");
        d.foot_contacts = [false; 4];
        assert_eq!(term("all_feet_in_air", &d), 1.0);
        d.foot_forces_horizontal[1] = 600.0;
        assert_eq!(term("stumbling", &d), 1.0);
        d.collisions = 2;
        assert_eq!(term("collision", &d), 2.0);
        d.joint_positions[3] += 0.2;
        assert!((term("hip_position", &d) - 0.04).abs() < 1e-12);
        d.projected_gravity = [0.1, 0.2, -0.97];
        assert!((term("orientation", &d) - 0.05).abs() < 1e-12);
    }

    #[test]
    fn trotting_counts_only_diagonal_pairs_on_flat_ground() {
        let mut d = standing();
        d.on_flat = true;
        d.foot_contacts = [true, false, false, true]; // LF + RH down
        assert_eq!(term("trotting", &d), 1.0);
        d.foot_contacts = [true, true, false, false]; // pace-like
        assert_eq!(term("trotting", &d), 0.0);
        d.foot_contacts = [true, false, false, true];
        d.on_flat = false;
        assert_eq!(term("trotting", &d), 0.0);
    }

    #[test]
    fn weights_scale_by_the_period_and_zero_switches_a_term_off() {
        let mut d = standing();
        d.base_linear_velocity_world = [0.6, 0.0, 0.0];
        d.torques = [10.0; 12];
        let full = compute(&RewardConfig { only_positive: false, ..Default::default() }, &d);
        let torques = RewardConfig::default().weights().iter().position(|(n, _)| *n == "torques").unwrap();
        assert!((full.terms[torques] - (-1e-5 * 1200.0 * 0.02)).abs() < 1e-15);
        let without = compute(&RewardConfig { torques: 0.0, only_positive: false, ..Default::default() }, &d);
        assert_eq!(without.terms[torques], 0.0);
        assert!(without.total > full.total);
        // Negative totals are clipped at zero unless asked not to.
        d.base_linear_velocity_world = [0.0; 3];
        d.collisions = 3;
        d.yaw_error = 3.0;
        assert_eq!(compute(&RewardConfig::default(), &d).total, 0.0);
        assert!(compute(&RewardConfig { only_positive: false, ..Default::default() }, &d).total < 0.0);
    }

    #[test]
    fn an_unclipped_collision_costs_its_full_weight_for_every_body() {
        assert_eq!(TERM_TABLE[COLLISION].name, "collision");
        let mut d = standing();
        d.base_linear_velocity_world = [0.6, 0.0, 0.0];
        let clipped = RewardConfig::default();
        let unclipped = RewardConfig { collision_unclipped: true, ..Default::default() };
        let free = compute(&unclipped, &d).total;
        assert!(free > 0.0);
        assert_eq!(free, compute(&clipped, &d).total, "no contact: the same reward either way");
        d.collisions = 1;
        let one = compute(&unclipped, &d).total;
        d.collisions = 3;
        let three = compute(&unclipped, &d).total;
        // Clipped, one body or three cost the same: the total stops at 0.
        assert_eq!(compute(&clipped, &d).total, 0.0);
        // Unclipped, each body costs 10 × 0.02 below the contact-free total.
        assert!((one - (free - 0.2)).abs() < 1e-12, "{one} vs {free}");
        assert!((three - (free - 0.6)).abs() < 1e-12, "{three} vs {free}");
        // The other negative terms are still clipped: a tilted, contact-free step stays at 0.
        d.collisions = 0;
        d.base_linear_velocity_world = [0.0; 3];
        d.projected_gravity = [0.7, 0.0, -0.7];
        d.yaw_error = 3.0;
        assert_eq!(compute(&unclipped, &d).total, 0.0);
    }

    #[test]
    fn a_typo_in_the_rewards_section_is_an_error() {
        let e = toml::from_str::<RewardConfig>("torqes = -1e-5").unwrap_err().to_string();
        assert!(e.contains("torqes"), "{e}");
        let config: RewardConfig = toml::from_str("torques = 0.0\naction_rate = -0.2").unwrap();
        assert_eq!((config.torques, config.action_rate, config.collision), (0.0, -0.2, -10.0));
    }

    #[test]
    fn a_narrower_command_speed_sigma_asks_for_closer_tracking_and_a_bad_one_is_refused() {
        let mut d = standing();
        d.base_linear_velocity_world = [0.7, 0.0, 0.0];
        let k = RewardConfig::default().weights().iter().position(|(n, _)| *n == "tracking_command_speed").unwrap();
        let wide = compute(&RewardConfig { tracking_command_speed: 1.0, ..Default::default() }, &d).terms[k];
        let narrow = compute(&RewardConfig { tracking_command_speed: 1.0, command_speed_sigma: 0.02, ..Default::default() }, &d).terms[k];
        assert!((wide - (-0.1f64).exp() * 0.02).abs() < 1e-12, "{wide}");
        assert!((narrow - (-0.5f64).exp() * 0.02).abs() < 1e-12, "{narrow}");
        for bad in ["command_speed_sigma = 0.0", "command_speed_sigma = -0.1", "command_speed_sigma = nan"] {
            let config: RewardConfig = toml::from_str(bad).unwrap();
            let e = config.validate().unwrap_err();
            assert_eq!(e.key, "rewards.command_speed_sigma", "{bad}: {e}");
        }
    }
}
