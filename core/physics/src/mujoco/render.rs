//! Offscreen pictures of the robot on its terrain with MuJoCo's own
//! renderer, from the same description the engines use (our URDF and the
//! `acro_terrain` shapes), for `acro render` and `acro eval --render`.
//!
//! The OpenGL context is headless EGL (Mesa's, from Debian's libegl1 and
//! libegl-mesa0; software rendering where there is no GPU), opened at run
//! time through `khronos-egl`. Poses come from any engine's states, so a
//! rapier run renders the same way as a MuJoCo one.

use super::{Layout, compile, ffi, library};
use crate::sim::{SimConfig, SimError};
use acro_robot::RobotModel;
use acro_terrain::Terrain;
use std::mem::MaybeUninit;

/// Where the robot is: what a frame needs of a state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotPose {
    /// Base position in the world \[m\].
    pub base_position: [f64; 3],
    /// (x, y, z, w).
    pub base_orientation: [f64; 4],
    /// In `JOINT_NAMES` order.
    pub joint_positions: [f64; 12],
}

impl From<&crate::RobotState> for RobotPose {
    fn from(s: &crate::RobotState) -> RobotPose {
        RobotPose { base_position: s.base_position, base_orientation: s.base_orientation, joint_positions: s.joint_positions }
    }
}

/// A chase camera: it looks at the base from behind and to the left.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChaseCamera {
    /// Camera distance from the base \[m\].
    pub distance: f64,
    /// Degrees; MuJoCo's convention (90: looking along +y).
    pub azimuth: f64,
    /// Degrees above the horizon, MuJoCo's convention (negative: looking down).
    pub elevation: f64,
}

impl Default for ChaseCamera {
    fn default() -> Self {
        ChaseCamera { distance: 3.2, azimuth: -35.0, elevation: -22.0 }
    }
}

/// EGL_PLATFORM_SURFACELESS_MESA (EGL_MESA_platform_surfaceless).
const PLATFORM_SURFACELESS_MESA: khronos_egl::Enum = 0x31DD;

/// One headless EGL context, current on the thread that made it.
struct EglContext {
    egl: khronos_egl::DynamicInstance<khronos_egl::EGL1_5>,
    display: khronos_egl::Display,
    context: khronos_egl::Context,
}

impl EglContext {
    fn new() -> Result<EglContext, String> {
        use khronos_egl as egl;
        // SAFETY: opens libEGL.so.1; its initialisers are the driver's own.
        let egl = unsafe { egl::DynamicInstance::<egl::EGL1_5>::load_required() }.map_err(|e| format!("no EGL library (libegl1, libegl-mesa0): {e}"))?;
        // No window system here: Mesa's surfaceless platform first, then the default display.
        // SAFETY: a platform enum and the default native display, no attributes.
        let surfaceless = unsafe { egl.get_platform_display(PLATFORM_SURFACELESS_MESA, egl::DEFAULT_DISPLAY, &[egl::ATTRIB_NONE]) }.ok().filter(|d| egl.initialize(*d).is_ok());
        let display = match surfaceless {
            Some(display) => display,
            None => {
                // SAFETY: as above.
                let display = unsafe { egl.get_display(egl::DEFAULT_DISPLAY) }.ok_or("EGL has no display")?;
                egl.initialize(display).map_err(|e| format!("EGL initialise: {e}"))?;
                display
            }
        };
        let wanted = [
            (egl::RED_SIZE, 8),
            (egl::GREEN_SIZE, 8),
            (egl::BLUE_SIZE, 8),
            (egl::ALPHA_SIZE, 8),
            (egl::DEPTH_SIZE, 24),
            (egl::STENCIL_SIZE, 8),
            (egl::SURFACE_TYPE, egl::PBUFFER_BIT),
            (egl::RENDERABLE_TYPE, egl::OPENGL_BIT),
        ];
        let attributes: Vec<egl::Int> = wanted.iter().flat_map(|(key, value)| [*key, *value]).chain([egl::NONE]).collect();
        let config = egl.choose_first_config(display, &attributes).map_err(|e| format!("EGL config: {e}"))?.ok_or("EGL offers no OpenGL config")?;
        egl.bind_api(egl::OPENGL_API).map_err(|e| format!("EGL OpenGL API: {e}"))?;
        let context = egl.create_context(display, config, None, &[egl::NONE]).map_err(|e| format!("EGL context: {e}"))?;
        // Surfaceless: MuJoCo renders into its own offscreen framebuffer.
        egl.make_current(display, None, None, Some(context)).map_err(|e| format!("EGL make current (surfaceless): {e}"))?;
        Ok(EglContext { egl, display, context })
    }
}

