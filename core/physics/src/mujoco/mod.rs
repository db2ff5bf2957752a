//! [`MujocoSimulation`]: the same robots on the same terrain in MuJoCo,
//! behind the same [`PhysicsEngine`] interface as rapier, for sim-to-sim
//! checks.
//!
//! The binding is bindgen on the headers of the wheel that the test peers
//! pin (`ffi.rs`, scripts/mujoco-bindings), with the library loaded at run
//! time from `.cache/mujoco/` (or `MUJOCO_DYLIB_PATH`), as the policy node
//! loads ONNX Runtime. Why not `mujoco-rs`: it links libmujoco when the
//! binary is built, so every binary of the workspace would need the
//! library found at start (an rpath or LD_LIBRARY_PATH), even on rapier;
//! and it binds MuJoCo 3.17, where the Python peer the tests compare with
//! is 4.0. Loaded at run time, no build needs MuJoCo and the library's
//! version is checked against the headers' when it is opened.
//!
//! The model: our URDF through MuJoCo's own URDF compiler, a free joint on
//! the base, then the settings a URDF cannot carry: the step, contact
//! filtering (robots touch the terrain only), friction, long cylinders as
//! capsules as in rapier, elliptic friction cones and a contact stiffness
//! closer to rapier's rigid contacts (both measured, see below). The
//! terrain comes from the same `acro_terrain` shapes as rapier's colliders.

mod ffi;
pub mod render;

use crate::engine::{Engine, PhysicsEngine};
use crate::imu::GRAVITY;
use crate::sim::{RobotStart, SimConfig, SimError};
use crate::state::RobotState;
use acro_robot::{FOOT_NAMES, JOINT_NAMES, RobotModel};
use acro_terrain::{Shape, Terrain};
use std::ffi::{CStr, CString};
use std::path::PathBuf;
use std::sync::OnceLock;

/// Where the set-up script puts the wheel's library.
fn default_library() -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.cache/mujoco/libmujoco.so")
}

/// The library, opened once per process and checked against the headers.
fn library() -> Result<&'static ffi::MuJoCo, SimError> {
    static LIBRARY: OnceLock<Result<ffi::MuJoCo, String>> = OnceLock::new();
    LIBRARY
        .get_or_init(|| {
            let path = std::env::var_os("MUJOCO_DYLIB_PATH").map(PathBuf::from).unwrap_or_else(default_library);
            // SAFETY: loading a C library runs its initialisers; libmujoco's are plain.
            let lib = unsafe { ffi::MuJoCo::new(&path) }
                .map_err(|e| format!("MuJoCo library not found or incomplete at {} ({e}); install it with ./scripts/setup.sh, or point MUJOCO_DYLIB_PATH at libmujoco.so", path.display()))?;
            // SAFETY: a plain getter.
            let version = unsafe { lib.mj_version() };
            if version as u32 != ffi::mjVERSION_HEADER {
                return Err(format!("{} is MuJoCo {version}, the binding was made for {} (scripts/mujoco-bindings)", path.display(), ffi::mjVERSION_HEADER));
            }
            Ok(lib)
        })
        .as_ref()
        .map_err(|e| SimError::EngineUnavailable(e.clone()))
}

/// The MuJoCo library's version string ("4.0.0"), if it can be opened.
pub fn version() -> Result<String, SimError> {
    let lib = library()?;
    // SAFETY: a static NUL-terminated string.
    Ok(unsafe { CStr::from_ptr(lib.mj_versionString()) }.to_string_lossy().into_owned())
}

// Contact filtering by bit masks (MuJoCo collides a pair when either's
// contype meets the other's conaffinity): terrain and robots meet, two
// terrain shapes never, a robot's own links only with self-collisions.
const TERRAIN_CONTYPE: i32 = 1;
const TERRAIN_CONAFFINITY: i32 = 2;
const ROBOT_CONTYPE: i32 = 2;
const ROBOT_CONAFFINITY: i32 = 1;
/// Contact stiffness as MuJoCo's (time constant [s], damping ratio). Its
/// default, 20 ms, is a soft contact that the feet sink into; rapier's
/// contacts are rigid. 10 ms, twice the 5 ms step, is the stiffest that
/// MuJoCo's documentation calls stable, and it halved the shipped actor's
/// falls at level 0 of the obstacle lanes (policy_models/README.md).
const CONTACT_SOLREF: [f64; 2] = [0.01, 1.0];
/// Geom groups: ray casts see group 0, the terrain.
const ROBOT_GROUP: i32 = 3;

