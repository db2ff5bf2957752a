//! Helpers for the system tests: the project's Python peers, our binary,
//! child processes that never outlive a test, and per-test DDS domains.
#![allow(dead_code)]

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub fn repo_root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The project's Python (with Cyclone DDS, rosbags, ...), made by scripts/setup.sh.
pub fn python() -> PathBuf {
    let python = repo_root().join(".venv/bin/python");
    assert!(python.exists(), "{} is missing: run ./scripts/setup.sh first (the README's test command does)", python.display());
    python
}

pub fn peer_script(name: &str) -> PathBuf {
    repo_root().join("tests/peers").join(name)
}

pub fn acro() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_acro"))
}

/// Cyclone DDS cannot find RustDDS on a loopback without multicast unless
/// it takes a participant index, so that RustDDS's unicast discovery probes
/// reach it (see README, "DDS discovery").
pub const CYCLONE_URI: &str = "<CycloneDDS><Domain><Discovery><ParticipantIndex>auto</ParticipantIndex></Discovery></Domain></CycloneDDS>";

/// A command with its own ROS domain, so parallel tests do not hear each other.
pub fn command_in_domain(program: impl AsRef<std::ffi::OsStr>, domain: u16) -> Command {
    let mut command = Command::new(program);
    command.env("ROS_DOMAIN_ID", domain.to_string()).env("CYCLONEDDS_URI", CYCLONE_URI).env("ACRO_LOG", "warn");
    command
}

/// A child process killed when dropped, so a failing test leaves nothing behind.
pub struct ChildGuard {
    pub child: Option<Child>,
    pub name: String,
}

impl ChildGuard {
    pub fn spawn(name: &str, mut command: Command) -> ChildGuard {
        let child = command.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
        ChildGuard { child: Some(child), name: name.to_string() }
    }

    /// Waits for the process to end (killing it after `timeout`) and returns
    /// (success, stdout, stderr).
    pub fn finish(mut self, timeout: Duration) -> (bool, String, String) {
        let mut child = self.child.take().expect("child");
        // Drain the pipes while waiting: a child with more output than a pipe
        // holds would otherwise block forever.
        let drain = |stream: Option<Box<dyn std::io::Read + Send>>| {
            std::thread::spawn(move || {
                let mut text = String::new();
                if let Some(mut s) = stream {
                    let mut bytes = Vec::new();
                    let _ = s.read_to_end(&mut bytes);
                    text = String::from_utf8_lossy(&bytes).into_owned();
                }
                text
            })
        };
        let out_reader = drain(child.stdout.take().map(|s| Box::new(s) as Box<dyn std::io::Read + Send>));
        let err_reader = drain(child.stderr.take().map(|s| Box::new(s) as Box<dyn std::io::Read + Send>));
        let deadline = Instant::now() + timeout;
        let status = loop {
            if let Some(status) = child.try_wait().expect("wait") {
                break Some(status);
            }
            if Instant::now() >= deadline {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let stdout = out_reader.join().unwrap_or_default();
        let stderr = err_reader.join().unwrap_or_default();
        if status.is_none() {
            return (false, stdout, format!("{stderr}\n[{} killed after {:?}]", self.name, timeout));
        }
        (status.unwrap().success(), stdout, stderr)
    }

    /// The child's stderr lines that `keep` accepts, collected as they come
    /// (a test watches a launcher's log); its stdout is drained unread, as
    /// a full pipe would stop the child.
    pub fn watch_stderr(&mut self, keep: fn(&str) -> bool) -> std::sync::Arc<std::sync::Mutex<Vec<String>>> {
        use std::io::BufRead;
        let lines = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let child = self.child.as_mut().expect("child");
        let (stdout, stderr) = (child.stdout.take().expect("piped"), child.stderr.take().expect("piped"));
        std::thread::spawn(move || std::io::copy(&mut std::io::BufReader::new(stdout), &mut std::io::sink()));
        let sink = lines.clone();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stderr).lines().map_while(Result::ok).filter(|l| keep(l)) {
                sink.lock().unwrap().push(line);
            }
        });
        lines
    }

    /// Sends SIGINT (as Ctrl-C would).
    pub fn interrupt(&self) {
        self.signal(2);
    }

    /// Sends a signal (9: kill -9, no chance to clean up).
    pub fn signal(&self, signal: i32) {
        if let Some(child) = &self.child {
            unsafe { libc_kill(child.id() as i32, signal) };
        }
    }
}

unsafe extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, signal: i32) -> i32;
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// A fresh scratch directory under target/, removed at the start of the next run.
pub fn scratch_dir(test: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// Runs a command to completion, panicking with its output if it fails.
pub fn run_ok(name: &str, command: Command, timeout: Duration) -> String {
    let (ok, stdout, stderr) = ChildGuard::spawn(name, command).finish(timeout);
    assert!(ok, "{name} failed\n--- stdout\n{stdout}\n--- stderr\n{stderr}");
    stdout
}

/// Reads a bag with the independent Python readers (tests/peers/bag_read.py).
pub fn bag_read(bag: &Path) -> serde_json::Value {
    let mut read = Command::new(python());
    read.arg(peer_script("bag_read.py")).arg(bag);
    serde_json::from_str(run_ok("bag_read.py", read, Duration::from_secs(120)).trim()).unwrap()
}

/// `acro bag record`'s closing table: topic -> (messages, lost, first_seq).
pub fn recorder_table(stdout: &str) -> std::collections::BTreeMap<String, (u64, u64, u64)> {
    stdout
        .lines()
        .skip_while(|l| !l.starts_with("topic "))
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (f.len() == 5).then(|| (f[0].to_string(), (f[1].parse().unwrap(), f[3].parse().unwrap(), f[4].parse().unwrap())))
        })
        .collect()
}

/// A lock-step sim + policy run recorded to `bag` (`acro bag record --all`).
/// The lock-step sim repeats its first sensor set until targets come, so the
/// recorder, started with the sim, is subscribed before the policy drives.
pub fn record_lockstep_run(domain: u16, sim_args: &[&str], policy_args: &[&str], bag: &Path) {
    let mut sim = command_in_domain(acro(), domain);
    sim.arg("sim").args(["--mode", "lockstep"]).args(sim_args);
    let sim = ChildGuard::spawn("acro sim", sim);
    let mut record = command_in_domain(acro(), domain);
    record.args(["bag", "record", "--all", "-o", bag.to_str().unwrap()]);
    let recorder = ChildGuard::spawn("acro bag record", record);
    std::thread::sleep(Duration::from_secs(3));
    let mut policy = command_in_domain(acro(), domain);
    policy.arg("policy").args(policy_args);
    let policy = ChildGuard::spawn("acro policy", policy);
    let (ok, _, err) = sim.finish(Duration::from_secs(120));
    assert!(ok, "{err}");
    std::thread::sleep(Duration::from_millis(800));
    policy.interrupt();
    recorder.interrupt();
    let _ = policy.finish(Duration::from_secs(10));
    let (ok, out, err) = recorder.finish(Duration::from_secs(20));
    assert!(ok, "{out}\n{err}");
}
