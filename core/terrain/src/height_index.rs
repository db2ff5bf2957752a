//! A terrain's shapes bucketed by plan position, with the boxes' rotations
//! computed once. `Terrain::height_at` tests every shape; the height scan asks
//! 1054 points per agent per control step, so the trainer asks this index
//! instead: the same numbers (same shape tests, same max), a few shapes each.

use crate::{Shape, Terrain};

/// Side of one bucket in metres: about a third of the scan's width, so a
/// scan touches a dozen buckets and a bucket holds a few shapes.
const CELL: f64 = 0.25;

/// Answers the same heights as [`Terrain::height_at`], testing only the shapes near a point.
#[derive(Debug, Clone)]
pub struct HeightIndex {
    shapes: Vec<(Shape, [[f64; 3]; 3])>,
    origin: [f64; 2],
    columns: usize,
    rows: usize,
    /// Bucket b holds `members[starts[b]..starts[b + 1]]` (indices into `shapes`).
    starts: Vec<u32>,
    members: Vec<u32>,
}

impl HeightIndex {
    /// Buckets a terrain's shapes by plan position.
    pub fn new(terrain: &Terrain) -> HeightIndex {
        let shapes: Vec<(Shape, [[f64; 3]; 3])> = terrain.shapes.iter().map(|s| (s.clone(), s.rotation_matrix())).collect();
        // Each shape's plan square (outside it `top_at` is None).
        let squares: Vec<[f64; 4]> = shapes
            .iter()
            .map(|(s, _)| {
                // Padded so that rounding at a square's edge cannot leave a
                // shape out of a bucket it reaches (extra members cost nothing
                // but a test).
                let (c, r) = (center(s), s.plan_reach() + 1e-6);
                [c[0] - r, c[1] - r, c[0] + r, c[1] + r]
            })
            .filter(|q| q.iter().all(|v| v.is_finite()))
            .collect();
        if squares.len() != shapes.len() || shapes.is_empty() {
            // Nothing to bucket (or a shape without finite bounds): one
            // bucket holding every shape keeps the answers exact.
            let members = (0..shapes.len() as u32).collect::<Vec<_>>();
            return HeightIndex { origin: [0.0; 2], columns: 1, rows: 1, starts: vec![0, members.len() as u32], members, shapes };
        }
        let min_x = squares.iter().map(|q| q[0]).fold(f64::INFINITY, f64::min);
        let min_y = squares.iter().map(|q| q[1]).fold(f64::INFINITY, f64::min);
        let max_x = squares.iter().map(|q| q[2]).fold(f64::NEG_INFINITY, f64::max);
        let max_y = squares.iter().map(|q| q[3]).fold(f64::NEG_INFINITY, f64::max);
        let columns = (((max_x - min_x) / CELL).floor() as usize + 1).max(1);
        let rows = (((max_y - min_y) / CELL).floor() as usize + 1).max(1);
        let mut buckets = vec![Vec::new(); columns * rows];
        for (i, q) in squares.iter().enumerate() {
            let (c0, c1) = (((q[0] - min_x) / CELL) as usize, (((q[2] - min_x) / CELL) as usize).min(columns - 1));
            let (r0, r1) = (((q[1] - min_y) / CELL) as usize, (((q[3] - min_y) / CELL) as usize).min(rows - 1));
            for r in r0..=r1 {
                for c in c0..=c1 {
                    buckets[r * columns + c].push(i as u32);
                }
            }
        }
        let mut starts = Vec::with_capacity(buckets.len() + 1);
        let mut members = Vec::new();
        starts.push(0);
        for b in buckets {
            members.extend(b);
            starts.push(members.len() as u32);
        }
        HeightIndex { shapes, origin: [min_x, min_y], columns, rows, starts, members }
    }

    /// `Terrain::height_at` of the indexed terrain.
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        let (fx, fy) = ((x - self.origin[0]) / CELL, (y - self.origin[1]) / CELL);
        // Outside every shape's square (or not a number): the ground.
        if !(fx >= 0.0 && fy >= 0.0) {
            return 0.0;
        }
        let (c, r) = (fx as usize, fy as usize);
        if c >= self.columns || r >= self.rows {
            return 0.0;
        }
        let b = r * self.columns + c;
        self.members[self.starts[b] as usize..self.starts[b + 1] as usize]
            .iter()
            .filter_map(|&i| {
                let (shape, rotation) = &self.shapes[i as usize];
                shape.top_at_with(x, y, Some(rotation))
            })
            .fold(0.0, f64::max)
    }
}

fn center(shape: &Shape) -> [f64; 3] {
    match shape {
        Shape::Box { center, .. } | Shape::Cylinder { center, .. } => *center,
    }
}

impl crate::scan::HeightSource for HeightIndex {
    fn height(&self, x: f64, y: f64) -> Option<f64> {
        Some(self.height_at(x, y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{Category, build_lane};

    #[test]
    fn answers_exactly_as_the_terrain_does_on_every_category() {
        let mut seed = 7u64;
        let mut uniform = |lo: f64, hi: f64| {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            lo + (hi - lo) * ((seed >> 11) as f64 / (1u64 << 53) as f64)
        };
        for category in Category::ALL {
            for level in [0, 7, 19] {
                let lane = build_lane(category, level, 3);
                let index = HeightIndex::new(&lane.terrain);
                let (mut raised, mut queries) = (0, 0);
                // Points anywhere on the lane, and points near each shape
                // (thin poles are rarely hit at random).
                let mut points: Vec<[f64; 2]> = (0..20_000).map(|_| [uniform(-3.0, 20.0), uniform(-3.0, 3.0)]).collect();
                for shape in &lane.terrain.shapes {
                    let (c, r) = (center(shape), shape.plan_reach());
                    points.extend((0..50).map(|_| [c[0] + uniform(-r, r), c[1] + uniform(-r, r)]));
                }
                for [x, y] in points {
                    let (exact, indexed) = (lane.terrain.height_at(x, y), index.height_at(x, y));
                    assert_eq!(exact.to_bits(), indexed.to_bits(), "{category:?} level {level} at ({x}, {y}): {exact} vs {indexed}");
                    raised += (exact > 0.0) as usize;
                    queries += 1;
                }
                // The comparison must have met the shapes, not only the ground.
                assert!(category == Category::Flat || raised > queries / 100, "{category:?} level {level}: {raised} raised of {queries}");
            }
        }
    }

    #[test]
    fn an_empty_terrain_is_the_ground() {
        let index = HeightIndex::new(&Terrain::flat());
        assert_eq!(index.height_at(1.0, -2.0), 0.0);
        assert_eq!(index.height_at(f64::NAN, 0.0), 0.0);
    }
}
