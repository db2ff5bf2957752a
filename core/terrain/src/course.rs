//! Course files: an obstacle course (the adapted Barkour course, or a
//! user's own) as TOML. The sim builds its terrain from the file and the
//! course node reads its gates and goals from the same file.
//!
//! The course runs along +x from x = 0; each obstacle is placed by its
//! start `x` and built from its kind's parameters; each obstacle's gates
//! are passed in order (a gate is a segment on the ground the base must
//! cross, as Barkour's `score_barkour.py` gates); the goals default to the
//! gate centres.

use crate::{Shape, Terrain};
use serde::Deserialize;

/// A course file as written (TOML); [`CourseFile::build`] makes a [`Course`] of it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CourseFile {
    /// The course's name, in reports.
    pub name: String,
    /// Start line to finish line \[m\].
    pub length: f64,
    /// Width of the course across y \[m\] (a gate reaches its edge).
    pub width: f64,
    /// Base start position (x, y) on the ground.
    pub start: [f64; 2],
    /// The obstacles, in course order along +x.
    pub obstacles: Vec<ObstacleSpec>,
}

/// One obstacle: `kind` names the variant, the other keys are its fields. Lengths in metres, `x` where it starts along the course.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
pub enum ObstacleSpec {
    /// A pause table to climb onto.
    Table {
        /// The obstacle's name, in reports.
        name: String,
        /// Where it starts along the course \[m\].
        x: f64,
        /// Its length along the course \[m\].
        length: f64,
        /// Its width across the course \[m\].
        width: f64,
        /// Its top above the ground \[m\].
        height: f64,
    },
    /// Poles alternately `spread` left and right of the centre line, each
    /// passed on its outer side (a slalom).
    WeavePoles {
        /// The obstacle's name, in reports.
        name: String,
        /// The first pole along the course \[m\].
        x: f64,
        /// Number of poles.
        count: u32,
        /// Distance between poles along the course \[m\].
        spacing: f64,
        /// Each pole's distance from the centre line \[m\].
        spread: f64,
        /// Pole radius \[m\].
        radius: f64,
        /// Pole height \[m\].
        height: f64,
    },
    /// Up a ramp at `angle_deg` to `height`, across a short top, down again.
    AFrame {
        /// The obstacle's name, in reports.
        name: String,
        /// Where the up ramp starts along the course \[m\].
        x: f64,
        /// The ramps' slope \[degrees\].
        angle_deg: f64,
        /// The top above the ground \[m\].
        height: f64,
        /// Length of the flat top \[m\].
        top_length: f64,
        /// Its width across the course \[m\].
        width: f64,
    },
    /// Two boards of `height` with a `gap` between them to jump across.
    BroadJump {
        /// The obstacle's name, in reports.
        name: String,
        /// Where the first board starts along the course \[m\].
        x: f64,
        /// Length of each board along the course \[m\].
        board_length: f64,
        /// The gap between the boards \[m\].
        gap: f64,
        /// The boards' top above the ground \[m\].
        height: f64,
        /// Their width across the course \[m\].
        width: f64,
    },
}

/// A segment the base must cross, belonging to an obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct Gate {
    /// The obstacle it belongs to.
    pub obstacle: String,
    /// One end of the segment (x, y) \[m\].
    pub a: [f64; 2],
    /// The other end \[m\].
    pub b: [f64; 2],
    /// The base must be at least this high when crossing (on a table).
    pub min_base_height: f64,
}

impl Gate {
    /// The segment's midpoint (x, y), the default goal.
    pub fn center(&self) -> [f64; 2] {
        [(self.a[0] + self.b[0]) / 2.0, (self.a[1] + self.b[1]) / 2.0]
    }
}

/// A course ready to run: its terrain, gates in order, goals, start.
#[derive(Debug, Clone, PartialEq)]
pub struct Course {
    /// The course's name.
    pub name: String,
    /// Start line to finish line \[m\].
    pub length: f64,
    /// The obstacles as shapes.
    pub terrain: Terrain,
    /// Every obstacle's gates, in the order they must be passed.
    pub gates: Vec<Gate>,
    /// The goals the policy follows (x, y, ground z), in order.
    pub goals: Vec<[f64; 3]>,
    /// Where the base starts (x, y, ground z).
    pub start: [f64; 3],
    /// The obstacles' names, in course order.
    pub obstacle_names: Vec<String>,
}