/// One robot's model and data: MuJoCo keeps per-robot randomisation
/// (mass, friction) in the model, so each robot has its own copy of the
/// compiled world; robots never touch, as in rapier.
struct Robot {
    model: *mut ffi::mjModel,
    data: *mut ffi::mjData,
    targets: [f64; 12],
    torques: [f64; 12],
    previous_base_velocity: [f64; 3],
    base_acceleration: [f64; 3],
    actuators: crate::Actuators,
}

/// Indices into the compiled model, the same for every robot's copy.
struct Layout {
    base_body: usize,
    qpos: [usize; 12],
    dof: [usize; 12],
    effort: [f64; 12],
    feet: [usize; 4],
    /// Robot geoms that are not feet, with their names (trip contacts).
    body_geoms: Vec<(usize, std::sync::Arc<str>)>,
    /// Bodies of the robot with their link names (for /tf).
    bodies: Vec<(usize, String)>,
    base_mass: f64,
    base_inertia: [f64; 3],
}

/// MuJoCo behind [`crate::PhysicsEngine`]: the same URDF, terrain, PD law and starts as the rapier world.
pub struct MujocoSimulation {
    lib: &'static ffi::MuJoCo,
    config: SimConfig,
    layout: Layout,
    robots: Vec<Robot>,
    time: f64,
}

// SAFETY: the model and data are owned by this value alone (each robot's
// copy), and MuJoCo keeps no thread-local state between calls.
unsafe impl Send for MujocoSimulation {}

impl Drop for MujocoSimulation {
    fn drop(&mut self) {
        for robot in &self.robots {
            // SAFETY: made by mj_makeData / mj_copyModel, freed once here.
            unsafe {
                self.lib.mj_deleteData(robot.data);
                self.lib.mj_deleteModel(robot.model);
            }
        }
    }
}

/// MuJoCo's (w, x, y, z) → (x, y, z, w).
fn from_wxyz(q: &[f64]) -> [f64; 4] {
    [q[1], q[2], q[3], q[0]]
}

/// The rotation R = Rz(yaw) Ry(pitch) Rx(roll) as (w, x, y, z).
fn rpy_quaternion_wxyz(rpy: [f64; 3]) -> [f64; 4] {
    let (sr, cr) = (rpy[0] / 2.0).sin_cos();
    let (sp, cp) = (rpy[1] / 2.0).sin_cos();
    let (sy, cy) = (rpy[2] / 2.0).sin_cos();
    [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]
}

/// The URDF text with MuJoCo's compiler settings inside `<robot>`.
fn urdf_for_mujoco(model: &RobotModel) -> Result<String, SimError> {
    let text = rapier3d_urdf::urdf_rs::write_to_string(&model.urdf).map_err(|e| SimError::Engine(format!("cannot write the URDF for MuJoCo: {e}")))?;
    let open = text.find("<robot").and_then(|at| text[at..].find('>').map(|end| at + end + 1)).ok_or_else(|| SimError::Engine("URDF without <robot>".into()))?;
    // discardvisual: only the collision shapes; fusestatic off: every link
    // stays a body (the /tf tree); balanceinertia: MuJoCo refuses inertias
    // that break the triangle inequality, rapier takes them.
    let settings = r#"<mujoco><compiler discardvisual="true" fusestatic="false" balanceinertia="true" autolimits="true"/></mujoco>"#;
    Ok(format!("{}{settings}{}", &text[..open], &text[open..]))
}

