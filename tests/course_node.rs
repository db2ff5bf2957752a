//! The course node as a real process: scoring a robot that drives the
//! course (a scripted stand-in publishing /odometry through every gate),
//! and an evaluation of the shipped stand-still policy on the real sim.

mod support;

use acro_msgs::acrobotics_msgs::{BarkourScore, CourseEvent};
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::std_msgs::{Header, StringMsg};
use acro_node::{AcroNode, NodeSettings, QosPreset};
use std::process::Command;
use std::time::{Duration, Instant};
use support::*;

fn course_file() -> std::path::PathBuf {
    repo_root().join("launch_configs/courses/barkour_adapted.toml")
}

#[test]
fn a_robot_through_every_gate_completes_and_is_scored_by_its_time() {
    let domain = 59;
    let out = scratch_dir("course_scripted");
    let mut course = command_in_domain(acro(), domain);
    course.args(["course", "--course", course_file().to_str().unwrap(), "--runs", "1", "--speed", "0.6", "--output-dir", out.to_str().unwrap(), "--label", "scripted"]);
    let course_node = ChildGuard::spawn("acro course", course);

    let layout = acro_terrain::course::CourseFile::from_file(&course_file()).unwrap().build().unwrap();
    let mut path = vec![[layout.start[0], layout.start[1], 1.5]];
    path.extend(layout.gates.iter().map(|g| [g.center()[0], g.center()[1], 1.5]));
    let end = *path.last().unwrap();
    path.push([end[0] + 0.5, end[1], 1.5]);

    let runtime = tokio::runtime::Runtime::new().unwrap();
    let (score, events) = runtime.block_on(async move {
        let mut settings = NodeSettings::new("scripted_robot");
        settings.domain_id = Some(domain);
        let mut node = AcroNode::new(settings).unwrap();
        let odometry = node.publisher::<Odometry>("/odometry", QosPreset::SensorData).unwrap();
        let reset = node.subscribe::<StringMsg>("/sim/reset", QosPreset::Command).unwrap();
        let scores = node.subscribe::<BarkourScore>("/course/score", QosPreset::Latched).unwrap();
        let events = node.subscribe::<CourseEvent>("/course/events", QosPreset::Default).unwrap();
        tokio::time::timeout(Duration::from_secs(30), reset.recv()).await.expect("the course node resets the sim first");
        // Drive the path at 0.6 m/s in sim time, 10x faster than real time.
        let mut t = 0.0f64;
        let publish = |t: f64, p: [f64; 3]| {
            let mut o = Odometry { header: Header::new(Time::from_secs_f64(t), "odom"), child_frame_id: "base".into(), ..Default::default() };
            o.pose.pose.position.x = p[0];
            o.pose.pose.position.y = p[1];
            o.pose.pose.position.z = p[2];
            odometry.publish(o);
        };
        for _ in 0..20 {
            publish(0.0, path[0]);
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        let mut seen = Vec::new();
        for w in path.windows(2) {
            let length = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
            let steps = (length / 0.6 / 0.005).ceil() as usize;
            for k in 1..=steps {
                let f = k as f64 / steps as f64;
                t += length / 0.6 / steps as f64;
                publish(t, [w[0][0] + f * (w[1][0] - w[0][0]), w[0][1] + f * (w[1][1] - w[0][1]), 1.5]);
                if k % 10 == 0 {
                    tokio::time::sleep(Duration::from_millis(5)).await;
                }
                while let Some((e, _)) = events.try_recv() {
                    seen.push(e);
                }
            }
        }
        let score = tokio::time::timeout(Duration::from_secs(20), scores.recv()).await.ok().map(|(s, _)| s);
        tokio::time::sleep(Duration::from_millis(300)).await;
        while let Some((e, _)) = events.try_recv() {
            seen.push(e);
        }
        drop((odometry, reset, scores, events));
        node.close().await;
        (score, seen)
    });
    let (ok, stdout, stderr) = course_node.finish(Duration::from_secs(30));
    assert!(ok, "{stdout}\n{stderr}");
    let score = score.unwrap_or_else(|| panic!("no /course/score\n{stdout}\n{stderr}"));
    assert!(score.completed, "{score:?}");
    assert_eq!(score.gates_passed, score.gates_total);
    assert_eq!((score.trips, score.obstacles_failed, score.obstacles_completed), (0, 0, 5));
    assert!((score.expected_time - 30.0).abs() < 1e-9);
    let expected = 1.0 - 0.01 * (score.run_time - 30.0).abs();
    assert!((score.score - expected).abs() < 1e-9, "{} vs {expected}", score.score);
    let gates = events.iter().filter(|e| e.kind == CourseEvent::GATE_PASSED).count();
    assert_eq!(gates as u32, score.gates_total, "one event per gate");
    assert!(events.iter().any(|e| e.kind == CourseEvent::FINISH));
    assert!(stdout.contains("Completion (%)") && stdout.contains("100.00"), "{stdout}");
    for file in ["run_000.json", "summary.json", "runs.csv", "trajectories.png"] {
        assert!(out.join(file).exists(), "{file} missing");
    }
}

/// `runs` of `model` twice: live (sim, policy and course node as processes
/// on DDS, lock-step) into the first folder, and with `acro eval` (no DDS)
/// into the second; and the course node's output.
fn live_and_in_process(domain: u16, model: &str, label: &str, runs: u32, timeout_factor: f64) -> (std::path::PathBuf, std::path::PathBuf, String) {
    let model = repo_root().join(model);
    let out = scratch_dir(&format!("course_eval_{label}"));
    let mut sim = command_in_domain(acro(), domain);
    sim.args(["sim", "--mode", "lockstep", "--course", course_file().to_str().unwrap()]);
    let _sim = ChildGuard::spawn("acro sim", sim);
    let mut policy = command_in_domain(acro(), domain);
    policy.args(["policy", "--mode", "lockstep", "--model", model.to_str().unwrap()]);
    let _policy = ChildGuard::spawn("acro policy", policy);
    let (runs, timeout_factor) = (runs.to_string(), timeout_factor.to_string());
    let mut course = command_in_domain(acro(), domain);
    course.args(["course", "--course", course_file().to_str().unwrap(), "--runs", &runs, "--timeout-factor", &timeout_factor, "--output-dir", out.to_str().unwrap(), "--label", label]);
    let stdout = run_ok("acro course", course, Duration::from_secs(120));
    let eval_out = scratch_dir(&format!("course_eval_{label}_inprocess"));
    let mut eval = Command::new(acro());
    eval.args(["eval", "--model", model.to_str().unwrap(), "--course", course_file().to_str().unwrap()]);
    eval.args(["--runs", &runs, "--timeout-factor", &timeout_factor, "--output-dir", eval_out.to_str().unwrap(), "--label", label]);
    run_ok("acro eval", eval, Duration::from_secs(120));
    (out, eval_out, stdout)
}

fn csv_rows(dir: &std::path::Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(dir.join("runs.csv")).unwrap().lines().skip(1).map(|l| l.split(',').map(String::from).collect()).collect()
}

/// The live runs are `acro eval`'s, run by run: the same seeds and speeds
/// give the same gates, trips and end, to one 5 ms step; the mean squared
/// torque to `torque_tolerance` (relative).
fn assert_same_runs(live: &std::path::Path, in_process: &std::path::Path, torque_tolerance: f64) {
    let (dds, direct) = (csv_rows(live), csv_rows(in_process));
    assert_eq!(dds.len(), direct.len());
    for (a, b) in dds.iter().zip(&direct) {
        // run, completed, score, (run_time), expected_time, commanded_speed, gates, gates_total, obstacles, failed, trips, ..., end_reason
        for column in [0, 1, 2, 4, 5, 6, 7, 8, 9, 10, 13] {
            assert_eq!(a[column], b[column], "column {column}: DDS {a:?} vs eval {b:?}");
        }
        let close = |column: usize, tolerance: f64| {
            let (x, y): (f64, f64) = (a[column].parse().unwrap(), b[column].parse().unwrap());
            assert!((x - y).abs() <= tolerance * x.abs().max(1.0), "column {column}: DDS {x} vs eval {y}");
        };
        close(3, 0.002); // run time (one 5 ms step)
        // Mean torque squared: the DDS path pairs each odometry with the
        // joint state of the same step; only a lost best-effort sample can
        // move it.
        close(11, torque_tolerance);
        close(12, 0.05); // trajectory length (best-effort samples may be missed)
    }
}

#[test]
fn an_evaluation_of_the_stand_still_policy_on_the_sim_scores_zero() {
    let started = Instant::now();
    let (out, eval_out, stdout) = live_and_in_process(60, "policy_models/stand_still.onnx", "stand_still", 3, 0.1);
    assert!(stdout.contains("stand_still") && stdout.contains("0.00"), "{stdout}");
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["runs"], 3);
    assert_eq!(summary["completion_percent"], 0.0);
    assert!(summary["mean_torque_squared"].is_null());
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4);
    // Each run: a fresh seed, a speed from [0.4, 0.8], a timeout.
    for (k, line) in csv.lines().skip(1).enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        let speed: f64 = fields[5].parse().unwrap();
        assert!((0.4..=0.8).contains(&speed), "run {k}: {line}");
        assert!(line.contains("timeout"), "run {k}: {line}");
    }
    assert!(started.elapsed() < Duration::from_secs(240));
    // acro eval (no DDS) gives the same metrics for the same seed.
    assert_same_runs(&out, &eval_out, 0.01);
}

