//! Speed tracking on flat ground: for each commanded speed, episodes on flat
//! lanes with the policy's mean action; the mean forward speed (distance
//! along the lane over the episode's length) against the command, and the
//! falls. Table on stdout, speeds.csv and speeds.png in the run directory.
//! With `sampled`, the actions are drawn as in training (mean plus the
//! learned std times N(0, 1)), which shows how far the exploration noise
//! alone moves the speed the actor was trained to hold (seeded from
//! `run.seed`: the same table at every call).

use acro_terrain::lanes::Category;
use anyhow::Result;
use std::fmt::Write;
use std::path::Path;
use tch::Tensor;

pub struct SpeedRow {
    pub command: f64,
    pub speeds: Vec<f64>,
    pub falls: usize,
}

impl SpeedRow {
    pub fn mean(&self) -> f64 {
        self.speeds.iter().sum::<f64>() / self.speeds.len().max(1) as f64
    }
}

/// An evaluation's file name: `name`, with the engine's name after it
/// where it is not the trainer's own (skills.csv beside skills_mujoco.csv).
pub fn file_stem(name: &str, engine: acro_physics::Engine) -> String {
    match engine {
        acro_physics::Engine::Rapier => name.to_string(),
        other => format!("{name}_{other}"),
    }
}

pub fn evaluate(run: &Path, commands: &[f64], episodes: usize, sampled: bool, engine: acro_physics::Engine) -> Result<Vec<SpeedRow>> {
    // Refused before the model is loaded: load_run falls back to policy.onnx, which has no std.
    if sampled && !run.join("weights.ot").exists() {
        anyhow::bail!("{}: sampled actions need the learned std, which is in the checkpoint (weights.ot), not in policy.onnx", run.display());
    }
    let (config, _vs, ac) = crate::load_run(run)?;
    // The same draws at every call, so that a table can be reproduced.
    tch::manual_seed(config.run.seed as i64);
    let mut rows = Vec::new();
    let progress = indicatif::ProgressBar::new((commands.len() * episodes) as u64);
    for &command in commands {
        let mut env_config = config.env.clone();
        env_config.agents = episodes;
        env_config.command_range = [command, command];
        env_config.noise.level = 0.0;
        env_config.domain.push_interval = 0.0;
        env_config.engine = engine;
        let mut env = acro_training::VecEnv::new(env_config).map_err(|e| anyhow::anyhow!(e))?;
        env.fix_lanes(&vec![(Category::Flat, 0); episodes]);
        let mut row = SpeedRow { command, speeds: Vec::new(), falls: 0 };
        let mut done = vec![false; episodes];
        let mut obs = Tensor::from_slice(&env.observe()).view([episodes as i64, -1]);
        while done.iter().any(|d| !d) {
            let actions = if sampled { ac.act(&obs).0 } else { tch::no_grad(|| ac.actor.forward(&obs)) };
            let step = env.step(&Vec::<f32>::try_from(&actions.view([-1]))?);
            for e in step.episodes {
                if std::mem::replace(&mut done[e.agent], true) {
                    continue;
                }
                progress.inc(1);
                if e.is_fall() {
                    row.falls += 1;
                } else {
                    row.speeds.push(e.distance / e.length.max(1e-9));
                }
            }
            obs = Tensor::from_slice(&step.observations).view([episodes as i64, -1]);
        }
        rows.push(row);
    }
    progress.finish_and_clear();
    let mut table = format!("{:>12} {:>12} {:>10} {:>8}\n", "command m/s", "speed m/s", "error %", "falls");
    let mut csv = String::from("command,mean_speed,error,falls,episodes\n");
    for r in &rows {
        let error = (r.mean() - r.command) / r.command;
        writeln!(table, "{:>12.2} {:>12.2} {:>+10.0} {:>5}/{}", r.command, r.mean(), error * 100.0, r.falls, episodes)?;
        writeln!(csv, "{:.2},{:.4},{:.4},{},{episodes}", r.command, r.mean(), error, r.falls)?;
    }
    print!("{table}");
    let title = "forward speed on flat ground against the command";
    let (stem, title) = if sampled { (file_stem("speeds_sampled", engine), format!("{title} (sampled actions, {engine})")) } else { (file_stem("speeds", engine), format!("{title} ({engine})")) };
    std::fs::write(run.join(format!("{stem}.csv")), csv)?;
    std::fs::write(run.join(format!("{stem}.txt")), &table)?;
    plot(&run.join(format!("{stem}.png")), &title, &rows)?;
    println!("wrote {stem}.csv, {stem}.txt and {stem}.png in {}", run.display());
    Ok(rows)
}

fn plot(path: &Path, title: &str, rows: &[SpeedRow]) -> Result<()> {
    use plotters::prelude::*;
    if !crate::log::font_available() {
        return Ok(());
    }
    let root = BitMapBackend::new(path, (700, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let top = rows.iter().flat_map(|r| r.speeds.iter().copied().chain([r.command])).fold(1.0f64, f64::max) * 1.1;
    let mut chart = ChartBuilder::on(&root).caption(title, ("sans-serif", 22)).margin(15).x_label_area_size(40).y_label_area_size(50).build_cartesian_2d(0.0..top, 0.0..top)?;
    chart.configure_mesh().x_desc("commanded speed [m/s]").y_desc("measured speed [m/s]").draw()?;
    chart.draw_series(LineSeries::new([(0.0, 0.0), (top, top)], BLACK.mix(0.4)))?.label("measured = command").legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.4)));
    chart
        .draw_series(rows.iter().flat_map(|r| r.speeds.iter().map(move |s| Circle::new((r.command, *s), 3, BLUE.mix(0.5).filled()))))?
        .label("episodes")
        .legend(|(x, y)| Circle::new((x + 10, y), 3, BLUE.filled()));
    chart.draw_series(LineSeries::new(rows.iter().map(|r| (r.command, r.mean())), RED.stroke_width(2)))?.label("mean").legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).position(SeriesLabelPosition::UpperLeft).draw()?;
    root.present()?;
    Ok(())
}
