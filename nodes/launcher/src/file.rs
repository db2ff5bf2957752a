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
    /// Which node: sim, policy or course.
    pub node: String,
    #[serde(default = "root_namespace")]
    pub namespace: String,
    /// The launch ends when a required node exits, with its exit code.
    #[serde(default)]
    pub required: bool,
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

pub const NODES: [&str; 3] = ["sim", "policy", "course"];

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