impl Drop for EglContext {
    fn drop(&mut self) {
        let _ = self.egl.make_current(self.display, None, None, None);
        let _ = self.egl.destroy_context(self.display, self.context);
        let _ = self.egl.terminate(self.display);
    }
}

/// An off-screen MuJoCo renderer (EGL), drawing frames of a robot on a terrain.
pub struct Renderer {
    lib: &'static ffi::MuJoCo,
    model: *mut ffi::mjModel,
    data: *mut ffi::mjData,
    layout: Layout,
    scene: Box<ffi::mjvScene>,
    context: Box<ffi::mjrContext>,
    option: Box<ffi::mjvOption>,
    camera: ffi::mjvCamera,
    /// The camera that follows the base.
    pub chase: ChaseCamera,
    width: usize,
    height: usize,
    // Dropped last: MuJoCo's context needs the GL context to free itself.
    _gl: EglContext,
}

/// A zeroed C struct on the heap, for MuJoCo's `mjv_default*` to fill (the
/// scene and context are tens of kilobytes).
fn zeroed_box<T>() -> Box<T> {
    // SAFETY: every type used here is a plain C struct for which all-zero is
    // a valid (empty) value; MuJoCo initialises it right after.
    unsafe { Box::new(MaybeUninit::<T>::zeroed().assume_init()) }
}

/// Colours (linear RGBA): terrain a warm grey, the robot ANYbotics red.
const TERRAIN_RGBA: [f32; 4] = [0.62, 0.60, 0.56, 1.0];
const GROUND_RGBA: [f32; 4] = [0.35, 0.42, 0.38, 1.0];
const ROBOT_RGBA: [f32; 4] = [0.85, 0.22, 0.15, 1.0];
const FOOT_RGBA: [f32; 4] = [0.15, 0.15, 0.15, 1.0];

impl Renderer {
    /// A renderer of `width` × `height` pixels for the robot on `terrain`.
    pub fn new(model: &RobotModel, terrain: &Terrain, width: usize, height: usize) -> Result<Renderer, SimError> {
        let lib = library()?;
        let gl = EglContext::new().map_err(SimError::EngineUnavailable)?;
        let m = compile(lib, model, terrain, &SimConfig::default(), Some((width, height)))?;
        let layout = Layout::read(lib, m, model).inspect_err(|_| {
            // SAFETY: compiled above and not shared.
            unsafe { lib.mj_deleteModel(m) }
        })?;
        // SAFETY: a live compiled model; the structs are filled by MuJoCo's
        // own defaults before use, and the GL context is current.
        unsafe {
            let n = (*m).ngeom as usize;
            let bodies = std::slice::from_raw_parts((*m).geom_bodyid, n);
            let types = std::slice::from_raw_parts((*m).geom_type, n);
            let rgba = std::slice::from_raw_parts_mut((*m).geom_rgba, 4 * n);
            for g in 0..n {
                let colour = if bodies[g] != 0 {
                    if layout.feet.contains(&g) { FOOT_RGBA } else { ROBOT_RGBA }
                } else if types[g] == ffi::mjtGeom::mjGEOM_PLANE as i32 {
                    GROUND_RGBA
                } else {
                    TERRAIN_RGBA
                };
                rgba[4 * g..4 * g + 4].copy_from_slice(&colour);
            }
            let data = lib.mj_makeData(m);
            let mut scene = zeroed_box::<ffi::mjvScene>();
            let mut context = zeroed_box::<ffi::mjrContext>();
            let mut option = zeroed_box::<ffi::mjvOption>();
            let mut camera: ffi::mjvCamera = MaybeUninit::zeroed().assume_init();
            lib.mjv_defaultScene(&mut *scene);
            lib.mjv_makeScene(m, &mut *scene, 4000);
            lib.mjv_defaultOption(&mut *option);
            // The robot's shapes are in their own group (ray casts skip it); show it.
            option.geomgroup[super::ROBOT_GROUP as usize] = 1;
            lib.mjv_defaultCamera(&mut camera);
            lib.mjr_defaultContext(&mut *context);
            lib.mjr_makeContext(m, &mut *context, ffi::mjtFontScale_::mjFONTSCALE_100 as i32);
            lib.mjr_setBuffer(ffi::mjtFramebuffer_::mjFB_OFFSCREEN as i32, &mut *context);
            if context.offWidth < width as i32 || context.offHeight < height as i32 {
                return Err(SimError::Engine(format!("MuJoCo's offscreen buffer is {}x{}, not {width}x{height}", context.offWidth, context.offHeight)));
            }
            Ok(Renderer { lib, model: m, data, layout, scene, context, option, camera, chase: ChaseCamera::default(), width, height, _gl: gl })
        }
    }

