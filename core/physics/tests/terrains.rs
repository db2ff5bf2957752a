//! Every terrain category at levels 0, 10 and 19 has the dimensions the
//! curriculum formula gives, measured both from the built rapier colliders
//! (vertical ray casts) and from the height function, which must agree.

use acro_physics::{SimConfig, Simulation};
use acro_robot::{DEFAULT_JOINT_POSITIONS, RobotModel};
use acro_terrain::lanes::{Category, Lane, build_lane, difficulty};

fn sim_on(lane: &Lane) -> Simulation {
    // The robot parked far away so that it does not shadow the rays.
    Simulation::new(&RobotModel::anymal_c(), &lane.terrain, SimConfig::default(), [-30.0, 0.0, 0.6], 0.0, DEFAULT_JOINT_POSITIONS).unwrap()
}

/// Colliders and height function agree everywhere except within 1 cm of an edge.
fn assert_colliders_match(lane: &Lane, sim: &Simulation) {
    let h = |x: f64, y: f64| lane.terrain.height_at(x, y);
    let mut checked = 0;
    for i in 0..=360 {
        for j in 0..=40 {
            let (x, y) = (i as f64 * 0.05, -2.0 + j as f64 * 0.1);
            let near_edge = [(0.01, 0.0), (-0.01, 0.0), (0.0, 0.01), (0.0, -0.01)].iter().any(|(dx, dy)| (h(x + dx, y + dy) - h(x, y)).abs() > 0.02);
            if near_edge {
                continue;
            }
            let from_colliders = sim.collider_height_at(x, y);
            assert!((from_colliders - h(x, y)).abs() < 2e-3, "{:?} level {}: at ({x:.2}, {y:.2}) colliders {from_colliders:.4}, height function {:.4}", lane.category, lane.level, h(x, y));
            checked += 1;
        }
    }
    assert!(checked > 10_000, "{checked}");
}

fn max_height(lane: &Lane) -> f64 {
    (0..1800).map(|i| lane.terrain.height_at(i as f64 * 0.01, 0.0)).fold(f64::MIN, f64::max)
}

fn measure(lane: &Lane) {
    let d = lane.difficulty;
    let h = |x: f64, y: f64| lane.terrain.height_at(x, y);
    match lane.category {
        Category::Flat => assert_eq!(max_height(lane), 0.0),
        Category::Steps => assert!((max_height(lane) - d).abs() < 1e-9),
        Category::Boxes => {
            let top = (0..1800).flat_map(|i| (0..40).map(move |j| (i, j))).map(|(i, j)| h(i as f64 * 0.01, -2.0 + j as f64 * 0.1)).fold(0.0, f64::max);
            assert!((top - d).abs() < 1e-9, "{top} vs {d}");
            // Each box spans the lane: no way around it.
            let on_box: Vec<f64> = (0..1800).map(|i| i as f64 * 0.01).filter(|x| h(*x, 0.0) > 0.0).collect();
            assert!(on_box.len() > 100, "boxes along the path: {}", on_box.len());
            for x in on_box {
                for j in 0..39 {
                    let y = -1.9 + j as f64 * 0.1;
                    assert!((h(x, y) - d).abs() < 1e-9, "a way around the box at x {x}, y {y}");
                }
            }
        }
        Category::Stairs => {
            // First riser and tread, walking up from the start.
            let first = (0..1800).map(|i| i as f64 * 0.001 + 1.5).find(|x| h(*x, 0.0) > 0.0).unwrap();
            let riser = h(first + 0.01, 0.0);
            let second = (0..2000).map(|i| first + i as f64 * 0.001).find(|x| h(*x, 0.0) > riser + 1e-9).unwrap();
            assert!((riser - d).abs() < 1e-9, "riser {riser} vs {d}");
            let tread_expected = 0.5 + lane.level as f64 * (0.3 - 0.5) / 20.0;
            assert!((second - first - tread_expected).abs() < 2e-3, "tread {} vs {tread_expected}", second - first);
        }
        Category::Gaps => {
            let heights: Vec<f64> = (0..18000).map(|i| h(i as f64 * 0.001, 0.0)).collect();
            let mut widths = Vec::new();
            let mut start = None;
            for (i, v) in heights.iter().enumerate() {
                match (start, *v == 0.0) {
                    (None, true) => start = Some(i),
                    (Some(s), false) => {
                        widths.push((i - s) as f64 * 0.001);
                        start = None;
                    }
                    _ => {}
                }
            }
            assert!(!widths.is_empty());
            for w in widths {
                assert!((w - d).abs() < 2e-3, "gap {w} vs {d}");
            }
        }
        Category::InclinedBoxes => {
            let x = 2.0 + (0.9f64.max(1.8 + lane.level as f64 * (0.9 - 1.8) / 20.0)) / 2.0;
            let tilt = ((h(x, 0.2) - h(x, -0.2)) / 0.4).atan();
            assert!((tilt.abs() - d).abs() < 1e-6, "tilt {tilt} vs {d}");
        }
        Category::Slopes => {
            let x0 = 2.0 + 0.05;
            let slope = ((h(x0 + 0.1, 0.0) - h(x0, 0.0)) / 0.1).atan();
            assert!((slope - d).abs() < 1e-6, "slope {} vs {}", slope.to_degrees(), d.to_degrees());
        }
        Category::WeavePoles => {
            let first_pole_x = 3.0;
            assert!(h(first_pole_x, d) > 1.0, "pole at y = {d}");
            assert_eq!(h(first_pole_x, d + 0.06), 0.0);
            assert!(h(first_pole_x + 1.5, -d) > 1.0, "next pole on the other side");
        }
    }
}

#[test]
fn every_category_at_levels_0_10_19_has_its_dimensions() {
    for category in Category::ALL {
        for level in [0, 10, 19] {
            let lane = build_lane(category, level, 11);
            assert_eq!(lane.difficulty, difficulty(category, level));
            measure(&lane);
            assert_colliders_match(&lane, &sim_on(&lane));
            assert!(!lane.goals.is_empty());
        }
    }
}
