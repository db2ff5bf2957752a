//! [`Simulation`]: one ANYmal C on a terrain in a rapier3d world.

use crate::state::RobotState;
use acro_robot::{FOOT_NAMES, RobotModel};
use acro_terrain::{Shape, Terrain};
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfRobot};

/// How the legs are jointed in rapier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointBackend {
    /// Impulse joints: constraints between free bodies; fast (the default).
    Impulse,
    /// Reduced-coordinate multibody: exact joints, slower (the reference).
    Multibody,
}

impl JointBackend {
    /// The name in configs: `impulse` or `multibody`.
    pub fn name(self) -> &'static str {
        match self {
            JointBackend::Impulse => "impulse",
            JointBackend::Multibody => "multibody",
        }
    }
}

impl std::str::FromStr for JointBackend {
    type Err = String;
    fn from_str(s: &str) -> Result<JointBackend, String> {
        match s {
            "impulse" => Ok(JointBackend::Impulse),
            "multibody" => Ok(JointBackend::Multibody),
            other => Err(format!("'{other}' is not impulse or multibody")),
        }
    }
}

impl std::fmt::Display for JointBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The physics settings shared by both engines.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// The physics step \[s\].
    pub dt: f64,
    /// PD stiffness \[N·m/rad\].
    pub kp: f64,
    /// PD damping \[N·m·s/rad\].
    pub kd: f64,
    /// rapier's joint model.
    pub backend: JointBackend,
    /// Friction coefficient of the terrain and the feet.
    pub friction: f64,
    /// Solver iterations per step.
    pub solver_iterations: usize,
    /// Added to the base mass (domain randomisation) \[kg\].
    pub added_base_mass: f64,
    /// Contacts between one robot's own links. Off by default, as in
    /// legged_gym's ANYmal C config (`self_collisions = 1`); on, each
    /// link pair not joined directly is tested every step (~6 % of it).
    pub self_collisions: bool,
    /// Collide with capsules where the description has a cylinder at least
    /// as long as it is wide (same radius, same overall length), as
    /// legged_gym does by default (`replace_cylinder_with_capsule`):
    /// parry has a closed-form capsule contact but only GJK for
    /// cylinders (~12 % of a step).
    pub capsules_for_cylinders: bool,
    /// rapier's continuous collision detection of fast bodies. Off by
    /// default: at the 5 ms step a foot (3 cm ball) would need 6 m/s to
    /// cross its own radius, and the thin shanks set off the sweep on
    /// ordinary swings (~14 % of a step).
    pub ccd: bool,
    /// What turns a target into a torque: the ideal PD (default) or the
    /// ANYdrive actuator network.
    pub actuator: crate::ActuatorModel,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            dt: acro_robot::PHYSICS_DT,
            kp: acro_robot::KP,
            kd: acro_robot::KD,
            backend: JointBackend::Impulse,
            friction: 1.0,
            solver_iterations: 4,
            added_base_mass: 0.0,
            self_collisions: false,
            capsules_for_cylinders: true,
            ccd: false,
            actuator: crate::ActuatorModel::Pd,
        }
    }
}

/// Why a world could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A link did not become a body.
    #[error("link {0} of the description did not become a body")]
    MissingBody(String),
    /// A start list that is empty or not finite.
    #[error("invalid start state: {0}")]
    BadStart(String),
    /// The engine is not in this build, or its library could not be loaded.
    #[error("physics engine unavailable: {0}")]
    EngineUnavailable(String),
    /// The engine could not take the model or the world.
    #[error("physics engine: {0}")]
    Engine(String),
    /// The actuator network could not be read.
    #[error(transparent)]
    Actuator(#[from] crate::actuator::ActuatorNetError),
}

/// Refuses an empty start list and non-finite start values (both engines).
pub(crate) fn check_starts(starts: &[RobotStart]) -> Result<(), SimError> {
    if starts.is_empty() {
        return Err(SimError::BadStart("no robots".into()));
    }
    for start in starts {
        if start.base_position.iter().chain(&start.joint_positions).chain([&start.yaw]).any(|v| !v.is_finite()) {
            return Err(SimError::BadStart("non-finite base position, yaw or joint position".into()));
        }
    }
    Ok(())
}

