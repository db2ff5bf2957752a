//! What a model says about itself in ONNX `metadata_props`, and the check a
//! runner makes before trusting it: the first difference is named.

use acro_obs::Layout;
use std::collections::BTreeMap;

/// Format 2 states every convention the observation builder and the action
/// path depend on (policy_models/FORMAT.md). Format 1 files lack those keys
/// and are read with the values format 2 names (`ModelInfo::upgraded_from`).
pub const FORMAT_VERSION: u32 = 2;
/// The oldest format this build reads (format 1, upgraded on reading).
pub const OLDEST_READABLE_FORMAT: u32 = 1;

/// The named conventions this build implements, each with its version
/// (FORMAT.md says what each one means). A model naming another version of
/// one is refused by name.
pub const CONVENTIONS: [(&str, &str); 11] = [
    ("action", "clip-scale-offset-v1"),
    ("previous_action", "clipped-raw-v1"),
    ("history", "oldest-first-repeat-first-v1"),
    ("height_scan", "yaw-frame-forward-major-v1"),
    ("height_value", "base-minus-offset-minus-ground-v1"),
    ("heading", "next-two-goals-v1"),
    ("roll_pitch", "zyx-euler-v1"),
    ("base_velocity_frame", "base-v1"),
    ("foot_contacts", "any-terrain-contact-v1"),
    ("joint_positions", "offset-from-default-v1"),
    ("elevation_map", "grid-map-bilinear-v1"),
];

/// The `metadata_props` keys (policy_models/FORMAT.md describes each value).
pub mod keys {
    /// The format number.
    pub const FORMAT_VERSION: &str = "acrobotics.format_version";
    /// The observation layout, as JSON ([`acro_obs::Layout`]).
    pub const LAYOUT: &str = "acrobotics.observation_layout";
    /// The joints the actions drive, in output order (JSON list).
    pub const JOINT_NAMES: &str = "acrobotics.joint_names";
    /// The pose the actions are offsets from \[rad\] (JSON list).
    pub const DEFAULT_JOINT_POSITIONS: &str = "acrobotics.default_joint_positions";
    /// Clipped action × this = target offset \[rad\].
    pub const ACTION_SCALE: &str = "acrobotics.action_scale";
    /// The PD stiffness the model was trained with \[N·m/rad\].
    pub const KP: &str = "acrobotics.kp";
    /// The PD damping \[N·m·s/rad\].
    pub const KD: &str = "acrobotics.kd";
    /// The policy period \[s\].
    pub const CONTROL_PERIOD: &str = "acrobotics.control_period";
    /// Format 2.
    pub const ACTION_CLIP: &str = "acrobotics.action_clip";
    /// Format 2: joint limits per joint \[rad\] (JSON list of pairs).
    pub const JOINT_LIMITS: &str = "acrobotics.joint_limits";
    /// Format 2: the foot-contact inputs' order (JSON list).
    pub const FOOT_NAMES: &str = "acrobotics.foot_names";
    /// Format 2: convention name → version (JSON object).
    pub const CONVENTIONS: &str = "acrobotics.conventions";
    /// Format 2: effort limits per joint \[N·m\] (JSON list).
    pub const EFFORT_LIMITS: &str = "acrobotics.effort_limits";
    /// Every key, in the order they are written.
    pub const ALL: [&str; 13] = [FORMAT_VERSION, LAYOUT, JOINT_NAMES, DEFAULT_JOINT_POSITIONS, ACTION_SCALE, KP, KD, CONTROL_PERIOD, ACTION_CLIP, JOINT_LIMITS, EFFORT_LIMITS, FOOT_NAMES, CONVENTIONS];
    /// The keys format 2 added (absent from format 1 files).
    pub const SINCE_2: [&str; 5] = [ACTION_CLIP, JOINT_LIMITS, EFFORT_LIMITS, FOOT_NAMES, CONVENTIONS];
}

