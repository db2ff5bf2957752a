//! One finished run, as both paths (`acro course`, `acro eval`) record it.

use acro_scoring::{Event, RunMetrics};

/// One finished run: its metrics, path and events (for the report and the plot).
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunRecord {
    pub run: u32,
    pub seed: u64,
    pub metrics: RunMetrics,
    pub events: Vec<Event>,
    #[serde(skip)]
    pub trajectory: Vec<[f64; 3]>,
}