/// A revolute joint as the PD controller sees it.
#[derive(Debug, Clone)]
struct Joint {
    parent: RigidBodyHandle,
    child: RigidBodyHandle,
    /// The joint frame in the parent body (URDF origin); the child frame
    /// equals it at q = 0.
    frame_in_parent: Pose,
    /// Joint axis in the joint frame (unit).
    axis: Vector,
    effort: f64,
    /// Degree of freedom index in the multibody, if any.
    multibody_dof: Option<usize>,
}

/// Where a robot starts: base position, heading, leg pose; at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotStart {
    /// The base's position \[m\].
    pub base_position: [f64; 3],
    /// Heading \[rad\].
    pub yaw: f64,
    /// Joint positions \[rad\], in `JOINT_NAMES` order.
    pub joint_positions: [f64; 12],
}

/// One robot's handles and controller state inside the shared world.
struct Robot {
    base: RigidBodyHandle,
    bodies: Vec<(String, RigidBodyHandle)>,
    joints: Vec<Joint>,
    feet: [ColliderHandle; 4],
    /// Non-foot robot colliders with their names.
    colliders: Vec<(ColliderHandle, std::sync::Arc<str>)>,
    multibody: Option<MultibodyJointHandle>,
    targets: [f64; 12],
    torques: [f64; 12],
    previous_base_velocity: [f64; 3],
    base_acceleration: [f64; 3],
    /// The base's mass properties from the description (added mass scales them).
    base_mass: MassProperties,
    actuators: crate::Actuators,
}

/// The base link's inertial as rapier-urdf imports it (mass, inertia
/// matrix at the inertial origin).
fn base_mass_properties(model: &RobotModel) -> MassProperties {
    let base = model.base_link();
    let inertial = model.urdf.links.iter().find(|l| l.name == base).map(|l| l.inertial.clone()).unwrap_or_default();
    let i = &inertial.inertia;
    let m = [i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz].map(|v| v as Real);
    MassProperties::with_inertia_matrix(v3(inertial.origin.xyz.0), inertial.mass.value as Real, rapier3d::math::Matrix::from_cols_array(&m))
}

/// `props` with `added` kg more, inertia scaled in proportion (the shape
/// of the mass distribution kept).
fn with_added_mass(props: &MassProperties, added: f64) -> MassProperties {
    let mass = props.mass();
    let scale = ((mass as f64 + added).max(0.1 * mass as f64) / mass as f64) as Real;
    MassProperties::with_principal_inertia_frame(props.local_com, mass * scale, props.principal_inertia() * scale, props.principal_inertia_local_frame)
}

/// One world with one or more robots on a terrain. Several robots share
/// the world (each in its own collision group, so they only touch the
/// terrain and themselves): the physics benchmark measured that ~1.8×
/// faster per robot-step than one world per robot.
pub struct Simulation {
    world: PhysicsWorld,
    config: SimConfig,
    robots: Vec<Robot>,
    time: f64,
}

/// Collision groups: group 1 is the terrain; robot k is in group 2 + k mod 31
/// and touches the terrain, and itself only with `self_collisions`.
fn robot_groups(index: usize, self_collisions: bool) -> InteractionGroups {
    let own = Group::from_bits_truncate(1 << (1 + index % 31));
    let filter = if self_collisions { Group::GROUP_1 | own } else { Group::GROUP_1 };
    InteractionGroups::new(own, filter, InteractionTestMode::And)
}

/// `urdf` with each collision cylinder at least as long as its diameter
/// replaced by the capsule of the same radius and overall length (URDF's
/// capsule length excludes the caps). Squat cylinders (the knee drives)
/// stay: as capsules they would grow into balls wider than the part.
fn with_capsules_for_cylinders(urdf: &rapier3d_urdf::urdf_rs::Robot) -> rapier3d_urdf::urdf_rs::Robot {
    use rapier3d_urdf::urdf_rs::Geometry;
    let mut urdf = urdf.clone();
    for collision in urdf.links.iter_mut().flat_map(|l| l.collision.iter_mut()) {
        if let Geometry::Cylinder { radius, length } = collision.geometry
            && length >= 2.0 * radius
        {
            collision.geometry = Geometry::Capsule { radius, length: length - 2.0 * radius };
        }
    }
    urdf
}

