use super::*;
use crate::sensing::quaternion_from_rpy;
use acro_obs::{GridHeightsRef, RobotInput, roll_pitch_yaw};
use acro_terrain::scan::HeightSource;
use acro_terrain::{Shape, Terrain};

fn standing(x: f64) -> RobotInput {
    RobotInput { base_orientation: [0.0, 0.0, 0.0, 1.0], base_position: [x, 0.0, 0.6], joint_positions: [0.3; 12], velocity_command: 0.6, ..Default::default() }
}

#[test]
fn every_named_profile_loads_and_a_bad_one_is_refused_with_its_reason() {
    for name in PROFILE_NAMES {
        RealismProfile::load(name).unwrap();
    }
    assert!(RealismProfile::load("ideal").unwrap().is_ideal());
    let err = RealismProfile::load("realistic").unwrap_err().to_string();
    assert!(err.contains("not one of ideal, full"), "{err}");
    let dir = std::env::temp_dir().join(format!("acro_realism_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[delay]\ntargets_ms = 250\n").unwrap();
    assert!(RealismProfile::load(bad.to_str().unwrap()).unwrap_err().to_string().contains("delay.targets_ms = 250"));
    std::fs::write(&bad, "[delay]\ntarget_ms = 5\n").unwrap();
    assert!(RealismProfile::load(bad.to_str().unwrap()).unwrap_err().to_string().contains("unknown field"));
    std::fs::write(&bad, "[joint_encoders]\nposition_std = 0.002\n[delay]\ntargets_ms = 20\n").unwrap();
    let mine = RealismProfile::load(bad.to_str().unwrap()).unwrap();
    assert_eq!(mine.joint_encoders.unwrap().position_std, 0.002);
    assert_eq!(mine.delay_steps(0.005), 4);
    let names: Vec<String> = mine.conditions().into_iter().map(|(n, _)| n).collect();
    assert_eq!(names, ["ideal", "joint_encoders", "delay", "all"]);
    let full: Vec<String> = RealismProfile::full().conditions().into_iter().map(|(n, _)| n).collect();
    assert_eq!(full, ["ideal", "joint_encoders", "imu", "odometry", "elevation_map", "delay", "all"]);
}

#[test]
fn the_ideal_profile_reads_the_truth() {
    let mut p = Perception::new(&RealismProfile::default(), 3);
    let truth = RobotInput { base_linear_velocity: [0.5, 0.1, 0.0], joint_velocities: [1.0; 12], ..standing(1.0) };
    let seen = p.sense(&truth);
    for (a, b) in seen.base_orientation.iter().zip(truth.base_orientation) {
        assert!((a - b).abs() < 1e-12);
    }
    assert_eq!(RobotInput { base_orientation: truth.base_orientation, ..seen }, truth);
}

#[test]
fn encoder_noise_has_the_profile_deviation_and_the_same_seed_gives_the_same_readings() {
    let profile = RealismProfile::load("joint_encoders").unwrap();
    let std = profile.joint_encoders.unwrap().position_std;
    let mut p = Perception::new(&profile, 7);
    let truth = standing(0.0);
    let errors: Vec<f64> = (0..2000).flat_map(|_| p.sense(&truth).joint_positions.map(|q| q - 0.3)).collect();
    let measured = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    assert!((measured / std - 1.0).abs() < 0.05, "{measured} against {std}");
    let (mut a, mut b) = (Perception::new(&profile, 9), Perception::new(&profile, 9));
    assert_eq!(a.sense(&truth), b.sense(&truth));
    assert_ne!(Perception::new(&profile, 10).sense(&truth), a.sense(&truth));
}

#[test]
fn the_imu_bias_is_drawn_per_run_and_held_through_it() {
    let profile = RealismProfile { imu: Some(ImuNoise { gyro_std: 0.0, tilt_std: 0.0, ..ImuNoise::default() }), ..Default::default() };
    let mut p = Perception::new(&profile, 1);
    let first = p.sense(&standing(0.0));
    let later = p.sense(&standing(0.0));
    assert_eq!(first.base_angular_velocity, later.base_angular_velocity);
    assert!(first.base_angular_velocity.iter().any(|w| w.abs() > 1e-6));
    let [roll, pitch, _] = roll_pitch_yaw(first.base_orientation);
    assert!(roll.abs() > 1e-7 && roll.abs() < 0.05 && pitch.abs() < 0.05);
    p.reset(2);
    assert_ne!(p.sense(&standing(0.0)).base_angular_velocity, first.base_angular_velocity);
}

#[test]
fn odometry_drift_grows_with_distance_and_not_standing_still() {
    let profile = RealismProfile::load("odometry_drift").unwrap();
    let drift = profile.odometry.unwrap().position_drift;
    let mut errors = Vec::new();
    for seed in 0..200 {
        let mut p = Perception::new(&profile, seed);
        for _ in 0..50 {
            p.sense(&standing(0.0));
        }
        assert_eq!(p.pose().estimated, [0.0, 0.0, 0.6], "no drift standing still");
        for step in 0..=1000 {
            p.sense(&standing(step as f64 * 0.02));
        }
        let e = p.pose();
        errors.push(((e.estimated[0] - e.truth[0]).powi(2) + (e.estimated[1] - e.truth[1]).powi(2)).sqrt());
    }
    // 20 m at 2 %: the error's spread is about 0.4 m (in each of two axes,
    // with the yaw's share on top).
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    assert!(rms > 20.0 * drift && rms < 20.0 * drift * 3.0, "rms position error after 20 m: {rms} m");
}

#[test]
fn a_localised_estimate_keeps_its_error_bounded_however_far_the_robot_goes() {
    let profile = RealismProfile::load("odometry").unwrap();
    let o = profile.odometry.unwrap();
    assert_eq!(o.estimator, Estimator::Localised);
    let rms = |metres: usize| {
        let errors: Vec<f64> = (0..300)
            .map(|seed| {
                let mut p = Perception::new(&profile, seed);
                for step in 0..=metres * 50 {
                    p.sense(&standing(step as f64 * 0.02));
                }
                let e = p.pose();
                e.estimated[0] - e.truth[0]
            })
            .collect();
        (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt()
    };
    let (short, long) = (rms(2), rms(60));
    for r in [short, long] {
        assert!((r / o.localisation_position_std - 1.0).abs() < 0.2, "rms x error {r} m against {}", o.localisation_position_std);
    }
}

#[test]
fn rpy_round_trips() {
    for (r, p, y) in [(0.1, -0.2, 0.3), (-0.5, 0.4, -2.9), (0.0, 0.0, 3.1)] {
        let back = roll_pitch_yaw(quaternion_from_rpy(r, p, y));
        for (a, b) in back.iter().zip([r, p, y]) {
            assert!((a - b).abs() < 1e-9, "{back:?} against {r} {p} {y}");
        }
    }
}

#[test]
fn the_delay_line_holds_each_set_for_its_steps() {
    let mut line = DelayLine::new(2, [0.0; 12]);
    line.push(0, [1.0; 12]);
    assert_eq!(line.at(0)[0], 0.0);
    assert_eq!(line.at(1)[0], 0.0);
    assert_eq!(line.at(2)[0], 1.0);
    line.push(4, [2.0; 12]);
    assert_eq!(line.at(5)[0], 1.0);
    assert_eq!(line.at(6)[0], 2.0);
    line.reset([3.0; 12]);
    assert_eq!(line.at(7)[0], 3.0);
    let mut none = DelayLine::new(0, [0.0; 12]);
    none.push(0, [1.0; 12]);
    assert_eq!(none.at(0)[0], 1.0);
}

/// A 0.55 m table 1.2 m deep, 1 m ahead of a robot standing on the ground.
fn table() -> Terrain {
    Terrain { shapes: vec![Shape::Box { center: [1.6, 0.0, 0.275], half_extents: [0.6, 0.6, 0.275], rpy: [0.0; 3] }] }
}

fn mapped(terrain: &Terrain, config: &ElevationMap, pose: &sensing::PoseEstimate) -> acro_terrain::grid_map::ElevationGrid {
    let mut mapper = ElevationMapper::new(config, 3.0, 0.04, 5);
    mapper.update(terrain, 0.0, 0.0, pose).clone()
}

#[test]
fn the_far_side_of_a_table_and_the_ground_behind_it_are_shadows() {
    let config = ElevationMap { range_noise: 0.0, ..ElevationMap::default() };
    let pose = sensing::PoseEstimate { truth: [0.0, 0.0, 0.55], estimated: [0.0, 0.0, 0.55], yaw_offset: 0.0 };
    let grid = mapped(&table(), &config, &pose);
    let map = GridHeightsRef(&grid);
    // The ground before the table and its front edge's top are seen, exactly.
    assert!((map.height(0.7, 0.0).unwrap()).abs() < 1e-6);
    assert!((map.height(1.1, 0.0).unwrap() - 0.55).abs() < 1e-6);
    // The sensors (0.6 m up) look over the 0.55 m top at a grazing angle, so
    // it is seen; the ground 0.3 m behind the table is not.
    assert!(map.height(2.5, 0.0).is_none(), "{:?}", map.height(2.5, 0.0));
    // Beside the table, nothing hides the ground.
    assert!(map.height(1.2, 1.2).is_some());
    // The policy's scan over a 0.3 m hurdle 0.2 m deep, 0.8 m ahead: the
    // ground behind it (up to 1.55 m) is a hole in the map, and the scan
    // reads it as unknown, not as a cliff.
    let hurdle = Terrain { shapes: vec![Shape::Box { center: [0.9, 0.0, 0.15], half_extents: [0.1, 0.5, 0.15], rpy: [0.0; 3] }] };
    let grid = mapped(&hurdle, &config, &pose);
    let heights = acro_terrain::scan::scan(&GridHeightsRef(&grid), pose.estimated, 0.0);
    let holes = heights.iter().filter(|h| h.is_none()).count();
    assert!(holes > 100 && holes < acro_terrain::scan::SCAN_POINTS / 3, "{holes} unknown scan points");
    assert!(heights.iter().flatten().all(|h| h.is_finite()));
}

#[test]
fn range_noise_grows_with_range_and_the_map_follows_the_odometry() {
    let config = ElevationMap::default();
    let pose = sensing::PoseEstimate { truth: [0.0, 0.0, 0.55], estimated: [0.0, 0.0, 0.55], yaw_offset: 0.0 };
    let grid = mapped(&Terrain::flat(), &config, &pose);
    let spread = |r0: f64, r1: f64| {
        let values: Vec<f64> = (0..grid.rows)
            .flat_map(|row| (0..grid.cols).map(move |col| (row, col)))
            .filter_map(|(row, col)| {
                let [x, y] = grid.cell_position(row, col);
                let r = x.hypot(y);
                let h = grid.at(row, col);
                (r > r0 && r < r1 && h.is_finite()).then_some(h as f64)
            })
            .collect();
        (values.iter().map(|h| h * h).sum::<f64>() / values.len() as f64).sqrt()
    };
    let (near, far) = (spread(0.5, 0.8), spread(1.2, 1.45));
    // (Fused returns: the many rays near a sensor average its noise down.)
    assert!(near > 0.0 && far > 1.5 * near, "height error near {near} m, far {far} m");
    // A drifted estimate: the same ground, 0.3 m off in x and 0.1 m up.
    let config = ElevationMap { range_noise: 0.0, ..ElevationMap::default() };
    let drifted = sensing::PoseEstimate { truth: [0.0, 0.0, 0.55], estimated: [0.3, 0.0, 0.65], yaw_offset: 0.0 };
    let grid = mapped(&table(), &config, &drifted);
    let map = GridHeightsRef(&grid);
    assert!((map.height(1.4, 0.0).unwrap() - 0.65).abs() < 1e-6, "the table's edge, moved with the estimate");
    assert!((map.height(0.9, 0.0).unwrap() - 0.1).abs() < 1e-6);
}

#[test]
fn the_exact_terrain_in_the_estimated_frame_is_where_the_estimate_puts_it() {
    let terrain = table();
    let pose = sensing::PoseEstimate { truth: [0.2, 0.1, 0.55], estimated: [0.5, -0.2, 0.6], yaw_offset: 0.3 };
    let seen = InEstimatedFrame { terrain: &terrain, pose };
    for w in [[1.3, 0.2], [0.5, 0.5], [2.1, -0.4]] {
        let h = terrain.height_at(w[0], w[1]);
        let o = pose.to_estimated([w[0], w[1], h]);
        assert!((seen.height(o[0], o[1]).unwrap() - o[2]).abs() < 1e-9, "{w:?}");
    }
}
