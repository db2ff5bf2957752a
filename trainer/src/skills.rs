//! The skills evaluation, like the paper's fundamental-skills figure: for
//! every terrain category and level, episodes at one commanded speed (0.6 m/s) with the policy's
//! mean action; success is reaching the lane's last goal, or covering 80 %
//! of v_cmd · 20 s (the curriculum's promotion distance, counted as the
//! run's `curriculum.progress` counts it), without falling.
//! Falls are counted on their own (a robot that stops short of the distance
//! fails without falling). Tables on stdout, skills.csv and skills.png in the
//! run directory.

use acro_terrain::lanes::{Category, LEVELS};
use anyhow::Result;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;
use tch::Tensor;

/// The header of skills.csv (read back by `skills_compare`).
pub const CSV_HEADER: &str = "category,level,difficulty,success_rate,fall_rate,episodes";

pub fn evaluate(run: &Path, episodes: usize, level_step: u32, speed: f64, engine: acro_physics::Engine) -> Result<()> {
    let (config, _vs, ac) = crate::load_run(run)?;
    let levels: Vec<u32> = (0..LEVELS).step_by(level_step.max(1) as usize).collect();
    let lanes: Vec<(Category, u32)> = Category::ALL.iter().flat_map(|c| levels.iter().map(move |l| (*c, *l))).collect();
    let mut env_config = config.env.clone();
    env_config.agents = lanes.len();
    env_config.command_range = [speed, speed];
    env_config.noise.level = 0.0;
    env_config.domain.push_interval = 0.0;
    env_config.engine = engine;
    env_config.curriculum.categories = Category::ALL.iter().map(|c| c.name().to_string()).collect();
    let mut env = acro_training::VecEnv::new(env_config).map_err(|e| anyhow::anyhow!(e))?;
    env.fix_lanes(&lanes);
    let n = lanes.len();
    // Per lane: (succeeded, fell) of each episode.
    let mut results: BTreeMap<(usize, u32), Vec<(bool, bool)>> = BTreeMap::new();
    let mut obs = Tensor::from_slice(&env.observe()).view([n as i64, -1]);
    let progress = indicatif::ProgressBar::new((n * episodes) as u64);
    let expected = 0.8 * speed * config.env.episode_length;
    let mut flat_speeds = Vec::new();
    while results.values().map(|v| v.len().min(episodes)).sum::<usize>() < n * episodes {
        let actions = tch::no_grad(|| ac.actor.forward(&obs));
        let flat: Vec<f32> = Vec::try_from(&actions.view([-1]))?;
        let step = env.step(&flat);
        for e in step.episodes {
            tracing::debug!(
                "{} level {}: {:.1} s, {:.2} m, {}",
                e.category.name(),
                e.level,
                e.length,
                e.distance,
                if e.finished {
                    "finished"
                } else if e.timeout {
                    "timeout"
                } else {
                    "fell"
                }
            );
            if e.category == Category::Flat && !e.is_fall() {
                flat_speeds.push(e.distance / e.length);
            }
            let key = (Category::ALL.iter().position(|c| *c == e.category).unwrap_or(0), e.level);
            let entry = results.entry(key).or_default();
            if entry.len() < episodes {
                // Counted as the run's promotion rule counts it: along x, a slalom
                // tracked exactly covers 0.4-0.6 of the distance and never succeeds.
                entry.push((e.finished || (e.timeout && e.progress >= expected), e.is_fall()));
                progress.inc(1);
            }
        }
        obs = Tensor::from_slice(&step.observations).view([n as i64, -1]);
    }
    progress.finish_and_clear();
    let share = |c: usize, l: u32, pick: fn(&(bool, bool)) -> bool| results.get(&(c, l)).map(|v| v.iter().filter(|e| pick(e)).count() as f64 / v.len().max(1) as f64).unwrap_or(0.0);
    let rate = |c: usize, l: u32| share(c, l, |e| e.0);
    let falls = |c: usize, l: u32| share(c, l, |e| e.1);
    let mut table = String::new();
    for (title, value) in [("success %", &rate as &dyn Fn(usize, u32) -> f64), ("falls %", &falls)] {
        write!(table, "{title:<16}")?;
        for l in &levels {
            write!(table, "{l:>5}")?;
        }
        table.push('\n');
        for (c, category) in Category::ALL.iter().enumerate() {
            write!(table, "{:<16}", category.name())?;
            for l in &levels {
                write!(table, "{:>5.0}", value(c, *l) * 100.0)?;
            }
            table.push('\n');
        }
    }
    let mut csv = format!("{CSV_HEADER}\n");
    for (c, category) in Category::ALL.iter().enumerate() {
        for l in &levels {
            writeln!(csv, "{},{l},{:.4},{:.3},{:.3},{episodes}", category.name(), acro_terrain::lanes::difficulty(*category, *l), rate(c, *l), falls(c, *l))?;
        }
    }
    let mean_speed = flat_speeds.iter().sum::<f64>() / flat_speeds.len().max(1) as f64;
    writeln!(table, "flat ground: mean forward speed {mean_speed:.2} m/s at a command of {speed:.2} m/s ({} episodes without a fall)", flat_speeds.len())?;
    print!("{table}");
    let stem = crate::speeds::file_stem("skills", engine);
    std::fs::write(run.join(format!("{stem}.csv")), csv)?;
    std::fs::write(run.join(format!("{stem}.txt")), &table)?;
    plot(&run.join(format!("{stem}.png")), &levels, &rate, &falls)?;
    println!("wrote {stem}.csv, {stem}.txt and {stem}.png in {}", run.display());
    Ok(())
}

fn plot(path: &Path, levels: &[u32], rate: &dyn Fn(usize, u32) -> f64, falls: &dyn Fn(usize, u32) -> f64) -> Result<()> {
    use plotters::prelude::*;
    if !crate::log::font_available() {
        return Ok(());
    }
    let root = BitMapBackend::new(path, (1000, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    // Two panels: success above, falls below (one chart of both overlaps).
    let panels = root.split_evenly((2, 1));
    for (panel, (title, value)) in panels.iter().zip([("success rate", rate), ("fall rate", falls)]) {
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("{title} per terrain category against difficulty level"), ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..(LEVELS - 1) as f64, 0.0..100.0)?;
        chart.configure_mesh().x_desc("level").y_desc(format!("{title} %")).draw()?;
        for (c, category) in Category::ALL.iter().enumerate() {
            let color = Palette99::pick(c).to_rgba();
            let points: Vec<(f64, f64)> = levels.iter().map(|l| (*l as f64, value(c, *l) * 100.0)).collect();
            chart.draw_series(LineSeries::new(points, color.stroke_width(2)))?.label(category.name()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    }
    root.present()?;
    Ok(())
}
