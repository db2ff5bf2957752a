//! The observation against hand-computed vectors.

use super::*;
use acro_robot::DEFAULT_JOINT_POSITIONS;
use acro_terrain::grid_map::ElevationGrid;
use acro_terrain::{Shape, Terrain};

fn quaternion_rpy(roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
    let (sr, cr) = (roll / 2.0).sin_cos();
    let (sp, cp) = (pitch / 2.0).sin_cos();
    let (sy, cy) = (yaw / 2.0).sin_cos();
    [sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy]
}

fn standing() -> RobotInput {
    RobotInput {
        base_orientation: [0.0, 0.0, 0.0, 1.0],
        base_position: [0.0, 0.0, 0.55],
        joint_positions: DEFAULT_JOINT_POSITIONS,
        foot_contacts: [true; 4],
        velocity_command: 0.6,
        ..Default::default()
    }
}

fn block<'a>(obs: &'a [f32], layout: &Layout, name: &str) -> &'a [f32] {
    let b = layout.block(name).unwrap();
    &obs[b.offset..b.offset + b.size]
}

#[test]
fn layout_is_51_plus_1054_plus_510() {
    let layout = Layout::standard();
    assert_eq!(layout.size, 1615);
    assert_eq!(OBS_SIZE, 1615);
    assert_eq!(layout.block("heights").unwrap().offset, 51);
    assert_eq!(layout.block("history").unwrap().offset, 1105);
    assert_eq!(Layout::from_json(&layout.to_json()).unwrap(), layout);
}

#[test]
fn level_robot_at_rest_on_flat_ground() {
    let layout = Layout::standard();
    let mut builder = ObservationBuilder::new(layout.clone());
    let goals = GoalTracker::new(vec![[2.0, 0.0, 0.0], [4.0, 0.0, 0.0]]);
    let obs = builder.build(&standing(), &goals, &Terrain::flat());
    let expected_proprio: Vec<f32> = [
        vec![0.0; 3],  // lin vel
        vec![0.0; 3],  // ang vel
        vec![0.0; 2],  // roll, pitch
        vec![0.0; 2],  // goals straight ahead
        vec![1.2],     // 0.6 m/s × 2.0
        vec![0.0; 12], // at the default pose
        vec![0.0; 12], // at rest
        vec![0.0; 12], // no previous action
        vec![1.0; 4],  // all feet down
    ]
    .concat()
    .into_iter()
    .map(|v| v as f32)
    .collect();
    assert_eq!(&obs[..51], &expected_proprio[..]);
    // Flat ground 0.55 m below the base: (0.55 − 0.5) × 5 = 0.25 everywhere.
    assert!(block(&obs, &layout, "heights").iter().all(|h| (h - 0.25).abs() < 1e-6));
    // First call: the history is the current proprioception, ten times.
    for k in 0..10 {
        assert_eq!(&block(&obs, &layout, "history")[k * 51..(k + 1) * 51], &expected_proprio[..]);
    }
}

#[test]
fn rolled_and_pitched_by_known_angles() {
    let layout = Layout::standard();
    let builder = ObservationBuilder::new(layout.clone());
    let mut robot = standing();
    robot.base_orientation = quaternion_rpy(0.1, -0.2, 0.7);
    let proprio = builder.proprioception(&robot, &GoalTracker::default());
    let rp = &proprio[6..8];
    assert!((rp[0] - 0.1).abs() < 1e-6 && (rp[1] + 0.2).abs() < 1e-6, "{rp:?}");
}

#[test]
fn heading_errors_to_two_known_goals() {
    let builder = ObservationBuilder::new(Layout::standard());
    let mut robot = standing();
    robot.base_orientation = quaternion_rpy(0.0, 0.0, 0.3);
    let goals = GoalTracker::new(vec![[1.0, 1.0, 0.0], [0.0, -2.0, 0.0]]);
    let proprio = builder.proprioception(&robot, &goals);
    let expected = [std::f64::consts::FRAC_PI_4 - 0.3, -std::f64::consts::FRAC_PI_2 - 0.3];
    assert!((proprio[8] as f64 - expected[0]).abs() < 1e-6, "{:?}", &proprio[8..10]);
    assert!((proprio[9] as f64 - expected[1]).abs() < 1e-6, "{:?}", &proprio[8..10]);
    // Wrapped: a goal behind-left at yaw 3.0 gives a small positive error, not ~-6.
    assert!((wrap_angle(3.5 - (-3.0)) - (6.5 - 2.0 * std::f64::consts::PI)).abs() < 1e-12);
}

