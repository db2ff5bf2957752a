//! Planar segment tests for gates (z is ignored).

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Does the path p → q (3-D, z ignored) cross the segment a–b?
pub fn segments_cross(p: [f64; 3], q: [f64; 3], a: [f64; 2], b: [f64; 2]) -> bool {
    let (p, q) = ([p[0], p[1]], [q[0], q[1]]);
    let d1 = cross(a, b, p);
    let d2 = cross(a, b, q);
    let d3 = cross(p, q, a);
    let d4 = cross(p, q, b);
    (d1 * d2 <= 0.0 && (d1 != 0.0 || d2 != 0.0)) && d3 * d4 <= 0.0
}

/// Horizontal distance from `p` (its x and y) to the segment from `a` to `b` \[m\].
pub fn distance_to_segment(p: [f64; 3], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let length_sq = dx * dx + dy * dy;
    let t = if length_sq > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / length_sq).clamp(0.0, 1.0) } else { 0.0 };
    ((p[0] - a[0] - t * dx).powi(2) + (p[1] - a[1] - t * dy).powi(2)).sqrt()
}
