//! The launch file format.

use anyhow::{Context, Result, bail};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchFile {
    /// DDS domain for every node (default: the launcher's ROS_DOMAIN_ID).
    pub domain_id: Option<u16>,
    /// Every node follows /clock (nodes can override).
    #[serde(default)]
    pub use_sim_time: bool,
    /// Seconds to wait after SIGINT, and again after SIGTERM, before escalating.
    #[serde(default = "default_shutdown_timeout")]
    pub shutdown_timeout: f64,
    #[serde(rename = "node")]
    pub nodes: Vec<NodeEntry>,
}

fn default_shutdown_timeout() -> f64 {
    5.0
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeEntry {
    /// Node name (also the log prefix).
    pub name: String,
    /// Which node: sim, policy, course, bridge or bag (`acro bag <command>`).
    pub node: String,
    #[serde(default = "root_namespace")]
    pub namespace: String,
    /// The launch ends when a required node exits, with its exit code.
    #[serde(default)]
    pub required: bool,
    /// Start this many seconds after the previous node (a recorder that must
    /// be subscribed before the policy starts driving a lock-step sim).
    #[serde(default)]
    pub start_after: f64,
    pub use_sim_time: Option<bool>,
    /// ROS 2 parameters of the node.
    #[serde(default)]
    pub params: toml::Table,
    /// Topic remaps, from = to.
    #[serde(default)]
    pub remaps: BTreeMap<String, String>,
    /// The node's own configuration (its config file's keys).
    #[serde(default)]
    pub config: toml::Table,
}

fn root_namespace() -> String {
    "/".into()
}

pub const NODES: [&str; 5] = ["sim", "policy", "course", "bridge", "bag"];

/// Keys of a bag section that are positional arguments of its command.
fn positional(command: &str) -> &'static [&'static str] {
    match command {
        "record" => &["topics"],
        "play" | "check-replay" | "info" => &["file"],
        _ => &[],
    }
}

/// A `node = "bag"` section as `acro bag` arguments: `command` names the
/// subcommand (record, play, check-replay), every other key is its flag
/// (`max_bag_size = 1000` → `--max-bag-size 1000`, `all = true` → `--all`).
pub fn bag_args(config: &toml::Table) -> Result<Vec<String>> {
    let command = config.get("command").and_then(|c| c.as_str()).context("a bag node needs command = \"record\", \"play\" or \"check-replay\"")?;
    let mut flags = vec![command.to_string()];
    let mut positionals = Vec::new();
    let scalar = |key: &str, v: &toml::Value| -> Result<String> {
        Ok(match v {
            toml::Value::String(s) => s.clone(),
            toml::Value::Integer(i) => i.to_string(),
            toml::Value::Float(f) => f.to_string(),
            other => bail!("key '{key}': {other} is not a string or number"),
        })
    };
    for (key, value) in config.iter().filter(|(k, _)| *k != "command") {
        let values: Vec<String> = match value {
            toml::Value::Boolean(_) => Vec::new(),
            toml::Value::Array(items) => items.iter().map(|v| scalar(key, v)).collect::<Result<_>>()?,
            v => vec![scalar(key, v)?],
        };
        if positional(command).contains(&key.as_str()) {
            positionals.extend(values);
        } else if let toml::Value::Boolean(on) = value {
            if *on {
                flags.push(format!("--{}", key.replace('_', "-")));
            }
        } else {
            flags.push(format!("--{}", key.replace('_', "-")));
            flags.extend(values);
        }
    }
    flags.extend(positionals);
    Ok(flags)
}

impl LaunchFile {
    pub fn from_file(path: &Path) -> Result<LaunchFile> {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read launch file {}", path.display()))?;
        let file: LaunchFile = toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        file.check().with_context(|| format!("launch file {}", path.display()))?;
        Ok(file)
    }

    /// Every node section parsed by that node's own config type, so a typo
    /// or a missing file is reported before anything starts.
    pub fn check(&self) -> Result<()> {
        if self.nodes.is_empty() {
            bail!("no [[node]] entries");
        }
        let mut names = std::collections::BTreeSet::new();
        for entry in &self.nodes {
            if !names.insert(&entry.name) {
                bail!("two nodes are named '{}'", entry.name);
            }
            if !(entry.start_after >= 0.0 && entry.start_after < 3600.0) {
                bail!("node '{}': start_after {} must be between 0 and 3600 s", entry.name, entry.start_after);
            }
            let text = toml::to_string(&entry.config)?;
            let context = || format!("node '{}' ({}), [node.config]", entry.name, entry.node);
            match entry.node.as_str() {
                "sim" => toml::from_str::<sim_driver::SimDriverConfig>(&text).map_err(anyhow::Error::from).and_then(|c| Ok(c.validate()?)).with_context(context)?,
                "policy" => {
                    let config = toml::from_str::<policy_node::PolicyConfig>(&text).map_err(anyhow::Error::from).with_context(context)?;
                    config.validate().with_context(context)?;
                    if !config.model.exists() {
                        bail!("{}: model file {} does not exist", context(), config.model.display());
                    }
                }
                "course" => toml::from_str::<course_node::CourseConfig>(&text).map_err(anyhow::Error::from).and_then(|c| c.validate()).with_context(context)?,
                "bridge" => toml::from_str::<bridge_node::BridgeConfig>(&text).map_err(anyhow::Error::from).and_then(|c| c.validate()).with_context(context)?,
                "bag" => {
                    let args = bag_args(&entry.config).with_context(context)?;
                    let command = bag_tools::parse_args(&args).map_err(|e| anyhow::anyhow!("{}: {}", context(), e.render().to_string().lines().next().unwrap_or_default()))?;
                    let file = match &command {
                        bag_tools::BagCommand::Play(a) => Some(&a.file),
                        bag_tools::BagCommand::CheckReplay(a) => Some(&a.file),
                        _ => None,
                    };
                    if let Some(file) = file.filter(|f| !f.exists()) {
                        bail!("{}: bag file {} does not exist", context(), file.display());
                    }
                }
                other => bail!("node '{}': unknown node '{other}' (one of {NODES:?})", entry.name),
            }
        }
        if !(self.shutdown_timeout > 0.0) {
            bail!("shutdown_timeout must be positive");
        }
        Ok(())
    }
}

/// Writes a node's section where the child can read it.
pub fn write_section(dir: &Path, entry: &NodeEntry) -> Result<PathBuf> {
    let path = dir.join(format!("{}.toml", entry.name));
    std::fs::write(&path, toml::to_string(&entry.config)?).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}
