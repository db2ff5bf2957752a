//! What a model says about itself in ONNX `metadata_props`, and the check a
//! runner makes before trusting it: the first difference is named.

use acro_obs::Layout;
use std::collections::BTreeMap;

pub const FORMAT_VERSION: u32 = 1;

pub mod keys {
    pub const FORMAT_VERSION: &str = "acrobotics.format_version";
    pub const LAYOUT: &str = "acrobotics.observation_layout";
    pub const JOINT_NAMES: &str = "acrobotics.joint_names";
    pub const DEFAULT_JOINT_POSITIONS: &str = "acrobotics.default_joint_positions";
    pub const ACTION_SCALE: &str = "acrobotics.action_scale";
    pub const KP: &str = "acrobotics.kp";
    pub const KD: &str = "acrobotics.kd";
    pub const CONTROL_PERIOD: &str = "acrobotics.control_period";
    pub const ALL: [&str; 8] = [FORMAT_VERSION, LAYOUT, JOINT_NAMES, DEFAULT_JOINT_POSITIONS, ACTION_SCALE, KP, KD, CONTROL_PERIOD];
}

#[derive(Debug, Clone, PartialEq)]
pub struct ModelInfo {
    pub format_version: u32,
    pub layout: Layout,
    pub joint_names: Vec<String>,
    pub default_joint_positions: Vec<f64>,
    pub action_scale: f64,
    pub kp: f64,
    pub kd: f64,
    pub control_period: f64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MetadataError {
    #[error("model metadata lacks '{0}' (not an Acrobotics model, or an older format)")]
    Missing(&'static str),
    #[error("model metadata '{key}' is malformed: {reason}")]
    Malformed { key: &'static str, reason: String },
    #[error("model does not fit this node: {0}")]
    Mismatch(String),
}

impl ModelInfo {
    /// What this build of the stack expects (SPEC sections 3 and 5).
    pub fn standard() -> ModelInfo {
        ModelInfo {
            format_version: FORMAT_VERSION,
            layout: Layout::standard(),
            joint_names: acro_robot::JOINT_NAMES.iter().map(|s| s.to_string()).collect(),
            default_joint_positions: acro_robot::DEFAULT_JOINT_POSITIONS.to_vec(),
            action_scale: acro_robot::ACTION_SCALE,
            kp: acro_robot::KP,
            kd: acro_robot::KD,
            control_period: acro_robot::CONTROL_PERIOD,
        }
    }

    pub fn to_props(&self) -> Vec<(String, String)> {
        let json = |v: &dyn Fn() -> serde_json::Value| v().to_string();
        vec![
            (keys::FORMAT_VERSION.into(), self.format_version.to_string()),
            (keys::LAYOUT.into(), self.layout.to_json()),
            (keys::JOINT_NAMES.into(), json(&|| serde_json::json!(self.joint_names))),
            (keys::DEFAULT_JOINT_POSITIONS.into(), json(&|| serde_json::json!(self.default_joint_positions))),
            (keys::ACTION_SCALE.into(), self.action_scale.to_string()),
            (keys::KP.into(), self.kp.to_string()),
            (keys::KD.into(), self.kd.to_string()),
            (keys::CONTROL_PERIOD.into(), self.control_period.to_string()),
        ]
    }

    pub fn from_props(props: &BTreeMap<String, String>) -> Result<ModelInfo, MetadataError> {
        let get = |key: &'static str| props.get(key).ok_or(MetadataError::Missing(key));
        let number = |key: &'static str| -> Result<f64, MetadataError> {
            get(key)?.trim().parse::<f64>().map_err(|e| MetadataError::Malformed { key, reason: e.to_string() })
        };
        let json = |key: &'static str| -> Result<serde_json::Value, MetadataError> {
            serde_json::from_str(get(key)?).map_err(|e| MetadataError::Malformed { key, reason: e.to_string() })
        };
        let format_version = get(keys::FORMAT_VERSION)?
            .parse()
            .map_err(|e: std::num::ParseIntError| MetadataError::Malformed { key: keys::FORMAT_VERSION, reason: e.to_string() })?;
        let layout = Layout::from_json(get(keys::LAYOUT)?).map_err(|e| MetadataError::Malformed { key: keys::LAYOUT, reason: e.to_string() })?;
        layout.masked_ranges().map_err(|reason| MetadataError::Malformed { key: keys::LAYOUT, reason })?;
        let joint_names: Vec<String> = serde_json::from_value(json(keys::JOINT_NAMES)?)
            .map_err(|e| MetadataError::Malformed { key: keys::JOINT_NAMES, reason: e.to_string() })?;
        let default_joint_positions: Vec<f64> = serde_json::from_value(json(keys::DEFAULT_JOINT_POSITIONS)?)
            .map_err(|e| MetadataError::Malformed { key: keys::DEFAULT_JOINT_POSITIONS, reason: e.to_string() })?;
        Ok(ModelInfo {
            format_version,
            layout,
            joint_names,
            default_joint_positions,
            action_scale: number(keys::ACTION_SCALE)?,
            kp: number(keys::KP)?,
            kd: number(keys::KD)?,
            control_period: number(keys::CONTROL_PERIOD)?,
        })
    }

    /// Refuses a model that would be fed or read differently from what it
    /// was trained on, naming the first difference.
    pub fn check_against(&self, expected: &ModelInfo) -> Result<(), MetadataError> {
        let mismatch = |what: String| Err(MetadataError::Mismatch(what));
        if self.format_version != expected.format_version {
            return mismatch(format!("format version {} (this node reads {})", self.format_version, expected.format_version));
        }
        if let Some(difference) = expected.layout.first_difference(&self.layout) {
            return mismatch(format!("observation layout: {difference}"));
        }
        if self.joint_names.len() != expected.joint_names.len() {
            return mismatch(format!("{} joints (expected {})", self.joint_names.len(), expected.joint_names.len()));
        }
        for (i, (theirs, ours)) in self.joint_names.iter().zip(&expected.joint_names).enumerate() {
            if theirs != ours {
                return mismatch(format!("joint {i} is {theirs} (expected {ours})"));
            }
        }
        for (i, (theirs, ours)) in self.default_joint_positions.iter().zip(&expected.default_joint_positions).enumerate() {
            if (theirs - ours).abs() > 1e-9 {
                return mismatch(format!("default position of {} is {theirs} (expected {ours})", expected.joint_names[i]));
            }
        }
        if self.default_joint_positions.len() != expected.default_joint_positions.len() {
            return mismatch(format!("{} default positions (expected {})", self.default_joint_positions.len(), expected.default_joint_positions.len()));
        }
        for (name, theirs, ours) in [
            ("action scale", self.action_scale, expected.action_scale),
            ("kp", self.kp, expected.kp),
            ("kd", self.kd, expected.kd),
            ("control period", self.control_period, expected.control_period),
        ] {
            if (theirs - ours).abs() > 1e-9 {
                return mismatch(format!("{name} {theirs} (expected {ours})"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn props_round_trip_and_differences_are_named() {
        let standard = ModelInfo::standard();
        let props: BTreeMap<String, String> = standard.to_props().into_iter().collect();
        let back = ModelInfo::from_props(&props).unwrap();
        assert_eq!(back, standard);
        back.check_against(&standard).unwrap();

        let mut permuted = standard.clone();
        permuted.joint_names.swap(0, 3);
        let err = permuted.check_against(&standard).unwrap_err().to_string();
        assert!(err.contains("joint 0 is RF_HAA (expected LF_HAA)"), "{err}");

        let mut missing = props.clone();
        missing.remove(keys::KD);
        assert_eq!(ModelInfo::from_props(&missing), Err(MetadataError::Missing(keys::KD)));

        // A masked model (an input ablation) reads back with its mask; an
        // unknown block in the mask is refused by name.
        let mut masked = standard.clone();
        masked.layout = masked.layout.with_masked(&["history".into()]).unwrap();
        let masked_props: BTreeMap<String, String> = masked.to_props().into_iter().collect();
        let back = ModelInfo::from_props(&masked_props).unwrap();
        assert_eq!(back.layout.masked, ["history"]);
        back.check_against(&standard).unwrap();
        let mut bad = masked_props.clone();
        bad.insert(keys::LAYOUT.into(), bad[keys::LAYOUT].replace("\"history\"]", "\"eyes\"]"));
        let err = ModelInfo::from_props(&bad).unwrap_err().to_string();
        assert!(err.contains("'eyes'"), "{err}");

        let mut resized = standard.clone();
        resized.layout.blocks[9].size = 1000;
        let err = resized.check_against(&standard).unwrap_err().to_string();
        assert!(err.contains("heights"), "{err}");
    }
}
