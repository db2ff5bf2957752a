//! The policy's periodic loop and the bridge's safety cycle on real-time
//! threads (issue 22): where the permission exists (root here) the kernel
//! says the threads are SCHED_FIFO at the configured priority, and the
//! status topics say so; without it (the same binary under `setpriv` and
//! `prlimit`, which take CAP_SYS_NICE, CAP_IPC_LOCK and the rtprio limit
//! away) the nodes run at normal scheduling and warn once with the fix.

mod support;

use acro_msgs::acrobotics_msgs::{BridgeStatus, PolicyStatus};
use acro_node::rt::{RealtimeConfig, make_current_thread_realtime, thread_scheduling};
use acro_node::{AcroNode, NodeSettings, QosPreset};
use std::process::Command;
use std::time::{Duration, Instant};
use support::{ChildGuard, acro, command_in_domain, repo_root};

/// The kernel thread id of `pid`'s thread named `name`.
fn thread_named(pid: u32, name: &str) -> Option<i32> {
    std::fs::read_dir(format!("/proc/{pid}/task")).ok()?.flatten().find_map(|task| {
        let comm = std::fs::read_to_string(task.path().join("comm")).ok()?;
        (comm.trim() == name).then(|| task.file_name().to_str()?.parse().ok()).flatten()
    })
}

/// Whether this process may use SCHED_FIFO (root, or rtprio granted).
fn permitted() -> bool {
    std::thread::spawn(|| make_current_thread_realtime(&RealtimeConfig { thread_priority: 1, lock_memory: false }).warning.is_none()).join().unwrap()
}

fn policy_and_bridge(domain: u16, wrap: &[&str]) -> (ChildGuard, ChildGuard) {
    let model = repo_root().join("policy_models/stand_still.onnx");
    let args = |node: &[&str]| -> Command {
        let mut command = if wrap.is_empty() { command_in_domain(acro(), domain) } else { command_in_domain(wrap[0], domain) };
        command.args(&wrap[1.min(wrap.len())..]);
        if !wrap.is_empty() {
            command.arg(acro());
        }
        command.args(node);
        command
    };
    let policy = ChildGuard::spawn("acro policy", args(&["policy", "--model", model.to_str().unwrap()]));
    let bridge = ChildGuard::spawn("acro bridge", args(&["bridge"]));
    (policy, bridge)
}

/// The first /policy/status and /bridge/status with a loop report.
fn statuses(domain: u16) -> (PolicyStatus, BridgeStatus) {
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async move {
        let mut settings = NodeSettings::new("realtime_probe");
        settings.domain_id = Some(domain);
        let mut node = AcroNode::new(settings).unwrap();
        let policy = node.subscribe::<PolicyStatus>("/policy/status", QosPreset::Latched).unwrap();
        let bridge = node.subscribe::<BridgeStatus>("/bridge/status", QosPreset::Latched).unwrap();
        let deadline = Instant::now() + Duration::from_secs(30);
        let (mut p, mut b) = (None, None);
        while (p.is_none() || b.is_none()) && Instant::now() < deadline {
            tokio::select! {
                (s, _) = policy.recv() => if !s.loop_scheduling.is_empty() { p = Some(s) },
                (s, _) = bridge.recv() => if s.loop_scheduling != "starting" && !s.loop_scheduling.is_empty() { b = Some(s) },
                _ = tokio::time::sleep(Duration::from_millis(200)) => {}
            }
        }
        drop((policy, bridge));
        node.close().await;
        (p.expect("a /policy/status with the loop's scheduling"), b.expect("a /bridge/status with the cycle's scheduling"))
    })
}