impl MujocoSimulation {
    /// A world of `starts.len()` robots on `terrain` (MuJoCo's library loaded at run time).
    pub fn new_many(model: &RobotModel, terrain: &Terrain, config: SimConfig, starts: &[RobotStart]) -> Result<MujocoSimulation, SimError> {
        crate::sim::check_starts(starts)?;
        let lib = library()?;
        let compiled = compile(lib, model, terrain, &config, None)?;
        let layout = Layout::read(lib, compiled, model).inspect_err(|_| {
            // SAFETY: compiled above and not shared.
            unsafe { lib.mj_deleteModel(compiled) }
        })?;
        let mut sim = MujocoSimulation { lib, config, layout, robots: Vec::with_capacity(starts.len()), time: 0.0 };
        for (index, start) in starts.iter().enumerate() {
            // SAFETY: the first robot takes the compiled model, the others copies of it.
            let model = if index == 0 { compiled } else { unsafe { lib.mj_copyModel(std::ptr::null_mut(), compiled) } };
            // SAFETY: a valid compiled model.
            let data = unsafe { lib.mj_makeData(model) };
            if model.is_null() || data.is_null() {
                return Err(SimError::Engine("MuJoCo could not allocate a robot".into()));
            }
            let actuators = crate::Actuators::new(sim.config.actuator, sim.config.kp, sim.config.kd)?;
            sim.robots.push(Robot { model, data, targets: start.joint_positions, torques: [0.0; 12], previous_base_velocity: [0.0; 3], base_acceleration: [0.0; 3], actuators });
            if sim.config.added_base_mass != 0.0 {
                sim.set_robot_added_mass(index, sim.config.added_base_mass);
            }
            sim.place(index, start);
        }
        Ok(sim)
    }

    /// Robot `index` at rest in `start`'s pose.
    fn place(&mut self, index: usize, start: &RobotStart) {
        let layout = &self.layout;
        let robot = &mut self.robots[index];
        robot.targets = start.joint_positions;
        robot.torques = [0.0; 12];
        robot.actuators.reset();
        robot.previous_base_velocity = [0.0; 3];
        robot.base_acceleration = [0.0; 3];
        let lib = self.lib;
        // SAFETY: data belongs to model; qpos has nq entries, the free joint first.
        unsafe {
            lib.mj_resetData(robot.model, robot.data);
            let qpos = std::slice::from_raw_parts_mut((*robot.data).qpos, (*robot.model).nq as usize);
            let (s, c) = (start.yaw / 2.0).sin_cos();
            layout.write_qpos(qpos, start.base_position, [0.0, 0.0, s, c], &start.joint_positions);
            lib.mj_forward(robot.model, robot.data);
        }
    }

    fn qpos(&self, index: usize) -> &[f64] {
        let robot = &self.robots[index];
        // SAFETY: nq entries, alive as long as the data.
        unsafe { std::slice::from_raw_parts((*robot.data).qpos, (*robot.model).nq as usize) }
    }

    fn qvel(&self, index: usize) -> &[f64] {
        let robot = &self.robots[index];
        // SAFETY: nv entries, alive as long as the data.
        unsafe { std::slice::from_raw_parts((*robot.data).qvel, (*robot.model).nv as usize) }
    }

    fn joint_states(&self, index: usize) -> ([f64; 12], [f64; 12]) {
        let (qpos, qvel) = (self.qpos(index), self.qvel(index));
        (std::array::from_fn(|j| qpos[self.layout.qpos[j]]), std::array::from_fn(|j| qvel[self.layout.dof[j]]))
    }

