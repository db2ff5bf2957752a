//! Skills of several runs side by side, like the paper's figure that sets
//! Acrobotics against Extreme Parkour per skill: each run's `skills.csv`
//! (written by `acro-train skills`) read back, one panel per terrain
//! category with success against difficulty, a line per run; a table of
//! mean success per category, a long-format CSV and the PNG.

use acro_terrain::lanes::Category;
use anyhow::{Context, Result};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// One row of a run's skills.csv.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    pub category: Category,
    pub level: u32,
    pub difficulty: f64,
    pub success: f64,
    pub falls: f64,
    pub episodes: usize,
}

/// A run's skills.csv, refused with the file and line where it is malformed.
pub fn read(run: &Path) -> Result<Vec<Cell>> {
    let path = run.join("skills.csv");
    let text = std::fs::read_to_string(&path).with_context(|| format!("{} has no skills.csv: run `acro-train skills --run {0}` first", run.display()))?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    anyhow::ensure!(header == crate::skills::CSV_HEADER, "{}: unexpected header {header:?}", path.display());
    lines
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, line)| {
            let bad = || format!("{} line {}: {line:?}", path.display(), i + 2);
            let f: Vec<&str> = line.split(',').collect();
            anyhow::ensure!(f.len() == 6, "{}", bad());
            Ok(Cell {
                category: Category::parse(f[0]).with_context(bad)?,
                level: f[1].parse().with_context(bad)?,
                difficulty: f[2].parse().with_context(bad)?,
                success: f[3].parse().with_context(bad)?,
                falls: f[4].parse().with_context(bad)?,
                episodes: f[5].parse().with_context(bad)?,
            })
        })
        .collect()
}

/// Run labels: the run folders' names, made unique with a suffix.
fn labels(runs: &[PathBuf]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for run in runs {
        let base = run.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| run.display().to_string());
        let (mut label, mut k) = (base.clone(), 2);
        while out.contains(&label) {
            label = format!("{base}_{k}");
            k += 1;
        }
        out.push(label);
    }
    out
}

pub fn compare(runs: &[PathBuf], output: &Path) -> Result<()> {
    anyhow::ensure!(runs.len() >= 2, "name at least two runs to compare (--run A --run B)");
    let cells: Vec<Vec<Cell>> = runs.iter().map(|r| read(r)).collect::<Result<_>>()?;
    let labels = labels(runs);
    std::fs::create_dir_all(output).with_context(|| format!("cannot create {}", output.display()))?;
    let mean = |cells: &[Cell], category: Category| -> Option<f64> {
        let of: Vec<f64> = cells.iter().filter(|c| c.category == category).map(|c| c.success).collect();
        (!of.is_empty()).then(|| of.iter().sum::<f64>() / of.len() as f64)
    };
    let width = labels.iter().map(|l| l.len()).max().unwrap_or(0).max(8);
    let mut table = format!("mean success % over the levels evaluated\n{:<16}", "category");
    for label in &labels {
        write!(table, " {label:>width$}")?;
    }
    table.push('\n');
    for category in Category::ALL {
        write!(table, "{:<16}", category.name())?;
        for run in &cells {
            match mean(run, category) {
                Some(m) => write!(table, " {:>width$.0}", m * 100.0)?,
                None => write!(table, " {:>width$}", "-")?,
            }
        }
        table.push('\n');
    }
    let mut csv = String::from("run,category,level,difficulty,success_rate,fall_rate,episodes\n");
    for (label, run) in labels.iter().zip(&cells) {
        for c in run {
            writeln!(csv, "\"{}\",{},{},{:.4},{:.3},{:.3},{}", label.replace('"', "'"), c.category.name(), c.level, c.difficulty, c.success, c.falls, c.episodes)?;
        }
    }
    print!("{table}");
    std::fs::write(output.join("skills_comparison.txt"), &table)?;
    std::fs::write(output.join("skills_comparison.csv"), csv)?;
    plot(&labels, &cells, &output.join("skills_comparison.png"))?;
    println!("wrote skills_comparison.txt, .csv and .png in {}", output.display());
    Ok(())
}

/// The x axis of a category's panel: what its difficulty measures, and the
/// factor from the CSV's unit (metres, radians) to the one shown. Flat
/// ground has one difficulty, so its panel is against the level.
fn axis(category: Category) -> (&'static str, f64) {
    match category {
        Category::Flat => ("level", 1.0),
        Category::Steps | Category::Boxes => ("height (m)", 1.0),
        Category::Stairs => ("riser (m)", 1.0),
        Category::Gaps => ("gap (m)", 1.0),
        Category::InclinedBoxes => ("tilt (deg)", 180.0 / std::f64::consts::PI),
        Category::Slopes => ("angle (deg)", 180.0 / std::f64::consts::PI),
        Category::WeavePoles => ("spreading (m)", 1.0),
    }
}

/// Eight panels (one per category, its physical difficulty on x), a line per run.
fn plot(labels: &[String], cells: &[Vec<Cell>], path: &Path) -> Result<()> {
    use plotters::prelude::*;
    let text = crate::log::font_available();
    let root = BitMapBackend::new(path, (1600, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((2, 4));
    for (panel, category) in panels.iter().zip(Category::ALL) {
        let (x_desc, scale) = axis(category);
        let x = |c: &Cell| if category == Category::Flat { c.level as f64 } else { c.difficulty * scale };
        let points = |run: &[Cell]| -> Vec<(f64, f64)> { run.iter().filter(|c| c.category == category).map(|c| (x(c), c.success * 100.0)).collect() };
        let xs: Vec<f64> = cells.iter().flat_map(|r| points(r)).map(|p| p.0).collect();
        let (lo, hi) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
        let (lo, hi) = if lo.is_finite() && hi > lo { (lo, hi) } else { (lo.min(0.0), lo.max(0.0) + 1.0) };
        let mut builder = ChartBuilder::on(panel);
        builder.margin(12);
        if text {
            builder.caption(category.name(), ("sans-serif", 20)).x_label_area_size(40).y_label_area_size(40);
        }
        let mut chart = builder.build_cartesian_2d(lo..hi, 0.0..105.0)?;
        if text {
            chart.configure_mesh().x_labels(5).x_desc(x_desc).y_desc("success %").draw()?;
        }
        for (i, (label, run)) in labels.iter().zip(cells).enumerate() {
            let color = Palette99::pick(i).to_rgba();
            let series = chart.draw_series(LineSeries::new(points(run), color.stroke_width(2)))?;
            if text {
                series.label(label.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            }
        }
        if text {
            chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).label_font(("sans-serif", 13)).draw()?;
        }
    }
    root.present()?;
    Ok(())
}
