//! Elevation maps in grid_map's layout, so a sim map and a real
//! `elevation_mapping` map are read by the same code.
//!
//! grid_map conventions: the map is centred on `center`; cell (row 0,
//! column 0) is the corner at +x, +y; rows run towards −x, columns towards
//! −y; a layer is stored column-major (index = column · rows + row), with the
//! `column_index` dimension first in the message layout. NaN means unknown.

use crate::scan::{HeightSource, scan_reach};

/// The robot-centred map the sim publishes by default and `acro eval`
/// samples: 3 m at 4 cm (75 × 75 cells). It holds the height scan at any yaw
/// (1.5 m on each side against the scan's 1.39 m reach), with 10 cm to spare
/// for a map centre that lags the base. A 2.5 m map did not: its ±1.26 m
/// left the scan's front corners off the map, read as flat ground.
pub const ROBOT_MAP_LENGTH: f64 = 3.0;
/// Cell size of that map \[m\].
pub const ROBOT_MAP_RESOLUTION: f64 = 0.04;

/// Whether a map of these side lengths, centred on the base, holds every
/// height-scan point at any yaw.
pub fn covers_scan(length_x: f64, length_y: f64) -> bool {
    length_x.min(length_y) / 2.0 >= scan_reach()
}

/// A square-celled height map, as `grid_map_msgs/GridMap` carries its elevation layer.
#[derive(Debug, Clone, PartialEq)]
pub struct ElevationGrid {
    /// The map's centre in its frame (x, y) \[m\].
    pub center: [f64; 2],
    /// Cell side \[m\].
    pub resolution: f64,
    /// Cells along x (row 0 at +x, as grid_map orders them).
    pub rows: usize,
    /// Cells along y (column 0 at +y).
    pub cols: usize,
    /// Column-major, NaN = unknown.
    pub data: Vec<f32>,
}

impl ElevationGrid {
    /// Samples `source` on a square map of side `length` around `center`.
    pub fn sample<S: HeightSource + ?Sized>(source: &S, center: [f64; 2], length: f64, resolution: f64) -> ElevationGrid {
        let mut grid = ElevationGrid { center, resolution, rows: 0, cols: 0, data: Vec::new() };
        grid.resample(source, center, length, resolution);
        grid
    }

    /// [`ElevationGrid::sample`] into this grid's buffer: no allocation when
    /// it already holds as many cells (the real-time sim loop reuses its maps).
    pub fn resample<S: HeightSource + ?Sized>(&mut self, source: &S, center: [f64; 2], length: f64, resolution: f64) {
        let n = (length / resolution).round().max(1.0) as usize;
        (self.center, self.resolution, self.rows, self.cols) = (center, resolution, n, n);
        self.data.clear();
        self.data.resize(n * n, f32::NAN);
        for col in 0..n {
            for row in 0..n {
                let [x, y] = self.cell_position(row, col);
                self.data[col * n + row] = source.height(x, y).map(|h| h as f32).unwrap_or(f32::NAN);
            }
        }
    }

    /// Side of the map along x \[m\].
    pub fn length_x(&self) -> f64 {
        self.rows as f64 * self.resolution
    }

    /// Side of the map along y \[m\].
    pub fn length_y(&self) -> f64 {
        self.cols as f64 * self.resolution
    }

    /// Centre of cell (row, col) in the map frame.
    pub fn cell_position(&self, row: usize, col: usize) -> [f64; 2] {
        [self.center[0] + self.length_x() / 2.0 - self.resolution * (row as f64 + 0.5), self.center[1] + self.length_y() / 2.0 - self.resolution * (col as f64 + 0.5)]
    }

    /// The height in cell (row, col) \[m\]; NaN where unknown.
    pub fn at(&self, row: usize, col: usize) -> f32 {
        self.data[col * self.rows + row]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Shape, Terrain};

    #[test]
    fn the_default_map_covers_the_scan_and_the_old_one_did_not() {
        assert!(covers_scan(ROBOT_MAP_LENGTH, ROBOT_MAP_LENGTH));
        assert!(!covers_scan(2.5, 2.5));
        assert!((scan_reach() - 1.393).abs() < 1e-3);
    }

    #[test]
    fn corner_cell_is_plus_x_plus_y_and_storage_is_column_major() {
        let terrain = Terrain { shapes: vec![Shape::Box { center: [1.0, 1.0, 0.25], half_extents: [0.5, 0.5, 0.25], rpy: [0.0; 3] }] };
        let grid = ElevationGrid::sample(&terrain, [0.5, 0.5], 2.0, 0.1);
        assert_eq!((grid.rows, grid.cols), (20, 20));
        assert_eq!(grid.cell_position(0, 0), [1.45, 1.45]);
        assert_eq!(grid.at(0, 0), 0.5); // on the box
        assert_eq!(grid.at(19, 19), 0.0); // (-0.45, -0.45): ground
        assert_eq!(grid.data[19], 0.0); // row 19 of column 0: x = -0.45, y = 1.45
    }

    #[test]
    fn resampling_a_used_grid_equals_a_fresh_sample_and_keeps_its_buffer() {
        let terrain = Terrain { shapes: vec![Shape::Box { center: [1.0, 1.0, 0.25], half_extents: [0.5, 0.5, 0.25], rpy: [0.0; 3] }] };
        let mut grid = ElevationGrid::sample(&Terrain::flat(), [-3.0, 2.0], 2.0, 0.1);
        let buffer = grid.data.as_ptr();
        grid.resample(&terrain, [0.5, 0.5], 2.0, 0.1);
        assert_eq!(grid, ElevationGrid::sample(&terrain, [0.5, 0.5], 2.0, 0.1));
        assert_eq!(grid.data.as_ptr(), buffer, "the same cells, the same buffer");
    }
}
