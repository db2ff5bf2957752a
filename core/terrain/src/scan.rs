//! The policy's height scan (SPEC section 5): 34 × 31 = 1054 points on a
//! 1.6 m (forward) × 1.0 m (lateral) grid in the robot's yaw frame,
//! shifted forward of the base, as heights relative to the base.

/// Points along the robot's heading.
pub const SCAN_FORWARD_POINTS: usize = 34;
/// Points across it.
pub const SCAN_LATERAL_POINTS: usize = 31;
/// Points in the scan.
pub const SCAN_POINTS: usize = SCAN_FORWARD_POINTS * SCAN_LATERAL_POINTS;
/// The scan's extent along the heading \[m\].
pub const SCAN_LENGTH: f64 = 1.6;
/// Its extent across \[m\].
pub const SCAN_WIDTH: f64 = 1.0;
/// The scan spans x ∈ [-0.3, 1.3] m in the yaw frame: mostly ahead.
pub const SCAN_BACK: f64 = 0.3;

/// How far the farthest scan point (a front corner) lies from the base:
/// 1.39 m. A robot-centred map must reach this far on every side for the
/// whole scan to read the ground at any yaw.
pub fn scan_reach() -> f64 {
    (SCAN_LENGTH - SCAN_BACK).hypot(SCAN_WIDTH / 2.0)
}

/// Something that knows the ground height at a point (None: unknown).
pub trait HeightSource {
    /// The ground height at (x, y) \[m\], None where unknown.
    fn height(&self, x: f64, y: f64) -> Option<f64>;
}

impl HeightSource for crate::Terrain {
    fn height(&self, x: f64, y: f64) -> Option<f64> {
        Some(self.height_at(x, y))
    }
}

/// Scan point k in the yaw frame: forward index k / 31, lateral index k % 31
/// (left to right, +y first).
pub fn scan_point_local(k: usize) -> [f64; 2] {
    let (i, j) = (k / SCAN_LATERAL_POINTS, k % SCAN_LATERAL_POINTS);
    let x = -SCAN_BACK + SCAN_LENGTH * i as f64 / (SCAN_FORWARD_POINTS - 1) as f64;
    let y = SCAN_WIDTH / 2.0 - SCAN_WIDTH * j as f64 / (SCAN_LATERAL_POINTS - 1) as f64;
    [x, y]
}

/// World (x, y) of every scan point for a base at `base` with heading `yaw`.
pub fn scan_points_world(base: [f64; 3], yaw: f64) -> Vec<[f64; 2]> {
    let (s, c) = yaw.sin_cos();
    (0..SCAN_POINTS).map(|k| to_world(base, s, c, scan_point_local(k))).collect()
}

fn to_world(base: [f64; 3], sin_yaw: f64, cos_yaw: f64, [x, y]: [f64; 2]) -> [f64; 2] {
    [base[0] + cos_yaw * x - sin_yaw * y, base[1] + sin_yaw * x + cos_yaw * y]
}

/// Terrain height minus base height at each scan point; `None` where the
/// source does not know.
pub fn scan<S: HeightSource + ?Sized>(source: &S, base: [f64; 3], yaw: f64) -> Vec<Option<f64>> {
    let mut heights = Vec::with_capacity(SCAN_POINTS);
    scan_each(source, base, yaw, |_, h| heights.push(h));
    heights
}

/// `scan`, handing each point's value to `visit(k, value)` instead of
/// collecting them (the trainer scans every agent every step).
pub fn scan_each<S: HeightSource + ?Sized>(source: &S, base: [f64; 3], yaw: f64, mut visit: impl FnMut(usize, Option<f64>)) {
    let (s, c) = yaw.sin_cos();
    for k in 0..SCAN_POINTS {
        let [x, y] = to_world(base, s, c, scan_point_local(k));
        visit(k, source.height(x, y).map(|h| h - base[2]));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Shape, Terrain};

    #[test]
    fn scan_grid_spans_the_layout() {
        assert_eq!(SCAN_POINTS, 1054);
        assert_eq!(scan_point_local(0), [-0.3, 0.5]);
        let last = scan_point_local(SCAN_POINTS - 1);
        assert!((last[0] - 1.3).abs() < 1e-12 && (last[1] + 0.5).abs() < 1e-12);
    }

    #[test]
    fn scan_over_a_known_step_returns_its_height() {
        // A 0.2 m step starting 0.5 m ahead of a base at 0.55 m, robot facing +y.
        let terrain = Terrain { shapes: vec![Shape::Box { center: [0.0, 2.5, 0.1], half_extents: [3.0, 2.0, 0.1], rpy: [0.0; 3] }] };
        let base = [0.0, 0.0, 0.55];
        let heights = scan(&terrain, base, std::f64::consts::FRAC_PI_2);
        for (k, h) in heights.iter().enumerate() {
            let [forward, _] = scan_point_local(k);
            let expected = if forward >= 0.5 { 0.2 - 0.55 } else { -0.55 };
            // Points within 1 cm of the edge may fall either side of it.
            if (forward - 0.5).abs() > 0.01 {
                assert!((h.unwrap() - expected).abs() < 0.01, "point {k} forward {forward}: {h:?}");
            }
        }
    }
}
