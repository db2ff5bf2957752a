//! Many runs into the paper's table: completion %, mean score with a 90 %
//! prediction interval, mean Σ τ² of the successful runs.

use crate::RunMetrics;
use serde::{Deserialize, Serialize};

/// The paper's evaluation table over many runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluationSummary {
    /// Runs summarised.
    pub runs: usize,
    /// Share of runs that completed \[%\].
    pub completion_percent: f64,
    /// Mean Barkour score over all runs (0 for those that do not complete).
    pub mean_score: f64,
    /// 90 % prediction interval of a run's score: mean ± t(0.95, n−1)·s·√(1 + 1/n).
    pub score_interval: (f64, f64),
    /// Mean over successful runs of the mean Σ τ² [N² m²]; None without success.
    pub mean_torque_squared: Option<f64>,
    /// Mean trips per run.
    pub mean_trips: f64,
    /// Mean length of the base's path \[m\]: how far the runs went, which
    /// tells models apart where none completes.
    pub mean_trajectory_length: f64,
}

/// Student's t quantile at 0.95 for `dof` degrees of freedom (table; the
/// normal value beyond 30).
fn t95(dof: usize) -> f64 {
    const TABLE: [f64; 30] = [
        6.314, 2.920, 2.353, 2.132, 2.015, 1.943, 1.895, 1.860, 1.833, 1.812, 1.796, 1.782, 1.771, 1.761, 1.753, 1.746, 1.740, 1.734, 1.729, 1.725, 1.721, 1.717, 1.714, 1.711, 1.708, 1.706, 1.703,
        1.701, 1.699, 1.697,
    ];
    if dof == 0 { f64::INFINITY } else { TABLE.get(dof - 1).copied().unwrap_or(1.645) }
}

/// Summarises runs; an empty list gives zeros.
pub fn summarize(runs: &[RunMetrics]) -> EvaluationSummary {
    let n = runs.len();
    let scores: Vec<f64> = runs.iter().map(|r| r.score).collect();
    let mean = if n > 0 { scores.iter().sum::<f64>() / n as f64 } else { 0.0 };
    let interval = if n > 1 {
        let s = (scores.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        let half = t95(n - 1) * s * (1.0 + 1.0 / n as f64).sqrt();
        (mean - half, mean + half)
    } else {
        (mean, mean)
    };
    let successes: Vec<&RunMetrics> = runs.iter().filter(|r| r.completed).collect();
    EvaluationSummary {
        runs: n,
        completion_percent: if n > 0 { 100.0 * successes.len() as f64 / n as f64 } else { 0.0 },
        mean_score: mean,
        score_interval: interval,
        mean_torque_squared: (!successes.is_empty()).then(|| successes.iter().map(|r| r.mean_torque_squared).sum::<f64>() / successes.len() as f64),
        mean_trips: if n > 0 { runs.iter().map(|r| r.trips as f64).sum::<f64>() / n as f64 } else { 0.0 },
        mean_trajectory_length: if n > 0 { runs.iter().map(|r| r.trajectory_length).sum::<f64>() / n as f64 } else { 0.0 },
    }
}

/// The paper's table, as text.
pub fn table(summary: &EvaluationSummary, label: &str) -> String {
    comparison_table(&[(label.to_string(), summary.clone())])
}

/// The paper's table with one row per model (its Tables 1-4).
pub fn comparison_table(rows: &[(String, EvaluationSummary)]) -> String {
    let mut out = format!("{:<24} | {:>14} | {:>28} | {:>20}\n{}\n", "run", "Completion (%)", "Barkour score", "Avg. torque (N^2m^2)", "-".repeat(96));
    for (label, summary) in rows {
        let torque = summary.mean_torque_squared.map(|t| format!("{t:.0}")).unwrap_or_else(|| "N.A.".into());
        out.push_str(&format!(
            "{:<24} | {:>14.2} | {:>6.2} [{:>6.2}, {:>6.2}] (90%) | {:>20}\n",
            label, summary.completion_percent, summary.mean_score, summary.score_interval.0, summary.score_interval.1, torque
        ));
    }
    out
}

/// One line that puts a few runs beside an earlier, larger evaluation of the
/// same model (its `summary.json`): one run of a chaotic system says little
/// alone, and across CPUs it is not the same run (issue 53).
pub fn against_reference(this: &EvaluationSummary, reference: &EvaluationSummary, reference_name: &str) -> String {
    let these =
        if this.runs == 1 { format!("this run: score {:.2}", this.mean_score) } else { format!("these {} runs: completion {:.1} %, score {:.2}", this.runs, this.completion_percent, this.mean_score) };
    format!(
        "{these}; the model's {} runs ({reference_name}): completion {:.1} %, score {:.2} [{:.2}, {:.2}] (90 % of runs), {:.1} trips per run",
        reference.runs, reference.completion_percent, reference.mean_score, reference.score_interval.0, reference.score_interval.1, reference.mean_trips
    )
}

/// One CSV row per model.
pub fn comparison_csv(rows: &[(String, EvaluationSummary)]) -> String {
    let mut out = String::from("model,runs,completion_percent,mean_score,score_interval_low,score_interval_high,mean_torque_squared,mean_trips,mean_trajectory_length\n");
    for (label, s) in rows {
        let torque = s.mean_torque_squared.map(|t| format!("{t:.1}")).unwrap_or_default();
        out.push_str(&format!(
            "\"{}\",{},{:.2},{:.4},{:.4},{:.4},{torque},{:.3},{:.3}\n",
            label.replace('"', "'"),
            s.runs,
            s.completion_percent,
            s.mean_score,
            s.score_interval.0,
            s.score_interval.1,
            s.mean_trips,
            s.mean_trajectory_length
        ));
    }
    out
}

/// One CSV row per run.
pub fn csv(runs: &[RunMetrics]) -> String {
    let mut out = String::from(
        "run,completed,score,run_time,expected_time,commanded_speed,gates_passed,gates_total,obstacles_completed,obstacles_failed,trips,mean_torque_squared,trajectory_length,end_reason\n",
    );
    for (i, r) in runs.iter().enumerate() {
        out.push_str(&format!(
            "{i},{},{:.4},{:.3},{:.3},{:.3},{},{},{},{},{},{:.1},{:.3},\"{}\"\n",
            r.completed,
            r.score,
            r.run_time,
            r.expected_time,
            r.commanded_speed,
            r.gates_passed,
            r.gates_total,
            r.obstacles_completed,
            r.obstacles_failed,
            r.trips,
            r.mean_torque_squared,
            r.trajectory_length,
            r.end_reason.replace('"', "'")
        ));
    }
    out
}
