//! How often a model's raw actions lie beyond its clip, on a recorded
//! lock-step run: `acro model info MODEL --bag BAG`. Past the clip the
//! robot sees the clip whatever the network says (a saturated policy is a
//! sim-to-real risk, and in training such a joint explores nothing). The
//! bag's messages go through the policy node's own input handling and step
//! (`PolicyState::apply`, `PolicyState::act`), in the order they were recorded.

use crate::node::{Arrival, PolicyState};
use acro_model::ModelInfo;
use acro_policy::PolicyRuntime;
use anyhow::{Context, Result};
use std::path::Path;

#[derive(Debug, Clone, PartialEq)]
pub struct Saturation {
    /// Sensor sets acted on.
    pub steps: usize,
    /// Raw action values beyond ±clip, of steps × 12.
    pub beyond: usize,
    pub per_joint: [usize; 12],
    /// The median of |raw action| over all values.
    pub median_abs: f64,
    pub clip: f64,
}

impl Saturation {
    pub fn share(&self) -> f64 {
        self.beyond as f64 / (self.steps * 12).max(1) as f64
    }

    pub fn describe(&self) -> String {
        let joints: Vec<String> = acro_robot::JOINT_NAMES.iter().zip(self.per_joint).map(|(j, n)| format!("{j} {:.0} %", 100.0 * n as f64 / self.steps.max(1) as f64)).collect();
        format!(
            "raw actions beyond the clip ±{}: {:.1} % of {} values over {} steps (median |raw action| {:.2}); per joint: {}",
            self.clip,
            100.0 * self.share(),
            self.steps * 12,
            self.steps,
            self.median_abs,
            joints.join(", ")
        )
    }
}

fn decode<M: serde::de::DeserializeOwned>(topic: &str, data: &[u8]) -> Result<M> {
    acro_msgs::codec::decode(data).with_context(|| format!("a {topic} message does not decode"))
}

/// The model's raw actions on the lock-step sensor sets of `bag`, commanded
/// `velocity_command` until the bag's `/cmd_vel` says otherwise.
pub fn from_bag(model: &Path, bag: &Path, velocity_command: f64) -> Result<Saturation> {
    let runtime = PolicyRuntime::load(model, &ModelInfo::standard())?;
    let clip = runtime.info.action_clip;
    let period_ns = (runtime.info.control_period * 1e9).round() as i64;
    let mut state = PolicyState::new(runtime, velocity_command);
    let bytes = std::fs::read(bag).with_context(|| format!("cannot read {}", bag.display()))?;
    let mut raw: Vec<[f64; 12]> = Vec::new();
    let mut last = None;
    for message in mcap::MessageStream::new(&bytes).with_context(|| format!("{} is not an MCAP file", bag.display()))? {
        let message = message.with_context(|| format!("reading {}", bag.display()))?;
        let (topic, data) = (message.channel.topic.as_str(), &message.data[..]);
        let arrived = acro_msgs::builtin_interfaces::Time::from_nanos(message.log_time as i64);
        let arrival = match topic {
            "/joint_states" => Arrival::JointStates(decode(topic, data)?),
            "/imu" => Arrival::Imu(decode(topic, data)?),
            "/odometry" => Arrival::Odometry(decode(topic, data)?),
            "/foot_contacts" => Arrival::FootContacts(decode(topic, data)?),
            "/elevation_map" => Arrival::ElevationMap(decode(topic, data)?),
            "/course/goals" => Arrival::Goals(decode(topic, data)?),
            "/cmd_vel" => Arrival::CmdVel(decode(topic, data)?),
            _ => continue,
        };
        // A message the node would refuse is left out here too.
        let _ = state.apply(arrived, arrival);
        if let Some(stamp) = state.sensors.inputs.complete_set(period_ns, last) {
            last = Some(stamp.to_nanos());
            state.act()?;
            raw.push(state.core.runtime().last_raw);
        }
    }
    if raw.is_empty() {
        anyhow::bail!("{} holds no complete lock-step sensor set (/joint_states, /imu, /odometry, /foot_contacts and /elevation_map stamped at one control period's end)", bag.display());
    }
    let mut per_joint = [0; 12];
    let mut all: Vec<f64> = Vec::with_capacity(raw.len() * 12);
    for a in &raw {
        for i in 0..12 {
            per_joint[i] += (a[i].abs() > clip) as usize;
            all.push(a[i].abs());
        }
    }
    all.sort_by(f64::total_cmp);
    Ok(Saturation { steps: raw.len(), beyond: per_joint.iter().sum(), per_joint, median_abs: all[all.len() / 2], clip })
}