    /// The terrain's force on geom `geom` of robot `index` [N, world frame]
    /// and its normal part, if they touch.
    /// The terrain's contact on a geom: the normal force, the force vector
    /// and the point on the geom's surface, weighted by normal force.
    /// MuJoCo's contact position is midway between the two surfaces; the
    /// geom's own surface is half the signed distance from it along the normal.
    fn terrain_contact(&self, index: usize, geom: usize) -> Option<(f64, [f64; 3], [f64; 3])> {
        let robot = &self.robots[index];
        // SAFETY: ncon contacts, geom_bodyid has ngeom entries.
        unsafe {
            let contacts = std::slice::from_raw_parts((*robot.data).contact, (*robot.data).ncon.max(0) as usize);
            let bodies = std::slice::from_raw_parts((*robot.model).geom_bodyid, (*robot.model).ngeom as usize);
            let mut touching = false;
            let (mut normal, mut force) = (0.0, [0.0; 3]);
            let (mut point_sum, mut plain_sum, mut count) = ([0.0; 3], [0.0; 3], 0.0);
            for (i, contact) in contacts.iter().enumerate() {
                let (g1, g2) = (contact.geom1 as usize, contact.geom2 as usize);
                // Which side is ours; the other must be the terrain (the world body).
                let sign = if g2 == geom && bodies[g1] == 0 {
                    1.0
                } else if g1 == geom && bodies[g2] == 0 {
                    -1.0
                } else {
                    continue;
                };
                touching = true;
                let mut local = [0.0; 6];
                self.lib.mj_contactForce(robot.model, robot.data, i as i32, local.as_mut_ptr());
                // The contact frame's rows are the normal (from geom1 to
                // geom2) and two tangents; the force is geom1's on geom2.
                let f = contact.frame;
                for k in 0..3 {
                    force[k] += sign * (local[0] * f[k] + local[1] * f[3 + k] + local[2] * f[6 + k]);
                }
                normal += local[0];
                // geom2's surface is at pos + dist/2 n, geom1's at pos - dist/2 n.
                for k in 0..3 {
                    let surface = contact.pos[k] + sign * contact.dist / 2.0 * f[k];
                    point_sum[k] += local[0].max(0.0) * surface;
                    plain_sum[k] += surface;
                }
                count += 1.0;
            }
            let point = if normal > 0.0 { point_sum.map(|p| p / normal) } else { plain_sum.map(|p| p / count) };
            touching.then_some((normal, force, point))
        }
    }
}

/// The world as MuJoCo compiles it: the robot from the URDF, the terrain,
/// the options; `offscreen`, the renderer's frame size.
fn compile(lib: &ffi::MuJoCo, model: &RobotModel, terrain: &Terrain, config: &SimConfig, offscreen: Option<(usize, usize)>) -> Result<*mut ffi::mjModel, SimError> {
    let urdf = CString::new(urdf_for_mujoco(model)?).map_err(|_| SimError::Engine("URDF with a NUL byte".into()))?;
    let mut error = [0 as std::os::raw::c_char; 1000];
    // SAFETY: NUL-terminated input, an error buffer of the size given; the
    // spec is deleted on every path below.
    unsafe {
        let spec = lib.mj_parseXMLString(urdf.as_ptr(), std::ptr::null(), error.as_mut_ptr(), error.len() as i32);
        if spec.is_null() {
            return Err(SimError::Engine(format!("MuJoCo's URDF compiler refused the description: {}", CStr::from_ptr(error.as_ptr()).to_string_lossy())));
        }
        if let Some((width, height)) = offscreen {
            let visual = &mut (*spec).visual;
            visual.global.offwidth = width as i32;
            visual.global.offheight = height as i32;
            // No lights in a URDF: a brighter headlight than MuJoCo's default.
            visual.headlight.ambient = [0.45; 3];
            visual.headlight.diffuse = [0.65; 3];
            visual.headlight.specular = [0.1; 3];
        }
        let result = build_spec(lib, spec, model, terrain, config).and_then(|()| {
            let compiled = lib.mj_compile(spec, std::ptr::null());
            if compiled.is_null() { Err(SimError::Engine("MuJoCo could not compile the world".into())) } else { Ok(compiled) }
        });
        lib.mj_deleteSpec(spec);
        let compiled = result?;
        configure_compiled(compiled, config);
        Ok(compiled)
    }
}

