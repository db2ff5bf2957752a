use super::*;
use acro_terrain::course::CourseFile;

fn course() -> Course {
    let text = include_str!("../../../launch_configs/courses/barkour_adapted.toml");
    toml::from_str::<CourseFile>(text).unwrap().build().unwrap()
}

/// Samples at 200 Hz along straight lines through `waypoints` at `speed`.
fn drive(waypoints: &[[f64; 3]], speed: f64) -> Vec<Sample> {
    let mut samples = Vec::new();
    let mut t = 0.0;
    for w in waypoints.windows(2) {
        let (a, b) = (w[0], w[1]);
        let length = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let steps = ((length / speed) / 0.005).ceil().max(1.0) as usize;
        for k in 0..steps {
            let f = k as f64 / steps as f64;
            samples.push(Sample { time: t, base_position: [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])], joint_torques: vec![10.0; 12], ..Default::default() });
            t += length / speed / steps as f64;
        }
    }
    let last = *waypoints.last().unwrap();
    samples.push(Sample { time: t, base_position: last, joint_torques: vec![10.0; 12], ..Default::default() });
    samples
}

/// A path through every gate centre, high above everything (so table gates count).
fn perfect_path(course: &Course) -> Vec<[f64; 3]> {
    let mut points = vec![[course.start[0], course.start[1], 1.5]];
    for gate in &course.gates {
        let [x, y] = gate.center();
        points.push([x, y, 1.5]);
    }
    let end = *points.last().unwrap();
    points.push([end[0] + 0.3, end[1], 1.5]);
    points
}

fn score(samples: Vec<Sample>, speed: f64) -> RunMetrics {
    let mut scorer = RunScorer::new(course(), speed, ScoringConfig::default());
    for s in samples {
        scorer.update(s);
    }
    scorer.metrics()
}

#[test]
fn a_clean_run_scores_by_its_time() {
    let c = course();
    let path = perfect_path(&c);
    let samples = drive(&path, 0.6);
    let m = score(samples, 0.6);
    assert!(m.completed, "{m:?}");
    assert_eq!((m.trips, m.obstacles_failed, m.obstacles_completed), (0, 0, 5));
    assert_eq!(m.gates_passed, m.gates_total);
    assert!((m.expected_time - 30.0).abs() < 1e-9);
    let expected_score = 1.0 - 0.01 * (m.run_time - 30.0).abs();
    assert!((m.score - expected_score).abs() < 1e-9, "{} vs {expected_score}", m.score);
    assert!(m.score > 0.5);
    assert!((m.mean_torque_squared - 1200.0).abs() < 1e-9);
    assert!(m.obstacle_progress.iter().all(|(_, p)| *p == 1.0));
}

#[test]
fn a_trip_costs_a_tenth_and_is_counted_once() {
    let c = course();
    let mut samples = drive(&perfect_path(&c), 0.6);
    for s in samples.iter_mut().skip(400).take(50) {
        s.body_contacts = vec!["LF_SHANK".into()];
    }
    let clean = score(drive(&perfect_path(&c), 0.6), 0.6);
    let m = score(samples, 0.6);
    assert_eq!(m.trips, 1);
    assert!((clean.score - m.score - 0.1).abs() < 1e-9);
}

#[test]
fn skipping_the_weave_fails_it() {
    let c = course();
    // Straight down the centre line: no weave gates, the rest passed.
    let mut path = vec![[c.start[0], 0.0, 1.5]];
    for gate in c.gates.iter().filter(|g| g.obstacle != "weave_poles") {
        let [x, y] = gate.center();
        path.push([x, y, 1.5]);
    }
    let end = *path.last().unwrap();
    path.push([end[0] + 0.3, end[1], 1.5]);
    let m = score(drive(&path, 0.6), 0.6);
    assert!(m.completed);
    assert_eq!(m.obstacles_failed, 1);
    let weave = m.obstacle_progress.iter().find(|(n, _)| n == "weave_poles").unwrap();
    assert_eq!(weave.1, 0.0);
    assert!((m.score - (1.0 - 0.01 * (m.run_time - m.expected_time).abs() - 0.1)).abs() < 1e-9);
}

#[test]
fn a_run_that_stops_scores_zero_and_times_out() {
    let c = course();
    let stand: Vec<Sample> = (0..(80.0 / 0.005) as usize).map(|k| Sample { time: k as f64 * 0.005, base_position: [c.start[0], 0.0, 0.55], ..Default::default() }).collect();
    let m = score(stand, 0.6);
    assert!(!m.completed);
    assert_eq!(m.score, 0.0);
    assert!(m.end_reason.starts_with("timeout"), "{}", m.end_reason);
}

#[test]
fn a_table_gate_needs_the_base_on_top() {
    let c = course();
    // The same path, but at walking height: the table gates never count.
    let low: Vec<[f64; 3]> = perfect_path(&c).into_iter().map(|[x, y, _]| [x, y, 0.5]).collect();
    let m = score(drive(&low, 0.6), 0.6);
    let table = m.obstacle_progress.iter().find(|(n, _)| n == "start_table").unwrap();
    assert_eq!(table.1, 0.0);
    assert!(!m.completed, "the finish is on the end table");
}

