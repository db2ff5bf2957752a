//! Forward kinematics from the URDF, as robot_state_publisher computes it:
//! each joint's transform from its parent link to its child link, the
//! joint's fixed origin (xyz, then roll-pitch-yaw about fixed axes) followed
//! by the motion about (or along) its axis. Moving joints go on `/tf`,
//! fixed ones on `/tf_static`.

use crate::{JOINT_NAMES, RobotModel};
use nalgebra::{Translation3, Unit, UnitQuaternion, Vector3};

/// One joint's transform: the pose of `child` in `parent`'s frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkTransform {
    /// The link the transform is expressed in.
    pub parent: String,
    /// The link it places.
    pub child: String,
    /// The child's origin in the parent frame \[m\].
    pub translation: [f64; 3],
    /// x, y, z, w.
    pub rotation: [f64; 4],
    /// A fixed joint: the same for every joint state (`/tf_static`).
    pub fixed: bool,
}

fn origin(o: &urdf_rs::Pose) -> nalgebra::Isometry3<f64> {
    let rotation = UnitQuaternion::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]);
    nalgebra::Isometry3::from_parts(Translation3::new(o.xyz[0], o.xyz[1], o.xyz[2]), rotation)
}

/// Every joint's transform at joint positions `q` (in [`JOINT_NAMES`] order).
pub fn joint_transforms(model: &RobotModel, q: &[f64; 12]) -> Vec<LinkTransform> {
    model
        .urdf
        .joints
        .iter()
        .map(|joint| {
            let position = JOINT_NAMES.iter().position(|n| *n == joint.name).map(|i| q[i]).unwrap_or(0.0);
            let axis = Unit::new_normalize(Vector3::new(joint.axis.xyz[0], joint.axis.xyz[1], joint.axis.xyz[2]));
            let motion = match joint.joint_type {
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => nalgebra::Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&axis, position)),
                urdf_rs::JointType::Prismatic => nalgebra::Isometry3::from_parts(Translation3::from(axis.into_inner() * position), UnitQuaternion::identity()),
                _ => nalgebra::Isometry3::identity(),
            };
            let pose = origin(&joint.origin) * motion;
            let (t, r) = (pose.translation.vector, pose.rotation);
            LinkTransform {
                parent: joint.parent.link.clone(),
                child: joint.child.link.clone(),
                translation: [t.x, t.y, t.z],
                rotation: [r.i, r.j, r.k, r.w],
                fixed: matches!(joint.joint_type, urdf_rs::JointType::Fixed),
            }
        })
        .collect()
}

/// Every link's pose relative to the base link at `q`: the joint transforms chained from the root.
pub fn link_poses(model: &RobotModel, q: &[f64; 12]) -> Vec<(String, nalgebra::Isometry3<f64>)> {
    let transforms = joint_transforms(model, q);
    let mut poses: Vec<(String, nalgebra::Isometry3<f64>)> = vec![(model.base_link().to_string(), nalgebra::Isometry3::identity())];
    // Parents before children: a tree of a few links, resolved in passes.
    let mut pending: Vec<&LinkTransform> = transforms.iter().collect();
    while !pending.is_empty() {
        let before = pending.len();
        pending.retain(|t| match poses.iter().find(|(name, _)| *name == t.parent).map(|(_, p)| *p) {
            Some(parent) => {
                let local = nalgebra::Isometry3::from_parts(
                    Translation3::new(t.translation[0], t.translation[1], t.translation[2]),
                    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(t.rotation[3], t.rotation[0], t.rotation[1], t.rotation[2])),
                );
                poses.push((t.child.clone(), parent * local));
                false
            }
            None => true,
        });
        if pending.len() == before {
            break; // links not connected to the root (a validated model has none)
        }
    }
    poses
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_link_hangs_off_the_base_and_a_knee_bend_moves_only_its_foot_side() {
        let model = RobotModel::anymal_c();
        let q = crate::DEFAULT_JOINT_POSITIONS;
        let poses = link_poses(&model, &q);
        assert_eq!(poses.len(), model.urdf.links.len(), "one pose per link");
        let mut bent = q;
        bent[2] += 0.5; // LF_KFE
        let moved: Vec<String> = link_poses(&model, &bent)
            .iter()
            .zip(&poses)
            .filter(|((_, a), (_, b))| (a.translation.vector - b.translation.vector).norm() > 1e-9 || a.rotation.angle_to(&b.rotation) > 1e-9)
            .map(|((n, _), _)| n.clone())
            .collect();
        assert_eq!(moved, ["LF_SHANK"], "the LF knee moves the LF shank only");
    }
}