/// What a model states about itself: the conventions a runner must share to run it.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInfo {
    /// The file's format number.
    pub format_version: u32,
    /// The observation the model reads.
    pub layout: Layout,
    /// The joints its 12 actions drive, in output order.
    pub joint_names: Vec<String>,
    /// The pose the actions are offsets from \[rad\].
    pub default_joint_positions: Vec<f64>,
    /// Clipped action × this = target offset \[rad\].
    pub action_scale: f64,
    /// PD stiffness it was trained with \[N·m/rad\].
    pub kp: f64,
    /// PD damping \[N·m·s/rad\].
    pub kd: f64,
    /// Policy period \[s\].
    pub control_period: f64,
    /// Raw actions are clipped to ±this before scaling.
    pub action_clip: f64,
    /// [lower, upper] per joint \[rad\]: targets are clamped into them.
    pub joint_limits: Vec<[f64; 2]>,
    /// The PD torque's bound per joint \[Nm\] (the runner clamps τ to ±this).
    pub effort_limits: Vec<f64>,
    /// The order of the foot-contact inputs.
    pub foot_names: Vec<String>,
    /// Convention name → version (see `CONVENTIONS`).
    pub conventions: BTreeMap<String, String>,
}

/// Why a model's metadata was refused; the key or the first difference is named.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MetadataError {
    /// A key is absent.
    #[error("model metadata lacks '{0}' (not an Acrobotics model, or an older format)")]
    Missing(&'static str),
    /// A value does not parse or is out of range.
    #[error("model metadata '{key}' is malformed: {reason}")]
    Malformed {
        /// The key.
        key: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The model is valid but differs from what this runner implements (the first difference).
    #[error("model does not fit this node: {0}")]
    Mismatch(String),
}

impl ModelInfo {
    /// What this build of the stack expects (SPEC sections 3 and 5).
    pub fn standard() -> ModelInfo {
        let robot = acro_robot::RobotModel::anymal_c();
        ModelInfo {
            format_version: FORMAT_VERSION,
            layout: Layout::standard(),
            joint_names: acro_robot::JOINT_NAMES.iter().map(|s| s.to_string()).collect(),
            default_joint_positions: acro_robot::DEFAULT_JOINT_POSITIONS.to_vec(),
            action_scale: acro_robot::ACTION_SCALE,
            kp: acro_robot::KP,
            kd: acro_robot::KD,
            control_period: acro_robot::CONTROL_PERIOD,
            action_clip: acro_robot::ACTION_CLIP,
            joint_limits: robot.joints.iter().map(|j| [j.lower, j.upper]).collect(),
            effort_limits: robot.joints.iter().map(|j| j.effort).collect(),
            foot_names: acro_robot::FOOT_NAMES.iter().map(|s| s.to_string()).collect(),
            conventions: CONVENTIONS.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect(),
        }
    }

    /// Whether this model was read from a format-1 file, whose missing
    /// keys took format 2's values (the caller says so in its log).
    pub fn upgraded_from(&self) -> Option<u32> {
        (self.format_version < FORMAT_VERSION).then_some(self.format_version)
    }

    /// The metadata as ONNX `metadata_props` (key, value) pairs.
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
            (keys::ACTION_CLIP.into(), self.action_clip.to_string()),
            (keys::JOINT_LIMITS.into(), json(&|| serde_json::json!(self.joint_limits))),
            (keys::EFFORT_LIMITS.into(), json(&|| serde_json::json!(self.effort_limits))),
            (keys::FOOT_NAMES.into(), json(&|| serde_json::json!(self.foot_names))),
            (keys::CONVENTIONS.into(), json(&|| serde_json::json!(self.conventions))),
        ]
    }

    /// Reads `metadata_props`; a format-1 file gets format 2's values for the keys it lacks.
    pub fn from_props(props: &BTreeMap<String, String>) -> Result<ModelInfo, MetadataError> {
        let get = |key: &'static str| props.get(key).ok_or(MetadataError::Missing(key));
        let number = |key: &'static str| -> Result<f64, MetadataError> { get(key)?.trim().parse::<f64>().map_err(|e| MetadataError::Malformed { key, reason: e.to_string() }) };
        let json = |key: &'static str| -> Result<serde_json::Value, MetadataError> { serde_json::from_str(get(key)?).map_err(|e| MetadataError::Malformed { key, reason: e.to_string() }) };
        let format_version = get(keys::FORMAT_VERSION)?.parse().map_err(|e: std::num::ParseIntError| MetadataError::Malformed { key: keys::FORMAT_VERSION, reason: e.to_string() })?;
        let layout = Layout::from_json(get(keys::LAYOUT)?).map_err(|e| MetadataError::Malformed { key: keys::LAYOUT, reason: e.to_string() })?;
        layout.masked_ranges().map_err(|reason| MetadataError::Malformed { key: keys::LAYOUT, reason: reason.to_string() })?;
        let joint_names: Vec<String> = serde_json::from_value(json(keys::JOINT_NAMES)?).map_err(|e| MetadataError::Malformed { key: keys::JOINT_NAMES, reason: e.to_string() })?;
        let default_joint_positions: Vec<f64> =
            serde_json::from_value(json(keys::DEFAULT_JOINT_POSITIONS)?).map_err(|e| MetadataError::Malformed { key: keys::DEFAULT_JOINT_POSITIONS, reason: e.to_string() })?;
        if !(OLDEST_READABLE_FORMAT..=FORMAT_VERSION).contains(&format_version) {
            return Err(MetadataError::Mismatch(format!("format version {format_version} (this node reads {OLDEST_READABLE_FORMAT} to {FORMAT_VERSION})")));
        }
        // Format 1 files predate the keys of format 2: they take today's
        // values, which are what format-1 models were trained with.
        let standard = ModelInfo::standard();
        let since_2 = format_version >= 2;
        let action_clip = if since_2 { number(keys::ACTION_CLIP)? } else { standard.action_clip };
        let typed = |key: &'static str| -> Result<serde_json::Value, MetadataError> { json(key) };
        let joint_limits: Vec<[f64; 2]> = if since_2 {
            serde_json::from_value(typed(keys::JOINT_LIMITS)?).map_err(|e| MetadataError::Malformed { key: keys::JOINT_LIMITS, reason: e.to_string() })?
        } else {
            standard.joint_limits.clone()
        };
        let effort_limits: Vec<f64> = if since_2 {
            serde_json::from_value(typed(keys::EFFORT_LIMITS)?).map_err(|e| MetadataError::Malformed { key: keys::EFFORT_LIMITS, reason: e.to_string() })?
        } else {
            standard.effort_limits.clone()
        };
        let foot_names: Vec<String> = if since_2 {
            serde_json::from_value(typed(keys::FOOT_NAMES)?).map_err(|e| MetadataError::Malformed { key: keys::FOOT_NAMES, reason: e.to_string() })?
        } else {
            standard.foot_names.clone()
        };
        let conventions: BTreeMap<String, String> = if since_2 {
            serde_json::from_value(typed(keys::CONVENTIONS)?).map_err(|e| MetadataError::Malformed { key: keys::CONVENTIONS, reason: e.to_string() })?
        } else {
            standard.conventions.clone()
        };
        Ok(ModelInfo {
            format_version,
            layout,
            joint_names,
            default_joint_positions,
            action_scale: number(keys::ACTION_SCALE)?,
            kp: number(keys::KP)?,
            kd: number(keys::KD)?,
            control_period: number(keys::CONTROL_PERIOD)?,
            action_clip,
            joint_limits,
            effort_limits,
            foot_names,
            conventions,
        })
    }

    /// The whole contract in words (`acro model info`): what a runner must
    /// do to feed this model and to turn its output into joint targets.
    /// policy_models/FORMAT.md says the same at length.
    pub fn describe(&self) -> String {
        use std::fmt::Write;
        let mut out = String::new();
        let l = &self.layout;
        let _ = writeln!(out, "format {}{}", self.format_version, if self.upgraded_from().is_some() { " (older: format 2's keys absent, read with today's values)" } else { "" });
        let _ = writeln!(out, "input 'obs' [batch, {}] float32, output 'actions' [batch, {}] float32", l.size, self.joint_names.len());
        let _ = writeln!(out, "observation blocks (value = clip(raw · scale, ±{})):", l.clip);
        for b in &l.blocks {
            let masked = if l.masked.contains(&b.name) { "  (fed as zeros: masked)" } else { "" };
            let _ = writeln!(out, "  {:<17} [{:>4}, {:>4})  scale {:<5} {}{masked}", b.name, b.offset, b.offset + b.size, b.scale, block_meaning(&b.name, self));
        }
        let _ = writeln!(out, "joints (order of joint_pos, joint_vel, previous_action, actions): {}", self.joint_names.join(", "));
        let _ = writeln!(out, "feet (order of foot_contacts): {}", self.foot_names.join(", "));
        let _ = writeln!(
            out,
            "action -> target: target_i = default_i + {} · clip(action_i, ±{}), then clamped into the joint limits; PD kp {} kd {} at the runner, every {} s",
            self.action_scale, self.action_clip, self.kp, self.kd, self.control_period
        );
        let _ = writeln!(out, "default pose: {:?}", self.default_joint_positions);
        let _ = writeln!(out, "joint limits: {:?}", self.joint_limits);
        let _ = writeln!(out, "PD torque: tau = clamp(kp (target - q) - kd qd, ±effort limit), effort limits {:?} Nm", self.effort_limits);
        let _ = writeln!(out, "conventions (policy_models/FORMAT.md):");
        for (name, version) in &self.conventions {
            let _ = writeln!(out, "  {name:<20} {version}");
        }
        out
    }

    /// Refuses a model that would be fed or read differently from what it
    /// was trained on, naming the first difference.
    pub fn check_against(&self, expected: &ModelInfo) -> Result<(), MetadataError> {
        let mismatch = |what: String| Err(MetadataError::Mismatch(what));
        if !(OLDEST_READABLE_FORMAT..=expected.format_version).contains(&self.format_version) {
            return mismatch(format!("format version {} (this node reads {OLDEST_READABLE_FORMAT} to {})", self.format_version, expected.format_version));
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
            ("action clip", self.action_clip, expected.action_clip),
        ] {
            if (theirs - ours).abs() > 1e-9 {
                return mismatch(format!("{name} {theirs} (expected {ours})"));
            }
        }
        if self.joint_limits.len() != expected.joint_limits.len() {
            return mismatch(format!("{} joint limits (expected {})", self.joint_limits.len(), expected.joint_limits.len()));
        }
        for (i, (theirs, ours)) in self.joint_limits.iter().zip(&expected.joint_limits).enumerate() {
            if (theirs[0] - ours[0]).abs() > 1e-9 || (theirs[1] - ours[1]).abs() > 1e-9 {
                return mismatch(format!("limits of {} are {theirs:?} (expected {ours:?})", expected.joint_names[i]));
            }
        }
        if self.effort_limits.len() != expected.effort_limits.len() || self.effort_limits.iter().zip(&expected.effort_limits).any(|(a, b)| (a - b).abs() > 1e-9) {
            return mismatch(format!("effort limits {:?} (expected {:?})", self.effort_limits, expected.effort_limits));
        }
        if self.foot_names.len() != expected.foot_names.len() {
            return mismatch(format!("{} feet (expected {})", self.foot_names.len(), expected.foot_names.len()));
        }
        for (i, (theirs, ours)) in self.foot_names.iter().zip(&expected.foot_names).enumerate() {
            if theirs != ours {
                return mismatch(format!("foot contact {i} is {theirs} (expected {ours})"));
            }
        }
        for (name, ours) in &expected.conventions {
            match self.conventions.get(name) {
                None => return mismatch(format!("convention '{name}' is not named (this node implements {ours})")),
                Some(theirs) if theirs != ours => return mismatch(format!("convention '{name}' is {theirs} (this node implements {ours})")),
                Some(_) => {}
            }
        }
        if let Some(extra) = self.conventions.keys().find(|k| !expected.conventions.contains_key(*k)) {
            return mismatch(format!("convention '{extra}' is unknown to this node"));
        }
        Ok(())
    }
}

