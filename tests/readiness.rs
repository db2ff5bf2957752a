//! `acro eval --realism`: the readiness report as a user runs it, with the
//! shipped model on the adapted course, and a bad profile refused at start.

mod support;

use std::process::Command;
use std::time::Duration;
use support::*;

fn course_file() -> std::path::PathBuf {
    repo_root().join("launch_configs/courses/barkour_adapted.toml")
}

fn shipped() -> std::path::PathBuf {
    repo_root().join("policy_models/paper_cpu_avg_7400_8000/policy.onnx")
}

fn csv_rows(path: &std::path::Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path).unwrap().lines().skip(1).map(|l| l.split(',').map(String::from).collect()).collect()
}

#[test]
fn the_readiness_report_runs_each_condition_with_both_actuators_and_its_ideal_pd_row_is_plain_eval() {
    let out = scratch_dir("readiness_report");
    let mut eval = Command::new(acro());
    eval.args(["eval", "--model", shipped().to_str().unwrap(), "--course", course_file().to_str().unwrap(), "--realism", "full", "--condition", "ideal", "elevation_map", "all"]);
    eval.args(["--runs", "2", "--timeout-factor", "0.15", "--output-dir", out.to_str().unwrap()]);
    let stdout = run_ok("acro eval --realism full", eval, Duration::from_secs(300));
    let rows = csv_rows(&out.join("readiness.csv"));
    let names: Vec<(String, String)> = rows.iter().map(|r| (r[0].clone(), r[1].clone())).collect();
    let expected: Vec<(String, String)> = ["pd", "anydrive_lstm"].iter().flat_map(|a| ["ideal", "elevation_map", "all"].iter().map(move |c| (a.to_string(), c.to_string()))).collect();
    assert_eq!(names, expected, "one row per actuator and condition:\n{stdout}");
    for (actuator, condition) in &expected {
        assert!(stdout.lines().any(|l| l.starts_with(actuator.as_str()) && l.contains(&format!("| {condition} "))), "{actuator} {condition} in the table:\n{stdout}");
    }
    assert!(std::fs::read(out.join("readiness.png")).unwrap().starts_with(b"\x89PNG"));
    // The ideal PD condition is plain `acro eval`, run for run.
    let plain_out = scratch_dir("readiness_plain");
    let mut plain = Command::new(acro());
    plain.args(["eval", "--model", shipped().to_str().unwrap(), "--course", course_file().to_str().unwrap(), "--runs", "2", "--timeout-factor", "0.15", "--output-dir", plain_out.to_str().unwrap()]);
    run_ok("acro eval", plain, Duration::from_secs(120));
    assert_eq!(csv_rows(&out.join("pd/ideal/runs.csv")), csv_rows(&plain_out.join("runs.csv")));
    // Under the full profile the same seeds give other runs: the policy
    // reads what the profile lets it sense.
    let all = csv_rows(&out.join("pd/all/runs.csv"));
    assert_ne!(all, csv_rows(&plain_out.join("runs.csv")));
    for row in &all {
        assert!(row.iter().all(|v| !v.contains("NaN") && !v.contains("inf")), "{row:?}");
    }
}

#[test]
fn a_bad_profile_or_condition_is_refused_before_any_run_with_the_reason() {
    let out = scratch_dir("readiness_refused");
    let refused = |args: &[&str], reason: &str| {
        let mut eval = Command::new(acro());
        eval.args(["eval", "--model", shipped().to_str().unwrap(), "--course", course_file().to_str().unwrap(), "--runs", "1", "--output-dir", out.to_str().unwrap()]);
        eval.args(args);
        let output = eval.output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{args:?} ran");
        assert!(stderr.contains(reason), "{args:?}: {stderr}");
        assert!(!out.join("readiness.csv").exists());
    };
    refused(&["--realism", "realistic"], "not one of ideal, full");
    let profile = out.join("slow.toml");
    std::fs::write(&profile, "[delay]\ntargets_ms = 500\n").unwrap();
    refused(&["--realism", profile.to_str().unwrap()], "delay.targets_ms = 500");
    std::fs::write(&profile, "[delay]\ntargets_ms = 20\n").unwrap();
    refused(&["--realism", profile.to_str().unwrap(), "--condition", "imu"], "condition 'imu' is not one of this profile's: ideal, delay");
}

