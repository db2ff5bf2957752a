//! The training log: one CSV row per iteration (appended, so a resumed run
//! continues it) and PNG curves of reward, episode length and terrain level.

use crate::TrainState;
use crate::ppo::UpdateStats;
use acro_terrain::lanes::Category;
use acro_training::VecEnv;
use anyhow::{Context, Result};
use std::io::Write;
use std::path::Path;

pub struct Row {
    pub iteration: usize,
    pub steps: u64,
    pub mean_return: f64,
    pub mean_length: f64,
    pub levels: Vec<(Category, f64)>,
    pub steps_per_s: f64,
    pub samples_per_s: f64,
    pub stats: UpdateStats,
    pub std: f64,
    pub pretraining: bool,
}

impl Row {
    pub fn new(state: &TrainState, env: &VecEnv, stats: &UpdateStats, steps_per_s: f64, samples_per_s: f64, std: f64) -> Row {
        let recent = &state.recent_episodes;
        let n = recent.len().max(1) as f64;
        Row {
            iteration: state.iteration,
            steps: state.total_steps,
            mean_return: recent.iter().map(|e| e.0).sum::<f64>() / n,
            mean_length: recent.iter().map(|e| e.1).sum::<f64>() / n,
            levels: env.mean_levels(),
            steps_per_s,
            samples_per_s,
            stats: stats.clone(),
            std,
            pretraining: env.pretraining(),
        }
    }

    /// The progress bar's message.
    pub fn summary(&self) -> String {
        let levels: Vec<String> = self.levels.iter().map(|(c, l)| format!("{} {l:.1}", short(*c))).collect();
        format!(
            "| reward {:.2} | len {:.1} s | levels {} | {:.0} steps/s{}",
            self.mean_return,
            self.mean_length,
            levels.join(" "),
            self.steps_per_s,
            if self.pretraining { " | flat pretraining" } else { "" }
        )
    }
}

fn short(c: Category) -> &'static str {
    match c {
        Category::Flat => "flat",
        Category::Steps => "step",
        Category::Boxes => "box",
        Category::Stairs => "stair",
        Category::Gaps => "gap",
        Category::InclinedBoxes => "incl",
        Category::Slopes => "slope",
        Category::WeavePoles => "weave",
    }
}

const HEADER: &str = "iteration,steps,mean_return,mean_episode_length_s,steps_per_s,update_samples_per_s,value_loss,surrogate_loss,entropy,kl,learning_rate,std,pretraining";
/// Columns after the levels (added later: a log written before them gets
/// them, empty, when its run is resumed).
const TRAILER: &[&str] = &["beyond_clip", "bound_loss"];

/// What the curves need of a row: iteration, return, length, levels.
type PlotRow = (usize, f64, f64, Vec<(Category, f64)>);

pub struct TrainLog {
    file: std::fs::File,
    rows: Vec<PlotRow>,
    /// The header's level columns: every row writes its levels in this
    /// order, whatever order the environment lists them in.
    columns: Option<Vec<Category>>,
}

impl TrainLog {
    /// A resumed log keeps the rows up to the checkpoint's iteration (rows
    /// written after it, before a kill, are dropped: those iterations run again).
    pub fn open(run: &Path, resume: bool, checkpoint_iteration: usize) -> Result<TrainLog> {
        let path = run.join("log.csv");
        let mut rows = Vec::new();
        let mut columns = None;
        if resume && path.exists() {
            let text = std::fs::read_to_string(&path)?;
            let kept: Vec<&str> =
                text.lines().enumerate().filter(|(k, l)| *k == 0 || l.split(',').next().and_then(|v| v.parse::<usize>().ok()).is_some_and(|i| i <= checkpoint_iteration)).map(|(_, l)| l).collect();
            let text = with_trailer(&kept).join("\n") + "\n";
            std::fs::write(&path, &text)?;
            let header: Vec<&str> = text.lines().next().unwrap_or("").split(',').collect();
            columns = Some(header.iter().filter_map(|h| h.strip_prefix("level_").and_then(Category::parse)).collect());
            for line in text.lines().skip(1) {
                let f: Vec<&str> = line.split(',').collect();
                let parse = |k: usize| f.get(k).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
                let levels = header.iter().enumerate().filter_map(|(k, h)| h.strip_prefix("level_").and_then(Category::parse).map(|c| (c, parse(k)))).collect();
                rows.push((parse(0) as usize, parse(2), parse(3), levels));
            }
        }
        let fresh = !resume || !path.exists();
        let file = std::fs::OpenOptions::new().create(true).append(!fresh).write(true).truncate(fresh).open(&path).with_context(|| format!("cannot open {}", path.display()))?;
        Ok(TrainLog { file, rows, columns })
    }

    pub fn append(&mut self, row: &Row) -> Result<()> {
        if self.file.metadata()?.len() == 0 {
            let levels: Vec<String> = row.levels.iter().map(|(c, _)| format!("level_{}", c.name())).collect();
            writeln!(self.file, "{HEADER},{},{}", levels.join(","), TRAILER.join(","))?;
            self.columns = Some(row.levels.iter().map(|(c, _)| *c).collect());
        }
        let s = &row.stats;
        // Under the header's columns; a category the header lacks is left out, a missing one left empty.
        let columns = self.columns.as_deref().unwrap_or_default();
        let levels: Vec<String> = columns.iter().map(|c| row.levels.iter().find(|(r, _)| r == c).map(|(_, l)| format!("{l:.3}")).unwrap_or_default()).collect();
        writeln!(
            self.file,
            "{},{},{:.5},{:.3},{:.1},{:.1},{:.5},{:.5},{:.4},{:.5},{:.6},{:.4},{},{},{:.4},{:.5}",
            row.iteration,
            row.steps,
            row.mean_return,
            row.mean_length,
            row.steps_per_s,
            row.samples_per_s,
            s.value_loss,
            s.surrogate_loss,
            s.entropy,
            s.kl,
            s.learning_rate,
            row.std,
            row.pretraining as u8,
            levels.join(","),
            s.beyond_clip,
            s.bound_loss
        )?;
        self.file.flush()?;
        self.rows.push((row.iteration, row.mean_return, row.mean_length, row.levels.clone()));
        Ok(())
    }

