//! The paper's eight training terrains (SPEC section 6): each an 18 m × 4 m
//! lane along +x from x = 0, centred on y = 0, with waypoint goals along it,
//! at any of 20 curriculum levels: D = α + l·(β − α)/20.

use crate::{Shape, Terrain};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Length of a training lane along +x \[m\].
pub const LANE_LENGTH: f64 = 18.0;
/// Width of a lane across y \[m\].
pub const LANE_WIDTH: f64 = 4.0;
/// Curriculum levels per category.
pub const LEVELS: u32 = 20;

/// The eight training terrains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Category {
    /// Flat ground.
    Flat,
    /// Single steps up and down, higher with the level.
    Steps,
    /// Boxes to climb, higher with the level.
    Boxes,
    /// Stairs, with taller risers and shorter treads with the level.
    Stairs,
    /// Gaps to cross, wider with the level.
    Gaps,
    /// Stepping stones tilted more, and shorter, with the level.
    InclinedBoxes,
    /// Ramps, steeper with the level.
    Slopes,
    /// Poles to weave through, spread wider with the level.
    WeavePoles,
}

impl Category {
    /// Every category, in the trainer's order.
    pub const ALL: [Category; 8] = [Category::Flat, Category::Steps, Category::Boxes, Category::Stairs, Category::Gaps, Category::InclinedBoxes, Category::Slopes, Category::WeavePoles];

    /// The name used in configs, logs and reports (snake_case).
    pub fn name(self) -> &'static str {
        match self {
            Category::Flat => "flat",
            Category::Steps => "steps",
            Category::Boxes => "boxes",
            Category::Stairs => "stairs",
            Category::Gaps => "gaps",
            Category::InclinedBoxes => "inclined_boxes",
            Category::Slopes => "slopes",
            Category::WeavePoles => "weave_poles",
        }
    }

    /// The category with that [`Category::name`].
    pub fn parse(name: &str) -> Option<Category> {
        Category::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The difficulty range [α, β] (SPEC section 6), in metres or radians.
    pub fn range(self) -> (f64, f64) {
        match self {
            Category::Flat => (0.0, 0.0),
            Category::Steps => (0.1, 0.8),
            Category::Boxes => (0.1, 1.0),
            Category::Stairs => (0.05, 0.25), // riser; the tread shrinks from 0.5 to 0.3 m
            Category::Gaps => (0.1, 1.0),
            Category::InclinedBoxes => (0.0, 50f64.to_radians()), // tilt; stones shorten from 1.8 to 0.9 m
            Category::Slopes => (10f64.to_radians(), 30f64.to_radians()),
            Category::WeavePoles => (0.1, 0.7), // lateral spreading of the poles
        }
    }
}

/// D = α + l·(β − α)/20 for level l in 0..20.
pub fn difficulty(category: Category, level: u32) -> f64 {
    let (alpha, beta) = category.range();
    alpha + level.min(LEVELS - 1) as f64 * (beta - alpha) / LEVELS as f64
}

/// Interpolates a secondary dimension over the levels the same way.
fn by_level(level: u32, easy: f64, hard: f64) -> f64 {
    easy + level.min(LEVELS - 1) as f64 * (hard - easy) / LEVELS as f64
}

/// One built lane: its shapes, where the robot starts and the goals it follows.
#[derive(Debug, Clone, PartialEq)]
pub struct Lane {
    /// Its category.
    pub category: Category,
    /// Its curriculum level, 0 to 19.
    pub level: u32,
    /// The level's difficulty D (see [`difficulty`]).
    pub difficulty: f64,
    /// The lane's shapes.
    pub terrain: Terrain,
    /// Start position of the base's ground projection (z = terrain height there).
    pub start: [f64; 3],
    /// Waypoint goals in order (x, y, z of the ground).
    pub goals: Vec<[f64; 3]>,
}

/// Where obstacles may stand: after a 2 m run-up, before the last 1 m.
const FIRST_OBSTACLE: f64 = 2.0;
const LAST_OBSTACLE: f64 = LANE_LENGTH - 1.0;
const HALF_WIDTH: f64 = LANE_WIDTH / 2.0;

