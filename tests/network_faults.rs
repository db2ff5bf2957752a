//! The deployment path over an impaired link between two "machines": the
//! robot side (sim in hardware mode + bridge) in one network namespace,
//! the operator side (policy, and this test as the operator's tools) in
//! another, joined by an Ethernet link that loses, delays, reorders,
//! duplicates or cuts frames (`network_faults/link.rs`; the kernel here has
//! no netem). Discovery crosses it with no settings. Each case runs 8 s;
//! the table of what the bridge and the policy counted goes to stderr and
//! into the README's robot-bridge section. Needs root (namespaces, TAP).

#[path = "network_faults/link.rs"]
mod link;
mod support;

use acro_msgs::acrobotics_msgs::{BridgeStatus, PolicyStatus};
use acro_msgs::std_msgs::Bool;
use acro_node::{AcroNode, NodeSettings, QosPreset};
use link::{Impairment, Link};
use std::time::{Duration, Instant};
use support::*;

/// `acro <args>` inside namespace `ns`, in `domain`.
fn acro_in(ns: &str, domain: u16, args: &[&str]) -> std::process::Command {
    let mut command = command_in_domain("ip", domain);
    command.args(["netns", "exec", ns]).arg(acro()).args(args);
    command
}

/// One case's figures, from the bridge's and the policy's status counters.
#[derive(Debug, Default, Clone)]
struct Figures {
    name: &'static str,
    faults: u64,
    fault_reasons: Vec<String>,
    targets_refused: u64,
    policy_skipped_stale: u64,
    frames_dropped: u64,
    frames_duplicated: u64,
    rearm_s: Vec<f64>,
    /// Share of the bridge's status messages in RUNNING while the case ran.
    running_share: Option<f64>,
}