#[test]
fn joint_offsets_and_velocities_are_scaled() {
    let builder = ObservationBuilder::new(Layout::standard());
    let mut robot = standing();
    robot.joint_positions[2] += 0.3;
    robot.joint_velocities[7] = 4.0;
    robot.base_linear_velocity = [0.5, -0.1, 0.0];
    robot.base_angular_velocity = [0.0, 0.0, 2.0];
    robot.foot_contacts[3] = false;
    let p = builder.proprioception(&robot, &GoalTracker::default());
    assert!((p[11 + 2] - 0.3).abs() < 1e-6); // joint pos scale 1.0
    assert!((p[23 + 7] - 0.2).abs() < 1e-6); // 4.0 × 0.05
    assert!((p[0] - 1.0).abs() < 1e-6 && (p[1] + 0.2).abs() < 1e-6); // × 2.0
    assert!((p[5] - 0.5).abs() < 1e-6); // 2.0 × 0.25
    assert_eq!(&p[47..51], &[1.0, 1.0, 1.0, 0.0]);
}

#[test]
fn history_shifts_by_exactly_one_step_per_call() {
    let layout = Layout::standard();
    let mut builder = ObservationBuilder::new(layout.clone());
    let goals = GoalTracker::default();
    let mut proprios = Vec::new();
    let mut last = Vec::new();
    for step in 0..14 {
        let mut robot = standing();
        robot.joint_velocities[0] = step as f64; // marks the step: value step × 0.05
        builder.set_previous_action([step as f64 * 0.01; 12]);
        proprios.push(builder.proprioception(&robot, &goals));
        last = builder.build(&robot, &goals, &Terrain::flat());
        let history = block(&last, &layout, "history");
        // Slot k (oldest first) holds the proprioception of step − 10 + k (clamped to step 0).
        for k in 0..10 {
            let source = (step as i64 - 10 + k as i64).max(0) as usize;
            let source = if step == 0 { 0 } else { source };
            assert_eq!(&history[k * 51..(k + 1) * 51], &proprios[source][..], "step {step} slot {k}");
        }
    }
    assert_eq!(last.len(), 1615);
}

#[test]
fn height_scan_over_a_known_step_agrees_from_both_sources() {
    let layout = Layout::standard();
    let terrain = Terrain { shapes: vec![Shape::Box { center: [1.5, 0.0, 0.1], half_extents: [1.0, 2.0, 0.1], rpy: [0.0; 3] }] };
    let grid = GridHeights { grid: ElevationGrid::sample(&terrain, [0.0, 0.0], 4.0, 0.02) };
    let robot = standing();
    let mut direct = ObservationBuilder::new(layout.clone());
    let mut mapped = ObservationBuilder::new(layout.clone());
    let a = direct.build(&robot, &GoalTracker::default(), &terrain);
    let b = mapped.build(&robot, &GoalTracker::default(), &grid);
    let scale = layout.block("heights").unwrap().scale as f32;
    for (k, (x, y)) in block(&a, &layout, "heights").iter().zip(block(&b, &layout, "heights")).enumerate() {
        let [forward, _] = acro_terrain::scan::scan_point_local(k);
        // Within one map cell of the step edge (x = 0.5) bilinear interpolation blends the two levels.
        if (forward - 0.5).abs() > 0.03 {
            assert!((x - y).abs() / scale < 0.01, "point {k}: direct {x}, grid map {y}");
        }
    }
    // And the step reads as 0.2 m higher than the ground: (0.55 − 0.5 − 0.2) × 5.
    let on_step = block(&a, &layout, "heights")[33 * 31 + 15];
    assert!((on_step - (-0.75)).abs() < 1e-5, "{on_step}");
}

#[test]
fn unknown_cells_read_as_nominal_ground() {
    let terrain = Terrain::flat();
    let mut grid = ElevationGrid::sample(&terrain, [0.0, 0.0], 1.0, 0.1);
    grid.data.iter_mut().for_each(|v| *v = f32::NAN);
    let heights = GridHeights { grid };
    assert_eq!(heights.height(0.0, 0.0), None);
    assert_eq!(Layout::standard().height_value(None), 0.0);
    // Off the map: unknown too.
    assert_eq!(heights.height(5.0, 0.0), None);
}

#[test]
fn goals_advance_when_reached_or_passed() {
    let mut goals = GoalTracker::new(vec![[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 1.0, 0.0]]);
    goals.update([0.8, 0.1, 0.5]);
    assert_eq!(goals.next_index(), 1);
    goals.update([2.2, 0.6, 0.5]); // passed the second goal without touching it
    assert_eq!(goals.next_index(), 2);
    goals.update([3.0, 0.9, 0.5]);
    assert!(goals.finished());
}

