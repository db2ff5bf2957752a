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

/// The smallest height variance a cell keeps \[m²\], so that a cell still
/// follows the map as the odometry drifts under it.
const MIN_VARIANCE: f64 = 1e-5;

/// One cell of the map: its own index (so that a slot reused for a cell
/// a window away reads the old one as unknown), its height and variance.
#[derive(Debug, Clone, Copy)]
struct Cell {
    key: (i32, i32),
    height: f32,
    variance: f32,
}

const EMPTY: Cell = Cell { key: (i32::MIN, i32::MIN), height: f32::NAN, variance: f32::INFINITY };

/// The map's cells, direct-mapped by their index modulo `side`: a window
/// around the robot, as grid_map's circular buffer keeps one, with no
/// hashing and nothing to clear as the robot moves on.
#[derive(Debug, Clone)]
struct Cells {
    side: usize,
    slots: Vec<Cell>,
}

impl Cells {
    fn new(side: usize) -> Cells {
        Cells { side, slots: vec![EMPTY; side * side] }
    }

    fn slot(&self, (i, j): (i32, i32)) -> usize {
        let n = self.side as i64;
        (i as i64).rem_euclid(n) as usize * self.side + (j as i64).rem_euclid(n) as usize
    }

    fn get(&self, key: (i32, i32)) -> Option<&Cell> {
        let cell = &self.slots[self.slot(key)];
        (cell.key == key).then_some(cell)
    }

    fn entry(&mut self, key: (i32, i32)) -> &mut Cell {
        let slot = self.slot(key);
        let cell = &mut self.slots[slot];
        if cell.key != key {
            *cell = Cell { key, ..EMPTY };
        }
        cell
    }

    fn clear(&mut self) {
        self.slots.fill(EMPTY);
    }
}

/// The cell holding the point (x, y) on a grid of `resolution`.
fn cell_key(x: f64, y: f64, resolution: f64) -> (i32, i32) {
    ((x / resolution).floor() as i32, (y / resolution).floor() as i32)
}

/// The fused cells as heights (None where never measured), so that the
/// robot-centred square is sampled as every map is (`ElevationGrid::resample`).
struct Known<'a> {
    cells: &'a Cells,
    resolution: f64,
}

impl HeightSource for Known<'_> {
    fn height(&self, x: f64, y: f64) -> Option<f64> {
        self.cells.get(cell_key(x, y, self.resolution)).map(|cell| cell.height as f64)
    }
}

/// One robot's elevation map; deterministic for a seed.
#[derive(Debug, Clone)]
pub struct ElevationMapper {
    config: ElevationMap,
    length: f64,
    resolution: f64,
    cells: Cells,
    next_scan: f64,
    rng: ChaCha8Rng,
    grid: ElevationGrid,
}

impl ElevationMapper {
    /// A map of side `length` at `resolution` (the sim's: 3 m at 4 cm).
    pub fn new(config: &ElevationMap, length: f64, resolution: f64, seed: u64) -> ElevationMapper {
        let grid = ElevationGrid { center: [0.0; 2], resolution, rows: 0, cols: 0, data: Vec::new() };
        // The window holds every return of a scan and the square around the
        // robot: the farthest sensor's reach on both sides, and the square.
        let reach = config.max_range + config.sensors.iter().map(|s| s[0].hypot(s[1])).fold(0.0, f64::max);
        let side = ((2.0 * reach + length) / resolution).ceil() as usize + 2;
        ElevationMapper { config: config.clone(), length, resolution, cells: Cells::new(side), next_scan: f64::NEG_INFINITY, rng: ChaCha8Rng::seed_from_u64(seed ^ 0x0e1e_fa7e), grid }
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

    fn scan<S: HeightSource + ?Sized>(&mut self, terrain: &S, true_yaw: f64, pose: &PoseEstimate) {
        let (s, c) = true_yaw.sin_cos();
        let res = self.resolution;
        let (near, far) = (self.config.min_range, self.config.max_range);
        // Rays 4 cm apart at the far end would lie far closer near the
        // sensor, measuring each cell many times over: half as many rays
        // out to half the range, each then splitting in two that inherit
        // its horizon (what it hides, it hides for both).
        let split = near + ((far - near) / 2.0 / res).floor() * res;
        let inner = ((std::f64::consts::TAU * far / res / 2.0).ceil() as usize).max(1);
        for k in 0..self.config.sensors.len() {
            let [bx, by, bz] = self.config.sensors[k];
            let origin = [pose.truth[0] + c * bx - s * by, pose.truth[1] + s * bx + c * by, pose.truth[2] + bz];
            for a in 0..inner {
                let azimuth = std::f64::consts::TAU * a as f64 / inner as f64;
                let horizon = self.march(terrain, origin, azimuth, near, split, f64::NEG_INFINITY, pose);
                for child in [-0.25, 0.25] {
                    let azimuth = azimuth + std::f64::consts::TAU * child / inner as f64;
                    self.march(terrain, origin, azimuth, split, far, horizon, pose);
                }
            }
        }
    }

    /// One ray from `origin` along `azimuth`, from range `from` (included)
    /// to `to` (excluded, but for the last ray's end): measures the ground
    /// whose slope from the sensor reaches the steepest seen so far, and
    /// returns that slope.
    #[allow(clippy::too_many_arguments, reason = "one ray's geometry; a struct would be built per ray")]
    fn march<S: HeightSource + ?Sized>(&mut self, terrain: &S, origin: [f64; 3], azimuth: f64, from: f64, to: f64, mut horizon: f64, pose: &PoseEstimate) -> f64 {
        let res = self.resolution;
        let (dy, dx) = azimuth.sin_cos();
        let last = to >= self.config.max_range;
        let mut r = from;
        while r < to - 1e-9 || (last && r <= to + 1e-9) {
            let (x, y) = (origin[0] + r * dx, origin[1] + r * dy);
            if let Some(h) = terrain.height(x, y) {
                let slope = (h - origin[2]) / r;
                if slope >= horizon {
                    self.measure(origin, [x, y, h], pose);
                    horizon = slope;
                }
            }
            r += res;
        }
        horizon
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
        let cell = self.cells.entry(cell_key(seen[0], seen[1], self.resolution));
        if cell.variance.is_infinite() {
            (cell.height, cell.variance) = (seen[2] as f32, variance as f32);
        } else {
            let (height, prior) = (cell.height as f64, cell.variance as f64);
            let total = prior + variance;
            cell.height = ((height * variance + seen[2] * prior) / total) as f32;
            cell.variance = (prior * variance / total).max(MIN_VARIANCE) as f32;
        }
    }

    /// The robot-centred square, its centre on a cell centre of the whole map.
    fn fill_grid(&mut self, center: [f64; 3]) {
        let res = self.resolution;
        let snap = |v: f64| ((v / res).floor() + 0.5) * res;
        let known = Known { cells: &self.cells, resolution: res };
        self.grid.resample(&known, [snap(center[0]), snap(center[1])], self.length, res);
    }
}
