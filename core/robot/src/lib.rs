//! ANYmal C: the facts every part of the stack must agree on (SPEC section 3)
//! and the robot description, loaded with `urdf-rs` and checked.

#![warn(missing_docs)]

pub mod kinematics;

use std::path::Path;

/// Joint order wherever a fixed order is needed (the ANYbotics URDF's
/// declaration order). On the wire joints are always matched by name.
pub const JOINT_NAMES: [&str; 12] = ["LF_HAA", "LF_HFE", "LF_KFE", "RF_HAA", "RF_HFE", "RF_KFE", "LH_HAA", "LH_HFE", "LH_KFE", "RH_HAA", "RH_HFE", "RH_KFE"];

/// Foot collision names, in leg order.
pub const FOOT_NAMES: [&str; 4] = ["LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"];

/// legged_gym's standing pose: HAA 0; HFE +0.4 front, -0.4 hind; KFE -0.8 front, +0.8 hind.
pub const DEFAULT_JOINT_POSITIONS: [f64; 12] = [0.0, 0.4, -0.8, 0.0, 0.4, -0.8, 0.0, -0.4, 0.8, 0.0, -0.4, 0.8];

/// Joint stiffness of the PD controller \[N·m/rad\] (legged_gym's ANYmal C).
pub const KP: f64 = 80.0;
/// Joint damping of the PD controller \[N·m·s/rad\].
pub const KD: f64 = 2.0;
/// A clipped action times this is the target offset from [`DEFAULT_JOINT_POSITIONS`] \[rad\].
pub const ACTION_SCALE: f64 = 0.5;
/// Actions are clipped to ±this before scaling, in training and on the
/// robot alike (extreme-parkour's clip_actions): a policy trained with the
/// clip may output larger means, which must not reach the joints.
pub const ACTION_CLIP: f64 = 1.2;
/// The physics step \[s\] (200 Hz).
pub const PHYSICS_DT: f64 = 0.005;
/// Physics steps per policy step.
pub const DECIMATION: u32 = 4;
/// 50 Hz.
pub const CONTROL_PERIOD: f64 = PHYSICS_DT * DECIMATION as f64;
/// Height of the base above the ground where a robot starts \[m\].
pub const SPAWN_HEIGHT: f64 = 0.6;

/// The project's ANYmal C description (see robots/anymal_c/README.md).
pub const ANYMAL_C_URDF: &str = include_str!("../../../robots/anymal_c/anymal_c.urdf");

/// Why a robot description was refused.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("cannot read robot description {path}: {reason}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        reason: String,
    },
    /// The text is not URDF (urdf-rs's message).
    #[error("robot description is not valid URDF: {0}")]
    Parse(String),
    /// One of the 12 joints is absent.
    #[error("robot description lacks joint {0} (needs all of {JOINT_NAMES:?})")]
    MissingJoint(String),
    /// A joint that must turn is of another kind.
    #[error("joint {name} is {kind}, expected revolute")]
    NotRevolute {
        /// The joint.
        name: String,
        /// Its URDF type.
        kind: String,
    },
    /// A joint's range, effort or speed limit is empty or missing.
    #[error("joint {name} has no usable limits (lower {lower}, upper {upper}, effort {effort}, velocity {velocity})")]
    BadLimits {
        /// The joint.
        name: String,
        /// Its lower position limit \[rad\].
        lower: f64,
        /// Its upper position limit \[rad\].
        upper: f64,
        /// Its torque limit \[N·m\].
        effort: f64,
        /// Its speed limit \[rad/s\].
        velocity: f64,
    },
    /// One of the 4 foot collisions is absent.
    #[error("robot description lacks the foot collision named {0}")]
    MissingFoot(String),
    /// A link has no positive mass or inertia.
    #[error("link {0} has no inertia (mass and inertia must be positive for every moving body)")]
    MissingInertia(String),
}

