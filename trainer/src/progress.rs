//! The campaign's learning curve on the course, not only on the curriculum:
//! each evaluated snapshot of a run (`<run>/progress/<iteration>/`, written
//! by `scripts/campaign`: `acro eval`'s runs CSV and summary, and the skills
//! CSV) joined with the training log's row of that iteration, as
//! `progress.csv` and `progress.png` in the run directory. The plot adds the
//! held-out completion of the checkpoints `scripts/snapshots` keeps.

use acro_terrain::lanes::Category;
use anyhow::{Context, Result};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// One evaluated snapshot.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    pub iteration: usize,
    pub steps: f64,
    pub runs: usize,
    pub completion_percent: f64,
    pub mean_score: f64,
    pub mean_gates: f64,
    pub max_gates: f64,
    pub mean_path_length: f64,
    /// Share of the rollout's mean action values beyond the clip (the log's
    /// `beyond_clip`; NaN where the log predates it).
    pub beyond_clip: f64,
    /// Mean curriculum level per category at that iteration.
    pub levels: Vec<(Category, f64)>,
    /// Mean skills success per category (every evaluated level).
    pub skills: Vec<(Category, f64)>,
}

/// Reads a CSV into rows of named fields.
fn read_csv(path: &Path) -> Result<Vec<BTreeMap<String, String>>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap_or("").split(',').map(str::to_string).collect();
    Ok(lines.filter(|l| !l.is_empty()).map(|l| header.iter().cloned().zip(split_csv(l)).collect()).collect())
}

/// Splits a CSV line on commas outside double quotes (the eval's
/// `end_reason` is quoted and may hold commas).
fn split_csv(line: &str) -> Vec<String> {
    let (mut fields, mut field, mut quoted) = (Vec::new(), String::new(), false);
    for c in line.chars() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => fields.push(std::mem::take(&mut field)),
            c => field.push(c),
        }
    }
    fields.push(field);
    fields
}

fn number(row: &BTreeMap<String, String>, key: &str) -> f64 {
    row.get(key).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN)
}

/// The snapshot evaluated in `dir` (iteration `iteration`) with its log row.
pub fn point(dir: &Path, iteration: usize, log: &[BTreeMap<String, String>]) -> Result<Point> {
    let runs = read_csv(&dir.join("runs.csv"))?;
    if runs.is_empty() {
        anyhow::bail!("{}: no runs in runs.csv", dir.display());
    }
    let n = runs.len() as f64;
    let completed = runs.iter().filter(|r| r.get("completed").is_some_and(|v| v == "true")).count() as f64;
    let gates: Vec<f64> = runs.iter().map(|r| number(r, "gates_passed")).collect();
    let mut skills: BTreeMap<Category, (f64, f64)> = BTreeMap::new();
    if let Ok(rows) = read_csv(&dir.join("skills.csv")) {
        for r in rows {
            if let Some(c) = r.get("category").and_then(|c| Category::parse(c)) {
                let e = skills.entry(c).or_default();
                e.0 += number(&r, "success_rate");
                e.1 += 1.0;
            }
        }
    }
    let row = log.iter().find(|r| number(r, "iteration") as usize == iteration);
    let levels = row.map(|r| r.iter().filter_map(|(k, v)| Some((Category::parse(k.strip_prefix("level_")?)?, v.parse().ok()?))).collect()).unwrap_or_default();
    Ok(Point {
        iteration,
        steps: row.map(|r| number(r, "steps")).unwrap_or(f64::NAN),
        runs: runs.len(),
        completion_percent: 100.0 * completed / n,
        mean_score: runs.iter().map(|r| number(r, "score")).sum::<f64>() / n,
        mean_gates: gates.iter().sum::<f64>() / n,
        max_gates: gates.iter().copied().fold(0.0, f64::max),
        mean_path_length: runs.iter().map(|r| number(r, "trajectory_length")).sum::<f64>() / n,
        beyond_clip: row.map(|r| number(r, "beyond_clip")).unwrap_or(f64::NAN),
        levels,
        skills: skills.into_iter().map(|(c, (sum, k))| (c, sum / k)).collect(),
    })
}

