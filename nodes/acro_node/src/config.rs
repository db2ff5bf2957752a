//! One loader for every node's configuration: a TOML section read, parsed
//! into the node's own type (each type denies unknown fields) and validated,
//! with the file or section named in every refusal. `acro <node> --config`
//! and `acro launch`'s check of each `[node.config]` both go through it.

use serde::de::DeserializeOwned;
use std::path::Path;

/// A node's configuration section.
pub trait NodeConfig: DeserializeOwned {
    /// Why a parsed section cannot run (names the field).
    type Invalid: std::fmt::Display;

    /// Refuses values the node cannot run with.
    fn validate(&self) -> Result<(), Self::Invalid>;

    /// Checks the files the node will open (a model, a course, a bag), so
    /// that a launch refuses a missing one before anything starts.
    fn check_files(&self) -> Result<(), Self::Invalid> {
        Ok(())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read {path}: {reason}")]
    Read { path: String, reason: String },
    #[error("{origin}: {reason}")]
    Parse { origin: String, reason: String },
    #[error("{origin}: {reason}")]
    Invalid { origin: String, reason: String },
}

/// A node's configuration from its TOML file.
pub fn load<C: NodeConfig>(path: &Path) -> Result<C, ConfigError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read { path: shown.clone(), reason: e.to_string() })?;
    parse(&text, &shown)
}

/// A node's configuration from TOML text; `origin` names it in errors.
pub fn parse<C: NodeConfig>(text: &str, origin: &str) -> Result<C, ConfigError> {
    let config: C = toml::from_str(text).map_err(|e| ConfigError::Parse { origin: origin.into(), reason: e.to_string() })?;
    config.validate().map_err(|e| ConfigError::Invalid { origin: origin.into(), reason: e.to_string() })?;
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Rate {
        hz: f64,
    }

    impl NodeConfig for Rate {
        type Invalid = String;
        fn validate(&self) -> Result<(), String> {
            if self.hz > 0.0 { Ok(()) } else { Err(format!("hz: {} must be positive", self.hz)) }
        }
    }

    #[test]
    fn a_section_is_parsed_validated_and_refused_with_its_origin() {
        assert_eq!(parse::<Rate>("hz = 50.0", "x.toml").unwrap().hz, 50.0);
        let unknown = parse::<Rate>("hz = 50.0\nhertz = 1", "x.toml").unwrap_err().to_string();
        assert!(unknown.starts_with("x.toml: ") && unknown.contains("unknown field `hertz`"), "{unknown}");
        assert_eq!(parse::<Rate>("hz = -1.0", "x.toml").unwrap_err().to_string(), "x.toml: hz: -1 must be positive");
        let missing = load::<Rate>(Path::new("/nonexistent/x.toml")).unwrap_err().to_string();
        assert!(missing.starts_with("cannot read /nonexistent/x.toml: "), "{missing}");
    }
}
