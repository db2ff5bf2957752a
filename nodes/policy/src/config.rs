//! The policy node's section of a launch file.

use serde::Deserialize;
use std::path::PathBuf;

/// When the policy acts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PolicyMode {
    /// 50 Hz on absolute deadlines (wall time or /clock).
    Periodic,
    /// Once per complete sensor set, i.e. when every input (the elevation
    /// map included) carries the same stamp at a control period boundary,
    /// as a lock-step sim or a bag of one sends them (deterministic runs
    /// and replays).
    Lockstep,
}

impl std::str::FromStr for PolicyMode {
    type Err = String;
    fn from_str(s: &str) -> Result<PolicyMode, String> {
        match s {
            "periodic" => Ok(PolicyMode::Periodic),
            "lockstep" => Ok(PolicyMode::Lockstep),
            other => Err(format!("'{other}' is not periodic or lockstep")),
        }
    }
}

impl std::fmt::Display for PolicyMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PolicyMode::Periodic => "periodic",
            PolicyMode::Lockstep => "lockstep",
        })
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PolicyConfig {
    /// The ONNX model (policy_models/).
    pub model: PathBuf,
    pub mode: PolicyMode,
    /// A required input older than this \[s\] stops the targets.
    pub max_input_age: f64,
    /// Commanded speed until /cmd_vel says otherwise [m/s].
    pub velocity_command: f64,
    /// SCHED_FIFO priority of the periodic loop's thread (1 to 99; 0: normal scheduling).
    pub thread_priority: u8,
    /// Lock the process's memory (mlockall) for the periodic loop.
    pub lock_memory: bool,
    /// Which engine computes the network: `auto` (the portable engine for
    /// the Acrobotics actor's graph, the same targets on every CPU; ONNX
    /// Runtime for other graphs), `portable` or `onnxruntime`.
    pub inference: acro_policy::Inference,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        let realtime = acro_node::RealtimeConfig::default();
        PolicyConfig {
            model: PathBuf::from("policy_models/stand_still.onnx"),
            mode: PolicyMode::Periodic,
            max_input_age: 0.1,
            velocity_command: 0.6,
            thread_priority: realtime.thread_priority,
            lock_memory: realtime.lock_memory,
            inference: acro_policy::Inference::Auto,
        }
    }
}

impl PolicyConfig {
    pub fn realtime(&self) -> acro_node::RealtimeConfig {
        acro_node::RealtimeConfig { thread_priority: self.thread_priority, lock_memory: self.lock_memory }
    }

    pub fn lockstep(&self) -> bool {
        self.mode == PolicyMode::Lockstep
    }

    pub fn validate(&self) -> anyhow::Result<()> {
        if !(self.max_input_age > 0.0) {
            anyhow::bail!("max_input_age: {} must be positive", self.max_input_age);
        }
        self.realtime().validate()?;
        let [lo, hi] = acro_obs::TRAINED_COMMAND_RANGE;
        if !(lo..=hi).contains(&self.velocity_command) {
            anyhow::bail!("velocity_command: {} m/s is outside the trained range [{lo}, {hi}] m/s", self.velocity_command);
        }
        Ok(())
    }
}

impl acro_node::config::NodeConfig for PolicyConfig {
    type Invalid = anyhow::Error;
    fn validate(&self) -> anyhow::Result<()> {
        PolicyConfig::validate(self)
    }
    fn check_files(&self) -> anyhow::Result<()> {
        if !self.model.exists() {
            anyhow::bail!("model file {} does not exist", self.model.display());
        }
        Ok(())
    }
}