#[test]
fn masked_blocks_are_zero_now_and_in_the_history_and_the_rest_is_unchanged() {
    let masked = Layout::standard().with_masked(&["foot_contacts".into(), "heights".into()]).unwrap();
    let mut full = ObservationBuilder::new(Layout::standard());
    let mut ablated = ObservationBuilder::new(masked.clone());
    let goals = GoalTracker::new(vec![[2.0, 0.0, 0.0]]);
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for step in 0..3 {
        let mut robot = standing();
        robot.base_linear_velocity = [0.1 * step as f64, 0.0, 0.0];
        a = full.build(&robot, &goals, &Terrain::flat());
        b = ablated.build(&robot, &goals, &Terrain::flat());
    }
    let zeroed: Vec<std::ops::Range<usize>> = masked.masked_ranges().unwrap();
    let contacts = masked.block("foot_contacts").unwrap().offset;
    let history = masked.block("history").unwrap().offset;
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        let in_history_contacts = i >= history && (i - history) % PROPRIO_SIZE >= contacts && (i - history) % PROPRIO_SIZE < contacts + 4;
        if zeroed.iter().any(|r| r.contains(&i)) || in_history_contacts {
            assert_eq!(*y, 0.0, "entry {i} is masked");
        } else {
            assert_eq!(x, y, "entry {i} is not masked");
        }
    }
    assert!(a[contacts..contacts + 4].iter().all(|c| *c == 1.0), "the full builder sees the contacts");
    // A mask travels with the layout's JSON; an unmasked layout's JSON is as it was.
    assert_eq!(Layout::from_json(&masked.to_json()).unwrap(), masked);
    assert!(!Layout::standard().to_json().contains("masked"));
    assert_eq!(Layout::standard().first_difference(&masked), None, "a mask is not a different input layout");
    let err = Layout::standard().with_masked(&["eyes".into()]).unwrap_err();
    let err = err.to_string();
    assert!(err.contains("'eyes'") && err.contains("joint_pos"), "{err}");
}

/// policy_models/FORMAT.md's worked example, value for value.
#[test]
fn the_format_documents_worked_example_holds() {
    let layout = Layout::standard();
    let mut builder = ObservationBuilder::new(layout.clone());
    let robot = RobotInput { base_position: [0.5, 0.0, 0.55], ..standing() };
    let goals = GoalTracker::new(vec![[1.2, 0.0, 0.0], [3.4, 0.0, 0.0]]);
    let obs = builder.build(&robot, &goals, &Terrain::flat());
    assert_eq!(block(&obs, &layout, "heading"), [0.0, 0.0]);
    assert_eq!(block(&obs, &layout, "velocity_command"), [1.2]);
    assert!(block(&obs, &layout, "joint_pos").iter().chain(block(&obs, &layout, "previous_action")).all(|v| *v == 0.0));
    assert_eq!(block(&obs, &layout, "foot_contacts"), [1.0; 4]);
    assert!(block(&obs, &layout, "heights").iter().all(|v| (*v - 0.25).abs() < 1e-6), "{:?}", &block(&obs, &layout, "heights")[..3]);
    let proprio = &obs[..PROPRIO_SIZE];
    for k in 0..HISTORY_LENGTH {
        assert_eq!(&block(&obs, &layout, "history")[k * PROPRIO_SIZE..(k + 1) * PROPRIO_SIZE], proprio);
    }
}

#[test]
fn the_default_map_holds_every_scan_point_at_any_yaw_and_a_2_5_m_map_did_not() {
    use acro_terrain::grid_map::{ROBOT_MAP_LENGTH, ROBOT_MAP_RESOLUTION};
    use acro_terrain::scan::{SCAN_POINTS, scan};
    let flat = Terrain { shapes: vec![] };
    let base = [0.3, -0.2, 0.5];
    let fewest_on_map = |length: f64| {
        let heights = GridHeights { grid: ElevationGrid::sample(&flat, [base[0], base[1]], length, ROBOT_MAP_RESOLUTION) };
        (0..16).map(|k| scan(&heights, base, k as f64 * std::f64::consts::TAU / 16.0).iter().filter(|h| h.is_some()).count()).min().unwrap()
    };
    assert_eq!(fewest_on_map(ROBOT_MAP_LENGTH), SCAN_POINTS);
    assert!(fewest_on_map(2.5) < SCAN_POINTS, "{}", fewest_on_map(2.5));
}