/// Why a course file was refused.
#[derive(Debug, thiserror::Error)]
pub enum CourseError {
    /// The file could not be read.
    #[error("cannot read course {path}: {reason}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        reason: String,
    },
    /// The file is not a valid course (TOML or an unknown key).
    #[error("course {path}: {reason}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message.
        reason: String,
    },
    /// An obstacle's values are out of range or overlap another's.
    #[error("course {course}, obstacle {obstacle}: {reason}")]
    Invalid {
        /// The course's name.
        course: String,
        /// The obstacle's name (`-` for the course itself).
        obstacle: String,
        /// What is wrong.
        reason: String,
    },
}

/// Where the base stands on a table (the body is ~0.5 m above the feet).
const ON_TOP_MARGIN: f64 = 0.3;

impl CourseFile {
    /// Reads and parses a course file (not yet checked: see [`CourseFile::build`]).
    pub fn from_file(path: &std::path::Path) -> Result<CourseFile, CourseError> {
        let text = std::fs::read_to_string(path).map_err(|e| CourseError::Read { path: path.display().to_string(), reason: e.to_string() })?;
        toml::from_str(&text).map_err(|e| CourseError::Parse { path: path.display().to_string(), reason: e.to_string() })
    }

    /// Checks the obstacles and builds the terrain, the gates and the goals.
    pub fn build(&self) -> Result<Course, CourseError> {
        let invalid = |obstacle: &str, reason: String| CourseError::Invalid { course: self.name.clone(), obstacle: obstacle.to_string(), reason };
        if !(self.length > 0.0 && self.width > 0.0) {
            return Err(invalid("-", format!("length {} and width {} must be positive", self.length, self.width)));
        }
        let mut shapes = Vec::new();
        let mut gates = Vec::new();
        let mut names = Vec::new();
        let mut previous_end = f64::NEG_INFINITY;
        let box_at = |x0: f64, x1: f64, top: f64, half_width: f64| Shape::Box { center: [(x0 + x1) / 2.0, 0.0, top / 2.0], half_extents: [(x1 - x0) / 2.0, half_width, top / 2.0], rpy: [0.0; 3] };
        for obstacle in &self.obstacles {
            let (name, x, end) = match obstacle {
                ObstacleSpec::Table { name, x, length, width, height } => {
                    positive(name, &[("length", *length), ("width", *width), ("height", *height)]).map_err(|r| invalid(name, r))?;
                    shapes.push(box_at(*x, x + length, *height, width / 2.0));
                    let cx = x + length / 2.0;
                    gates.push(Gate { obstacle: name.clone(), a: [cx, width / 2.0], b: [cx, -width / 2.0], min_base_height: height + ON_TOP_MARGIN });
                    (name, *x, x + length)
                }
                ObstacleSpec::WeavePoles { name, x, count, spacing, spread, radius, height } => {
                    positive(name, &[("spacing", *spacing), ("radius", *radius), ("height", *height)]).map_err(|r| invalid(name, r))?;
                    if *count == 0 {
                        return Err(invalid(name, "count must be at least 1".into()));
                    }
                    let mut sign = 1.0;
                    for k in 0..*count {
                        let px = x + k as f64 * spacing;
                        shapes.push(Shape::Cylinder { center: [px, sign * spread, height / 2.0], radius: *radius, half_height: height / 2.0 });
                        // Pass outside the pole, between it and its side's edge: a
                        // slalom whose width grows with the spread.
                        let edge = sign * self.width / 2.0;
                        gates.push(Gate { obstacle: name.clone(), a: [px, sign * (spread + radius)], b: [px, edge], min_base_height: 0.0 });
                        sign = -sign;
                    }
                    (name, *x, x + (*count as f64 - 1.0) * spacing)
                }
                ObstacleSpec::AFrame { name, x, angle_deg, height, top_length, width } => {
                    positive(name, &[("angle_deg", *angle_deg), ("height", *height), ("width", *width)]).map_err(|r| invalid(name, r))?;
                    if *angle_deg >= 80.0 {
                        return Err(invalid(name, format!("angle_deg {angle_deg} is not a ramp")));
                    }
                    let a = angle_deg.to_radians();
                    let run = height / a.tan();
                    let thickness = 0.2;
                    let slope = (run * run + height * height).sqrt();
                    let half = width / 2.0;
                    let ramp = |x0: f64, up: f64| Shape::Box {
                        center: [x0 + run / 2.0 + up * thickness / 2.0 * a.sin(), 0.0, height / 2.0 - thickness / 2.0 * a.cos()],
                        half_extents: [slope / 2.0, half, thickness / 2.0],
                        rpy: [0.0, -up * a, 0.0],
                    };
                    shapes.push(ramp(*x, 1.0));
                    shapes.push(box_at(x + run, x + run + top_length, *height, half));
                    shapes.push(ramp(x + run + top_length, -1.0));
                    let apex = x + run + top_length / 2.0;
                    gates.push(Gate { obstacle: name.clone(), a: [apex, half], b: [apex, -half], min_base_height: height + ON_TOP_MARGIN - 0.1 });
                    let end = x + 2.0 * run + top_length;
                    gates.push(Gate { obstacle: name.clone(), a: [end + 0.3, half], b: [end + 0.3, -half], min_base_height: 0.0 });
                    (name, *x, end)
                }
                ObstacleSpec::BroadJump { name, x, board_length, gap, height, width } => {
                    positive(name, &[("board_length", *board_length), ("gap", *gap), ("height", *height), ("width", *width)]).map_err(|r| invalid(name, r))?;
                    let half = width / 2.0;
                    shapes.push(box_at(*x, x + board_length, *height, half));
                    let landing = x + board_length + gap;
                    shapes.push(box_at(landing, landing + board_length, *height, half));
                    let cx = landing + board_length / 2.0;
                    gates.push(Gate { obstacle: name.clone(), a: [cx, half], b: [cx, -half], min_base_height: height + ON_TOP_MARGIN - 0.1 });
                    (name, *x, landing + board_length)
                }
            };
            if x < previous_end {
                return Err(invalid(name, format!("starts at x = {x} inside the previous obstacle (which ends at {previous_end:.2})")));
            }
            if end > self.length + 1e-9 {
                return Err(invalid(name, format!("ends at x = {end:.2}, past the course length {}", self.length)));
            }
            previous_end = end;
            names.push(name.clone());
        }
        let terrain = Terrain { shapes };
        let goals = gates
            .iter()
            .map(|g| {
                let [x, y] = g.center();
                [x, y, terrain.height_at(x, y)]
            })
            .collect();
        let start = [self.start[0], self.start[1], terrain.height_at(self.start[0], self.start[1])];
        Ok(Course { name: self.name.clone(), length: self.length, terrain, gates, goals, start, obstacle_names: names })
    }
}