/// A walking actor's runs after the first as well: each starts as `acro
/// eval`'s do, with no history or action of the run before, no targets
/// answering its last state, and its own speed and goals from the first step.
#[test]
fn a_walking_actors_live_runs_are_acro_evals_run_by_run() {
    let (out, eval_out, _) = live_and_in_process(65, "policy_models/cpu_small/policy.onnx", "cpu_small", 4, 0.3);
    let rows = csv_rows(&out);
    assert!(rows.iter().any(|r| r[13].contains("fell")), "the walking actor falls at the table: {rows:?}");
    // A walking robot's torques swing within a stride and peak at a fall,
    // so one lost sample moves their mean more than a standing robot's
    // (1.6 % seen under load, with every other column equal).
    assert_same_runs(&out, &eval_out, 0.05);
}

#[test]
fn several_models_run_the_same_runs_and_give_one_table_row_each() {
    let out = scratch_dir("course_eval_compare");
    let stand_still = repo_root().join("policy_models/stand_still.onnx");
    let shipped = repo_root().join("policy_models/cpu_small/policy.onnx");
    let mut eval = Command::new(acro());
    eval.args(["eval", "--model", stand_still.to_str().unwrap(), shipped.to_str().unwrap(), "--course", course_file().to_str().unwrap()]);
    eval.args(["--runs", "2", "--timeout-factor", "0.1", "--output-dir", out.to_str().unwrap()]);
    let stdout = run_ok("acro eval, two models", eval, Duration::from_secs(180));
    let table: Vec<&str> = stdout.lines().filter(|l| l.starts_with("stand_still ") || l.starts_with("cpu_small ")).collect();
    assert!(table.len() >= 2, "one row per model in the printed table:\n{stdout}");

    let csv = std::fs::read_to_string(out.join("comparison.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.iter().map(|r| r[0]).collect::<Vec<_>>(), ["\"stand_still\"", "\"cpu_small\""], "{csv}");
    let png = std::fs::read(out.join("comparison.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"), "comparison.png");
    // The image grows with the rows: 130 px plus 30 per model (IHDR height).
    assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 130 + 30 * 2, "comparison.png: a row per model");
    let runs = |label: &str| -> Vec<Vec<String>> { std::fs::read_to_string(out.join(label).join("runs.csv")).unwrap().lines().skip(1).map(|l| l.split(',').map(String::from).collect()).collect() };
    let (a, b) = (runs("stand_still"), runs("cpu_small"));
    assert_eq!((a.len(), b.len()), (2, 2));
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x[5], y[5], "the same commanded speed for both models in each run");
    }
    // Each model's row is its own summary, not a copy of the other's.
    for (row, label) in rows.iter().zip(["stand_still", "cpu_small"]) {
        let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join(label).join("summary.json")).unwrap()).unwrap();
        assert_eq!(row[1].parse::<u64>().unwrap(), summary["runs"].as_u64().unwrap());
        assert!((row[3].parse::<f64>().unwrap() - summary["mean_score"].as_f64().unwrap()).abs() < 1e-4, "{label}");
        assert!((row[7].parse::<f64>().unwrap() - summary["mean_trips"].as_f64().unwrap()).abs() < 1e-3, "{label}");
        assert!((row[8].parse::<f64>().unwrap() - summary["mean_trajectory_length"].as_f64().unwrap()).abs() < 1e-3, "{label}");
    }
    // Neither completes, but the walking actor goes further than the one that stands.
    let path = |row: &Vec<&str>| row[8].parse::<f64>().unwrap();
    assert!(path(&rows[1]) > path(&rows[0]) + 0.2, "{csv}");

    // A model that cannot be loaded is refused by name before any run.
    let bad = scratch_dir("course_eval_compare_bad");
    let mut eval = Command::new(acro());
    eval.args(["eval", "--model", stand_still.to_str().unwrap(), "/nowhere/model.onnx", "--course", course_file().to_str().unwrap(), "--runs", "1", "--output-dir", bad.to_str().unwrap()]);
    let output = eval.output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success() && stderr.contains("/nowhere/model.onnx"), "{stderr}");
    assert!(!bad.join("stand_still").exists(), "no run before every model loaded");
}