#[test]
fn the_robot_bridge_over_a_lossy_reordering_and_partitioned_link() {
    assert!(std::path::Path::new("/dev/net/tun").exists(), "this test needs /dev/net/tun and root (network namespaces)");
    let domain = 146;
    let link = Link::new("acnf", 78);
    let [robot_ns, operator_ns] = link.namespaces.clone();
    let root = repo_root();
    // sim_robot.toml's sim and bridge sections; the test arms (no arm_after).
    let launch: toml::Table = toml::from_str(&std::fs::read_to_string(root.join("launch_configs/sim_robot.toml")).unwrap()).unwrap();
    let dir = scratch_dir("network_faults");
    let section = |name: &str| -> String {
        let node = launch["node"].as_array().unwrap().iter().find(|n| n["name"].as_str() == Some(name)).unwrap();
        let mut config = node["config"].as_table().unwrap().clone();
        config.remove("arm_after");
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, toml::to_string(&config).unwrap()).unwrap();
        path.to_str().unwrap().to_string()
    };
    let _sim = ChildGuard::spawn("acro sim", acro_in(&robot_ns, domain, &["--namespace", "/robot", "sim", "--config", &section("robot")]));
    let _bridge = ChildGuard::spawn("acro bridge", acro_in(&robot_ns, domain, &["bridge", "--config", &section("bridge")]));
    let model = root.join("policy_models/stand_still.onnx");
    let _policy = ChildGuard::spawn("acro policy", acro_in(&operator_ns, domain, &["--namespace", "/acro", "policy", "--model", model.to_str().unwrap(), "--max-input-age", "0.25"]));
    let impairment = link.impairment.clone();
    let counts = link.counts.clone();
    let figures = link::in_namespace(&operator_ns, move || {
        let runtime = tokio::runtime::Runtime::new().unwrap();
        runtime.block_on(async move {
            let mut settings = NodeSettings::new("operator");
            settings.domain_id = Some(domain);
            let mut node = AcroNode::new(settings).unwrap();
            let arm = node.publisher::<Bool>("/bridge/arm", QosPreset::Command).unwrap();
            let reset = node.publisher::<acro_msgs::std_msgs::StringMsg>("/sim/reset", QosPreset::Command).unwrap();
            let status = node.subscribe::<BridgeStatus>("/bridge/status", QosPreset::Latched).unwrap();
            let policy_status = node.subscribe::<PolicyStatus>("/policy/status", QosPreset::Latched).unwrap();
            // The newest status within `within`.
            let newest = async |within: Duration| -> Option<BridgeStatus> {
                let mut last = None;
                let until = Instant::now() + within;
                while let Ok((s, _)) = tokio::time::timeout(until.saturating_duration_since(Instant::now()), status.recv()).await {
                    last = Some(s);
                }
                last
            };
            // Arms until a status says RUNNING (on a clean link); the seconds it took.
            let run = async |what: &str| -> f64 {
                let asked = Instant::now();
                let mut last = String::new();
                loop {
                    assert!(asked.elapsed() < Duration::from_secs(60), "{what}: the bridge never ran over the link; last status: {last}");
                    arm.publish(Bool { data: true });
                    let until = Instant::now() + Duration::from_millis(2500);
                    while let Ok((s, _)) = tokio::time::timeout(until.saturating_duration_since(Instant::now()), status.recv()).await {
                        last = format!("{}: {}", s.state_name, s.reason);
                        if s.state == BridgeStatus::RUNNING {
                            return asked.elapsed().as_secs_f64();
                        }
                    }
                    // A robot that fell while faulted, or cannot stand from where it
                    // lies, is stood up by a human: here, the sim is reset (README).
                    if ["did not reach", "stalled", "roll", "pitch"].iter().any(|w| last.contains(w)) {
                        reset.publish(acro_msgs::std_msgs::StringMsg { data: String::new() });
                        tokio::time::sleep(Duration::from_secs(1)).await;
                    }
                }
            };
            let first = run("the first arm").await;
            eprintln!("over the link with no settings: RUNNING {first:.1} s after the first arm request");
            let cases: [(&str, Impairment); 6] = [
                ("clean link", Impairment::default()),
                ("loss 1 %", Impairment { loss: 0.01, ..Default::default() }),
                ("loss 5 %", Impairment { loss: 0.05, ..Default::default() }),
                ("loss 20 %", Impairment { loss: 0.20, ..Default::default() }),
                ("delay 5-50 ms (reorders)", Impairment { delay: Duration::from_millis(5), jitter: Duration::from_millis(45), ..Default::default() }),
                ("duplicate 10 %, delay 5-15 ms", Impairment { duplicate: 0.10, delay: Duration::from_millis(5), jitter: Duration::from_millis(10), ..Default::default() }),
            ];
            let mut table = Vec::new();
            let snapshot = async || {
                let b = newest(Duration::from_millis(300)).await.expect("a bridge status");
                let mut p = None;
                while let Some((s, _)) = policy_status.try_recv() {
                    p = Some(s);
                }
                (b, p.map(|p| p.skipped_stale).unwrap_or(0))
            };
            for (name, case) in cases {
                let (before, skipped_before) = snapshot().await;
                let link_before = *counts.lock().unwrap();
                *impairment.lock().unwrap() = case;
                let mut f = Figures { name, ..Default::default() };
                let until = Instant::now() + Duration::from_secs(8);
                let mut faults_seen = before.faults;
                let (mut running, mut all) = (0u32, 0u32);
                let mut last_arm = Instant::now();
                while Instant::now() < until {
                    let Ok((s, _)) = tokio::time::timeout(Duration::from_millis(250), status.recv()).await else { continue };
                    all += 1;
                    running += u32::from(s.state == BridgeStatus::RUNNING);
                    if s.faults > faults_seen {
                        faults_seen = s.faults;
                        f.fault_reasons.push(s.reason.clone());
                    }
                    // The operator re-arms a faulted bridge, once a second at most.
                    if s.state == BridgeStatus::FAULT && last_arm.elapsed() > Duration::from_secs(1) {
                        arm.publish(Bool { data: true });
                        last_arm = Instant::now();
                    }
                }
                f.running_share = Some(running as f64 / all.max(1) as f64);
                *impairment.lock().unwrap() = Impairment::default();
                let (after, skipped_after) = snapshot().await;
                let link_after = *counts.lock().unwrap();
                f.faults = after.faults - before.faults;
                f.targets_refused = after.target_messages_refused - before.target_messages_refused;
                f.policy_skipped_stale = skipped_after - skipped_before;
                f.frames_dropped = link_after.dropped - link_before.dropped;
                f.frames_duplicated = link_after.duplicated - link_before.duplicated;
                if after.state != BridgeStatus::RUNNING {
                    f.rearm_s.push(run(name).await);
                }
                table.push(f);
            }
            // A 2 s partition between the operator (policy) and the robot: the
            // bridge damps within its watchdog; after the heal an arm runs it again.
            let (before, _) = snapshot().await;
            *impairment.lock().unwrap() = Impairment { partitioned: true, ..Default::default() };
            tokio::time::sleep(Duration::from_secs(2)).await;
            *impairment.lock().unwrap() = Impairment::default();
            let healed = Instant::now();
            let after = loop {
                let s = newest(Duration::from_millis(300)).await;
                if let Some(s) = s.filter(|s| s.faults > before.faults) {
                    break s;
                }
                assert!(healed.elapsed() < Duration::from_secs(10), "no fault seen after the partition");
            };
            let mut partition = Figures { name: "partition 2 s", faults: after.faults - before.faults, fault_reasons: vec![after.reason.clone()], ..Default::default() };
            partition.rearm_s.push(run("after the partition").await);
            table.push(partition);
            node.close().await;
            table
        })
    });
    eprintln!("| case | bridge faults in 8 s | RUNNING share | re-arm after the case (s) | targets refused | policy ticks skipped (stale inputs) | frames dropped | frames duplicated |");
    eprintln!("|---|---|---|---|---|---|---|---|");
    for f in &figures {
        let rearm = f.rearm_s.iter().map(|s| format!("{s:.1}")).collect::<Vec<_>>().join(", ");
        eprintln!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            f.name,
            f.faults,
            f.running_share.map(|r| format!("{:.0} %", r * 100.0)).unwrap_or_else(|| "-".into()),
            if rearm.is_empty() { "-".into() } else { rearm },
            f.targets_refused,
            f.policy_skipped_stale,
            f.frames_dropped,
            f.frames_duplicated
        );
        for reason in &f.fault_reasons {
            eprintln!("  {}: {reason}", f.name);
            // A lossy link may only starve the watchdog (and a robot shaken by
            // repeated faults may miss its soft start): never a bad value, never
            // a stale or odd robot state, which stays on the robot's side.
            assert!(reason.starts_with("watchdog: policy command") || reason.starts_with("soft start"), "{}: {reason}", f.name);
        }
    }
    let partition = figures.last().unwrap();
    assert!(partition.faults >= 1, "the partition did not fault the bridge");
    let age: f64 = partition.fault_reasons[0].split("command ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!(age <= 0.100, "the partitioned bridge damped with its last command {age} s old (watchdog 50 ms + a 5 ms cycle)");
    let clean = &figures[0];
    assert!(clean.frames_dropped == 0 && clean.faults <= 1, "{clean:?}");
    let duplicated = figures.iter().find(|f| f.name.starts_with("duplicate")).unwrap();
    assert!(duplicated.frames_duplicated > 0, "{duplicated:?}");
}