/// The live sim under the full profile: `/odometry` and `/imu` carry what
/// the robot reads, `/ground_truth/odometry` the truth beside them, the
/// elevation map its ray-cast, noisy map.
#[test]
fn the_live_sim_publishes_what_the_robot_reads_and_the_truth_beside_it() {
    use acro_msgs::grid_map_msgs::GridMap;
    use acro_msgs::nav_msgs::Odometry;
    use acro_node::{AcroNode, NodeSettings, QosPreset};
    let domain = 181;
    let mut sim = command_in_domain(acro(), domain);
    sim.args(["sim", "--course", course_file().to_str().unwrap(), "--realism", "full", "--duration", "60"]);
    let _sim = ChildGuard::spawn("acro sim --realism full", sim);
    let terrain = acro_terrain::course::CourseFile::from_file(&course_file()).unwrap().build().unwrap().terrain;
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async {
        let mut settings = NodeSettings::new("realism_reader");
        settings.domain_id = Some(domain);
        let mut node = AcroNode::new(settings).unwrap();
        let odometry = node.subscribe::<Odometry>("/odometry", QosPreset::SensorData).unwrap();
        let truth = node.subscribe::<Odometry>("/ground_truth/odometry", QosPreset::SensorData).unwrap();
        let maps = node.subscribe::<GridMap>("/elevation_map", QosPreset::SensorData).unwrap();
        let wait = Duration::from_secs(20);
        let seconds = |o: &Odometry| o.header.stamp.to_nanos() as f64 * 1e-9;
        // Past the first half second, one estimate and the truth of one step.
        let mut estimate = tokio::time::timeout(wait, odometry.recv()).await.expect("/odometry").0;
        while seconds(&estimate) < 0.5 {
            estimate = tokio::time::timeout(wait, odometry.recv()).await.expect("/odometry").0;
        }
        let mut real = tokio::time::timeout(wait, truth.recv()).await.expect("/ground_truth/odometry").0;
        while real.header.stamp.to_nanos() < estimate.header.stamp.to_nanos() {
            real = tokio::time::timeout(wait, truth.recv()).await.expect("/ground_truth/odometry").0;
        }
        if real.header.stamp == estimate.header.stamp {
            let (a, b) = (&estimate.twist.twist.angular, &real.twist.twist.angular);
            assert!((a.x - b.x).abs() + (a.y - b.y).abs() + (a.z - b.z).abs() > 1e-6, "the gyro's bias and noise: {a:?} against {b:?}");
        }
        let standing = real.pose.pose.position.z;
        assert!((0.4..0.7).contains(&standing), "standing: {standing} m");
        // The map: the terrain to within the range noise, where it was seen.
        let message = tokio::time::timeout(wait, maps.recv()).await.expect("/elevation_map").0;
        let grid = acro_robot_io::grid_from_message(&message).unwrap();
        let (mut seen, mut off) = (0, 0.0f64);
        for row in 0..grid.rows {
            for col in 0..grid.cols {
                let h = grid.at(row, col);
                if h.is_finite() {
                    let [x, y] = grid.cell_position(row, col);
                    seen += 1;
                    off = off.max((h as f64 - terrain.height_at(x, y)).abs());
                }
            }
        }
        assert!(seen > grid.rows * grid.cols / 2, "{seen} of {} cells seen", grid.rows * grid.cols);
        assert!(off > 1e-4 && off < 0.6, "largest height error {off} m (cells on an edge read the other side)");
        drop((odometry, truth, maps));
        node.close().await;
    });
}
