//! Every run's base path over the course map (PNG): obstacles in grey,
//! gates in blue, trips as red crosses, where failed runs ended as black dots.

use crate::node::RunRecord;
use acro_scoring::Event;
use acro_terrain::Shape;
use acro_terrain::course::Course;
use plotters::prelude::*;

/// DejaVu Sans from the system (fonts-dejavu-core); without it the plot has no text.
fn font_available() -> bool {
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
        if !run.metrics.completed {
            if let Some(end) = run.trajectory.last() {
                chart.draw_series(std::iter::once(Circle::new((end[0], end[1]), 6, BLACK.filled())))?;
            }
        }
    }
    root.present()?;
    Ok(())
}
