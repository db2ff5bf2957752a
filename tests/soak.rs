//! The soak: `launch_configs/soak.toml` (the Barkour course walked in a
//! loop in real time, every topic recorded with size-based splitting) for
//! `ACRO_SOAK_SECONDS` (180 here; `scripts/soak` runs 7200), every process
//! sampled every `ACRO_SOAK_EVERY` s (10; the script's 60): RSS, open
//! files, the policy's missed deadlines and lateness, the bag's size. The
//! samples go to soak.csv and soak.png in `ACRO_SOAK_OUT` (a scratch folder;
//! the script's results/soak/). Memory must stay flat within 5 % after the
//! first third of the run, open files must not grow, no process may die,
//! and the bag must split and read back.

mod support;

use acro_msgs::acrobotics_msgs::PolicyStatus;
use acro_node::{AcroNode, NodeSettings, QosPreset};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use support::*;

#[derive(Debug, Clone, Default)]
struct Sample {
    t: f64,
    /// Per process: RSS [kB] and open file descriptors.
    processes: BTreeMap<String, (u64, u64)>,
    deadlines_missed: u64,
    /// The policy's largest lateness since the last sample and the p99 of
    /// what its statuses reported [µs].
    lateness_max_us: f64,
    lateness_p99_us: f64,
    bag_bytes: u64,
    bag_files: usize,
}

fn env_or(key: &str, default: u64) -> u64 {
    std::env::var(key).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn proc_figures(pid: i32) -> Option<(u64, u64)> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let rss = status.lines().find(|l| l.starts_with("VmRSS:"))?.split_whitespace().nth(1)?.parse().ok()?;
    let fds = std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?.count() as u64;
    Some((rss, fds))
}

fn bag_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir).map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "mcap")).collect()).unwrap_or_default();
    files.sort();
    files
}