/// Free base, options and terrain in the parsed spec.
///
/// # Safety
/// `spec` must be a live spec from `mj_parseXMLString`.
unsafe fn build_spec(lib: &ffi::MuJoCo, spec: *mut ffi::mjSpec, model: &RobotModel, terrain: &Terrain, config: &SimConfig) -> Result<(), SimError> {
    // SAFETY: per the function's contract; names are NUL-terminated.
    unsafe {
        let base_name = CString::new(model.base_link()).map_err(|_| SimError::MissingBody("base".into()))?;
        let base = lib.mjs_findBody(spec, base_name.as_ptr());
        let world = lib.mjs_findBody(spec, c"world".as_ptr());
        if base.is_null() || world.is_null() {
            return Err(SimError::MissingBody(model.base_link().to_string()));
        }
        lib.mjs_addFreeJoint(base);
        let option = &mut (*spec).option;
        option.timestep = config.dt;
        option.gravity = [0.0, 0.0, -GRAVITY];
        // MuJoCo's soft contacts creep under a steady sideways load: with
        // its default pyramidal cone the standing feet slid apart (base at
        // 0.29 m after 10 s). Elliptic cones and a high impedance ratio, as
        // MuJoCo Menagerie's ANYmal C sets them, hold them (0.513 m).
        option.cone = ffi::mjtCone::mjCONE_ELLIPTIC as i32;
        option.impratio = 100.0;
        // The ground plane z = 0, then the shapes.
        let plane = &mut *lib.mjs_addGeom(world, std::ptr::null());
        plane.type_ = ffi::mjtGeom::mjGEOM_PLANE;
        plane.size = [0.0, 0.0, 1.0];
        set_terrain_contact(plane, config);
        for shape in &terrain.shapes {
            let geom = &mut *lib.mjs_addGeom(world, std::ptr::null());
            match shape {
                Shape::Box { center, half_extents, rpy } => {
                    geom.type_ = ffi::mjtGeom::mjGEOM_BOX;
                    geom.size = *half_extents;
                    geom.pos = *center;
                    geom.quat = rpy_quaternion_wxyz(*rpy);
                }
                Shape::Cylinder { center, radius, half_height } => {
                    // MuJoCo's cylinders stand along z, as the weave poles do.
                    geom.type_ = ffi::mjtGeom::mjGEOM_CYLINDER;
                    geom.size = [*radius, *half_height, 0.0];
                    geom.pos = *center;
                }
            }
            set_terrain_contact(geom, config);
        }
        Ok(())
    }
}

fn set_terrain_contact(geom: &mut ffi::mjsGeom, config: &SimConfig) {
    geom.contype = TERRAIN_CONTYPE;
    geom.conaffinity = TERRAIN_CONAFFINITY;
    geom.group = 0;
    geom.friction[0] = config.friction;
    geom.solref = CONTACT_SOLREF;
}

/// Robot geoms: contact filtering, group, friction, capsules for long
/// cylinders (same radius and overall length, as rapier's config asks).
///
/// # Safety
/// `m` must be a live compiled model.
unsafe fn configure_compiled(m: *mut ffi::mjModel, config: &SimConfig) {
    // SAFETY: per the function's contract; every array has ngeom rows.
    unsafe {
        let n = (*m).ngeom as usize;
        let bodies = std::slice::from_raw_parts((*m).geom_bodyid, n);
        let types = std::slice::from_raw_parts_mut((*m).geom_type, n);
        let sizes = std::slice::from_raw_parts_mut((*m).geom_size, 3 * n);
        let contype = std::slice::from_raw_parts_mut((*m).geom_contype, n);
        let conaffinity = std::slice::from_raw_parts_mut((*m).geom_conaffinity, n);
        let group = std::slice::from_raw_parts_mut((*m).geom_group, n);
        let friction = std::slice::from_raw_parts_mut((*m).geom_friction, 3 * n);
        for g in 0..n {
            if bodies[g] == 0 {
                continue;
            }
            let solref = std::slice::from_raw_parts_mut((*m).geom_solref.add(2 * g), 2);
            solref.copy_from_slice(&CONTACT_SOLREF);
            contype[g] = ROBOT_CONTYPE;
            conaffinity[g] = if config.self_collisions { ROBOT_CONAFFINITY | ROBOT_CONTYPE } else { ROBOT_CONAFFINITY };
            group[g] = ROBOT_GROUP;
            friction[3 * g] = config.friction;
            // A cylinder's size is (radius, half length); a capsule's
            // (radius, half length of the straight part). The capsule lies
            // inside the cylinder's bounding sphere and box, so the
            // compiled bounds still hold.
            let (radius, half) = (sizes[3 * g], sizes[3 * g + 1]);
            if config.capsules_for_cylinders && types[g] == ffi::mjtGeom::mjGEOM_CYLINDER as i32 && half >= radius {
                types[g] = ffi::mjtGeom::mjGEOM_CAPSULE as i32;
                sizes[3 * g + 1] = half - radius;
            }
        }
    }
}