fn slab(x0: f64, x1: f64, top: f64, y_half: f64) -> Shape {
    Shape::Box { center: [(x0 + x1) / 2.0, 0.0, top / 2.0], half_extents: [(x1 - x0) / 2.0, y_half, top / 2.0], rpy: [0.0; 3] }
}

/// How lanes are shaped beyond their category and level (the training
/// config's `[env.lanes]`, read as it is); the default is the lanes as they
/// always were.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LaneOptions {
    /// Every second step platform, the first included, is a table of a width
    /// drawn from this range \[m\], centred on the lane's line, as the
    /// Barkour course's 1.2 m wide tables; the others span the lane. `None`:
    /// every platform spans the lane.
    pub step_table_widths: Option<[f64; 2]>,
    /// The goal after each table lies this far \[m\] (drawn from the range,
    /// on a random side) left or right of the lane's line, so that the robot
    /// leaves the table at an angle, as on the Barkour course, whose first
    /// weave-pole gate lies 1.6 m past the start table's gate and 1 m to the
    /// left. `None`: every goal is on the line. Needs `step_table_widths`.
    pub step_table_exit_offsets: Option<[f64; 2]>,
    /// The weave poles' distance along the lane \[m\], drawn per lane from
    /// this range. `None`: 1.5 m, as the lanes always were. The Barkour
    /// course's poles are 1.0 m apart, a sharper slalom than any level of
    /// 1.5 m lanes: `paper_cpu_6070` touched them 4.0 times a run through
    /// the poles, and 2.0 times on a copy of the course with 1.5 m.
    pub weave_pole_spacings: Option<[f64; 2]>,
    /// Each weave lane's goals lie this far \[m\] outside their poles'
    /// centres, drawn per lane from this range. `None`: 0.45 m, as the lanes
    /// always were. The Barkour course's goals are its gates' centres,
    /// 0.77 m outside its poles (halfway from the pole to the 4 m course's
    /// edge), a wider slalom than any lane: `paper_cpu_7400` completed 12 of
    /// 20 runs on the course and 17 of 20 on a copy 2.9 m wide, whose goals
    /// lie 0.49 m outside the poles.
    pub weave_goal_offsets: Option<[f64; 2]>,
    /// Every second ramp of the slopes lanes, the first included, is this
    /// wide \[m\] (drawn per ramp), centred on the lane's line, as the
    /// Barkour course's 1.2 m wide A-frame; the others span the lane, so
    /// that walking around cannot pass a level. `None`: every ramp spans the
    /// lane, and a policy never meets a ramp's side edge.
    pub slope_ramp_widths: Option<[f64; 2]>,
    /// A goal this far \[m\] (drawn, on a random side) left or right of the
    /// line, 0.6 m before each narrow ramp's foot, so that the robot meets
    /// the ramp at an angle, as on the course, whose last weave-pole goal
    /// lies 1.3 m to the side and 0.6 m before the A-frame. The line's goals
    /// in the 1.5 m before the foot give way to it. `None`: every goal is on
    /// the line. Needs `slope_ramp_widths`.
    pub slope_entry_offsets: Option<[f64; 2]>,
    /// Half the gaps lanes (drawn per lane) are the Barkour course's broad
    /// jump, repeated: from the ground up onto a 1.0 m board of a height
    /// drawn per lane from this range \[m\], across the gap D to a 1.0 m
    /// landing board, down to the ground and 1.0-1.6 m on to the next. The
    /// others are the 0.5 m walkway, which starts on top and never asks for
    /// the step up onto a take-off board that is shorter than the robot.
    /// `None`: every gaps lane is the walkway.
    pub gap_broad_jump_heights: Option<[f64; 2]>,
    /// In the steps lanes, the base starts this far \[m\] before the first
    /// platform (drawn per lane) instead of 1.3 m. The Barkour course's base
    /// starts 0.7 m before its start table: `paper_cpu_7400` failed to get
    /// onto it in 3 of 30 runs (seeds 1-30) and in 0 of 30 with a 2.2 m
    /// run-up (`launch_configs/courses/barkour_runup.toml`).
    pub step_start_distances: Option<[f64; 2]>,
}

