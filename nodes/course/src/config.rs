use serde::Deserialize;
use std::path::PathBuf;

/// The course node's section of a launch file.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct CourseConfig {
    /// The course file (the sim must run the same one).
    pub course: PathBuf,
    /// Number of runs; the sim driver is reset with a new seed before each.
    pub runs: u32,
    /// Seed of the first run (run k uses seed + k), also for the speeds.
    pub seed: u64,
    /// Commanded speed [m/s]; 0 draws each run's from [0.4, 0.8] (the paper's range).
    pub commanded_speed: f64,
    /// A run times out after this multiple of E(t_command) = length / speed.
    pub timeout_factor: f64,
    /// Where reports, the table and the plot go.
    pub output_dir: PathBuf,
    /// Name of the evaluated policy in the table.
    pub label: String,
    /// Give up when no /odometry arrives for this long [s of wall time].
    pub input_timeout: f64,
    /// An earlier evaluation of the same model (its `summary.json`), printed
    /// under the table so that one run is read against many.
    pub reference: Option<PathBuf>,
    /// Which pose the runs are judged on: `odometry` (the robot's own, the
    /// default) or `ground_truth` (the sim's `/ground_truth/odometry`, for a
    /// sim whose realism profile makes `/odometry` an estimate that drifts).
    pub scoring_odometry: ScoringOdometry,
}

/// The pose a run is judged on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ScoringOdometry {
    /// `/odometry`.
    #[default]
    Odometry,
    /// `/ground_truth/odometry`.
    GroundTruth,
}

impl std::str::FromStr for ScoringOdometry {
    type Err = String;
    fn from_str(s: &str) -> Result<ScoringOdometry, String> {
        match s {
            "odometry" => Ok(ScoringOdometry::Odometry),
            "ground_truth" => Ok(ScoringOdometry::GroundTruth),
            other => Err(format!("'{other}' is not odometry or ground_truth")),
        }
    }
}

impl Default for CourseConfig {
    fn default() -> Self {
        CourseConfig {
            course: PathBuf::from("launch_configs/courses/barkour_adapted.toml"),
            runs: 1,
            seed: 1,
            commanded_speed: 0.0,
            timeout_factor: 2.5,
            output_dir: PathBuf::from("results/barkour"),
            label: "policy".into(),
            input_timeout: 15.0,
            reference: None,
            scoring_odometry: ScoringOdometry::Odometry,
        }
    }
}

impl CourseConfig {
    pub fn validate(&self) -> anyhow::Result<()> {
        acro_terrain::course::CourseFile::from_file(&self.course)?.build()?;
        if self.runs == 0 {
            anyhow::bail!("runs: must be at least 1");
        }
        if self.commanded_speed != 0.0 && !(0.05..=3.0).contains(&self.commanded_speed) {
            anyhow::bail!("commanded_speed: {} m/s is outside 0.05..3 (0 draws from [0.4, 0.8])", self.commanded_speed);
        }
        if !(self.timeout_factor > 0.0) {
            anyhow::bail!("timeout_factor: must be positive");
        }
        if !(self.input_timeout > 0.0) {
            anyhow::bail!("input_timeout: must be positive");
        }
        self.reference_summary()?;
        Ok(())
    }

    /// The reference evaluation, read and checked (None without one).
    pub fn reference_summary(&self) -> anyhow::Result<Option<acro_scoring::evaluation::EvaluationSummary>> {
        let Some(path) = &self.reference else { return Ok(None) };
        let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("reference: cannot read {}: {e}", path.display()))?;
        let summary: acro_scoring::evaluation::EvaluationSummary = serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("reference: {} is not an evaluation summary.json: {e}", path.display()))?;
        if summary.runs == 0 {
            anyhow::bail!("reference: {} summarises no runs", path.display());
        }
        Ok(Some(summary))
    }
}

impl acro_node::config::NodeConfig for CourseConfig {
    type Invalid = anyhow::Error;
    fn validate(&self) -> anyhow::Result<()> {
        CourseConfig::validate(self)
    }
}
