//! The elevation map a robot builds from its own depth sensors, in the frame
//! of its own odometry (as elevation_mapping does):
//!
//! - every `update_period`, each sensor casts rays all round, out to its
//!   range; a ray marks the ground it reaches and stops being able to see
//!   anything lower behind it, so the far side of a table top and the ground
//!   behind a step are shadows, never measured, and read as unknown (NaN);
//! - each return is off along its ray by the range noise, and lands in the
//!   map where the odometry believes it to be, so the map drifts with it;
//! - returns are fused per cell as a Kalman filter fuses them (the variance
//!   of each return's height from its range noise);
//! - the policy reads a robot-centred square of it, moved by whole cells.
//!
//! Written here rather than taken from a crate: the heightfield viewshed
//! (the radial sweep below) is twenty lines, and the crates that cast rays
//! (parry, rapier) would need the terrain as a collision world in every
//! caller, the trainer's environments included.

use crate::ElevationMap;
use crate::sensing::PoseEstimate;
use acro_terrain::grid_map::ElevationGrid;
use acro_terrain::scan::HeightSource;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::collections::HashMap;

/// The smallest height variance a cell keeps \[m²\], so that a cell still
/// follows the map as the odometry drifts under it.
const MIN_VARIANCE: f64 = 1e-5;

#[derive(Debug, Clone, Copy)]
struct Cell {
    height: f64,
    variance: f64,
}

/// One robot's elevation map; deterministic for a seed.
#[derive(Debug, Clone)]
pub struct ElevationMapper {
    config: ElevationMap,
    length: f64,
    resolution: f64,
    cells: HashMap<(i64, i64), Cell>,
    next_scan: f64,
    rng: ChaCha8Rng,
    grid: ElevationGrid,
}

impl ElevationMapper {
    /// A map of side `length` at `resolution` (the sim's: 3 m at 4 cm).
    pub fn new(config: &ElevationMap, length: f64, resolution: f64, seed: u64) -> ElevationMapper {
        let grid = ElevationGrid { center: [0.0; 2], resolution, rows: 0, cols: 0, data: Vec::new() };
        ElevationMapper { config: config.clone(), length, resolution, cells: HashMap::new(), next_scan: f64::NEG_INFINITY, rng: ChaCha8Rng::seed_from_u64(seed), grid }
    }

    /// A new run: an empty map.
    pub fn reset(&mut self, seed: u64) {
        self.cells.clear();
        self.next_scan = f64::NEG_INFINITY;
        self.rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0e1e_fa7e);
    }

    /// The map at `time` \[s\]: scans `terrain` when a scan is due, from the
    /// true base pose (`pose.truth`, `true_yaw`), and returns the square
    /// around the estimated base.
    pub fn update<S: HeightSource + ?Sized>(&mut self, terrain: &S, time: f64, true_yaw: f64, pose: &PoseEstimate) -> &ElevationGrid {
        if time >= self.next_scan {
            self.scan(terrain, true_yaw, pose);
            self.next_scan = time + self.config.update_period;
        }
        self.fill_grid(pose.estimated);
        &self.grid
    }

    /// Cells known in the whole map (measured at least once).
    pub fn known_cells(&self) -> usize {
        self.cells.len()
    }

    fn key(&self, x: f64, y: f64) -> (i64, i64) {
        ((x / self.resolution).floor() as i64, (y / self.resolution).floor() as i64)
    }

    fn scan<S: HeightSource + ?Sized>(&mut self, terrain: &S, true_yaw: f64, pose: &PoseEstimate) {
        let (s, c) = true_yaw.sin_cos();
        let res = self.resolution;
        let azimuths = (std::f64::consts::TAU * self.config.max_range / res).ceil() as usize;
        let samples = ((self.config.max_range - self.config.min_range) / res).floor() as usize + 1;
        for k in 0..self.config.sensors.len() {
            let [bx, by, bz] = self.config.sensors[k];
            let origin = [pose.truth[0] + c * bx - s * by, pose.truth[1] + s * bx + c * by, pose.truth[2] + bz];
            for a in 0..azimuths {
                let (dy, dx) = (std::f64::consts::TAU * a as f64 / azimuths as f64).sin_cos();
                // The steepest slope seen so far along this ray: ground whose
                // slope from the sensor lies below it is in a shadow.
                let mut horizon = f64::NEG_INFINITY;
                for i in 0..samples {
                    let r = self.config.min_range + i as f64 * res;
                    let (x, y) = (origin[0] + r * dx, origin[1] + r * dy);
                    let Some(h) = terrain.height(x, y) else { continue };
                    let slope = (h - origin[2]) / r;
                    if slope >= horizon {
                        self.measure(origin, [x, y, h], pose);
                    }
                    horizon = horizon.max(slope);
                }
            }
        }
        // A robot-centric map forgets what it has left far behind.
        if self.cells.len() > 4 * ((self.length / res).ceil() as usize).pow(2) {
            let (cx, cy) = (pose.estimated[0], pose.estimated[1]);
            let keep = self.length;
            self.cells.retain(|&(i, j), _| ((i as f64 + 0.5) * res - cx).abs() < keep && ((j as f64 + 0.5) * res - cy).abs() < keep);
        }
    }

    /// One return off along its ray by the range noise, fused into the cell
    /// the odometry puts it in.
    fn measure(&mut self, origin: [f64; 3], point: [f64; 3], pose: &PoseEstimate) {
        let ray = [point[0] - origin[0], point[1] - origin[1], point[2] - origin[2]];
        let range = (ray[0] * ray[0] + ray[1] * ray[1] + ray[2] * ray[2]).sqrt();
        let sigma = self.config.range_noise * range * range;
        let error: f64 = StandardNormal.sample(&mut self.rng);
        let stretch = 1.0 + sigma * error / range;
        let seen = pose.to_estimated([origin[0] + ray[0] * stretch, origin[1] + ray[1] * stretch, origin[2] + ray[2] * stretch]);
        // The height's share of the range error.
        let variance = (sigma * ray[2].abs() / range).powi(2).max(MIN_VARIANCE);
        let key = self.key(seen[0], seen[1]);
        let cell = self.cells.entry(key).or_insert(Cell { height: seen[2], variance: f64::INFINITY });
        if cell.variance.is_infinite() {
            *cell = Cell { height: seen[2], variance };
        } else {
            let total = cell.variance + variance;
            cell.height = (cell.height * variance + seen[2] * cell.variance) / total;
            cell.variance = (cell.variance * variance / total).max(MIN_VARIANCE);
        }
    }

    /// The robot-centred square, its centre on a cell centre of the whole map.
    fn fill_grid(&mut self, center: [f64; 3]) {
        let res = self.resolution;
        let n = (self.length / res).round().max(1.0) as usize;
        let snap = |v: f64| ((v / res).floor() + 0.5) * res;
        let centre = [snap(center[0]), snap(center[1])];
        let grid = &mut self.grid;
        (grid.center, grid.resolution, grid.rows, grid.cols) = (centre, res, n, n);
        grid.data.clear();
        grid.data.resize(n * n, f32::NAN);
        for col in 0..n {
            for row in 0..n {
                let [x, y] = grid.cell_position(row, col);
                let key = ((x / res).floor() as i64, (y / res).floor() as i64);
                if let Some(cell) = self.cells.get(&key) {
                    grid.data[col * n + row] = cell.height as f32;
                }
            }
        }
    }
}