impl Lane {
    /// The length of the path from the start through every goal, per metre
    /// of it along x: 1 for goals on the line, more for a slalom.
    pub fn path_stretch(&self) -> f64 {
        let mut points = std::iter::once(self.start).chain(self.goals.iter().copied());
        let Some(first) = points.next() else { return 1.0 };
        let (mut length, mut last) = (0.0, first);
        for p in points {
            length += (p[0] - last[0]).hypot(p[1] - last[1]);
            last = p;
        }
        let along = last[0] - first[0];
        if along > 0.0 { (length / along).max(1.0) } else { 1.0 }
    }
}

/// A value from an option's range; a range of one value takes no draw, so
/// that the lanes after it stay as they were.
fn draw(rng: &mut ChaCha8Rng, [near, far]: [f64; 2]) -> f64 {
    if near < far { rng.random_range(near..=far) } else { near }
}

/// Builds a lane, deterministic for (category, level, seed).
pub fn build_lane(category: Category, level: u32, seed: u64) -> Lane {
    build_lane_with(category, level, seed, &LaneOptions::default())
}

/// Builds a lane with `options`, deterministic for (category, level, seed, options).
pub fn build_lane_with(category: Category, level: u32, seed: u64, options: &LaneOptions) -> Lane {
    let d = difficulty(category, level);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ ((category as u64) << 32) ^ level as u64);
    let mut shapes = Vec::new();
    let mut goals: Vec<[f64; 2]> = (1..=8).map(|k| [k as f64 * 2.0 + 1.0, 0.0]).collect();
    let mut start_height = 0.0;
    let mut start_x = 0.7;
    match category {
        Category::Flat => {}
        Category::Steps => {
            // Platforms of height D, 1.5 m long, with 1.5 m of ground between.
            // A policy trained only on platforms spanning the lane climbs a
            // 4 m wide 0.55 m table and falls off the course's 1.2 m wide one
            // (policy_models/paper_cpu/README.md): tables teach it the narrow top.
            let mut x = FIRST_OBSTACLE;
            let mut k = 0;
            let mut table_ends = Vec::new();
            while x + 1.5 <= LAST_OBSTACLE {
                let half_width = match options.step_table_widths {
                    Some([narrow, wide]) if k % 2 == 0 => {
                        table_ends.push(x + 1.5);
                        rng.random_range(narrow..=wide) / 2.0
                    }
                    _ => HALF_WIDTH,
                };
                shapes.push(slab(x, x + 1.5, d, half_width));
                x += 3.0;
                k += 1;
            }
            // Drawn after the widths, so that the tables stay as they were without the offsets.
            if let Some([near, far]) = options.step_table_exit_offsets {
                for end in table_ends {
                    if let Some(goal) = goals.iter_mut().find(|g| g[0] > end) {
                        let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                        goal[1] = side * rng.random_range(near..=far);
                    }
                }
            }
            // Drawn last, so that the platforms and goals stay as they were without it.
            if let Some(range) = options.step_start_distances {
                start_x = FIRST_OBSTACLE - draw(&mut rng, range);
            }
        }
        Category::Boxes => {
            // Boxes of height D to climb onto and step off, across the whole
            // lane: with 1-2 m wide boxes in the 4 m lane a robot could go by
            // them, and boxes of 0.91-0.96 m, above the knee height that limits
            // climbing, "passed" in 1 of 4 skills episodes (campaign, iteration 2250).
            let mut x = FIRST_OBSTACLE;
            while x + 1.0 <= LAST_OBSTACLE {
                let length = rng.random_range(0.6..1.0);
                shapes.push(Shape::Box { center: [x + length / 2.0, 0.0, d / 2.0], half_extents: [length / 2.0, HALF_WIDTH, d / 2.0], rpy: [0.0; 3] });
                x += length + rng.random_range(1.0..2.0);
            }
        }
        Category::Stairs => {
            // Up a flight, across a 1 m landing, down a flight; repeated.
            let riser = d;
            let tread = by_level(level, 0.5, 0.3);
            let steps = 5usize;
            let mut x = FIRST_OBSTACLE;
            loop {
                let flight = tread * steps as f64;
                if x + 2.0 * flight + 1.0 > LAST_OBSTACLE {
                    break;
                }
                for k in 0..steps {
                    let top = riser * (k + 1) as f64;
                    let x0 = x + tread * k as f64;
                    // Each step a box from the ground up: a vertical riser, exact edges.
                    shapes.push(slab(x0, x0 + tread, top, HALF_WIDTH));
                }
                let landing = x + flight;
                shapes.push(slab(landing, landing + 1.0, riser * steps as f64, HALF_WIDTH));
                for k in 0..steps {
                    let top = riser * (steps - k) as f64;
                    let x0 = landing + 1.0 + tread * k as f64;
                    shapes.push(slab(x0, x0 + tread, top, HALF_WIDTH));
                }
                x = landing + 1.0 + flight + 1.0;
            }
        }
        Category::Gaps => match options.gap_broad_jump_heights {
            Some([low, high]) if rng.random_bool(0.5) => {
                // Broad jumps: take-off board, gap D, landing board, ground.
                let height = rng.random_range(low..=high);
                let mut x = FIRST_OBSTACLE;
                while x + 2.0 + d <= LAST_OBSTACLE {
                    shapes.push(slab(x, x + 1.0, height, HALF_WIDTH));
                    shapes.push(slab(x + 1.0 + d, x + 2.0 + d, height, HALF_WIDTH));
                    x += 2.0 + d + rng.random_range(1.0..1.6);
                }
            }
            _ => {
                // A 0.5 m high walkway broken by gaps of width D.
                let height = 0.5;
                start_height = height;
                let mut x = 0.0;
                let mut first = true;
                while x < LANE_LENGTH {
                    let length = if first { FIRST_OBSTACLE + 0.5 } else { rng.random_range(1.0..1.6) };
                    let end = (x + length).min(LANE_LENGTH);
                    shapes.push(slab(x, end, height, HALF_WIDTH));
                    x = end + d;
                    first = false;
                }
            }
        },
        Category::InclinedBoxes => {
            // Stepping stones tilted alternately left and right by D.
            let length = by_level(level, 1.8, 0.9);
            let height = 0.3;
            start_height = height;
            shapes.push(slab(0.0, FIRST_OBSTACLE, height, HALF_WIDTH));
            let mut x = FIRST_OBSTACLE;
            let mut sign = 1.0;
            while x + length <= LAST_OBSTACLE {
                shapes.push(Shape::Box { center: [x + length / 2.0, 0.0, height / 2.0], half_extents: [length / 2.0 - 0.02, 0.6, height / 2.0], rpy: [sign * d, 0.0, 0.0] });
                sign = -sign;
                x += length;
            }
            shapes.push(slab(x, LANE_LENGTH, height, HALF_WIDTH));
        }
        Category::Slopes => {
            // A ramp up at angle D to a 2 m top, then down; repeated while it fits.
            let rise = 0.6f64.min(3.0 * d.tan());
            let run = rise / d.tan();
            let mut x = FIRST_OBSTACLE;
            let mut k = 0;
            let mut narrow_feet = Vec::new();
            while x + 2.0 * run + 2.0 <= LAST_OBSTACLE {
                let half_width = match options.slope_ramp_widths {
                    Some([narrow, wide]) if k % 2 == 0 => {
                        narrow_feet.push(x);
                        rng.random_range(narrow..=wide) / 2.0
                    }
                    _ => HALF_WIDTH,
                };
                let thickness = 0.2;
                let slope_length = (run * run + rise * rise).sqrt();
                // A tilted slab whose top face runs from (x, 0) to (x + run, rise).
                let mid = |x0: f64, up: f64| {
                    let cx = x0 + run / 2.0 + up * thickness / 2.0 * d.sin();
                    [cx, 0.0, rise / 2.0 - thickness / 2.0 * d.cos()]
                };
                shapes.push(Shape::Box { center: mid(x, 1.0), half_extents: [slope_length / 2.0, half_width, thickness / 2.0], rpy: [0.0, -d, 0.0] });
                shapes.push(slab(x + run, x + run + 2.0, rise, half_width));
                shapes.push(Shape::Box { center: mid(x + run + 2.0, -1.0), half_extents: [slope_length / 2.0, half_width, thickness / 2.0], rpy: [0.0, d, 0.0] });
                x += 2.0 * run + 3.0;
                k += 1;
            }
            // Drawn after the widths, so that the ramps stay as they were without the offsets.
            if let Some([near, far]) = options.slope_entry_offsets {
                for foot in narrow_feet {
                    goals.retain(|g| !(foot - 1.5..foot).contains(&g[0]));
                    let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                    goals.push([foot - 0.6, side * rng.random_range(near..=far)]);
                }
                goals.sort_by(|a, b| a[0].total_cmp(&b[0]));
            }
        }
        Category::WeavePoles => {
            // Poles every 1.5 m (or a spacing drawn from the options' range),
            // alternately D left and right of the centre line; the goals pass
            // each pole on its outer side (a slalom).
            goals.clear();
            let spacing = options.weave_pole_spacings.map_or(1.5, |range| draw(&mut rng, range));
            let outside = options.weave_goal_offsets.map_or(0.45, |range| draw(&mut rng, range));
            let mut x = FIRST_OBSTACLE + 1.0;
            let mut sign = 1.0;
            while x <= LAST_OBSTACLE {
                shapes.push(Shape::Cylinder { center: [x, sign * d, 0.6], radius: 0.05, half_height: 0.6 });
                goals.push([x, sign * (d + outside)]);
                sign = -sign;
                x += spacing;
            }
            goals.push([LANE_LENGTH - 0.5, 0.0]);
        }
    }
    let terrain = Terrain { shapes };
    let goals = goals.into_iter().map(|[x, y]| [x, y, terrain.height_at(x, y)]).collect();
    Lane { category, level, difficulty: d, start: [start_x, 0.0, start_height.max(terrain.height_at(start_x, 0.0))], terrain, goals }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn difficulty_follows_the_formula() {
        assert_eq!(difficulty(Category::Steps, 0), 0.1);
        assert!((difficulty(Category::Steps, 10) - 0.45).abs() < 1e-12);
        assert!((difficulty(Category::Steps, 19) - (0.1 + 19.0 * 0.7 / 20.0)).abs() < 1e-12);
        assert!((difficulty(Category::Slopes, 19).to_degrees() - 29.0).abs() < 1e-9);
    }

    #[test]
    fn step_tables_alternate_with_platforms_that_span_the_lane() {
        let plain = build_lane(Category::Steps, 13, 5);
        assert_eq!(plain, build_lane_with(Category::Steps, 13, 5, &LaneOptions::default()), "the default is the lanes as before");
        let tables = build_lane_with(Category::Steps, 13, 5, &LaneOptions { step_table_widths: Some([1.2, 2.0]), ..Default::default() });
        assert_eq!(tables.terrain.shapes.len(), plain.terrain.shapes.len());
        let half_widths: Vec<f64> = tables.terrain.shapes.iter().map(|s| if let Shape::Box { half_extents, .. } = s { half_extents[1] } else { panic!("{s:?}") }).collect();
        for (k, half) in half_widths.iter().enumerate() {
            if k % 2 == 0 {
                assert!((0.6..=1.0).contains(half), "platform {k} is a table: {half}");
            } else {
                assert_eq!(*half, HALF_WIDTH, "platform {k} spans the lane");
            }
        }
        assert!(half_widths.len() >= 4);
        // On a table's top, and beside it on the ground.
        let first = &tables.terrain.shapes[0];
        let Shape::Box { center, half_extents, .. } = first else { unreachable!() };
        assert!((tables.terrain.height_at(center[0], 0.0) - tables.difficulty).abs() < 1e-9);
        assert_eq!(tables.terrain.height_at(center[0], half_extents[1] + 0.2), 0.0);
    }

    #[test]
    fn the_goal_after_each_table_lies_off_the_line_and_the_tables_stay_as_they_were() {
        let widths = LaneOptions { step_table_widths: Some([1.0, 1.6]), ..Default::default() };
        let turns = LaneOptions { step_table_exit_offsets: Some([0.6, 1.2]), ..widths };
        let mut sides = std::collections::BTreeSet::new();
        for seed in 0..20 {
            let straight = build_lane_with(Category::Steps, 13, seed, &widths);
            let turning = build_lane_with(Category::Steps, 13, seed, &turns);
            assert_eq!(straight.terrain, turning.terrain, "seed {seed}: the same tables");
            let table_ends: Vec<f64> =
                straight.terrain.shapes.iter().step_by(2).map(|s| if let Shape::Box { center, half_extents, .. } = s { center[0] + half_extents[0] } else { panic!("{s:?}") }).collect();
            let exits: Vec<usize> = table_ends.iter().map(|end| turning.goals.iter().position(|g| g[0] > *end).unwrap()).collect();
            assert_eq!(exits.len(), 3, "seed {seed}: {table_ends:?}");
            for (k, (a, b)) in straight.goals.iter().zip(&turning.goals).enumerate() {
                assert_eq!(a[0], b[0]);
                if exits.contains(&k) {
                    assert!((0.6..=1.2).contains(&b[1].abs()), "seed {seed} goal {k}: {b:?}");
                    sides.insert(b[1] > 0.0);
                    // The goal is on the terrain: its z is the ground's there.
                    assert_eq!(b[2], turning.terrain.height_at(b[0], b[1]));
                } else {
                    assert_eq!(a, b, "seed {seed} goal {k} stays on the line");
                }
            }
        }
        assert_eq!(sides.len(), 2, "both sides are drawn");
    }

    #[test]
    fn weave_poles_stand_as_far_apart_as_drawn_and_every_pole_has_its_goal() {
        let pole_xs = |lane: &Lane| -> Vec<f64> { lane.terrain.shapes.iter().map(|s| if let Shape::Cylinder { center, .. } = s { center[0] } else { panic!("{s:?}") }).collect() };
        let plain = build_lane(Category::WeavePoles, 13, 5);
        assert!(pole_xs(&plain).windows(2).all(|w| (w[1] - w[0] - 1.5).abs() < 1e-9), "1.5 m without the option");
        assert_eq!(plain, build_lane_with(Category::WeavePoles, 13, 5, &LaneOptions { step_table_widths: Some([1.0, 1.6]), ..Default::default() }), "other options leave the poles alone");
        let course = build_lane_with(Category::WeavePoles, 13, 5, &LaneOptions { weave_pole_spacings: Some([1.0, 1.0]), ..Default::default() });
        let xs = pole_xs(&course);
        assert!(xs.windows(2).all(|w| (w[1] - w[0] - 1.0).abs() < 1e-9), "{xs:?}");
        assert!(xs.len() > pole_xs(&plain).len(), "more poles in the same lane");
        // One goal outside each pole, then the lane's end.
        assert_eq!(course.goals.len(), xs.len() + 1);
        for (goal, x) in course.goals.iter().zip(&xs) {
            assert_eq!(goal[0], *x);
            assert!((goal[1].abs() - (course.difficulty + 0.45)).abs() < 1e-9);
        }
        let mut spacings = std::collections::BTreeSet::new();
        for seed in 0..20 {
            let lane = build_lane_with(Category::WeavePoles, 13, seed, &LaneOptions { weave_pole_spacings: Some([1.0, 1.5]), ..Default::default() });
            let xs = pole_xs(&lane);
            let spacing = xs[1] - xs[0];
            assert!((1.0..=1.5).contains(&spacing), "seed {seed}: {spacing}");
            assert!(xs.windows(2).all(|w| (w[1] - w[0] - spacing).abs() < 1e-9), "one spacing a lane");
            spacings.insert((spacing * 1000.0).round() as i64);
        }
        assert!(spacings.len() > 10, "drawn per lane: {spacings:?}");
    }

    #[test]
    fn a_slalom_stretches_the_path_and_a_straight_lane_does_not() {
        assert_eq!(build_lane(Category::Steps, 12, 3).path_stretch(), 1.0);
        let wide = LaneOptions { weave_pole_spacings: Some([1.0, 1.0]), weave_goal_offsets: Some([0.77, 0.77]), ..Default::default() };
        let (low, high) = (build_lane_with(Category::WeavePoles, 0, 3, &wide), build_lane_with(Category::WeavePoles, 13, 3, &wide));
        // Level 13: goals 1.26 m off the line, 1 m apart (2.7 m of path a
        // metre), between a straight start and end.
        assert!((2.3..2.7).contains(&high.path_stretch()), "{}", high.path_stretch());
        assert!(1.0 < low.path_stretch() && low.path_stretch() < high.path_stretch());
    }

    #[test]
    fn steps_lanes_start_as_far_before_their_first_platform_as_drawn() {
        let tables = LaneOptions { step_table_widths: Some([1.0, 1.6]), step_table_exit_offsets: Some([0.6, 1.5]), ..Default::default() };
        let close = LaneOptions { step_start_distances: Some([0.6, 1.3]), ..tables };
        let mut drawn = std::collections::BTreeSet::new();
        for seed in 0..20 {
            let (far, lane) = (build_lane_with(Category::Steps, 12, seed, &tables), build_lane_with(Category::Steps, 12, seed, &close));
            assert_eq!(far.start[0], 0.7, "1.3 m before the first platform without the option");
            assert_eq!((&far.terrain, &far.goals), (&lane.terrain, &lane.goals), "seed {seed}: the same platforms and goals");
            let distance = FIRST_OBSTACLE - lane.start[0];
            assert!((0.6..=1.3).contains(&distance), "seed {seed}: {distance}");
            assert_eq!(lane.start[2], 0.0, "on the ground");
            drawn.insert((distance * 1000.0).round() as i64);
        }
        assert!(drawn.len() > 10, "drawn per lane: {drawn:?}");
        let other = build_lane_with(Category::Gaps, 12, 3, &close);
        assert_eq!(other.start[0], build_lane_with(Category::Gaps, 12, 3, &tables).start[0], "other categories start where they did");
    }

    #[test]
    fn weave_goals_lie_as_far_outside_their_poles_as_drawn() {
        let offsets = |lane: &Lane| -> Vec<f64> {
            let poles = lane.terrain.shapes.iter().map(|s| if let Shape::Cylinder { center, .. } = s { center[1] } else { panic!("{s:?}") });
            poles.zip(&lane.goals).map(|(y, goal)| ((goal[1] - y) * y.signum() * 1e9).round() / 1e9).collect()
        };
        let plain = build_lane(Category::WeavePoles, 13, 5);
        assert!(offsets(&plain).iter().all(|o| *o == 0.45), "0.45 m without the option: {:?}", offsets(&plain));
        let spacing = LaneOptions { weave_pole_spacings: Some([1.0, 1.5]), ..Default::default() };
        let wide = LaneOptions { weave_goal_offsets: Some([0.45, 0.8]), ..spacing };
        let mut drawn = std::collections::BTreeSet::new();
        for seed in 0..20 {
            let (narrow, lane) = (build_lane_with(Category::WeavePoles, 13, seed, &spacing), build_lane_with(Category::WeavePoles, 13, seed, &wide));
            assert_eq!(narrow.terrain, lane.terrain, "seed {seed}: the same poles");
            let o = offsets(&lane);
            assert!((0.45..=0.8).contains(&o[0]) && o.iter().all(|x| *x == o[0]), "seed {seed}: one offset a lane, in range: {o:?}");
            assert!(lane.goals.iter().all(|g| g[1].abs() < HALF_WIDTH), "seed {seed}: inside the lane");
            drawn.insert((o[0] * 1000.0).round() as i64);
        }
        assert!(drawn.len() > 10, "drawn per lane: {drawn:?}");
    }

    #[test]
    fn narrow_ramps_alternate_with_ramps_that_span_the_lane_and_are_met_from_the_side() {
        let plain = build_lane(Category::Slopes, 19, 5);
        let widths = LaneOptions { slope_ramp_widths: Some([1.0, 1.6]), ..Default::default() };
        let narrow = build_lane_with(Category::Slopes, 19, 5, &widths);
        assert_eq!(narrow.terrain.shapes.len(), plain.terrain.shapes.len());
        assert_eq!(narrow.goals, plain.goals, "the goals stay on the line without the offsets");
        // Three shapes a ramp (up, top, down), one width each.
        let half_widths: Vec<f64> = narrow.terrain.shapes.iter().map(|s| if let Shape::Box { half_extents, .. } = s { half_extents[1] } else { panic!("{s:?}") }).collect();
        let ramps: Vec<&[f64]> = half_widths.chunks(3).collect();
        assert!(ramps.len() >= 3, "{half_widths:?}");
        for (k, ramp) in ramps.iter().enumerate() {
            assert!(ramp.iter().all(|h| *h == ramp[0]), "ramp {k}: {ramp:?}");
            if k % 2 == 0 {
                assert!((0.5..=0.8).contains(&ramp[0]), "ramp {k} is narrow: {ramp:?}");
            } else {
                assert_eq!(ramp[0], HALF_WIDTH, "ramp {k} spans the lane");
            }
        }
        // On the first ramp's top, and beside it on the ground.
        let Shape::Box { center, half_extents, .. } = &narrow.terrain.shapes[1] else { unreachable!() };
        assert!((narrow.terrain.height_at(center[0], 0.0) - 0.6).abs() < 1e-9);
        assert_eq!(narrow.terrain.height_at(center[0], half_extents[1] + 0.2), 0.0);
        let foot = FIRST_OBSTACLE;
        let turns = LaneOptions { slope_entry_offsets: Some([0.6, 1.3]), ..widths };
        let mut sides = std::collections::BTreeSet::new();
        for seed in 0..20 {
            let straight = build_lane_with(Category::Slopes, 19, seed, &widths);
            let turning = build_lane_with(Category::Slopes, 19, seed, &turns);
            assert_eq!(straight.terrain, turning.terrain, "seed {seed}: the same ramps");
            let entry = turning.goals[0];
            assert!((entry[0] - (foot - 0.6)).abs() < 1e-9 && (0.6..=1.3).contains(&entry[1].abs()), "seed {seed}: {entry:?}");
            assert_eq!(entry[2], 0.0, "on the ground before the ramp");
            sides.insert(entry[1] > 0.0);
            assert!(turning.goals.windows(2).all(|w| w[0][0] < w[1][0]), "goals in order along the lane");
            // The next goal is on the line, up the ramp.
            assert!(turning.goals[1][1] == 0.0 && turning.goals[1][2] > 0.0, "{:?}", turning.goals[1]);
        }
        assert_eq!(sides.len(), 2, "both sides are drawn");
    }

    #[test]
    fn half_the_gaps_lanes_are_broad_jumps_from_the_ground_when_asked() {
        let plain = build_lane(Category::Gaps, 14, 5);
        assert_eq!(plain.start[2], 0.5, "the walkway starts on top");
        let jumps = LaneOptions { gap_broad_jump_heights: Some([0.2, 0.4]), ..Default::default() };
        let (mut boards, mut walkways) = (0, 0);
        for seed in 0..20 {
            let lane = build_lane_with(Category::Gaps, 14, seed, &jumps);
            let first = &lane.terrain.shapes[0];
            let Shape::Box { center, half_extents, .. } = first else { panic!("{first:?}") };
            if center[0] - half_extents[0] > 0.0 {
                boards += 1;
                assert_eq!(lane.start[2], 0.0, "seed {seed}: a broad-jump lane starts on the ground");
                let height = 2.0 * half_extents[2];
                assert!((0.2..=0.4).contains(&height), "seed {seed}: {height}");
                // Take-off board, gap D, landing board: pairs of 1 m boards D apart, the gap's floor the ground.
                assert!(lane.terrain.shapes.len() >= 6 && lane.terrain.shapes.len().is_multiple_of(2), "seed {seed}");
                for pair in lane.terrain.shapes.chunks(2) {
                    let [Shape::Box { center: a, half_extents: ha, .. }, Shape::Box { center: b, half_extents: hb, .. }] = pair else { panic!("{pair:?}") };
                    assert!((ha[0] - 0.5).abs() < 1e-9 && (hb[0] - 0.5).abs() < 1e-9 && ha[2] == hb[2]);
                    let gap = (b[0] - hb[0]) - (a[0] + ha[0]);
                    assert!((gap - lane.difficulty).abs() < 1e-9, "seed {seed}: gap {gap}");
                    assert_eq!(lane.terrain.height_at(a[0] + ha[0] + gap / 2.0, 0.0), 0.0);
                    assert!((lane.terrain.height_at(a[0], 0.0) - height).abs() < 1e-9);
                }
            } else {
                walkways += 1;
                assert_eq!(lane.start[2], 0.5, "seed {seed}: the walkway, started on top");
                assert!(lane.terrain.shapes.iter().all(|s| matches!(s, Shape::Box { half_extents, .. } if half_extents[2] == 0.25)), "seed {seed}");
            }
        }
        assert!(boards >= 5 && walkways >= 5, "both kinds: {boards} broad jumps, {walkways} walkways");
    }

    #[test]
    fn lanes_are_deterministic_for_a_seed() {
        for category in Category::ALL {
            assert_eq!(build_lane(category, 7, 3), build_lane(category, 7, 3));
        }
        assert_ne!(build_lane(Category::Boxes, 7, 3), build_lane(Category::Boxes, 7, 4));
    }
}
