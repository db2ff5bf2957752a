//! `acro eval --realism <profile>`: the readiness report. The same runs
//! (the same seeds, so the same commanded speeds) under each of the
//! profile's perturbations alone and all of them together, with the ideal
//! PD and with the ANYdrive actuator network: one row per condition, how
//! much of the course survives each before a robot is risked on it.

use crate::config::CourseConfig;
use crate::eval::{EvalOptions, evaluate_loaded};
use crate::record::RunRecord;
use acro_model::ModelInfo;
use acro_physics::ActuatorModel;
use acro_policy::PolicyRuntime;
use acro_realism::RealismProfile;
use acro_scoring::evaluation::EvaluationSummary;
use anyhow::{Context, Result};
use std::path::Path;

/// One condition's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadinessRow {
    /// The actuator model.
    pub actuator: ActuatorModel,
    /// The condition: ideal, a perturbation's name, or all.
    pub condition: String,
    /// The paper's figures.
    pub summary: EvaluationSummary,
    /// Runs that got past the first gate (onto the start table).
    pub onto_start_table: usize,
    /// Mean gates passed per run.
    pub mean_gates: f64,
}

impl ReadinessRow {
    fn from_records(actuator: ActuatorModel, condition: &str, records: &[RunRecord], summary: EvaluationSummary) -> ReadinessRow {
        let n = records.len().max(1) as f64;
        ReadinessRow {
            actuator,
            condition: condition.to_string(),
            summary,
            onto_start_table: records.iter().filter(|r| r.metrics.gates_passed >= 1).count(),
            mean_gates: records.iter().map(|r| r.metrics.gates_passed as f64).sum::<f64>() / n,
        }
    }

    /// `actuator · condition`, the row's label in plots.
    pub fn label(&self) -> String {
        format!("{} · {}", self.actuator, self.condition)
    }
}

/// Runs the report; writes `readiness.csv`, `readiness.png` and each
/// condition's folder (`<actuator>/<condition>/`) into the output folder.
/// `only`: the conditions to run (all of them when empty); a name the
/// profile does not have is refused before the first run.
pub fn report(config: &CourseConfig, model: &Path, options: &EvalOptions, profile: &RealismProfile, actuators: &[ActuatorModel], only: &[String]) -> Result<Vec<ReadinessRow>> {
    let mut conditions = profile.conditions();
    if let Some(unknown) = only.iter().find(|name| !conditions.iter().any(|(c, _)| c == *name)) {
        anyhow::bail!("condition '{unknown}' is not one of this profile's: {}", conditions.iter().map(|(c, _)| c.as_str()).collect::<Vec<_>>().join(", "));
    }
    if !only.is_empty() {
        conditions.retain(|(c, _)| only.contains(c));
    }
    let mut runtime = PolicyRuntime::load_with(model, &ModelInfo::standard(), options.inference).with_context(|| format!("model {}", model.display()))?;
    let mut rows = Vec::new();
    for &actuator in actuators {
        for (condition, realism) in &conditions {
            println!("== {actuator} · {condition}");
            let config = CourseConfig { label: format!("{actuator}-{condition}"), output_dir: config.output_dir.join(actuator.to_string()).join(condition), ..config.clone() };
            let options = EvalOptions { actuator, realism: realism.clone(), render: false, ..options.clone() };
            let (records, summary) = evaluate_loaded(&config, &mut runtime, &options)?;
            rows.push(ReadinessRow::from_records(actuator, condition, &records, summary));
        }
    }
    let dir = &config.output_dir;
    println!("\nreadiness of {} ({} runs a condition, seeds {}..):\n{}", model.display(), config.runs, config.seed, table(&rows));
    std::fs::write(dir.join("readiness.csv"), csv(&rows)).with_context(|| format!("cannot write in {}", dir.display()))?;
    let labelled: Vec<(String, EvaluationSummary)> = rows.iter().map(|r| (r.label(), r.summary.clone())).collect();
    let png = dir.join("readiness.png");
    match crate::plot::comparison(&labelled, &png) {
        Ok(()) => println!("wrote {}, readiness.csv and a folder per condition in {}", png.display(), dir.display()),
        Err(e) => tracing::warn!("no plot: {e}"),
    }
    Ok(rows)
}

/// The completion of the first row (ideal, with the first actuator: the
/// ideal PD by default), the reference every row is held to.
fn reference(rows: &[ReadinessRow]) -> f64 {
    rows.first().map(|r| r.summary.completion_percent).unwrap_or(0.0)
}

/// One line per condition.
pub fn table(rows: &[ReadinessRow]) -> String {
    let reference = reference(rows);
    let mut out = format!(
        "{:<14} | {:<15} | {:>9} | {:>8} | {:>13} | {:>6} | {:>22} | {:>6}\n{}\n",
        "actuator",
        "condition",
        "completed",
        "vs first",
        "onto 1st gate",
        "gates",
        "Barkour score (90 %)",
        "trips",
        "-".repeat(116)
    );
    for r in rows {
        let s = &r.summary;
        let completed = (s.completion_percent / 100.0 * s.runs as f64).round() as usize;
        out.push_str(&format!(
            "{:<14} | {:<15} | {:>9} | {:>+8.1} | {:>13} | {:>6.2} | {:>5.2} [{:>5.2}, {:>5.2}] | {:>6.2}\n",
            r.actuator.to_string(),
            r.condition,
            format!("{completed}/{} ", s.runs),
            s.completion_percent - reference,
            format!("{}/{}", r.onto_start_table, s.runs),
            r.mean_gates,
            s.mean_score,
            s.score_interval.0,
            s.score_interval.1,
            s.mean_trips
        ));
    }
    out.push_str("(vs first: completion points against the first row)\n");
    out
}

/// One CSV row per condition.
pub fn csv(rows: &[ReadinessRow]) -> String {
    let mut out = String::from("actuator,condition,runs,completion_percent,completion_vs_first,onto_start_table,mean_gates,mean_score,score_interval_low,score_interval_high,mean_trips\n");
    let reference = reference(rows);
    for r in rows {
        let s = &r.summary;
        out.push_str(&format!(
            "{},{},{},{:.2},{:.2},{},{:.3},{:.4},{:.4},{:.4},{:.3}\n",
            r.actuator,
            r.condition,
            s.runs,
            s.completion_percent,
            s.completion_percent - reference,
            r.onto_start_table,
            r.mean_gates,
            s.mean_score,
            s.score_interval.0,
            s.score_interval.1,
            s.mean_trips
        ));
    }
    out
}