fn plot(samples: &[Sample], path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    if !course_node::plot::font_available() {
        return Ok(());
    }
    let root = BitMapBackend::new(path, (1200, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((3, 1));
    let end = samples.last().map(|s| s.t / 60.0).unwrap_or(1.0).max(0.1);
    let names: Vec<String> = samples.last().map(|s| s.processes.keys().cloned().collect()).unwrap_or_default();
    let rss_max = samples.iter().flat_map(|s| s.processes.values().map(|v| v.0 as f64 / 1024.0)).fold(1.0, f64::max);
    let mut chart =
        ChartBuilder::on(&areas[0]).caption("RSS per process [MB]", ("sans-serif", 22)).margin(10).x_label_area_size(30).y_label_area_size(60).build_cartesian_2d(0.0..end, 0.0..rss_max * 1.1)?;
    chart.configure_mesh().x_desc("minutes").draw()?;
    for (k, name) in names.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        let points: Vec<(f64, f64)> = samples.iter().filter_map(|s| s.processes.get(name).map(|v| (s.t / 60.0, v.0 as f64 / 1024.0))).collect();
        chart.draw_series(LineSeries::new(points, color))?.label(name.as_str()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    let late_max = samples.iter().map(|s| s.lateness_max_us / 1000.0).fold(1.0, f64::max);
    let mut chart = ChartBuilder::on(&areas[1])
        .caption("policy lateness [ms]: max (red), p99 (blue) per interval", ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..end, 0.0..late_max * 1.1)?;
    chart.configure_mesh().x_desc("minutes").draw()?;
    chart.draw_series(LineSeries::new(samples.iter().map(|s| (s.t / 60.0, s.lateness_max_us / 1000.0)), &RED))?;
    chart.draw_series(LineSeries::new(samples.iter().map(|s| (s.t / 60.0, s.lateness_p99_us / 1000.0)), &BLUE))?;
    let bag_max = samples.iter().map(|s| s.bag_bytes as f64 / 1e6).fold(1.0, f64::max);
    let mut chart =
        ChartBuilder::on(&areas[2]).caption("bag size [MB], all files", ("sans-serif", 22)).margin(10).x_label_area_size(30).y_label_area_size(60).build_cartesian_2d(0.0..end, 0.0..bag_max * 1.1)?;
    chart.configure_mesh().x_desc("minutes").draw()?;
    chart.draw_series(LineSeries::new(samples.iter().map(|s| (s.t / 60.0, s.bag_bytes as f64 / 1e6)), &BLUE))?;
    root.present()?;
    Ok(())
}

#[test]
fn the_soak_keeps_memory_and_files_flat_and_the_bag_splits() {
    let seconds = env_or("ACRO_SOAK_SECONDS", 180);
    let every = env_or("ACRO_SOAK_EVERY", 10);
    let out = std::env::var("ACRO_SOAK_OUT").map(PathBuf::from).unwrap_or_else(|_| scratch_dir("soak"));
    std::fs::create_dir_all(&out).unwrap();
    let domain = env_or("ACRO_SOAK_DOMAIN", 147) as u16;
    // The shipped file with its outputs in `out` and, for the short form, a smaller split.
    let mut file: toml::Table = toml::from_str(&std::fs::read_to_string(repo_root().join("launch_configs/soak.toml")).unwrap()).unwrap();
    file.insert("domain_id".into(), toml::Value::Integer(domain as i64));
    let bag_dir = out.join("bag");
    let _ = std::fs::remove_dir_all(&bag_dir);
    std::fs::create_dir_all(&bag_dir).unwrap();
    let max_bag_size = env_or("ACRO_SOAK_MAX_BAG_SIZE", 4_000_000);
    for node in file["node"].as_array_mut().unwrap() {
        let config = node.get_mut("config").unwrap().as_table_mut().unwrap();
        if config.contains_key("output_dir") {
            config.insert("output_dir".into(), toml::Value::String(out.join("course").display().to_string()));
        }
        if config.get("command").and_then(|c| c.as_str()) == Some("record") {
            config.insert("output".into(), toml::Value::String(bag_dir.join("soak.mcap").display().to_string()));
            config.insert("max_bag_size".into(), toml::Value::Integer(max_bag_size as i64));
        }
    }
    let launch_file = out.join("soak.toml");
    std::fs::write(&launch_file, toml::to_string(&file).unwrap()).unwrap();
    let mut command = command_in_domain(acro(), domain);
    command.current_dir(repo_root()).arg("launch").arg(&launch_file).env("ACRO_LOG", "info,ros2_client=warn,rustdds=warn,course_node=warn");
    let mut launch = ChildGuard::spawn("acro launch (soak)", command);
    // Only the launcher's pid and exit lines: two hours of the nodes' logs would fill the test's memory.
    let lines = launch.watch_stderr(|line| line.contains(", pid ") || line.contains("exited"));
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let samples = runtime.block_on(async {
        let mut settings = NodeSettings::new("soak_sampler");
        settings.domain_id = Some(domain);
        let mut node = AcroNode::new(settings).unwrap();
        let status = node.subscribe::<PolicyStatus>("/policy/status", QosPreset::Latched).unwrap();
        let started = Instant::now();
        let progress = indicatif::ProgressBar::new(seconds);
        progress.set_style(indicatif::ProgressStyle::with_template("soak {bar:40} {pos}/{len} s {msg}").unwrap());
        let mut samples = Vec::new();
        let mut next = Duration::from_secs(every);
        let (mut lateness, mut last_status) = (Vec::new(), PolicyStatus::default());
        while started.elapsed() < Duration::from_secs(seconds) {
            while let Ok((s, _)) = tokio::time::timeout(Duration::from_millis(100), status.recv()).await {
                lateness.push(s.period_error_us.abs());
                last_status = s;
            }
            if started.elapsed() < next {
                continue;
            }
            next += Duration::from_secs(every);
            let mut sample = Sample { t: started.elapsed().as_secs_f64(), ..Default::default() };
            for line in lines.lock().unwrap().iter().filter(|l| l.contains("started ")) {
                let name = line.split("started ").nth(1).and_then(|r| r.split(' ').next()).unwrap_or("?").to_string();
                let pid: i32 = line.split(", pid ").nth(1).and_then(|p| p.split_whitespace().next()).and_then(|p| p.parse().ok()).unwrap_or(0);
                let figures = proc_figures(pid).unwrap_or_else(|| panic!("{name} (pid {pid}) is gone at {:.0} s", sample.t));
                sample.processes.insert(name, figures);
            }
            lateness.sort_by(f64::total_cmp);
            sample.lateness_p99_us = lateness.get(lateness.len().saturating_sub(1).min(lateness.len() * 99 / 100)).copied().unwrap_or(0.0);
            sample.lateness_max_us = lateness.last().copied().unwrap_or(0.0);
            lateness.clear();
            sample.deadlines_missed = last_status.deadlines_missed;
            let files = bag_files(&bag_dir);
            sample.bag_files = files.len();
            sample.bag_bytes = files.iter().map(|f| std::fs::metadata(f).map(|m| m.len()).unwrap_or(0)).sum();
            progress.set_position(sample.t as u64);
            progress.set_message(format!("{} bag files, {:.0} MB", sample.bag_files, sample.bag_bytes as f64 / 1e6));
            samples.push(sample);
        }
        progress.finish_and_clear();
        node.close().await;
        samples
    });
    launch.interrupt();
    let (_, _, _) = launch.finish(Duration::from_secs(30));
    // soak.csv and soak.png.
    let names: Vec<String> = samples.last().map(|s| s.processes.keys().cloned().collect()).unwrap_or_default();
    let mut csv = String::from("t_s");
    for name in &names {
        csv += &format!(",{name}_rss_kb,{name}_fds");
    }
    csv += ",policy_deadlines_missed,policy_lateness_max_us,policy_lateness_p99_us,bag_bytes,bag_files\n";
    for s in &samples {
        csv += &format!("{:.1}", s.t);
        for name in &names {
            let (rss, fds) = s.processes.get(name).copied().unwrap_or_default();
            csv += &format!(",{rss},{fds}");
        }
        csv += &format!(",{},{:.0},{:.0},{},{}\n", s.deadlines_missed, s.lateness_max_us, s.lateness_p99_us, s.bag_bytes, s.bag_files);
    }
    std::fs::write(out.join("soak.csv"), &csv).unwrap();
    plot(&samples, &out.join("soak.png")).unwrap();
    eprintln!("{csv}");
    assert!(samples.len() >= 3, "{} samples", samples.len());
    // Memory flat within 5 % (and 2 MB for the smallest processes) from the first third on; files flat.
    let reference = &samples[samples.len() / 3];
    let last = samples.last().unwrap();
    for name in &names {
        let (rss0, fds0) = reference.processes[name];
        let (rss1, fds1) = last.processes[name];
        eprintln!(
            "{name}: RSS {:.1} MB at {:.0} s -> {:.1} MB at {:.0} s ({:+.1} %), files {fds0} -> {fds1}",
            rss0 as f64 / 1024.0,
            reference.t,
            rss1 as f64 / 1024.0,
            last.t,
            (rss1 as f64 / rss0 as f64 - 1.0) * 100.0
        );
        assert!(rss1 as f64 <= rss0 as f64 * 1.05 + 2048.0, "{name}: RSS grew from {rss0} kB to {rss1} kB");
        assert!(fds1 <= fds0 + 2, "{name}: open files grew from {fds0} to {fds1}");
    }
    // The bag split by size, and every finished file reads back.
    let files = bag_files(&bag_dir);
    assert!(files.len() >= 2, "the bag did not split at {max_bag_size} bytes: {files:?}");
    for f in &files {
        let contents = bag_tools::bag_file::BagContents::read(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert!(contents.complete && contents.damage.is_empty() && !contents.messages.is_empty(), "{}: complete {} damage {:?}", f.display(), contents.complete, contents.damage);
    }
}