fn name_id(lib: &ffi::MuJoCo, m: *const ffi::mjModel, kind: ffi::mjtObj::Type, name: &str) -> Option<usize> {
    let name = CString::new(name).ok()?;
    // SAFETY: a live model, a NUL-terminated name.
    let id = unsafe { lib.mj_name2id(m, kind as i32, name.as_ptr()) };
    (id >= 0).then_some(id as usize)
}

fn id_name(lib: &ffi::MuJoCo, m: *const ffi::mjModel, kind: ffi::mjtObj::Type, id: usize) -> Option<String> {
    // SAFETY: a live model; the name is NUL-terminated or null.
    let name = unsafe { lib.mj_id2name(m, kind as i32, id as i32) };
    (!name.is_null()).then(|| unsafe { CStr::from_ptr(name) }.to_string_lossy().into_owned())
}

impl Layout {
    /// A pose into `qpos`: the free joint (position, then MuJoCo's w x y z
    /// from our x y z w), then each joint at its address.
    fn write_qpos(&self, qpos: &mut [f64], base_position: [f64; 3], orientation: [f64; 4], joints: &[f64; 12]) {
        qpos[..3].copy_from_slice(&base_position);
        qpos[3..7].copy_from_slice(&[orientation[3], orientation[0], orientation[1], orientation[2]]);
        for j in 0..12 {
            qpos[self.qpos[j]] = joints[j];
        }
    }

    fn read(lib: &ffi::MuJoCo, m: *mut ffi::mjModel, model: &RobotModel) -> Result<Layout, SimError> {
        let base_body = name_id(lib, m, ffi::mjtObj::mjOBJ_BODY, model.base_link()).ok_or_else(|| SimError::MissingBody(model.base_link().into()))?;
        let mut qpos = [0; 12];
        let mut dof = [0; 12];
        let mut effort = [0.0; 12];
        for (j, name) in JOINT_NAMES.iter().enumerate() {
            let id = name_id(lib, m, ffi::mjtObj::mjOBJ_JOINT, name).ok_or_else(|| SimError::MissingBody(format!("joint {name}")))?;
            // SAFETY: jnt_* arrays have njnt rows; id is one of them.
            unsafe {
                qpos[j] = *(*m).jnt_qposadr.add(id) as usize;
                dof[j] = *(*m).jnt_dofadr.add(id) as usize;
            }
            effort[j] = model.joints.iter().find(|s| s.name == *name).map(|s| s.effort).unwrap_or(0.0);
        }
        let mut feet = [0; 4];
        for (i, name) in FOOT_NAMES.iter().enumerate() {
            feet[i] = name_id(lib, m, ffi::mjtObj::mjOBJ_GEOM, name).ok_or_else(|| SimError::MissingBody(format!("foot {name}")))?;
        }
        // SAFETY: a live model; its arrays have ngeom / nbody rows.
        let (ngeom, nbody, geom_body, base_mass, base_inertia) = unsafe {
            let ngeom = (*m).ngeom as usize;
            let inertia = std::slice::from_raw_parts((*m).body_inertia.add(3 * base_body), 3);
            (ngeom, (*m).nbody as usize, std::slice::from_raw_parts((*m).geom_bodyid, ngeom).to_vec(), *(*m).body_mass.add(base_body), [inertia[0], inertia[1], inertia[2]])
        };
        let body_geoms =
            (0..ngeom).filter(|g| geom_body[*g] != 0 && !feet.contains(g)).map(|g| (g, id_name(lib, m, ffi::mjtObj::mjOBJ_GEOM, g).unwrap_or_else(|| format!("geom{g}")).into())).collect();
        let bodies = (1..nbody).filter_map(|b| id_name(lib, m, ffi::mjtObj::mjOBJ_BODY, b).map(|n| (b, n))).collect();
        Ok(Layout { base_body, qpos, dof, effort, feet, body_geoms, bodies, base_mass, base_inertia })
    }
}

impl PhysicsEngine for MujocoSimulation {
    fn engine(&self) -> Engine {
        Engine::Mujoco
    }