/// A foot: the sphere collision named in [`FOOT_NAMES`], on its link.
#[derive(Debug, Clone, PartialEq)]
pub struct Foot {
    /// Its collision name, one of [`FOOT_NAMES`].
    pub name: String,
    /// The link that carries the sphere (a shank).
    pub link: String,
    /// The sphere's centre in the link frame (its collision origin).
    pub center: [f64; 3],
    /// 0 where the collision is not a sphere.
    pub radius: f64,
}

/// One revolute joint as the description gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct JointSpec {
    /// The joint's name, one of [`JOINT_NAMES`].
    pub name: String,
    /// The link it is attached to.
    pub parent: String,
    /// The link it moves.
    pub child: String,
    /// Lower position limit \[rad\].
    pub lower: f64,
    /// Upper position limit \[rad\].
    pub upper: f64,
    /// Torque limit \[N·m\].
    pub effort: f64,
    /// Speed limit \[rad/s\].
    pub velocity: f64,
}

/// A checked robot description: the 12 joints in [`JOINT_NAMES`] order,
/// the 4 feet, and every body with mass.
#[derive(Debug, Clone)]
pub struct RobotModel {
    /// The parsed description.
    pub urdf: urdf_rs::Robot,
    /// The 12 joints, in [`JOINT_NAMES`] order.
    pub joints: Vec<JointSpec>,
    /// The URDF text it was read from (the physics loader parses it again).
    pub source: String,
}

impl RobotModel {
    /// The shipped ANYmal C description.
    pub fn anymal_c() -> RobotModel {
        RobotModel::from_urdf_str(ANYMAL_C_URDF).expect("the shipped ANYmal C URDF is valid")
    }

