//! What a finished run leaves, for `acro course` (over DDS) and `acro eval`
//! (in process) alike: the run line, the progress bar, and the report (the table on stdout; summary.json, runs.csv, run_NNN.json
//! and trajectories.png).

use crate::config::CourseConfig;
use crate::record::RunRecord;
use acro_scoring::RunMetrics;
use acro_scoring::evaluation::{self, EvaluationSummary};
use acro_terrain::course::Course;
use anyhow::{Context, Result};

/// The progress bar over an evaluation's runs (hidden without a terminal).
pub fn progress_bar(runs: u32, label: &str) -> indicatif::ProgressBar {
    let progress = indicatif::ProgressBar::new(runs as u64);
    progress.set_style(indicatif::ProgressStyle::with_template("{msg:>10} [{bar:30}] {pos}/{len} runs, {elapsed} (eta {eta})").expect("template").progress_chars("=> "));
    progress.set_message(label.to_string());
    progress
}

/// The run line printed after each run.
pub fn run_line(record: &RunRecord) -> String {
    let m = &record.metrics;
    format!(
        "run {}: {} score {:.3}, t_run {:.1} s (E {:.1} s at {:.2} m/s), gates {}/{}, trips {}, {}",
        record.run,
        if m.completed { "completed" } else { "not completed" },
        m.score,
        m.run_time,
        m.expected_time,
        m.commanded_speed,
        m.gates_passed,
        m.gates_total,
        m.trips,
        m.end_reason
    )
}

/// The table on stdout (with the configured reference evaluation's line
/// under it); summary.json, runs.csv, run_NNN.json and trajectories.png in
/// the output folder (shared by `acro course` and `acro eval`).
pub fn report(course: &Course, records: &[RunRecord], config: &CourseConfig) -> Result<EvaluationSummary> {
    let (label, dir) = (&config.label, &config.output_dir);
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    for record in records {
        let path = dir.join(format!("run_{:03}.json", record.run));
        std::fs::write(&path, serde_json::to_string_pretty(record)?).with_context(|| format!("cannot write {}", path.display()))?;
    }
    let metrics: Vec<RunMetrics> = records.iter().map(|r| r.metrics.clone()).collect();
    let summary = evaluation::summarize(&metrics);
    println!("{}", evaluation::table(&summary, label));
    if let (Some(reference), Some(path)) = (config.reference_summary()?, &config.reference) {
        println!("{}", evaluation::against_reference(&summary, &reference, &path.parent().unwrap_or(path).display().to_string()));
    }
    std::fs::write(dir.join("summary.json"), serde_json::to_string_pretty(&summary)?)?;
    std::fs::write(dir.join("runs.csv"), evaluation::csv(&metrics))?;
    let png = dir.join("trajectories.png");
    match crate::plot::trajectories(course, records, &png) {
        Ok(()) => println!("wrote {}, summary.json, runs.csv and run_*.json in {}", png.display(), dir.display()),
        Err(e) => tracing::warn!("no plot: {e}"),
    }
    Ok(summary)
}