    fn config(&self) -> &SimConfig {
        &self.config
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn robot_count(&self) -> usize {
        self.robots.len()
    }

    fn set_robot_targets(&mut self, index: usize, targets: [f64; 12]) {
        if targets.iter().all(|t| t.is_finite()) {
            self.robots[index].targets = targets;
        }
    }

    fn robot_targets(&self, index: usize) -> [f64; 12] {
        self.robots[index].targets
    }

    fn set_robot_gains(&mut self, index: usize, kp: [f64; 12], kd: [f64; 12]) {
        self.robots[index].actuators.set_gains(kp, kd);
    }

    fn step(&mut self) {
        let dt = self.config.dt;
        for index in 0..self.robots.len() {
            let (q, qd) = self.joint_states(index);
            let layout = &self.layout;
            let robot = &mut self.robots[index];
            // SAFETY: qfrc_applied and qvel have nv entries; the step owns the data.
            unsafe {
                let applied = std::slice::from_raw_parts_mut((*robot.data).qfrc_applied, (*robot.model).nv as usize);
                robot.torques = robot.actuators.torques(&robot.targets, &q, &qd, |j| layout.effort[j]);
                for j in 0..12 {
                    applied[layout.dof[j]] = robot.torques[j];
                }
                self.lib.mj_step(robot.model, robot.data);
                let v = std::slice::from_raw_parts((*robot.data).qvel, 3);
                for k in 0..3 {
                    robot.base_acceleration[k] = (v[k] - robot.previous_base_velocity[k]) / dt;
                }
                robot.previous_base_velocity = [v[0], v[1], v[2]];
            }
        }
        self.time += dt;
    }

    fn reset_robot(&mut self, index: usize, start: RobotStart) {
        self.place(index, &start);
    }

    fn robot_state_into(&self, index: usize, out: &mut RobotState) {
        let robot = &self.robots[index];
        let (qpos, qvel) = (self.qpos(index), self.qvel(index));
        let orientation = from_wxyz(&qpos[3..7]);
        let (q, qd) = self.joint_states(index);
        let body_contacts = std::mem::take(&mut out.body_contacts);
        *out = RobotState {
            time: self.time,
            base_position: [qpos[0], qpos[1], qpos[2]],
            base_orientation: orientation,
            base_linear_velocity_world: [qvel[0], qvel[1], qvel[2]],
            // A free joint's angular velocity is in the body frame.
            base_angular_velocity_world: crate::state::rotate(orientation, [qvel[3], qvel[4], qvel[5]]),
            base_linear_acceleration_world: robot.base_acceleration,
            joint_positions: q,
            joint_velocities: qd,
            joint_torques: robot.torques,
            body_contacts,
            ..Default::default()
        };
        out.set_base_frame_velocities();
        for (i, foot) in self.layout.feet.iter().enumerate() {
            if let Some((normal, force, point)) = self.terrain_contact(index, *foot) {
                out.foot_contact[i] = true;
                out.foot_normal_force[i] = normal;
                out.foot_force[i] = force;
                out.foot_contact_point[i] = Some(point);
            }
        }
        out.body_contacts.clear();
        out.body_contacts.extend(self.layout.body_geoms.iter().filter(|(g, _)| self.terrain_contact(index, *g).is_some()).map(|(_, n)| n.clone()));
    }

    fn set_robot_added_mass(&mut self, index: usize, mass: f64) {
        let layout = &self.layout;
        let robot = &self.robots[index];
        let scale = (layout.base_mass + mass).max(0.1 * layout.base_mass) / layout.base_mass;
        // SAFETY: this robot's own model copy; body arrays have nbody rows.
        unsafe {
            *(*robot.model).body_mass.add(layout.base_body) = layout.base_mass * scale;
            let inertia = std::slice::from_raw_parts_mut((*robot.model).body_inertia.add(3 * layout.base_body), 3);
            for k in 0..3 {
                inertia[k] = layout.base_inertia[k] * scale;
            }
            // Derived quantities (subtree masses, ...) follow the new mass.
            // mj_setConst works in the data at the model's reference pose:
            // the robot's state is kept across it.
            let (nq, nv) = ((*robot.model).nq as usize, (*robot.model).nv as usize);
            let qpos = std::slice::from_raw_parts((*robot.data).qpos, nq).to_vec();
            let qvel = std::slice::from_raw_parts((*robot.data).qvel, nv).to_vec();
            self.lib.mj_setConst(robot.model, robot.data);
            std::slice::from_raw_parts_mut((*robot.data).qpos, nq).copy_from_slice(&qpos);
            std::slice::from_raw_parts_mut((*robot.data).qvel, nv).copy_from_slice(&qvel);
            self.lib.mj_forward(robot.model, robot.data);
        }
    }

    fn robot_base_mass(&self, index: usize) -> f64 {
        // SAFETY: body_mass has nbody rows.
        unsafe { *(*self.robots[index].model).body_mass.add(self.layout.base_body) }
    }

    fn set_robot_friction(&mut self, index: usize, friction: f64) {
        let robot = &self.robots[index];
        // SAFETY: this robot's own model copy; geom_friction has 3 × ngeom entries.
        unsafe {
            let n = (*robot.model).ngeom as usize;
            let bodies = std::slice::from_raw_parts((*robot.model).geom_bodyid, n);
            let values = std::slice::from_raw_parts_mut((*robot.model).geom_friction, 3 * n);
            for g in (0..n).filter(|g| bodies[*g] != 0) {
                values[3 * g] = friction;
            }
        }
    }

    fn push_robot_base(&mut self, index: usize, delta_v: [f64; 3]) {
        let robot = &self.robots[index];
        // SAFETY: qvel has nv ≥ 6 entries; the free joint's linear part is in the world frame.
        unsafe {
            let v = std::slice::from_raw_parts_mut((*robot.data).qvel, 3);
            for k in 0..3 {
                v[k] += delta_v[k];
            }
        }
    }

    fn collider_height_at(&self, x: f64, y: f64) -> f64 {
        let top = 10.0;
        let robot = &self.robots[0];
        let groups: [ffi::mjtByte; 6] = [1, 0, 0, 0, 0, 0];
        let mut geom = [-1];
        // SAFETY: a live model and data, arrays of the sizes MuJoCo reads.
        let distance = unsafe { self.lib.mj_ray(robot.model, robot.data, [x, y, top].as_ptr(), [0.0, 0.0, -1.0].as_ptr(), groups.as_ptr(), true, -1, geom.as_mut_ptr(), std::ptr::null_mut()) };
        if distance < 0.0 { f64::NEG_INFINITY } else { top - distance }
    }

    fn body_poses(&self) -> Vec<(String, [f64; 3], [f64; 4])> {
        let robot = &self.robots[0];
        self.layout
            .bodies
            .iter()
            .map(|(b, name)| {
                // SAFETY: xpos / xquat have nbody rows of 3 / 4.
                let (p, q) = unsafe { (std::slice::from_raw_parts((*robot.data).xpos.add(3 * b), 3), std::slice::from_raw_parts((*robot.data).xquat.add(4 * b), 4)) };
                (name.clone(), [p[0], p[1], p[2]], from_wxyz(q))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_conventions_agree_with_the_physics_state() {
        let q = rpy_quaternion_wxyz([0.0, 0.0, 0.7]);
        assert!((q[0] - 0.35_f64.cos()).abs() < 1e-12 && (q[3] - 0.35_f64.sin()).abs() < 1e-12);
        assert_eq!(from_wxyz(&q), [q[1], q[2], q[3], q[0]]);
        // Roll then pitch then yaw, as rapier's rpy_rotation composes them.
        let q = from_wxyz(&rpy_quaternion_wxyz([0.3, -0.2, 1.1]));
        let x = crate::state::rotate(q, [1.0, 0.0, 0.0]);
        let (cp, sp, cy, sy) = ((-0.2_f64).cos(), (-0.2_f64).sin(), 1.1_f64.cos(), 1.1_f64.sin());
        let expected = [cy * cp, sy * cp, -sp];
        for k in 0..3 {
            assert!((x[k] - expected[k]).abs() < 1e-12, "{x:?} vs {expected:?}");
        }
    }

    #[test]
    fn the_urdf_carries_mujocos_compiler_settings_inside_robot() {
        let text = urdf_for_mujoco(&RobotModel::anymal_c()).unwrap();
        let robot = text.find("<robot").unwrap();
        let settings = text.find("<mujoco>").unwrap();
        let first_link = text.find("<link").unwrap();
        assert!(robot < settings && settings < first_link, "{}", &text[..300.min(text.len())]);
    }
}
