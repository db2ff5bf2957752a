//! Running a launch file: children, log prefixes, exit codes, shutdown.

use crate::file::{LaunchFile, NodeEntry, write_section};
use anyhow::{Context, Result};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

struct Running {
    name: String,
    required: bool,
    child: Child,
    exit: Option<i32>,
    /// A respawned node's next start, once it has exited.
    restart_at: Option<Instant>,
    /// How many times it was started again.
    restarts: u32,
}

fn code(status: std::process::ExitStatus) -> i32 {
    use std::os::unix::process::ExitStatusExt;
    status.code().unwrap_or_else(|| 128 + status.signal().unwrap_or(0))
}

/// Forwards a child's output line by line, prefixed with its name.
fn forward(name: String, stream: impl std::io::Read + Send + 'static, to_stderr: bool) {
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines().map_while(Result::ok) {
            if to_stderr {
                eprintln!("[{name}] {line}");
            } else {
                println!("[{name}] {line}");
            }
        }
    });
}

/// Signals every child still running, last started first, and waits up to
/// `timeout` for them; returns whether all have exited.
fn signal_all(children: &mut [Running], signal: Signal, timeout: Duration) -> bool {
    for running in children.iter_mut().rev() {
        if running.exit.is_none() {
            let _ = kill(Pid::from_raw(running.child.id() as i32), signal);
        }
    }
    let deadline = Instant::now() + timeout;
    loop {
        for running in children.iter_mut() {
            if running.exit.is_none()
                && let Ok(Some(status)) = running.child.try_wait()
            {
                running.exit = Some(code(status));
            }
        }
        if children.iter().all(|r| r.exit.is_some()) {
            return true;
        }
        if Instant::now() >= deadline {
            return false;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Starts one node of `file` as a child, its output forwarded with its name.
fn start(file: &LaunchFile, entry: &NodeEntry, dir: &std::path::Path, acro: &std::path::Path) -> Result<Child> {
    let section = write_section(dir, entry)?;
    let mut command = Command::new(acro);
    command.args(["--node-name", &entry.name, "--namespace", &entry.namespace]);
    if entry.use_sim_time.unwrap_or(file.use_sim_time) {
        command.arg("--use-sim-time");
    }
    for (key, value) in &entry.params {
        command.args(["-p", &format!("{key}:={value}")]);
    }
    for (from, to) in &entry.remaps {
        command.args(["--remap", &format!("{from}:={to}")]);
    }
    if entry.node == "bag" {
        command.arg("bag").args(crate::file::bag_args(&entry.config)?);
    } else {
        command.arg(&entry.node).arg("--config").arg(&section);
    }
    if let Some(domain) = file.domain_id {
        command.env("ROS_DOMAIN_ID", domain.to_string());
    }
    command.stdout(Stdio::piped()).stderr(Stdio::piped()).stdin(Stdio::null());
    let mut child = command.spawn().with_context(|| format!("cannot start node '{}'", entry.name))?;
    forward(entry.name.clone(), child.stdout.take().expect("piped"), false);
    forward(entry.name.clone(), child.stderr.take().expect("piped"), true);
    tracing::info!("started {} ({}), pid {}", entry.name, entry.node, child.id());
    Ok(child)
}

/// Starts the nodes of `file`; returns the exit code the launch ends with.
pub fn launch(file: &LaunchFile, acro: &std::path::Path, interrupted: Arc<AtomicBool>) -> Result<i32> {
    let dir = std::env::temp_dir().join(format!("acro_launch_{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut children: Vec<Running> = Vec::new();
    for entry in &file.nodes {
        if entry.start_after > 0.0 {
            let until = std::time::Instant::now() + Duration::from_secs_f64(entry.start_after);
            while std::time::Instant::now() < until && !interrupted.load(Ordering::SeqCst) {
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        let child = start(file, entry, &dir, acro)?;
        children.push(Running { name: entry.name.clone(), required: entry.required, child, exit: None, restart_at: None, restarts: 0 });
    }
    let mut result;
    let mut stopped_by_user = false;
    loop {
        if interrupted.load(Ordering::SeqCst) {
            tracing::info!("interrupted: stopping the nodes");
            result = 130;
            stopped_by_user = true;
            break;
        }
        let mut ended_by = None;
        for (running, entry) in children.iter_mut().zip(&file.nodes) {
            if running.exit.is_none()
                && let Some(status) = running.child.try_wait()?
            {
                let exit = code(status);
                running.exit = Some(exit);
                if running.required {
                    ended_by = Some((running.name.clone(), exit));
                } else if entry.respawn {
                    tracing::warn!("node {} exited with {exit}: respawning in {} s", running.name, entry.respawn_delay);
                    running.restart_at = Some(Instant::now() + Duration::from_secs_f64(entry.respawn_delay));
                } else if exit != 0 {
                    tracing::warn!("node {} exited with {exit}", running.name);
                }
            }
            if running.restart_at.is_some_and(|at| Instant::now() >= at) {
                running.restart_at = None;
                running.restarts += 1;
                running.child = start(file, entry, &dir, acro)?;
                running.exit = None;
                tracing::info!("respawned {} ({}), pid {} (restart {})", running.name, entry.node, running.child.id(), running.restarts);
            }
        }
        if let Some((name, exit)) = ended_by {
            tracing::info!("required node {name} exited with {exit}: stopping the others");
            result = exit;
            break;
        }
        if children.iter().all(|r| r.exit.is_some() && r.restart_at.is_none()) {
            result = children.iter().map(|r| r.exit.unwrap_or(0)).find(|c| *c != 0).unwrap_or(0);
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let timeout = Duration::from_secs_f64(file.shutdown_timeout);
    if !signal_all(&mut children, Signal::SIGINT, timeout) && !signal_all(&mut children, Signal::SIGTERM, timeout) {
        for running in children.iter_mut().filter(|r| r.exit.is_none()) {
            tracing::warn!("{} did not stop: SIGKILL", running.name);
            let _ = running.child.kill();
            if let Ok(status) = running.child.wait() {
                running.exit = Some(code(status));
            }
        }
    }
    // Ctrl-C is a normal way to end a launch: 0 when every node shut down
    // cleanly, else the first node's failure (or 130 if none says more).
    if stopped_by_user {
        let codes: Vec<i32> = children.iter().map(|r| r.exit.unwrap_or(130)).collect();
        result = if codes.iter().all(|c| *c == 0) { 0 } else { codes.into_iter().find(|c| *c != 0).unwrap_or(130) };
        for running in children.iter().filter(|r| r.exit != Some(0)) {
            tracing::warn!("{} did not shut down cleanly: exit {:?}", running.name, running.exit);
        }
    }
    // Give the forwarding threads a moment to print the last lines.
    std::thread::sleep(Duration::from_millis(100));
    let _ = std::fs::remove_dir_all(&dir);
    Ok(result)
}
