//! The bridge's section of a launch file (launch_configs/robot.toml).

use acro_robot::JOINT_NAMES;
use acro_safety::SafetyConfig;
use serde::Deserialize;
use std::collections::BTreeMap;

/// The robot's command interface (`output` in the bridge's section).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandOutput {
    /// std_msgs/Float64MultiArray in the controller's joint order (ros2_control's forward_command_controller).
    ForwardPosition,
    /// A one-point trajectory_msgs/JointTrajectory.
    JointTrajectory,
    /// acrobotics_msgs/JointPdCommand: position, velocity, kp, kd, effort.
    PdCommand,
}

impl CommandOutput {
    pub fn name(self) -> &'static str {
        match self {
            CommandOutput::ForwardPosition => "forward_position",
            CommandOutput::JointTrajectory => "joint_trajectory",
            CommandOutput::PdCommand => "pd_command",
        }
    }
}

impl std::fmt::Display for CommandOutput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeConfig {
    /// The safety cycle \[Hz\]: state checks and one command to the robot each.
    pub rate_hz: f64,
    /// The command interface the robot takes.
    pub output: CommandOutput,
    pub command_topic: String,
    /// Where the policy node's topics live: its inputs are published as
    /// `<policy_namespace>/joint_states` etc., its targets read from
    /// `<policy_namespace>/joint_targets` (launch the policy in that namespace).
    pub policy_namespace: String,
    /// Arm automatically this long after start \[s\] (0: never). For the sim
    /// stand-in only; a real robot is armed by an operator on /bridge/arm.
    pub arm_after: f64,
    pub robot: RobotInterface,
    pub safety: SafetyConfig,
    /// SCHED_FIFO priority of the safety cycle's thread (1 to 99; 0: normal scheduling).
    pub thread_priority: u8,
    /// Lock the process's memory (mlockall) for the safety cycle.
    pub lock_memory: bool,
}

#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotInterface {
    /// The robot's joint names in its controller's order (the order of
    /// Float64MultiArray data and of the trajectory's joint_names).
    pub joint_names: Vec<String>,
    /// Our joint name → the robot's (identity where missing).
    pub name_map: BTreeMap<String, String>,
    pub joint_states: String,
    pub imu: String,
    pub odometry: String,
    pub elevation_map: String,
    pub foot_contacts: String,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        BridgeConfig {
            rate_hz: 200.0,
            output: CommandOutput::ForwardPosition,
            command_topic: "/forward_position_controller/commands".into(),
            policy_namespace: "/acro".into(),
            arm_after: 0.0,
            robot: RobotInterface::default(),
            safety: SafetyConfig::default(),
            thread_priority: acro_node::RealtimeConfig::default().thread_priority,
            lock_memory: acro_node::RealtimeConfig::default().lock_memory,
        }
    }
}

impl Default for RobotInterface {
    fn default() -> Self {
        RobotInterface {
            joint_names: JOINT_NAMES.iter().map(|s| s.to_string()).collect(),
            name_map: BTreeMap::new(),
            joint_states: "/joint_states".into(),
            imu: "/imu".into(),
            odometry: "/odometry".into(),
            elevation_map: "/elevation_map".into(),
            foot_contacts: "/foot_contacts".into(),
        }
    }
}

impl BridgeConfig {
    /// The robot's name for each of our joints, in model order.
    pub fn robot_names(&self) -> Vec<String> {
        JOINT_NAMES.iter().map(|j| self.robot.name_map.get(*j).cloned().unwrap_or_else(|| j.to_string())).collect()
    }

    /// For each controller slot, the model joint it carries.
    pub fn controller_order(&self) -> anyhow::Result<Vec<usize>> {
        acro_robot_io::slot_order(&self.robot.joint_names, &self.robot_names()).map_err(|e| anyhow::anyhow!("robot.joint_names: {e} (our joints after robot.name_map)"))
    }

    pub fn realtime(&self) -> acro_node::RealtimeConfig {
        acro_node::RealtimeConfig { thread_priority: self.thread_priority, lock_memory: self.lock_memory }
    }

    pub fn validate(&self) -> anyhow::Result<()> {
        self.realtime().validate()?;
        if !(self.rate_hz > 0.0 && self.rate_hz <= 2000.0) {
            anyhow::bail!("rate_hz: {} must be in (0, 2000]", self.rate_hz);
        }
        for key in self.robot.name_map.keys() {
            if !JOINT_NAMES.contains(&key.as_str()) {
                anyhow::bail!("robot.name_map: '{key}' is not one of our joints ({})", JOINT_NAMES.join(", "));
            }
        }
        let order = self.controller_order()?;
        let mut seen = order.clone();
        seen.sort();
        seen.dedup();
        if order.len() != 12 || seen.len() != 12 {
            anyhow::bail!("robot.joint_names: needs each of the 12 joints exactly once, got {:?}", self.robot.joint_names);
        }
        if !(self.arm_after >= 0.0) {
            anyhow::bail!("arm_after: {} must not be negative", self.arm_after);
        }
        if (self.safety.cycle_period - 1.0 / self.rate_hz).abs() > 1e-9 {
            anyhow::bail!("safety.cycle_period ({}) must be 1 / rate_hz ({})", self.safety.cycle_period, 1.0 / self.rate_hz);
        }
        self.safety.validate()?;
        Ok(())
    }
}

impl acro_node::config::NodeConfig for BridgeConfig {
    type Invalid = anyhow::Error;
    fn validate(&self) -> anyhow::Result<()> {
        BridgeConfig::validate(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_output_is_an_enum_that_names_its_choices() {
        let config: BridgeConfig = toml::from_str("output = 'pd_command'").unwrap();
        assert_eq!(config.output, CommandOutput::PdCommand);
        let bad = toml::from_str::<BridgeConfig>("output = 'torque'").unwrap_err().to_string();
        assert!(bad.contains("torque") && bad.contains("forward_position") && bad.contains("joint_trajectory"), "{bad}");
        assert_eq!(BridgeConfig::default().output.to_string(), "forward_position");
    }
}