    /// Frame size in pixels (width, height).
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Puts the robot in `pose` and the chase camera on its base.
    fn pose(&mut self, pose: &RobotPose) {
        // SAFETY: qpos has nq entries, the free joint first.
        unsafe {
            let qpos = std::slice::from_raw_parts_mut((*self.data).qpos, (*self.model).nq as usize);
            self.layout.write_qpos(qpos, pose.base_position, pose.base_orientation, &pose.joint_positions);
            self.lib.mj_forward(self.model, self.data);
        }
        self.camera.type_ = ffi::mjtCamera_::mjCAMERA_FREE as i32;
        self.camera.lookat = pose.base_position;
        self.camera.distance = self.chase.distance;
        self.camera.azimuth = self.chase.azimuth;
        self.camera.elevation = self.chase.elevation;
        // SAFETY: the scene was made for this model; no perturbation.
        unsafe { self.lib.mjv_updateScene(self.model, self.data, &*self.option, std::ptr::null(), &mut self.camera, ffi::mjtCatBit_::mjCAT_ALL as i32, &mut *self.scene) };
    }

    /// The frame of `pose`: RGB, rows from the top.
    pub fn frame(&mut self, pose: &RobotPose) -> Vec<u8> {
        self.pose(pose);
        let viewport = ffi::mjrRect { left: 0, bottom: 0, width: self.width as i32, height: self.height as i32 };
        let mut pixels = vec![0u8; 3 * self.width * self.height];
        // SAFETY: the GL context is current on this thread (the renderer is
        // not Send); the buffer holds width × height RGB pixels.
        unsafe {
            self.lib.mjr_render(viewport, &mut *self.scene, &*self.context);
            self.lib.mjr_readPixels(pixels.as_mut_ptr(), std::ptr::null_mut(), viewport, &*self.context);
        }
        // OpenGL's rows start at the bottom.
        let row = 3 * self.width;
        let mut flipped = Vec::with_capacity(pixels.len());
        for r in (0..self.height).rev() {
            flipped.extend_from_slice(&pixels[r * row..(r + 1) * row]);
        }
        flipped
    }

    /// Where `point` (world frame) lands in the last frame [pixels from the
    /// top left], by the scene's own camera; None behind the camera.
    pub fn project(&self, point: [f64; 3]) -> Option<[f64; 2]> {
        // MuJoCo's scene camera for the left eye (both are equal in mono).
        let camera = &self.scene.camera[0];
        let f = camera.forward.map(f64::from);
        let up = camera.up.map(f64::from);
        let right = [f[1] * up[2] - f[2] * up[1], f[2] * up[0] - f[0] * up[2], f[0] * up[1] - f[1] * up[0]];
        let v: Vec<f64> = (0..3).map(|k| point[k] - camera.pos[k] as f64).collect();
        let dot = |a: &[f64; 3]| a[0] * v[0] + a[1] * v[1] + a[2] * v[2];
        let depth = dot(&f);
        if depth <= 0.0 {
            return None;
        }
        let near = camera.frustum_near as f64;
        let (x, y) = (dot(&right) * near / depth, dot(&up) * near / depth);
        let (bottom, top) = (camera.frustum_bottom as f64, camera.frustum_top as f64);
        // A free camera leaves the width to the viewport's aspect, as mjr_render does.
        let center = camera.frustum_center as f64;
        let half_width = if camera.frustum_width > 0.0 { camera.frustum_width as f64 } else { 0.5 * (top - bottom) * self.width as f64 / self.height as f64 };
        Some([(x - (center - half_width)) / (2.0 * half_width) * self.width as f64, (top - y) / (top - bottom) * self.height as f64])
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        // SAFETY: made in `new`, freed once, with the GL context still current.
        unsafe {
            self.lib.mjr_freeContext(&mut *self.context);
            self.lib.mjv_freeScene(&mut *self.scene);
            self.lib.mj_deleteData(self.data);
            self.lib.mj_deleteModel(self.model);
        }
    }
}