/// Every evaluated snapshot of `run`, in iteration order.
pub fn collect(run: &Path) -> Result<Vec<Point>> {
    let log = read_csv(&run.join("log.csv")).unwrap_or_default();
    let mut points = Vec::new();
    let dir = run.join("progress");
    let entries = std::fs::read_dir(&dir).with_context(|| format!("{} has no progress/ (scripts/campaign writes it)", run.display()))?;
    for entry in entries {
        let path = entry?.path();
        let Some(iteration) = path.file_name().and_then(|n| n.to_str()).and_then(|n| n.parse::<usize>().ok()) else { continue };
        if path.join("runs.csv").exists() {
            points.push(point(&path, iteration, &log)?);
        }
    }
    points.sort_by_key(|p| p.iteration);
    Ok(points)
}

/// A held-out figure of the checkpoints `scripts/snapshots` keeps
/// (`<run>/snapshots/validation.csv`), as (iteration, `column`'s value): the
/// rows of the file's first seed, the one it picks on (others confirm a
/// pick), where the value is a number. Empty where the run has none.
pub fn held_out(run: &Path, column: &str) -> Vec<(f64, f64)> {
    picking_seed_points(&run.join("snapshots/validation.csv"), |r| number(r, "iteration"), column)
}

/// (x of a row, `column`'s value) for the rows of `file`'s first seed, where
/// both are numbers, in x order; empty where there is no file.
fn picking_seed_points(file: &Path, x: impl Fn(&BTreeMap<String, String>) -> f64, column: &str) -> Vec<(f64, f64)> {
    let Ok(rows) = read_csv(file) else { return Vec::new() };
    let seed = rows.first().and_then(|r| r.get("seed").cloned());
    let mut points: Vec<(f64, f64)> = rows.iter().filter(|r| r.get("seed") == seed.as_ref()).map(|r| (x(r), number(r, column))).filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    points
}

/// The same figure of the checkpoint averages `scripts/snapshots` evaluates
/// (`<run>/snapshots/averages.csv`, WINDOWS and WITH), each at the iteration
/// of its newest checkpoint: the last of the `+`-joined labels in `models`
/// (`paper_cpu_7400+8320` → 8320).
pub fn held_out_averages(run: &Path, column: &str) -> Vec<(f64, f64)> {
    let newest = |r: &BTreeMap<String, String>| r.get("models").and_then(|m| m.rsplit('+').next()).and_then(|n| n.parse::<f64>().ok()).unwrap_or(f64::NAN);
    picking_seed_points(&run.join("snapshots/averages.csv"), newest, column)
}

pub fn csv(points: &[Point]) -> String {
    let mut out = String::from("iteration,steps,runs,completion_percent,mean_score,mean_gates_passed,max_gates_passed,mean_path_length_m,beyond_clip");
    for c in Category::ALL {
        write!(out, ",level_{}", c.name()).unwrap();
    }
    for c in Category::ALL {
        write!(out, ",skills_{}", c.name()).unwrap();
    }
    out.push('\n');
    let find = |list: &[(Category, f64)], c: Category| list.iter().find(|(k, _)| *k == c).map(|(_, v)| format!("{v:.3}")).unwrap_or_default();
    for p in points {
        write!(out, "{},{},{},{:.1},{:.4},{:.2},{},{:.2},{:.4}", p.iteration, p.steps, p.runs, p.completion_percent, p.mean_score, p.mean_gates, p.max_gates, p.mean_path_length, p.beyond_clip)
            .unwrap();
        for c in Category::ALL {
            write!(out, ",{}", find(&p.levels, c)).unwrap();
        }
        for c in Category::ALL {
            write!(out, ",{}", find(&p.skills, c)).unwrap();
        }
        out.push('\n');
    }
    out
}

/// `progress.csv` and `progress.png` in `run`.
pub fn write(run: &Path) -> Result<()> {
    let points = collect(run)?;
    std::fs::write(run.join("progress.csv"), csv(&points))?;
    let log = read_csv(&run.join("log.csv")).unwrap_or_default();
    let held_out = HeldOut { completion: held_out(run, "completion_percent"), trips: held_out(run, "completed_trips"), averages: held_out_averages(run, "completion_percent") };
    plot(run, &points, &log, &held_out)?;
    match points.last() {
        Some(p) => println!(
            "{} snapshots; the last, iteration {}: completion {:.0} %, score {:.3}, gates {:.1} (max {}), path {:.1} m; progress.csv and progress.png in {}",
            points.len(),
            p.iteration,
            p.completion_percent,
            p.mean_score,
            p.mean_gates,
            p.max_gates,
            p.mean_path_length,
            run.display()
        ),
        None => println!("no evaluated snapshots yet in {}", run.join("progress").display()),
    }
    Ok(())
}