/// A collider's contact with the terrain.
struct TerrainContact {
    magnitude: f64,
    force: [f64; 3],
    point: Option<[f64; 3]>,
}

fn v3(a: [f64; 3]) -> Vector {
    Vector::new(a[0] as Real, a[1] as Real, a[2] as Real)
}

fn a3(v: Vector) -> [f64; 3] {
    [v.x as f64, v.y as f64, v.z as f64]
}

fn rpy_rotation(rpy: [f64; 3]) -> Rotation {
    Rotation::from_rotation_z(rpy[2] as Real) * Rotation::from_rotation_y(rpy[1] as Real) * Rotation::from_rotation_x(rpy[0] as Real)
}

fn urdf_pose(pose: &rapier3d_urdf::urdf_rs::Pose) -> Pose {
    let xyz = pose.xyz.0;
    let rpy = pose.rpy.0;
    Pose::from_parts(v3(xyz), rpy_rotation(rpy))
}

impl Simulation {
    /// One robot with its base at `base_position`, heading `yaw`, legs in
    /// `joint_positions`, at rest, on `terrain`.
    pub fn new(model: &RobotModel, terrain: &Terrain, config: SimConfig, base_position: [f64; 3], yaw: f64, joint_positions: [f64; 12]) -> Result<Simulation, SimError> {
        Simulation::new_many(model, terrain, config, &[RobotStart { base_position, yaw, joint_positions }])
    }

    /// Several robots in one world (trainers: one per environment, placed on their own lanes).
    pub fn new_many(model: &RobotModel, terrain: &Terrain, config: SimConfig, starts: &[RobotStart]) -> Result<Simulation, SimError> {
        check_starts(starts)?;
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -crate::imu::GRAVITY as Real);
        world.integration_parameters.dt = config.dt as Real;
        world.integration_parameters.num_solver_iterations = config.solver_iterations.max(1);
        if !config.ccd {
            world.integration_parameters.max_ccd_substeps = 0;
        }