#[test]
fn evaluation_table_has_the_paper_columns() {
    let c = course();
    let good = score(drive(&perfect_path(&c), 0.6), 0.6);
    let bad = score(vec![Sample::default(), Sample { time: 100.0, ..Default::default() }], 0.6);
    let summary = evaluation::summarize(&[good.clone(), good.clone(), bad]);
    assert!((summary.completion_percent - 200.0 / 3.0).abs() < 1e-9);
    assert!((summary.mean_score - 2.0 * good.score / 3.0).abs() < 1e-9);
    assert!(summary.score_interval.0 < summary.mean_score && summary.score_interval.1 > summary.mean_score);
    assert_eq!(summary.mean_torque_squared, Some(1200.0));
    let text = evaluation::table(&summary, "stand_still");
    assert!(text.contains("Completion (%)") && text.contains("66.67"), "{text}");
    assert_eq!(evaluation::csv(&[good]).lines().count(), 2);
}

/// Length of the path up to the finish gate (the last gate).
fn length_to_finish(path: &[[f64; 3]]) -> f64 {
    // perfect_path ends with the last gate centre, then 0.3 m beyond it.
    path[..path.len() - 1].windows(2).map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt()).sum()
}

#[test]
fn hand_computed_scores_of_synthetic_runs() {
    let c = course();
    let path = perfect_path(&c);
    let v_cmd = 0.6;
    let expected = 18.0 / v_cmd;
    let to_finish = length_to_finish(&path);
    // Perfect: reaches the finish exactly at E(t_command): R = 1.0.
    let perfect = score(drive(&path, to_finish / expected), v_cmd);
    assert!(perfect.completed);
    assert!((perfect.score - 1.0).abs() < 1e-3, "{}", perfect.score);
    // 10 s slow: R = 0.9.
    let slow = score(drive(&path, to_finish / (expected + 10.0)), v_cmd);
    assert!((slow.score - 0.9).abs() < 1e-3, "{}", slow.score);
    // One trip: 0.9 − 0.1 on the slow run.
    let mut tripped = drive(&path, to_finish / (expected + 10.0));
    for s in tripped.iter_mut().skip(2000).take(20) {
        s.pitch = 1.0;
    }
    let tripped = score(tripped, v_cmd);
    assert_eq!(tripped.trips, 1);
    assert!((tripped.score - 0.8).abs() < 1e-3, "{}", tripped.score);
    // A fall before the end table: the run ends there and scores 0.
    let mut fall = drive(&path, 0.6);
    let at = fall.iter().position(|s| s.base_position[0] > 15.5).unwrap();
    fall[at].roll = 1.5;
    let fall = score(fall, v_cmd);
    assert!(!fall.completed && fall.score == 0.0 && fall.end_reason.starts_with("fell"), "{fall:?}");
    assert!(fall.obstacles_completed == 4, "{fall:?}");
    // A run that never starts: no samples at all.
    let never = RunScorer::new(course(), v_cmd, ScoringConfig::default()).metrics();
    assert!(!never.completed && never.score == 0.0 && never.gates_passed == 0);
}

#[test]
fn course_gates_sit_over_the_obstacles_they_belong_to() {
    let c = course();
    let file: CourseFile = toml::from_str(include_str!("../../../launch_configs/courses/barkour_adapted.toml")).unwrap();
    for gate in &c.gates {
        let [x, y] = gate.center();
        let h = c.terrain.height_at(x, y);
        let spec = file.obstacles.iter().find(|o| match o {
            acro_terrain::course::ObstacleSpec::Table { name, .. }
            | acro_terrain::course::ObstacleSpec::WeavePoles { name, .. }
            | acro_terrain::course::ObstacleSpec::AFrame { name, .. }
            | acro_terrain::course::ObstacleSpec::BroadJump { name, .. } => *name == gate.obstacle,
        });
        match spec.expect("gate of a known obstacle") {
            acro_terrain::course::ObstacleSpec::Table { height, .. } => assert_eq!(h, *height, "{gate:?} over its table"),
            acro_terrain::course::ObstacleSpec::BroadJump { height, .. } => assert_eq!(h, *height, "{gate:?} over the landing board"),
            acro_terrain::course::ObstacleSpec::AFrame { height, .. } => {
                // The apex gate is on top, the exit gate past the frame on the ground.
                assert!(h == *height || h == 0.0, "{gate:?} at height {h}");
            }
            acro_terrain::course::ObstacleSpec::WeavePoles { spread, radius, .. } => {
                // Each weave gate starts at its pole's outer edge.
                let pole_top = c.terrain.height_at(gate.a[0], gate.a[1] - gate.a[1].signum() * (radius + 0.001));
                assert!(pole_top > 1.0, "{gate:?}: no pole next to it");
                assert!((gate.a[1].abs() - (spread + radius)).abs() < 1e-9);
                assert_eq!(h, 0.0, "the weave is walked on the ground");
            }
        }
    }
}

#[test]
fn a_run_is_put_beside_its_models_evaluation() {
    let reference: crate::evaluation::EvaluationSummary = serde_json::from_str(
        r#"{"runs": 30, "completion_percent": 86.66666666666667, "mean_score": 0.11973, "score_interval": [-0.06388, 0.30335],
            "mean_torque_squared": 6884.9, "mean_trips": 7.0, "mean_trajectory_length": 25.9}"#,
    )
    .unwrap();
    let mut this = reference.clone();
    this.runs = 1;
    this.mean_score = 0.091;
    let line = crate::evaluation::against_reference(&this, &reference, "acro eval, seeds 1-30");
    assert_eq!(line, "this run: score 0.09; the model's 30 runs (acro eval, seeds 1-30): completion 86.7 %, score 0.12 [-0.06, 0.30] (90 % of runs), 7.0 trips per run");
    // A summary with a field this build does not know is refused, not half read.
    assert!(serde_json::from_str::<crate::evaluation::EvaluationSummary>(r#"{"runs": 1, "extra": 0}"#).is_err());
}