/// One block of the observation in words.
fn block_meaning(name: &str, info: &ModelInfo) -> String {
    let l = &info.layout;
    match name {
        "base_lin_vel" => "base linear velocity [m/s], base frame (x forward, y left, z up)".into(),
        "base_ang_vel" => "base angular velocity [rad/s], base frame".into(),
        "roll_pitch" => "roll, pitch [rad] of the base (ZYX Euler angles of its orientation)".into(),
        "heading" => "yaw error [rad] to the next goal and to the one after, wrapped to (-pi, pi]".into(),
        "velocity_command" => "commanded forward speed [m/s]".into(),
        "joint_pos" => "joint position minus the default pose [rad]".into(),
        "joint_vel" => "joint velocity [rad/s]".into(),
        "previous_action" => format!("the previous raw action, clipped to ±{} (0 at an episode's start)", info.action_clip),
        "foot_contacts" => "1 where the foot touches the terrain, else 0".into(),
        "heights" => format!(
            "34 x 31 points in the yaw frame, forward-major: x from -0.3 to 1.3 m, y from +0.5 to -0.5 m; value clip(base_z - {} - ground, ±{}) · scale, unknown ground 0",
            l.height_offset, l.height_clip
        ),
        "history" => "the previous 10 proprioception vectors (blocks above, as fed), oldest first; at an episode's start all 10 are the current one".into(),
        _ => String::new(),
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
        // Format 2 needs its own keys: a file without the clip is refused, naming it.
        let mut no_clip = props.clone();
        no_clip.remove(keys::ACTION_CLIP);
        assert_eq!(ModelInfo::from_props(&no_clip), Err(MetadataError::Missing(keys::ACTION_CLIP)));
        // A format-1 file (none of format 2's keys) reads with today's values.
        let mut v1 = props.clone();
        for k in keys::SINCE_2 {
            v1.remove(k);
        }
        v1.insert(keys::FORMAT_VERSION.into(), "1".into());
        let old = ModelInfo::from_props(&v1).unwrap();
        assert_eq!(old.upgraded_from(), Some(1));
        assert_eq!((old.action_clip, &old.foot_names, &old.conventions), (standard.action_clip, &standard.foot_names, &standard.conventions));
        old.check_against(&standard).unwrap();
        assert_eq!(standard.upgraded_from(), None);
        // A permuted contact order, another clip, another convention: refused by name.
        let mut feet = standard.clone();
        feet.foot_names.swap(0, 1);
        assert!(feet.check_against(&standard).unwrap_err().to_string().contains("foot contact 0 is RF_FOOT (expected LF_FOOT)"));
        let mut clip = standard.clone();
        clip.action_clip = 100.0;
        assert!(clip.check_against(&standard).unwrap_err().to_string().contains("action clip 100"));
        let mut other = standard.clone();
        other.conventions.insert("history".into(), "newest-first-v1".into());
        let err = other.check_against(&standard).unwrap_err().to_string();
        assert!(err.contains("convention 'history' is newest-first-v1"), "{err}");
        let mut future = props.clone();
        future.insert(keys::FORMAT_VERSION.into(), "3".into());
        assert!(ModelInfo::from_props(&future).unwrap_err().to_string().contains("format version 3"));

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
