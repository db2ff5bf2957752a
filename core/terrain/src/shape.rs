/// One static primitive. Angles in radians; boxes rotate by roll, pitch,
/// yaw (URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)) about their centre.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A box, rotated about its centre.
    Box {
        /// Its centre \[m\].
        center: [f64; 3],
        /// Half its size along its own axes \[m\].
        half_extents: [f64; 3],
        /// Roll, pitch, yaw \[rad\].
        rpy: [f64; 3],
    },
    /// A vertical cylinder (a weave pole).
    Cylinder {
        /// Its centre \[m\].
        center: [f64; 3],
        /// Its radius \[m\].
        radius: f64,
        /// Half its height \[m\].
        half_height: f64,
    },
}

fn rotation(rpy: [f64; 3]) -> [[f64; 3]; 3] {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], [-sp, cp * sr, cp * cr]]
}

impl Shape {
    /// The same shape moved by (dx, dy) (lanes laid out in a grid).
    pub fn translated(&self, dx: f64, dy: f64) -> Shape {
        match *self {
            Shape::Box { center, half_extents, rpy } => Shape::Box { center: [center[0] + dx, center[1] + dy, center[2]], half_extents, rpy },
            Shape::Cylinder { center, radius, half_height } => Shape::Cylinder { center: [center[0] + dx, center[1] + dy, center[2]], radius, half_height },
        }
    }

    /// The highest point of this shape above (x, y), if the vertical line
    /// through (x, y) meets it.
    pub fn top_at(&self, x: f64, y: f64) -> Option<f64> {
        self.top_at_with(x, y, None)
    }

    /// Half the side of the square in plan, centred on the shape, outside
    /// which `top_at` is always None.
    pub fn plan_reach(&self) -> f64 {
        match self {
            Shape::Cylinder { radius, .. } => *radius,
            Shape::Box { half_extents, .. } => (half_extents[0] * half_extents[0] + half_extents[1] * half_extents[1] + half_extents[2] * half_extents[2]).sqrt(),
        }
    }

    /// The box's rotation matrix (identity for a cylinder), for callers that
    /// ask the same shape many times (`crate::HeightIndex`).
    pub fn rotation_matrix(&self) -> [[f64; 3]; 3] {
        match self {
            Shape::Box { rpy, .. } => rotation(*rpy),
            Shape::Cylinder { .. } => [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        }
    }

    /// `top_at`, with the box's rotation matrix given when the caller has it
    /// already (the same numbers either way).
    pub(crate) fn top_at_with(&self, x: f64, y: f64, cached_rotation: Option<&[[f64; 3]; 3]>) -> Option<f64> {
        match self {
            Shape::Cylinder { center, radius, half_height } => {
                let (dx, dy) = (x - center[0], y - center[1]);
                (dx * dx + dy * dy <= radius * radius).then_some(center[2] + half_height)
            }
            Shape::Box { center, half_extents, rpy } => {
                // Far from the box in plan: no trigonometry (this runs for
                // every scan point against every shape of a lane).
                let reach = self.plan_reach();
                if (x - center[0]).abs() > reach || (y - center[1]).abs() > reach {
                    return None;
                }
                // Intersect the vertical line with the box in its own frame
                // (slab method); the exit point is the top surface.
                let r = cached_rotation.copied().unwrap_or_else(|| rotation(*rpy));
                // World direction (0,0,1) and origin (x,y,0) in box coordinates.
                let origin = [x - center[0], y - center[1], -center[2]];
                let local_origin: [f64; 3] = std::array::from_fn(|i| (0..3).map(|j| r[j][i] * origin[j]).sum());
                let local_dir: [f64; 3] = std::array::from_fn(|i| r[2][i]);
                let (mut t_min, mut t_max) = (f64::NEG_INFINITY, f64::INFINITY);
                for i in 0..3 {
                    let (o, d, h) = (local_origin[i], local_dir[i], half_extents[i]);
                    if d.abs() < 1e-12 {
                        if o.abs() > h {
                            return None;
                        }
                    } else {
                        let (a, b) = ((-h - o) / d, (h - o) / d);
                        t_min = t_min.max(a.min(b));
                        t_max = t_max.min(a.max(b));
                    }
                }
                (t_max >= t_min).then_some(t_max)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_and_cylinder_tops() {
        let step = Shape::Box { center: [1.0, 0.0, 0.1], half_extents: [0.5, 2.0, 0.1], rpy: [0.0; 3] };
        assert_eq!(step.top_at(1.2, 0.3), Some(0.2));
        assert_eq!(step.top_at(1.6, 0.3), None);
        // A 45-degree tilted slab: the top rises with x.
        let ramp = Shape::Box { center: [0.0, 0.0, 0.0], half_extents: [1.0, 1.0, 0.05], rpy: [0.0, -std::f64::consts::FRAC_PI_4, 0.0] };
        let top = ramp.top_at(0.3, 0.0).unwrap();
        assert!((top - (0.3 + 0.05 * 2f64.sqrt())).abs() < 1e-9, "{top}");
        let pole = Shape::Cylinder { center: [2.0, 1.0, 0.5], radius: 0.05, half_height: 0.5 };
        assert_eq!(pole.top_at(2.03, 1.0), Some(1.0));
        assert_eq!(pole.top_at(2.1, 1.0), None);
    }
}
