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
    /// Start the node again whenever it exits (ROS 2 launch's `respawn`),
    /// until the launch ends.
    #[serde(default)]
    pub respawn: bool,
    /// Seconds between an exit and the restart (ROS 2 launch's `respawn_delay`).
    #[serde(default)]
    pub respawn_delay: f64,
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

/// A node kind a launch file can name (`node = "sim"`, started as
/// `acro sim`) and the check of its `[node.config]` section. The `acro`
/// binary registers its kinds, so the launcher imports no node crate.
#[derive(Clone, Copy)]
pub struct NodeKind {
    pub name: &'static str,
    check: fn(&toml::Table) -> Result<()>,
}

impl NodeKind {
    /// A node whose section is the configuration type `C`: parsed, validated
    /// and its files checked by the one loader (`acro_node::config`).
    pub fn configured<C: acro_node::config::NodeConfig>(name: &'static str) -> NodeKind {
        NodeKind { name, check: check_config::<C> }
    }

    /// A node whose section another check reads (a bag section is command-line flags).
    pub fn checked_by(name: &'static str, check: fn(&toml::Table) -> Result<()>) -> NodeKind {
        NodeKind { name, check }
    }
}

fn check_config<C: acro_node::config::NodeConfig>(section: &toml::Table) -> Result<()> {
    let config: C = acro_node::config::parse(&toml::to_string(section)?, "[node.config]").map_err(|e| anyhow::anyhow!("{e}"))?;
    config.check_files().map_err(|e| anyhow::anyhow!("[node.config]: {e}"))
}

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
    pub fn from_file(path: &Path, kinds: &[NodeKind]) -> Result<LaunchFile> {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read launch file {}", path.display()))?;
        let file: LaunchFile = toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        file.check(kinds).with_context(|| format!("launch file {}", path.display()))?;
        Ok(file)
    }

    /// Every node section checked by its kind (parsed by that node's own
    /// config type), so a typo or a missing file is reported before anything starts.
    pub fn check(&self, kinds: &[NodeKind]) -> Result<()> {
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
            if entry.respawn && entry.required {
                bail!("node '{}': required and respawn exclude each other (a required node's exit ends the launch; a respawned one is started again)", entry.name);
            }
            if !(entry.respawn_delay >= 0.0 && entry.respawn_delay < 3600.0) {
                bail!("node '{}': respawn_delay {} must be between 0 and 3600 s", entry.name, entry.respawn_delay);
            }
            if entry.respawn_delay > 0.0 && !entry.respawn {
                bail!("node '{}': respawn_delay is set but respawn is not", entry.name);
            }
            let context = || format!("node '{}' ({})", entry.name, entry.node);
            let Some(kind) = kinds.iter().find(|k| k.name == entry.node) else {
                bail!("node '{}': unknown node '{}' (one of {:?})", entry.name, entry.node, kinds.iter().map(|k| k.name).collect::<Vec<_>>());
            };
            (kind.check)(&entry.config).with_context(context)?;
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