/// What `scripts/snapshots` measured on held-out seeds, as (iteration, value).
struct HeldOut {
    /// Completion % of the kept checkpoints.
    completion: Vec<(f64, f64)>,
    /// Trips per completed run of the kept checkpoints.
    trips: Vec<(f64, f64)>,
    /// Completion % of the checkpoint averages, at their newest checkpoint.
    averages: Vec<(f64, f64)>,
}

/// The snapshots' figures; from the training log (every iteration) the
/// share beyond the clip and the levels; the held-out completion and trips
/// per completed run of the kept checkpoints and their averages.
fn plot(run: &Path, points: &[Point], log: &[BTreeMap<String, String>], held_out: &HeldOut) -> Result<()> {
    use plotters::prelude::*;
    if points.is_empty() || !crate::log::font_available() {
        return Ok(());
    }
    let path = run.join("progress.png");
    let root = BitMapBackend::new(&path, (1200, 1560)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((6, 1));
    let first = points[0].iteration as f64;
    let last_log = log.last().map(|r| number(r, "iteration")).filter(|v| v.is_finite()).unwrap_or(0.0);
    let last_held_out = held_out.completion.last().map(|p| p.0).unwrap_or(0.0);
    let last = (points[points.len() - 1].iteration as f64).max(last_log).max(last_held_out).max(first + 1.0);
    let from_log = |key: &str, factor: f64| -> Vec<(f64, f64)> { log.iter().map(|r| (number(r, "iteration"), number(r, key) * factor)).filter(|(x, y)| x.is_finite() && y.is_finite()).collect() };
    let x = |p: &Point| p.iteration as f64;
    type Series = Vec<(String, Vec<(f64, f64)>)>;
    let panels: [(&str, f64, Series); 5] = [
        (
            "the course (acro eval): completion % and score x 100",
            100.0,
            vec![
                ("completion %".into(), points.iter().map(|p| (x(p), p.completion_percent)).collect()),
                ("score x 100".into(), points.iter().map(|p| (x(p), p.mean_score * 100.0)).collect()),
                ("completion %, kept checkpoints on held-out seeds (scripts/snapshots)".into(), held_out.completion.clone()),
                ("completion %, checkpoint averages on held-out seeds, at their newest checkpoint".into(), held_out.averages.clone()),
            ],
        ),
        ("gates passed (of 11)", 11.0, vec![("mean".into(), points.iter().map(|p| (x(p), p.mean_gates)).collect()), ("best run".into(), points.iter().map(|p| (x(p), p.max_gates)).collect())]),
        ("mean path length on the course [m]", points.iter().map(|p| p.mean_path_length).fold(1.0, f64::max) * 1.1, vec![("path".into(), points.iter().map(|p| (x(p), p.mean_path_length)).collect())]),
        (
            // Each trip costs 0.1 of a completed run's score, so above 10 it is 0.
            "trips per completed run, kept checkpoints on held-out seeds (scripts/snapshots)",
            held_out.trips.iter().map(|p| p.1).fold(15.0, f64::max),
            vec![("mean trips of the completed runs".into(), held_out.trips.clone())],
        ),
        ("raw mean actions beyond the clip [% of values], every iteration (training log)", 100.0, vec![("beyond clip".into(), from_log("beyond_clip", 100.0))]),
    ];
    for (area, (title, top, series)) in areas.iter().zip(panels) {
        let mut chart = ChartBuilder::on(area).caption(title, ("sans-serif", 20)).margin(8).x_label_area_size(28).y_label_area_size(50).build_cartesian_2d(first..last, 0.0..top)?;
        chart.configure_mesh().x_desc("iteration").draw()?;
        for (k, (name, pts)) in series.into_iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?.label(name).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            if pts.len() <= 100 {
                chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 3, color.filled())))?;
            }
        }
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    }
    let mut chart = ChartBuilder::on(&areas[5])
        .caption("mean curriculum level per category, every iteration (training log)", ("sans-serif", 20))
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(50)
        .build_cartesian_2d(first..last, 0.0..20.0)?;
    chart.configure_mesh().x_desc("iteration").draw()?;
    for (k, c) in Category::ALL.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        let pts = from_log(&format!("level_{}", c.name()), 1.0);
        chart.draw_series(LineSeries::new(pts, color.stroke_width(2)))?.label(c.name()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_snapshot_joins_its_eval_skills_and_log_row() {
        let run = std::env::temp_dir().join(format!("acro_progress_{}", std::process::id()));
        let dir = run.join("progress/250");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("runs.csv"),
            "run,completed,score,run_time,expected_time,commanded_speed,gates_passed,gates_total,obstacles_completed,obstacles_failed,trips,mean_torque_squared,trajectory_length,end_reason\n\
             0,true,0.8000,30.0,32.0,0.56,11,11,5,0,1,15000.0,18.5,\"finished\"\n\
             1,false,0.0000,4.4,32.0,0.56,3,11,1,0,3,19486.7,3.5,\"fell: roll 1.31, pitch 0.08 rad\"\n",
        )
        .unwrap();
        std::fs::write(dir.join("skills.csv"), "category,level,difficulty,success_rate,fall_rate,episodes\nsteps,0,0.1,1.000,0.000,2\nsteps,2,0.17,0.500,0.500,2\n").unwrap();
        std::fs::write(run.join("log.csv"), "iteration,steps,level_steps,beyond_clip\n249,1,2.0,0.9\n250,6144000,3.5,0.25\n").unwrap();
        let points = collect(&run).unwrap();
        assert_eq!(points.len(), 1);
        let p = &points[0];
        assert_eq!((p.iteration, p.runs, p.max_gates), (250, 2, 11.0));
        assert_eq!(p.completion_percent, 50.0);
        assert!((p.mean_score - 0.4).abs() < 1e-12 && (p.mean_gates - 7.0).abs() < 1e-12 && (p.mean_path_length - 11.0).abs() < 1e-12);
        assert_eq!(p.beyond_clip, 0.25);
        assert_eq!(p.levels, vec![(Category::Steps, 3.5)]);
        assert_eq!(p.skills, vec![(Category::Steps, 0.75)]);
        let text = csv(&points);
        assert!(text.lines().nth(1).unwrap().starts_with("250,6144000,2,50.0,0.4000,7.00,11,11.00,0.2500"), "{text}");
        std::fs::remove_dir_all(&run).unwrap();
    }

    #[test]
    fn held_out_completion_is_read_for_the_picking_seed_in_iteration_order() {
        let run = std::env::temp_dir().join(format!("acro_held_out_{}", std::process::id()));
        assert!(held_out(&run, "completion_percent").is_empty(), "no snapshots/ yet");
        std::fs::create_dir_all(run.join("snapshots")).unwrap();
        std::fs::write(
            run.join("snapshots/validation.csv"),
            "iteration,seed,runs,completed,completion_percent,mean_gates,onto_start_table,mean_trips,mean_score,completed_trips\n\
             5840,1001,30,13,43.3,6.83,29,8.57,0.0000,11.50\n\
             5820,1001,30,8,26.7,4.80,30,6.73,0.0000,\n\
             5840,2001,30,11,36.7,6.70,30,8.07,0.0060,10.25\n",
        )
        .unwrap();
        assert_eq!(held_out(&run, "completion_percent"), vec![(5820.0, 26.7), (5840.0, 43.3)]);
        // A row without completed runs has no trips figure.
        assert_eq!(held_out(&run, "completed_trips"), vec![(5840.0, 11.5)]);
        std::fs::remove_dir_all(&run).unwrap();
    }

    #[test]
    fn averages_are_placed_at_their_newest_checkpoint_for_the_picking_seed() {
        let run = std::env::temp_dir().join(format!("acro_held_out_averages_{}", std::process::id()));
        assert!(held_out_averages(&run, "completion_percent").is_empty(), "no snapshots/ yet");
        std::fs::create_dir_all(run.join("snapshots")).unwrap();
        std::fs::write(
            run.join("snapshots/averages.csv"),
            "models,seed,runs,completed,completion_percent
             paper_cpu_7400+8320,1001,30,28,93.3
             8200+8240,1001,30,19,63.3
             paper_cpu_7400+8320,2001,30,25,83.3
             unlabelled,1001,30,1,3.3
",
        )
        .unwrap();
        assert_eq!(held_out_averages(&run, "completion_percent"), vec![(8240.0, 63.3), (8320.0, 93.3)]);
        std::fs::remove_dir_all(&run).unwrap();
    }
}