fn wait_for_thread(pid: u32, name: &str) -> i32 {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        if let Some(tid) = thread_named(pid, name) {
            return tid;
        }
        assert!(Instant::now() < deadline, "process {pid} has no thread {name}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn where_permitted_the_loops_really_run_on_sched_fifo_and_say_so() {
    let domain = 110;
    let (policy, bridge) = policy_and_bridge(domain, &[]);
    let mut sim = command_in_domain(acro(), domain);
    sim.args(["sim", "--duration", "30"]);
    let sim = ChildGuard::spawn("acro sim", sim);
    let (p, b) = statuses(domain);
    let (policy_pid, bridge_pid, sim_pid) = (policy.child.as_ref().unwrap().id(), bridge.child.as_ref().unwrap().id(), sim.child.as_ref().unwrap().id());
    let read = |pid, name| thread_scheduling(wait_for_thread(pid, name)).unwrap();
    if permitted() {
        // Read back from the kernel (sched_getscheduler on the thread), not from the node's word.
        assert_eq!(read(policy_pid, "policy-rt"), (libc::SCHED_FIFO, 50));
        assert_eq!(read(bridge_pid, "bridge-rt"), (libc::SCHED_FIFO, 50));
        assert_eq!(read(sim_pid, "sim-rt"), (libc::SCHED_FIFO, 50), "the sim's realtime stepping");
        assert_eq!(read(sim_pid, "sim-out"), (libc::SCHED_FIFO, 49));
        // The publishing threads just below; the DDS threads ten below.
        assert_eq!(read(policy_pid, "policy-out"), (libc::SCHED_FIFO, 49));
        assert_eq!(read(bridge_pid, "bridge-out"), (libc::SCHED_FIFO, 49));
        assert_eq!((p.loop_scheduling.as_str(), p.memory_locked), ("SCHED_FIFO 50", true), "{p:?}");
        assert_eq!((b.loop_scheduling.as_str(), b.memory_locked), ("SCHED_FIFO 50", true), "{b:?}");
    } else {
        assert_eq!(read(policy_pid, "policy-rt").0, libc::SCHED_OTHER);
        assert_eq!(p.loop_scheduling, "SCHED_OTHER");
    }
    // The status topics' counters are live: no deadline missed on an idle loop.
    assert_eq!(p.deadlines_missed, 0, "{p:?}");
    policy.interrupt();
    bridge.interrupt();
    let (ok, _, err) = policy.finish(Duration::from_secs(10));
    assert!(ok, "{err}");
    let (ok, _, err) = bridge.finish(Duration::from_secs(10));
    assert!(ok, "{err}");
    sim.interrupt();
    let (ok, _, err) = sim.finish(Duration::from_secs(10));
    assert!(ok, "{err}");
}

#[test]
fn without_the_permission_the_loops_run_at_normal_scheduling_and_warn_once_with_the_fix() {
    let domain = 111;
    // No rtprio, 64 KiB of lockable memory, and for root also no CAP_SYS_NICE
    // or CAP_IPC_LOCK (a user without them cannot drop them from the bounding set).
    let mut wrap = vec!["prlimit", "--rtprio=0:0", "--memlock=65536:65536"];
    // SAFETY: geteuid reads the process's effective user id.
    if unsafe { libc::geteuid() } == 0 {
        wrap.extend(["setpriv", "--inh-caps=-sys_nice,-ipc_lock", "--bounding-set=-sys_nice,-ipc_lock", "--"]);
    }
    let (policy, bridge) = policy_and_bridge(domain, &wrap);
    let (p, b) = statuses(domain);
    assert_eq!((p.loop_scheduling.as_str(), p.memory_locked), ("SCHED_OTHER", false), "{p:?}");
    assert_eq!((b.loop_scheduling.as_str(), b.memory_locked), ("SCHED_OTHER", false), "{b:?}");
    let tid = wait_for_thread(policy.child.as_ref().unwrap().id(), "policy-rt");
    assert_eq!(thread_scheduling(tid).unwrap().0, libc::SCHED_OTHER);
    // The fallback runs the loop: the policy says why it is silent (no inputs), the bridge damps.
    assert!(p.inactive_reason.contains("received yet"), "{p:?}");
    assert_eq!(b.state_name, "DISARMED");
    policy.interrupt();
    bridge.interrupt();
    for (name, guard) in [("policy", policy), ("bridge", bridge)] {
        let (ok, _, err) = guard.finish(Duration::from_secs(10));
        assert!(ok, "{name}: {err}");
        let warnings: Vec<&str> = err.lines().filter(|l| l.contains("SCHED_FIFO 50 refused")).collect();
        assert_eq!(warnings.len(), 1, "{name} warns once:\n{err}");
        for fix in ["rtprio", "memlock", "--cap-add=sys_nice", "memory not locked"] {
            assert!(warnings[0].contains(fix), "{name}'s warning names {fix}: {}", warnings[0]);
        }
    }
}
