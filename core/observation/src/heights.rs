//! Heights from an elevation map (a GridMap on the wire), bilinear between
//! cell centres. NaN rule: cells that are NaN are left out and the valid
//! neighbours' weights renormalised; a point with no valid neighbour, or
//! outside the map, is unknown (`None`), which the layout reads as nominal
//! ground.

use acro_terrain::grid_map::ElevationGrid;
use acro_terrain::scan::HeightSource;

/// Heights from an owned grid.
#[derive(Debug, Clone)]
pub struct GridHeights {
    /// The elevation map.
    pub grid: ElevationGrid,
}

/// The same heights from a borrowed grid: a control loop reads the newest
/// map where it lies instead of copying it each step.
#[derive(Debug, Clone, Copy)]
pub struct GridHeightsRef<'a>(pub &'a ElevationGrid);

impl HeightSource for GridHeights {
    fn height(&self, x: f64, y: f64) -> Option<f64> {
        bilinear(&self.grid, x, y)
    }
}

impl HeightSource for GridHeightsRef<'_> {
    fn height(&self, x: f64, y: f64) -> Option<f64> {
        bilinear(self.0, x, y)
    }
}

fn bilinear(g: &ElevationGrid, x: f64, y: f64) -> Option<f64> {
    // Continuous row/column coordinates of the point (cell centres at integers).
    let row = (g.center[0] + g.length_x() / 2.0 - x) / g.resolution - 0.5;
    let col = (g.center[1] + g.length_y() / 2.0 - y) / g.resolution - 0.5;
    if !(row > -0.5 && col > -0.5 && row < g.rows as f64 - 0.5 && col < g.cols as f64 - 0.5) {
        return None;
    }
    let (r0, c0) = (row.floor().max(0.0) as usize, col.floor().max(0.0) as usize);
    let (r1, c1) = ((r0 + 1).min(g.rows - 1), (c0 + 1).min(g.cols - 1));
    let (fr, fc) = ((row - r0 as f64).clamp(0.0, 1.0), (col - c0 as f64).clamp(0.0, 1.0));
    let corners = [(r0, c0, (1.0 - fr) * (1.0 - fc)), (r1, c0, fr * (1.0 - fc)), (r0, c1, (1.0 - fr) * fc), (r1, c1, fr * fc)];
    let (mut sum, mut weight) = (0.0, 0.0);
    for (r, c, w) in corners {
        let v = g.at(r, c);
        if v.is_finite() && w > 0.0 {
            sum += v as f64 * w;
            weight += w;
        }
    }
    (weight > 1e-9).then(|| sum / weight)
}