#[test]
fn a_sim_killed_mid_run_leaves_the_run_aborted_not_a_fall() {
    let domain = 145;
    let dir = scratch_dir("course_sim_killed");
    let mut sim = command_in_domain(acro(), domain);
    sim.args(["sim", "--mode", "lockstep", "--course", course_file().to_str().unwrap()]);
    let sim = ChildGuard::spawn("acro sim", sim);
    let mut policy = command_in_domain(acro(), domain);
    policy.args(["policy", "--mode", "lockstep", "--model", repo_root().join("policy_models/paper_cpu_avg_7400_8000/policy.onnx").to_str().unwrap()]);
    let _policy = ChildGuard::spawn("acro policy", policy);
    let config = dir.join("course.toml");
    std::fs::write(&config, format!("course = '{}'\nruns = 1\ninput_timeout = 3.0\noutput_dir = '{}'\n", course_file().display(), dir.join("out").display())).unwrap();
    let mut course = command_in_domain(acro(), domain);
    course.args(["course", "--config", config.to_str().unwrap()]);
    let course = ChildGuard::spawn("acro course", course);
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let events = runtime.block_on(async {
        let mut settings = NodeSettings::new("course_observer");
        settings.domain_id = Some(domain);
        let mut node = AcroNode::new(settings).unwrap();
        let events = node.subscribe::<CourseEvent>("/course/events", QosPreset::Default).unwrap();
        let scores = node.subscribe::<BarkourScore>("/course/score", QosPreset::Latched).unwrap();
        let mut seen = Vec::new();
        // Kill the sim 3 s of wall time into the run.
        let started = loop {
            let (e, _) = tokio::time::timeout(Duration::from_secs(90), events.recv()).await.expect("the run starts");
            let start = e.kind == CourseEvent::START;
            seen.push(e);
            if start {
                break Instant::now();
            }
        };
        while started.elapsed() < Duration::from_secs(3) {
            if let Ok((e, _)) = tokio::time::timeout(Duration::from_millis(100), events.recv()).await {
                seen.push(e);
            }
        }
        sim.signal(9);
        let deadline = Instant::now() + Duration::from_secs(20);
        while !seen.iter().any(|e| e.kind == CourseEvent::ABORTED) && Instant::now() < deadline {
            if let Ok((e, _)) = tokio::time::timeout(Duration::from_millis(200), events.recv()).await {
                seen.push(e);
            }
        }
        assert!(scores.try_recv().is_none(), "an aborted run has no score");
        node.close().await;
        seen
    });
    let aborted = events.iter().find(|e| e.kind == CourseEvent::ABORTED).unwrap_or_else(|| panic!("no ABORTED event: {events:?}"));
    assert!(aborted.detail.contains("no /odometry for 3 s"), "{}", aborted.detail);
    assert!(aborted.run_time > 1.0, "the run had been going: {aborted:?}");
    assert!(!events.iter().any(|e| e.detail.starts_with("fall")), "{events:?}");
    let (ok, _, stderr) = course.finish(Duration::from_secs(20));
    assert!(!ok && stderr.contains("aborted") && stderr.contains("unscored"), "{stderr}");
}