        // Terrain: the ground plane z = 0 (a half-space: parry's contact with
        // it is closed-form, with a box slab it was GJK) and the shapes.
        let terrain_groups = InteractionGroups::new(Group::GROUP_1, Group::ALL, InteractionTestMode::And);
        let ground = ColliderBuilder::halfspace(rapier3d::na::Unit::new_unchecked(Vector::Z)).friction(config.friction as Real);
        world.colliders.insert(ground.collision_groups(terrain_groups));
        for shape in &terrain.shapes {
            let collider = match shape {
                Shape::Box { center, half_extents, rpy } => {
                    ColliderBuilder::cuboid(half_extents[0] as Real, half_extents[1] as Real, half_extents[2] as Real).position(Pose::from_parts(v3(*center), rpy_rotation(*rpy)))
                }
                Shape::Cylinder { center, radius, half_height } => ColliderBuilder::cylinder(*half_height as Real, *radius as Real)
                    // rapier's cylinder axis is Y; stand it up along Z.
                    .position(Pose::from_parts(v3(*center), Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2))),
            };
            world.colliders.insert(collider.friction(config.friction as Real).collision_groups(terrain_groups));
        }
        // The description as it collides, made once for all the robots.
        let urdf = if config.capsules_for_cylinders { std::borrow::Cow::Owned(with_capsules_for_cylinders(&model.urdf)) } else { std::borrow::Cow::Borrowed(&model.urdf) };
        let mut sim = Simulation { world, config, robots: Vec::with_capacity(starts.len()), time: 0.0 };
        for (index, start) in starts.iter().enumerate() {
            let robot = sim.insert_robot(model, &urdf, index)?;
            sim.robots.push(robot);
            sim.place(index, start.base_position, start.yaw, start.joint_positions);
        }
        // Build the broad phase so that queries work before the first step.
        sim.world.detect_collisions(&(), &());
        Ok(sim)
    }

    /// Robot `index` from `urdf` (`model`'s description, with the collision
    /// shapes the config asks for).
    fn insert_robot(&mut self, model: &RobotModel, urdf: &rapier3d_urdf::urdf_rs::Robot, index: usize) -> Result<Robot, SimError> {
        let config = &self.config;
        let world = &mut self.world;
        let options = UrdfLoaderOptions {
            rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
            collider_blueprint: ColliderBuilder::default().density(0.0).friction(config.friction as Real).collision_groups(robot_groups(index, config.self_collisions)),
            ..Default::default()
        };
        let robot = UrdfRobot::from_robot(urdf, options, std::path::Path::new("."));
        let link_names: Vec<String> = robot.links.iter().map(|l| urdf.links[l.urdf_link_index].name.clone()).collect();
        let collider_names: Vec<Vec<String>> = robot.links.iter().map(|l| urdf.links[l.urdf_link_index].collision.iter().map(|c| c.name.clone().unwrap_or_default()).collect()).collect();
        let (body_handles, collider_handles, multibody) = match config.backend {
            JointBackend::Impulse => {
                let handles = robot.insert_using_impulse_joints(&mut world.bodies, &mut world.colliders, &mut world.impulse_joints);
                (handles.links.iter().map(|l| l.body).collect::<Vec<_>>(), handles.links.iter().map(|l| l.colliders.iter().map(|c| c.handle).collect::<Vec<_>>()).collect::<Vec<_>>(), None)
            }
            JointBackend::Multibody => {
                let handles = robot.insert_using_multibody_joints(&mut world.bodies, &mut world.colliders, &mut world.multibody_joints, rapier3d_urdf::UrdfMultibodyOptions::DISABLE_SELF_CONTACTS);
                let any_joint = handles.joints.iter().find_map(|j| j.joint);
                (handles.links.iter().map(|l| l.body).collect::<Vec<_>>(), handles.links.iter().map(|l| l.colliders.iter().map(|c| c.handle).collect::<Vec<_>>()).collect::<Vec<_>>(), any_joint)
            }
        };
        let bodies: Vec<(String, RigidBodyHandle)> = link_names.iter().cloned().zip(body_handles.iter().copied()).collect();
        let body = |name: &str| bodies.iter().find(|(n, _)| n == name).map(|(_, h)| *h).ok_or_else(|| SimError::MissingBody(name.to_string()));
        let base = body(model.base_link())?;

        let mut feet = [ColliderHandle::invalid(); 4];
        let mut robot_colliders = Vec::new();
        for (names, handles) in collider_names.iter().zip(&collider_handles) {
            for (name, handle) in names.iter().zip(handles) {
                match FOOT_NAMES.iter().position(|f| f == name) {
                    Some(i) => feet[i] = *handle,
                    None => robot_colliders.push((*handle, name.as_str().into())),
                }
            }
        }

        let mut joints = Vec::with_capacity(12);
        for spec in &model.joints {
            let urdf_joint = urdf.joints.iter().find(|j| j.name == spec.name).expect("validated model");
            let axis = v3(urdf_joint.axis.xyz.0).normalize();
            joints.push(Joint { parent: body(&spec.parent)?, child: body(&spec.child)?, frame_in_parent: urdf_pose(&urdf_joint.origin), axis, effort: spec.effort, multibody_dof: None });
        }
        // rapier's set_additional_mass would replace the imported inertial
        // (the colliders have no density): scale the description's instead.
        let base_mass = base_mass_properties(model);
        if let Some(rb) = world.bodies.get_mut(base)
            && config.added_base_mass != 0.0
        {
            rb.set_additional_mass_properties(with_added_mass(&base_mass, config.added_base_mass), true);
        }

        Ok(Robot {
            base,
            bodies,
            joints,
            feet,
            colliders: robot_colliders,
            multibody,
            targets: [0.0; 12],
            torques: [0.0; 12],
            previous_base_velocity: [0.0; 3],
            base_acceleration: [0.0; 3],
            base_mass,
            actuators: crate::Actuators::new(config.actuator, config.kp, config.kd)?,
        })
    }

    /// Puts robot `index` at rest in the given pose (forward kinematics from the base).
    fn place(&mut self, index: usize, base_position: [f64; 3], yaw: f64, q: [f64; 12]) {
        let base_pose = Pose::from_parts(v3(base_position), Rotation::from_rotation_z(yaw as Real));
        let robot = &mut self.robots[index];
        robot.targets = q;
        let mut poses: Vec<(RigidBodyHandle, Pose)> = vec![(robot.base, base_pose)];
        // JOINT_NAMES order has each leg's joints root to tip, so parents come first.
        for (i, joint) in robot.joints.iter().enumerate() {
            let parent_pose = poses.iter().find(|(h, _)| *h == joint.parent).map(|(_, p)| *p).expect("parent placed first");
            let rotation = Rotation::from_axis_angle(joint.axis, q[i] as Real);
            poses.push((joint.child, parent_pose * joint.frame_in_parent * Pose::from_rotation(rotation)));
        }
        match robot.multibody {
            None => {
                for (handle, pose) in poses {
                    let rb = &mut self.world.bodies[handle];
                    rb.set_position(pose, true);
                    rb.set_linvel(Vector::ZERO, true);
                    rb.set_angvel(Vector::ZERO, true);
                }
            }
            Some(handle) => Simulation::place_multibody(&mut self.world, robot, handle, base_pose, q),
        }
        robot.previous_base_velocity = [0.0; 3];
        robot.base_acceleration = [0.0; 3];
    }

    fn place_multibody(world: &mut PhysicsWorld, robot: &mut Robot, handle: MultibodyJointHandle, base_pose: Pose, q: [f64; 12]) {
        let bodies = &mut world.bodies;
        let Some((multibody, _)) = world.multibody_joints.get_mut(handle) else { return };
        // Generalised coordinates: the free root, then one per revolute link.
        let mut dof = 0;
        let mut displacement = vec![0.0_f32; multibody.ndofs()];
        let links: Vec<(RigidBodyHandle, usize)> = multibody.links().map(|l| (l.rigid_body_handle(), l.joint().ndofs())).collect();
        // The root is a free joint starting at the identity: displace it by
        // the base pose (translation, then rotation vector).
        if links.first().is_some_and(|(_, n)| *n == 6) {
            let (axis, angle) = base_pose.rotation.to_axis_angle();
            let rotation_vector = axis * angle;
            displacement[..3].copy_from_slice(&[base_pose.translation.x, base_pose.translation.y, base_pose.translation.z]);
            displacement[3..6].copy_from_slice(&[rotation_vector.x, rotation_vector.y, rotation_vector.z]);
        }
        for (body, ndofs) in links {
            if let Some(j) = robot.joints.iter_mut().position(|j| j.child == body) {
                robot.joints[j].multibody_dof = Some(dof);
                displacement[dof] = q[j] as Real;
            }
            dof += ndofs;
        }
        multibody.apply_displacements(&displacement);
        multibody.forward_kinematics(bodies, false);
        multibody.update_rigid_bodies(bodies, false);
        for v in multibody.generalized_velocity_mut().iter_mut() {
            *v = 0.0;
        }
    }

    /// The settings it was built with.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Simulated time \[s\].
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Robots in the world.
    pub fn robot_count(&self) -> usize {
        self.robots.len()
    }

    /// Joint position targets q* of robot 0 in `JOINT_NAMES` order (held until changed).
    pub fn set_targets(&mut self, targets: [f64; 12]) {
        self.set_robot_targets(0, targets);
    }

    /// Joint position targets of robot `index` (a set with a non-finite value is ignored whole).
    pub fn set_robot_targets(&mut self, index: usize, targets: [f64; 12]) {
        if targets.iter().all(|t| t.is_finite()) {
            self.robots[index].targets = targets;
        }
    }

    /// Joint PD gains of robot `index` as a joint-level command sets them
    /// (see [`crate::Actuators::set_gains`]); kp 0 with kd > 0 is damping.
    pub fn set_robot_gains(&mut self, index: usize, kp: [f64; 12], kd: [f64; 12]) {
        self.robots[index].actuators.set_gains(kp, kd);
    }

    /// Robot 0's current targets.
    pub fn targets(&self) -> [f64; 12] {
        self.robots[0].targets
    }

    /// Robot `index`'s current targets.
    pub fn robot_targets(&self, index: usize) -> [f64; 12] {
        self.robots[index].targets
    }

    fn joint_frame_world(&self, joint: &Joint) -> Pose {
        *self.world.bodies[joint.parent].position() * joint.frame_in_parent
    }

    /// (q, q̇) of every joint of a robot, from its bodies' poses and velocities.
    fn joint_states(&self, robot: &Robot) -> ([f64; 12], [f64; 12]) {
        let mut q = [0.0; 12];
        let mut qd = [0.0; 12];
        for (i, joint) in robot.joints.iter().enumerate() {
            let frame = self.joint_frame_world(joint);
            let child = &self.world.bodies[joint.child];
            let relative = frame.rotation.inverse() * child.position().rotation;
            let (x, y, z, w) = (relative.x, relative.y, relative.z, relative.w);
            let along = Vector::new(x, y, z).dot(joint.axis);
            let mut angle = 2.0 * (along as f64).atan2(w as f64);
            if angle > std::f64::consts::PI {
                angle -= 2.0 * std::f64::consts::PI;
            } else if angle < -std::f64::consts::PI {
                angle += 2.0 * std::f64::consts::PI;
            }
            q[i] = angle;
            let axis_world = frame.rotation * joint.axis;
            let parent = &self.world.bodies[joint.parent];
            qd[i] = (child.angvel() - parent.angvel()).dot(axis_world) as f64;
        }
        (q, qd)
    }

    /// One physics step for every robot: PD torques from its targets, then rapier.
    pub fn step(&mut self) {
        for index in 0..self.robots.len() {
            let (q, qd) = self.joint_states(&self.robots[index]);
            let robot = &mut self.robots[index];
            let joints = &robot.joints;
            let torques = robot.actuators.torques(&robot.targets, &q, &qd, |i| joints[i].effort);
            let robot = &self.robots[index];
            // A fixed array, not a Vec: the sim's real-time step allocates nothing of its own.
            let mut applied = [None; 12];
            for (i, joint) in robot.joints.iter().enumerate() {
                let tau = torques[i];
                let axis_world = self.joint_frame_world(joint).rotation * joint.axis;
                applied[i] = Some((joint.child, joint.parent, axis_world * tau as Real));
            }
            for (_, handle) in &robot.bodies {
                self.world.bodies[*handle].reset_torques(false);
            }
            for (child, parent, torque) in applied.into_iter().flatten() {
                self.world.bodies[child].add_torque(torque, true);
                self.world.bodies[parent].add_torque(-torque, true);
            }
            self.robots[index].torques = torques;
        }
        self.world.step();
        self.time += self.config.dt;
        for robot in &mut self.robots {
            let velocity = a3(self.world.bodies[robot.base].linvel());
            for k in 0..3 {
                robot.base_acceleration[k] = (velocity[k] - robot.previous_base_velocity[k]) / self.config.dt;
            }
            robot.previous_base_velocity = velocity;
        }
    }

    /// Puts robot `index` back at rest in a new pose (a trainer's episode
    /// reset), with its targets at that pose.
    pub fn reset_robot(&mut self, index: usize, start: RobotStart) {
        self.place(index, start.base_position, start.yaw, start.joint_positions);
        self.robots[index].torques = [0.0; 12];
        self.robots[index].actuators.reset();
        for (_, handle) in &self.robots[index].bodies {
            self.world.bodies[*handle].reset_torques(false);
            self.world.bodies[*handle].reset_forces(false);
        }
    }

    /// Domain randomisation: mass added to robot `index`'s base \[kg\].
    pub fn set_robot_added_mass(&mut self, index: usize, mass: f64) {
        let props = with_added_mass(&self.robots[index].base_mass, mass);
        let rb = &mut self.world.bodies[self.robots[index].base];
        rb.set_additional_mass_properties(props, true);
    }

    /// Robot `index`'s base mass \[kg\] as the physics sees it.
    pub fn robot_base_mass(&self, index: usize) -> f64 {
        self.world.bodies[self.robots[index].base].mass() as f64
    }

    /// Domain randomisation: friction of robot `index`'s colliders (feet included).
    pub fn set_robot_friction(&mut self, index: usize, friction: f64) {
        let robot = &self.robots[index];
        for handle in robot.feet.iter().chain(robot.colliders.iter().map(|(h, _)| h)) {
            if let Some(c) = self.world.colliders.get_mut(*handle) {
                c.set_friction(friction as Real);
            }
        }
    }

    /// Pushes robot 0's base: adds `delta_v` [m/s] to its linear velocity (legged_gym's push).
    pub fn push_base(&mut self, delta_v: [f64; 3]) {
        self.push_robot_base(0, delta_v);
    }

    /// Adds `delta_v` \[m/s\] to robot `index`'s base velocity.
    pub fn push_robot_base(&mut self, index: usize, delta_v: [f64; 3]) {
        let rb = &mut self.world.bodies[self.robots[index].base];
        let v = rb.linvel() + v3(delta_v);
        rb.set_linvel(v, true);
    }

    /// The terrain's contact on a collider, if it touches: the force
    /// magnitude [N] and the force vector [N, world frame] from the normal
    /// impulses (a foot against a riser shows as a horizontal force), and
    /// with `with_point` the point on the collider's surface
    /// (impulse-weighted over the manifolds' points; feet only, as this runs
    /// for every body collider each step).
    fn terrain_contact(&self, collider: ColliderHandle, with_point: bool) -> Option<TerrainContact> {
        let mut touching = false;
        let mut magnitude = 0.0;
        let mut vector = [0.0; 3];
        let (mut point_sum, mut weight, mut plain_sum, mut plain_count) = ([0.0; 3], 0.0, [0.0; 3], 0usize);
        let own_pose = if with_point { self.world.colliders.get(collider).map(|c| *c.position()) } else { None };
        for pair in self.world.narrow_phase.contact_pairs_with(collider) {
            let other = if pair.collider1 == collider { pair.collider2 } else { pair.collider1 };
            // Terrain colliders are the ones without a body (a lookup, where
            // searching the terrain list cost 4 % of a training step).
            let is_terrain = self.world.colliders.get(other).is_some_and(|c| c.parent().is_none());
            if is_terrain && pair.has_any_active_contact() {
                touching = true;
                magnitude += pair.total_impulse_magnitude() as f64;
                let impulse = a3(pair.total_impulse());
                for k in 0..3 {
                    vector[k] += impulse[k];
                }
                let Some(pose) = own_pose else { continue };
                let ours_first = pair.collider1 == collider;
                for manifold in pair.manifolds() {
                    for contact in manifold.points.iter().filter(|c| c.dist <= 0.0 || c.data.impulse > 0.0) {
                        let local = if ours_first { contact.local_p1 } else { contact.local_p2 };
                        let world = a3(pose.transform_point(local));
                        let w = contact.data.impulse as f64;
                        for k in 0..3 {
                            point_sum[k] += w * world[k];
                            plain_sum[k] += world[k];
                        }
                        weight += w;
                        plain_count += 1;
                    }
                }
            }
        }
        let point = if weight > 0.0 { Some(point_sum.map(|p| p / weight)) } else { (plain_count > 0).then(|| plain_sum.map(|p| p / plain_count as f64)) };
        touching.then(|| TerrainContact { magnitude: magnitude / self.config.dt, force: vector.map(|v| v / self.config.dt), point })
    }

    /// Robot 0's state.
    pub fn state(&self) -> RobotState {
        self.robot_state(0)
    }

    /// Robot `index`'s state after the last step.
    pub fn robot_state(&self, index: usize) -> RobotState {
        let mut state = RobotState::default();
        self.robot_state_into(index, &mut state);
        state
    }

    /// Robot `index`'s state after the last step, into `out` (its contact
    /// list reused: no allocation once it has grown).
    pub fn robot_state_into(&self, index: usize, out: &mut RobotState) {
        let robot = &self.robots[index];
        let base = &self.world.bodies[robot.base];
        let pose = base.position();
        let r = pose.rotation;
        let orientation = [r.x as f64, r.y as f64, r.z as f64, r.w as f64];
        let (q, qd) = self.joint_states(robot);
        let body_contacts = std::mem::take(&mut out.body_contacts);
        *out = RobotState {
            time: self.time,
            base_position: a3(pose.translation),
            base_orientation: orientation,
            base_linear_velocity_world: a3(base.linvel()),
            base_angular_velocity_world: a3(base.angvel()),
            base_linear_acceleration_world: robot.base_acceleration,
            joint_positions: q,
            joint_velocities: qd,
            joint_torques: robot.torques,
            body_contacts,
            ..Default::default()
        };
        out.set_base_frame_velocities();
        for (i, foot) in robot.feet.iter().enumerate() {
            if let Some(contact) = self.terrain_contact(*foot, true) {
                out.foot_contact[i] = true;
                out.foot_normal_force[i] = contact.magnitude;
                out.foot_force[i] = contact.force;
                out.foot_contact_point[i] = contact.point;
            }
        }
        out.body_contacts.clear();
        out.body_contacts.extend(robot.colliders.iter().filter(|(h, _)| self.terrain_contact(*h, false).is_some()).map(|(_, n)| n.clone()));
    }

    /// Height of the terrain colliders at (x, y), by a vertical ray cast
    /// (robot bodies excluded): the check that colliders and height
    /// function agree.
    pub fn collider_height_at(&self, x: f64, y: f64) -> f64 {
        let top = 10.0;
        let ray = Ray::new(Vector::new(x as Real, y as Real, top as Real), Vector::new(0.0, 0.0, -1.0));
        match self.world.cast_ray(&ray, 20.0, true, QueryFilter::exclude_dynamic()) {
            Some((_, toi)) => top - toi as f64,
            None => f64::NEG_INFINITY,
        }
    }

    /// World pose of every body of robot 0 by link name (for /tf and viewers).
    pub fn body_poses(&self) -> Vec<(String, [f64; 3], [f64; 4])> {
        self.robots[0]
            .bodies
            .iter()
            .map(|(name, h)| {
                let p = self.world.bodies[*h].position();
                let r = p.rotation;
                (name.clone(), a3(p.translation), [r.x as f64, r.y as f64, r.z as f64, r.w as f64])
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d_urdf::urdf_rs::Geometry;

    fn collision_geometry(urdf: &rapier3d_urdf::urdf_rs::Robot, name: &str) -> Geometry {
        let collision = urdf.links.iter().flat_map(|l| &l.collision).find(|c| c.name.as_deref() == Some(name));
        collision.unwrap_or_else(|| panic!("no collision {name}")).geometry.clone()
    }

    #[test]
    fn long_cylinders_become_capsules_of_the_same_extent_and_squat_ones_stay() {
        let model = RobotModel::anymal_c();
        let converted = with_capsules_for_cylinders(&model.urdf);
        for name in ["base", "LF_SHANK", "RH_SHANK"] {
            let Geometry::Cylinder { radius, length } = collision_geometry(&model.urdf, name) else { panic!("{name} is not a cylinder") };
            match collision_geometry(&converted, name) {
                Geometry::Capsule { radius: r, length: l } => {
                    assert_eq!(r, radius, "{name}");
                    assert!((l + 2.0 * r - length).abs() < 1e-12, "{name}: overall {} vs {length}", l + 2.0 * r);
                }
                other => panic!("{name}: {other:?}"),
            }
        }
        for name in ["LF_KFE", "RH_KFE"] {
            assert!(matches!(collision_geometry(&converted, name), Geometry::Cylinder { .. }), "{name}");
        }
        assert!(matches!(collision_geometry(&converted, "LF_FOOT"), Geometry::Sphere { .. }));
    }

    #[test]
    fn robots_touch_themselves_only_with_self_collisions_and_never_each_other() {
        let terrain = InteractionGroups::new(Group::GROUP_1, Group::ALL, InteractionTestMode::And);
        for self_collisions in [false, true] {
            let (a, b) = (robot_groups(3, self_collisions), robot_groups(4, self_collisions));
            assert!(a.test(terrain) && terrain.test(a));
            assert_eq!(a.test(a), self_collisions);
            assert!(!a.test(b) && !b.test(a));
        }
    }
}