    /// curves.png: mean return, episode length and mean level per category against iteration.
    pub fn plot(&self, run: &Path) -> Result<()> {
        use plotters::prelude::*;
        if self.rows.len() < 2 || !font_available() {
            return Ok(());
        }
        let path = run.join("curves.png");
        let root = BitMapBackend::new(&path, (1200, 900)).into_drawing_area();
        root.fill(&WHITE)?;
        let areas = root.split_evenly((3, 1));
        let last = self.rows.last().map(|r| r.0).unwrap_or(1) as f64;
        let first = self.rows.first().map(|r| r.0).unwrap_or(0) as f64;
        let series: [(&str, Vec<(f64, f64)>); 2] =
            [("mean episode return", self.rows.iter().map(|r| (r.0 as f64, r.1)).collect()), ("mean episode length [s]", self.rows.iter().map(|r| (r.0 as f64, r.2)).collect())];
        for (area, (title, points)) in areas.iter().zip(series) {
            let (lo, hi) = points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (_, y)| (a.min(*y), b.max(*y)));
            let pad = ((hi - lo) * 0.1).max(1e-3);
            let mut chart = ChartBuilder::on(area)
                .caption(title, ("sans-serif", 22))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(60)
                .build_cartesian_2d(first..last.max(first + 1.0), (lo - pad)..(hi + pad))?;
            chart.configure_mesh().x_desc("iteration").draw()?;
            chart.draw_series(LineSeries::new(points, &BLUE))?;
        }
        let mut chart = ChartBuilder::on(&areas[2])
            .caption("mean terrain level per category", ("sans-serif", 22))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(first..last.max(first + 1.0), 0.0..20.0)?;
        chart.configure_mesh().x_desc("iteration").draw()?;
        let categories: Vec<Category> = self.rows.last().map(|r| r.3.iter().map(|(c, _)| *c).collect()).unwrap_or_default();
        for (k, category) in categories.iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            let points: Vec<(f64, f64)> = self.rows.iter().filter_map(|r| r.3.iter().find(|(c, _)| c == category).map(|(_, l)| (r.0 as f64, *l))).collect();
            chart.draw_series(LineSeries::new(points, color))?.label(category.name()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
        root.present()?;
        Ok(())
    }
}

/// The log's lines with the trailer columns: a header without them gets
/// them, and each of its rows as many empty fields.
fn with_trailer(lines: &[&str]) -> Vec<String> {
    let Some(header) = lines.first() else { return Vec::new() };
    if header.ends_with(&TRAILER.join(",")) {
        return lines.iter().map(|l| l.to_string()).collect();
    }
    let pad = ",".repeat(TRAILER.len());
    std::iter::once(format!("{header},{}", TRAILER.join(","))).chain(lines[1..].iter().map(|l| format!("{l}{pad}"))).collect()
}

/// DejaVu Sans from the system; without it the plot is skipped (said once in the log).
pub fn font_available() -> bool {
    use plotters::style::FontStyle;
    static FOUND: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *FOUND.get_or_init(|| {
        for path in ["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "/usr/share/fonts/TTF/DejaVuSans.ttf"] {
            if let Ok(bytes) = std::fs::read(path) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        tracing::warn!("no DejaVu Sans font: curves.png is not drawn (apt install fonts-dejavu-core)");
        false
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(iteration: usize, levels: Vec<(Category, f64)>) -> Row {
        Row { iteration, steps: 0, mean_return: 0.0, mean_length: 0.0, levels, steps_per_s: 0.0, samples_per_s: 0.0, stats: UpdateStats::default(), std: 0.5, pretraining: false }
    }

    #[test]
    fn rows_write_their_levels_under_the_headers_columns_whatever_their_order() {
        let run = std::env::temp_dir().join(format!("acro_log_columns_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&run);
        std::fs::create_dir_all(&run).unwrap();
        let mut log = TrainLog::open(&run, false, 0).unwrap();
        log.append(&row(1, vec![(Category::Flat, 1.0), (Category::Steps, 2.0)])).unwrap();
        drop(log);
        // Resumed, with the environment listing the categories the other way round.
        let mut log = TrainLog::open(&run, true, 1).unwrap();
        log.append(&row(2, vec![(Category::Steps, 12.0), (Category::Flat, 11.0)])).unwrap();
        let text = std::fs::read_to_string(run.join("log.csv")).unwrap();
        let lines: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
        let column = |name: &str| lines[0].iter().position(|h| *h == name).unwrap();
        assert_eq!((lines[2][column("level_flat")], lines[2][column("level_steps")]), ("11.000", "12.000"), "{text}");
        assert_eq!(lines[2].len(), lines[0].len(), "{text}");
        let _ = std::fs::remove_dir_all(&run);
    }
}