fn positive(_name: &str, values: &[(&str, f64)]) -> Result<(), String> {
    for (field, value) in values {
        if !(value.is_finite() && *value > 0.0) {
            return Err(format!("{field} = {value} must be positive"));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHIPPED: &str = include_str!("../../../launch_configs/courses/barkour_adapted.toml");

    #[test]
    fn the_adapted_barkour_course_builds_with_five_obstacles_in_order() {
        let course: CourseFile = toml::from_str(SHIPPED).unwrap();
        let course = course.build().unwrap();
        assert_eq!(course.length, 18.0);
        assert_eq!(course.obstacle_names, ["start_table", "weave_poles", "a_frame", "broad_jump", "end_table"]);
        // Gates run forward along the course.
        assert!(course.gates.windows(2).all(|w| w[1].center()[0] >= w[0].center()[0]));
        assert_eq!(course.goals.len(), course.gates.len());
        // The A-frame is 30 degrees.
        let h = |x: f64| course.terrain.height_at(x, 0.0);
        let (x0, _) = (0..18000).map(|i| i as f64 * 0.001).map(|x| (x, h(x))).find(|(x, v)| *x > 6.0 && *v > 0.0).unwrap();
        let slope = ((h(x0 + 0.3) - h(x0 + 0.1)) / 0.2).atan().to_degrees();
        assert!((slope - 30.0).abs() < 0.1, "{slope}");
    }

    #[test]
    fn a_malformed_course_is_refused_naming_the_field() {
        let typo = SHIPPED.replacen("height = ", "hieght = ", 1);
        let err = toml::from_str::<CourseFile>(&typo).unwrap_err().to_string();
        assert!(err.contains("hieght"), "{err}");
        let overlap = SHIPPED.replacen("x = 3.4", "x = 1.5", 1);
        let err = toml::from_str::<CourseFile>(&overlap).unwrap().build().unwrap_err().to_string();
        assert!(err.contains("weave_poles") && err.contains("inside the previous obstacle"), "{err}");
        let negative = SHIPPED.replacen("gap = 0.7", "gap = -0.7", 1);
        let err = toml::from_str::<CourseFile>(&negative).unwrap().build().unwrap_err().to_string();
        assert!(err.contains("broad_jump") && err.contains("gap"), "{err}");
    }
}
