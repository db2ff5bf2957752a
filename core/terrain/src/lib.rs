//! Terrain as exact primitive shapes (boxes, tilted boxes, vertical
//! cylinders) on a ground plane at z = 0, with the height function computed
//! from the same shapes, so colliders and height samples cannot disagree.

#![warn(missing_docs)]

pub mod course;
pub mod grid_map;
pub mod height_index;
pub mod lanes;
pub mod scan;
/// Primitive shapes, their rotations and their height tests.
pub mod shape;

pub use height_index::HeightIndex;
pub use shape::Shape;

/// A terrain: primitives standing on the ground plane z = 0 (which is always present).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Terrain {
    /// The primitives, in no particular order.
    pub shapes: Vec<Shape>,
}

impl Terrain {
    /// The ground plane alone.
    pub fn flat() -> Terrain {
        Terrain::default()
    }

    /// Height of the terrain surface at (x, y): the top of the highest shape
    /// over that point, or 0 for the ground.
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        self.shapes.iter().filter_map(|s| s.top_at(x, y)).fold(0.0, f64::max)
    }
}