    /// Reads and checks a URDF file.
    pub fn from_file(path: &Path) -> Result<RobotModel, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|e| ModelError::Read { path: path.display().to_string(), reason: e.to_string() })?;
        RobotModel::from_urdf_str(&text)
    }

    /// Parses and checks URDF text: the 12 revolute joints with limits, the 4 feet, and mass on every link.
    pub fn from_urdf_str(text: &str) -> Result<RobotModel, ModelError> {
        let urdf = urdf_rs::read_from_string(text).map_err(|e| ModelError::Parse(e.to_string()))?;
        let mut joints = Vec::with_capacity(12);
        for name in JOINT_NAMES {
            let joint = urdf.joints.iter().find(|j| j.name == name).ok_or_else(|| ModelError::MissingJoint(name.into()))?;
            if !matches!(joint.joint_type, urdf_rs::JointType::Revolute) {
                return Err(ModelError::NotRevolute { name: name.into(), kind: format!("{:?}", joint.joint_type) });
            }
            let l = &joint.limit;
            // urdf-rs reads a missing <limit> as 0..0, which would lock the joint.
            if !(l.upper > l.lower && l.effort > 0.0 && l.velocity > 0.0) {
                return Err(ModelError::BadLimits { name: name.into(), lower: l.lower, upper: l.upper, effort: l.effort, velocity: l.velocity });
            }
            joints.push(JointSpec { name: name.into(), parent: joint.parent.link.clone(), child: joint.child.link.clone(), lower: l.lower, upper: l.upper, effort: l.effort, velocity: l.velocity });
        }
        for foot in FOOT_NAMES {
            let found = urdf.links.iter().any(|l| l.collision.iter().any(|c| c.name.as_deref() == Some(foot)));
            if !found {
                return Err(ModelError::MissingFoot(foot.into()));
            }
        }
        for link in &urdf.links {
            let i = &link.inertial;
            if !(i.mass.value > 0.0 && i.inertia.ixx > 0.0 && i.inertia.iyy > 0.0 && i.inertia.izz > 0.0) {
                return Err(ModelError::MissingInertia(link.name.clone()));
            }
        }
        Ok(RobotModel { urdf, joints, source: text.to_string() })
    }

    /// The sum of every link's mass \[kg\].
    pub fn total_mass(&self) -> f64 {
        self.urdf.links.iter().map(|l| l.inertial.mass.value).sum()
    }

    /// The four feet in [`FOOT_NAMES`] order (the description was checked to have them).
    pub fn feet(&self) -> Vec<Foot> {
        FOOT_NAMES
            .iter()
            .filter_map(|foot| {
                self.urdf.links.iter().find_map(|link| {
                    let collision = link.collision.iter().find(|c| c.name.as_deref() == Some(*foot))?;
                    let radius = match collision.geometry {
                        urdf_rs::Geometry::Sphere { radius } => radius,
                        _ => 0.0,
                    };
                    Some(Foot { name: foot.to_string(), link: link.name.clone(), center: collision.origin.xyz.0, radius })
                })
            })
            .collect()
    }

    /// The root link (the one no joint has as child).
    pub fn base_link(&self) -> &str {
        let children: Vec<&str> = self.urdf.joints.iter().map(|j| j.child.link.as_str()).collect();
        self.urdf.links.iter().map(|l| l.name.as_str()).find(|l| !children.contains(l)).unwrap_or("base")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_description_has_13_bodies_and_the_real_limits() {
        let model = RobotModel::anymal_c();
        assert_eq!(model.urdf.links.len(), 13);
        assert!((model.total_mass() - 52.13).abs() < 0.01, "{}", model.total_mass());
        assert_eq!(model.base_link(), "base");
        let feet = model.feet();
        assert_eq!(feet.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(), FOOT_NAMES);
        assert_eq!(feet.iter().map(|f| f.link.as_str()).collect::<Vec<_>>(), ["LF_SHANK", "RF_SHANK", "LH_SHANK", "RH_SHANK"]);
        assert!(feet.iter().all(|f| f.radius > 0.02 && f.center.iter().any(|c| c.abs() > 0.1)), "{feet:?}");
        let lf_haa = &model.joints[0];
        assert_eq!((lf_haa.lower, lf_haa.upper, lf_haa.effort, lf_haa.velocity), (-0.72, 0.49, 80.0, 7.5));
        let collisions: usize = model.urdf.links.iter().map(|l| l.collision.len()).sum();
        assert_eq!(collisions, 13, "legged_gym's 13 primitive shapes");
    }

    #[test]
    fn a_description_missing_a_joint_foot_or_inertia_is_refused_by_name() {
        let missing_joint = ANYMAL_C_URDF.replace("name=\"RH_KFE\"", "name=\"RH_KNEE\"");
        assert!(matches!(RobotModel::from_urdf_str(&missing_joint), Err(ModelError::MissingJoint(j)) if j == "RH_KFE"));
        let missing_foot = ANYMAL_C_URDF.replace("collision name=\"LH_FOOT\"", "collision name=\"LH_TOE\"");
        assert!(matches!(RobotModel::from_urdf_str(&missing_foot), Err(ModelError::MissingFoot(f)) if f == "LH_FOOT"));
        let start = ANYMAL_C_URDF.find("<link name=\"RF_THIGH\">").unwrap();
        let mass = start + ANYMAL_C_URDF[start..].find("<mass value=\"").unwrap();
        let end = mass + ANYMAL_C_URDF[mass..].find("/>").unwrap();
        let massless = format!("{}<mass value=\"0\" {}", &ANYMAL_C_URDF[..mass], &ANYMAL_C_URDF[end..]);
        let err = RobotModel::from_urdf_str(&massless).unwrap_err();
        assert!(err.to_string().contains("RF_THIGH"), "{err}");
        let unlimited = ANYMAL_C_URDF.replacen("lower=\"-0.72\" upper=\"0.49\"", "", 1);
        assert!(matches!(RobotModel::from_urdf_str(&unlimited), Err(ModelError::BadLimits { name, .. }) if name == "LF_HAA"));
    }
}
