//! Every run's base path over the course map (PNG): obstacles in grey,
//! gates in blue, trips as red crosses, where failed runs ended as black dots.

use crate::record::RunRecord;
use acro_scoring::Event;
use acro_terrain::Shape;
use acro_terrain::course::Course;
use plotters::prelude::*;

/// DejaVu Sans from the system (fonts-dejavu-core); without it the plot has no text.
pub fn font_available() -> bool {
    use std::sync::OnceLock;
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED.get_or_init(|| {
        for path in ["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "/usr/share/fonts/TTF/DejaVuSans.ttf"] {
            if let Ok(bytes) = std::fs::read(path) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

pub fn trajectories(course: &Course, runs: &[RunRecord], path: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let text = font_available();
    let root = BitMapBackend::new(path, (1600, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut builder = ChartBuilder::on(&root);
    builder.margin(20);
    if text {
        builder.caption(format!("{}: {} runs", course.name, runs.len()), ("sans-serif", 26)).x_label_area_size(40).y_label_area_size(50);
    }
    let mut chart = builder.build_cartesian_2d(-0.5f64..course.length + 0.5, -2.2f64..2.2)?;
    if text {
        chart.configure_mesh().x_desc("x [m]").y_desc("y [m]").draw()?;
    }
    for shape in &course.terrain.shapes {
        match shape {
            Shape::Box { center, half_extents, .. } => {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(center[0] - half_extents[0], center[1] - half_extents[1]), (center[0] + half_extents[0], center[1] + half_extents[1])],
                    RGBColor(200, 200, 200).filled(),
                )))?;
            }
            Shape::Cylinder { center, .. } => {
                chart.draw_series(std::iter::once(Circle::new((center[0], center[1]), 5, RGBColor(90, 90, 90).filled())))?;
            }
        }
    }
    for gate in &course.gates {
        chart.draw_series(LineSeries::new([(gate.a[0], gate.a[1]), (gate.b[0], gate.b[1])], BLUE.stroke_width(2)))?;
    }
    for (i, run) in runs.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart.draw_series(LineSeries::new(run.trajectory.iter().map(|p| (p[0], p[1])), color.stroke_width(2)))?;
        for event in &run.events {
            if let Event::Trip { position, .. } = event {
                chart.draw_series(std::iter::once(Cross::new((position[0], position[1]), 7, RED.stroke_width(3))))?;
            }
        }
        if !run.metrics.completed
            && let Some(end) = run.trajectory.last()
        {
            chart.draw_series(std::iter::once(Circle::new((end[0], end[1]), 6, BLACK.filled())))?;
        }
    }
    root.present()?;
    Ok(())
}

/// One row per model, horizontal bars (the labels stay readable for the
/// 23 rows of the paper's ablations): completion (%), mean Barkour score
/// with its 90 % prediction interval, and how far the runs went (mean path
/// length, which still tells models apart when none completes).
pub fn comparison(rows: &[(String, acro_scoring::evaluation::EvaluationSummary)], path: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let text = font_available();
    let n = rows.len();
    let label_width = if text { 30 + 8 * rows.iter().map(|r| r.0.len()).max().unwrap_or(0) as u32 } else { 10 };
    let height = 130 + 30 * n as u32;
    let root = BitMapBackend::new(path, (label_width + 3 * 330, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let (labels, plots) = root.split_horizontally(label_width);
    let panels = plots.split_evenly((1, 3));
    let longest = rows.iter().map(|r| r.1.mean_trajectory_length).fold(0.0, f64::max);
    let distance_top = if longest > 0.0 { (longest * 1.15).ceil() } else { 1.0 };
    type Value<'a> = &'a dyn Fn(usize) -> (f64, Option<(f64, f64)>);
    let panel = |area: &DrawingArea<BitMapBackend, plotters::coord::Shift>, title: &str, top: f64, value: Value| -> Result<(), Box<dyn std::error::Error>> {
        let mut builder = ChartBuilder::on(area);
        builder.margin(15).margin_top(10).margin_right(30);
        if text {
            builder.caption(title, ("sans-serif", 18)).x_label_area_size(30).y_label_area_size(5);
        }
        let mut chart = builder.build_cartesian_2d(0f64..top, 0f64..n as f64)?;
        if text {
            chart.configure_mesh().disable_y_mesh().y_labels(0).x_labels(5).draw()?;
        }
        for i in 0..n {
            // Row 0 at the top.
            let y = (n - 1 - i) as f64;
            let (v, interval) = value(i);
            let color = Palette99::pick(i).to_rgba();
            chart.draw_series(std::iter::once(Rectangle::new([(0.0, y + 0.15), (v.clamp(0.0, top), y + 0.85)], color.filled())))?;
            if let Some((lo, hi)) = interval {
                chart.draw_series(std::iter::once(PathElement::new([(lo.clamp(0.0, top), y + 0.5), (hi.clamp(0.0, top), y + 0.5)], BLACK.stroke_width(2))))?;
            }
        }
        Ok(())
    };
    panel(&panels[0], "Completion (%)", 100.0, &|i| (rows[i].1.completion_percent, None))?;
    panel(&panels[1], "Barkour score (90 % interval)", 1.0, &|i| (rows[i].1.mean_score, Some(rows[i].1.score_interval)))?;
    panel(&panels[2], "Mean path length (m)", distance_top, &|i| (rows[i].1.mean_trajectory_length, None))?;
    if text {
        // Aligned with the bars: the charts' plotting area starts below the
        // caption (~10 + 18 + margins) and ends above the x labels (30 + 15).
        let (top, bottom) = (15.0 + 10.0 + 28.0, 30.0 + 15.0);
        let row_height = (height as f64 - top - bottom) / n as f64;
        for (i, (label, _)) in rows.iter().enumerate() {
            let y = top + row_height * (i as f64 + 0.5) - 7.0;
            labels.draw(&Text::new(label.clone(), (10, y as i32), ("sans-serif", 14)))?;
        }
    }
    root.present()?;
    Ok(())
}
