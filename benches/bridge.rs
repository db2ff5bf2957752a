//! Bridge benchmark (prints figures; not a timed test), under a load the
//! bench starts on every core:
//!
//! 1. The 200 Hz safety cycle on its real-time thread (`BridgeCycle::step`,
//!    armed and running, fed at 400 Hz as the DDS side feeds it), beside the
//!    baseline of the same thread only sleeping to the same deadlines; at
//!    SCHED_FIFO 50 and at normal scheduling.
//! 2. `acro bridge` as a process (PD command output) with a fake robot and
//!    policy over DDS: the period between the commands' stamps (taken on the
//!    cycle's thread), and cycle → command at the robot.
//!
//!   cargo bench --bench bridge                     # 20 s per loop
//!   BENCH_SECONDS=600 BENCH_PARTS=loops BENCH_SCHEDULING=fifo cargo bench --bench bridge   # the 10-minute drift check
//!   (BENCH_PARTS: a comma list of loops, node)

use acro_msgs::acrobotics_msgs::{BridgeStatus, JointPdCommand};
use acro_msgs::sensor_msgs::{Imu, JointState};
use acro_msgs::std_msgs::Header;
use acro_node::{AcroNode, NodeSettings, QosPreset};
use acro_safety::{PolicyCommand, SafetyConfig, SafetyLayer};
use bridge_node::cycle::{BridgeCycle, BridgeInputs, CycleReport};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[path = "common/rt.rs"]
mod rt;

fn cycles_under_load() {
    let duration = Duration::from_secs(rt::seconds());
    let period = Duration::from_millis(5);
    let load = rt::Load::start();
    println!("under load (a busy thread on each of {} cores), {} s per loop, 200 Hz:", load.cores(), duration.as_secs());
    for (label, config) in rt::schedulings() {
        let baseline = rt::measure_loop("baseline", period, config, duration, |_| {});
        let started = Instant::now();
        let (mut inputs_in, mut inputs_out) = acro_node::rt::latest(BridgeInputs::default());
        let feeding = Arc::new(AtomicBool::new(true));
        let feeder = {
            let feeding = feeding.clone();
            std::thread::spawn(move || {
                let mut inputs = BridgeInputs { arm_requests: 1, arm: true, ..Default::default() };
                while feeding.load(Ordering::Relaxed) {
                    let now = started.elapsed().as_secs_f64();
                    inputs.joints = Some((acro_robot::DEFAULT_JOINT_POSITIONS, [0.0; 12], now));
                    inputs.attitude = Some((0.0, 0.0, now));
                    inputs.command = Some(PolicyCommand { targets: acro_robot::DEFAULT_JOINT_POSITIONS, received: now });
                    inputs_in.write(inputs);
                    std::thread::sleep(Duration::from_micros(2500));
                }
            })
        };
        let safety = SafetyLayer::new(SafetyConfig::default()).unwrap();
        let mut cycle = BridgeCycle::new(safety, 0.0);
        let mut report = CycleReport::default();
        let running = Arc::new(std::sync::atomic::AtomicU64::new(0));
        let counted = running.clone();
        let measured = rt::measure_loop("bridge-rt", period, config, duration, move |_| {
            cycle.step(inputs_out.read(), started.elapsed().as_secs_f64(), &mut report, &mut |_| {});
            if report.state_name == "RUNNING" {
                counted.fetch_add(1, Ordering::Relaxed);
            }
        });
        feeding.store(false, Ordering::Relaxed);
        feeder.join().unwrap();
        let (b, c) = (baseline.lateness, measured.lateness);
        println!("  {label} (the thread got: {}{})", measured.report.scheduling, if measured.report.memory_locked { ", memory locked" } else { "" });
        println!("    {}", b.row("baseline: the thread only sleeping to the deadlines"));
        println!("    {}", c.row("safety cycle (requests, checks, soft start, handoff)"));
        println!(
            "    p99 {:.2}x the baseline's; {} of {} cycles RUNNING; drift after {} s: {:+.0} us (baseline {:+.0} us)",
            c.p99 / b.p99.max(1.0),
            running.load(Ordering::Relaxed),
            c.n,
            duration.as_secs(),
            measured.drift_us,
            baseline.drift_us
        );
    }
}

async fn bridge_under_load(domain: u16) {
    let seconds = rt::seconds();
    let dir = std::env::temp_dir().join("acro_bridge_bench");
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("bridge.toml");
    std::fs::write(&config, "output = \"pd_command\"\ncommand_topic = \"/robot/command\"\narm_after = 1.0\n").unwrap();
    let _bridge = rt::spawn(domain, &["bridge", "--config", config.to_str().unwrap()]);
    let mut settings = NodeSettings::new("bridge_bench");
    settings.domain_id = Some(domain);
    // The bench's DDS threads below the bridge's cycle, as a robot's driver's would be.
    let mut node = acro_node::rt::spawning_threads_at(40, || AcroNode::new(settings)).unwrap();
    let joints = node.publisher::<JointState>("/joint_states", QosPreset::SensorData).unwrap();
    let imu = node.publisher::<Imu>("/imu", QosPreset::SensorData).unwrap();
    let targets = node.publisher::<JointState>("/acro/joint_targets", QosPreset::Command).unwrap();
    let commands = node.subscribe::<JointPdCommand>("/robot/command", QosPreset::Command).unwrap();
    let status = node.subscribe::<BridgeStatus>("/bridge/status", QosPreset::Latched).unwrap();
    let feeding = Arc::new(AtomicBool::new(true));
    let feeder = {
        let feeding = feeding.clone();
        tokio::spawn(async move {
            let mut rate = acro_node::Rate::new(acro_node::Clock::Wall, Duration::from_millis(5));
            let names: Vec<String> = acro_robot::JOINT_NAMES.iter().map(|s| s.to_string()).collect();
            let mut k = 0u64;
            while feeding.load(Ordering::Relaxed) {
                rate.tick().await;
                let stamp = acro_node::clock::wall_now();
                let pose = acro_robot::DEFAULT_JOINT_POSITIONS.to_vec();
                joints.publish(JointState { header: Header::new(stamp, ""), name: names.clone(), position: pose.clone(), velocity: vec![0.0; 12], effort: vec![0.0; 12] });
                let mut reading = Imu { header: Header::new(stamp, "base"), ..Default::default() };
                reading.orientation.w = 1.0;
                imu.publish(reading);
                if k.is_multiple_of(4) {
                    targets.publish(JointState { header: Header::new(stamp, ""), name: names.clone(), position: pose, ..Default::default() });
                }
                k += 1;
            }
            drop((joints, imu, targets));
        })
    };
    // Armed and running before measuring.
    let ready = Instant::now() + Duration::from_secs(30);
    loop {
        assert!(Instant::now() < ready, "the bridge did not reach RUNNING");
        if let Ok((s, _)) = tokio::time::timeout(Duration::from_millis(500), status.recv()).await
            && s.state == BridgeStatus::RUNNING
        {
            break;
        }
    }
    // What queued while waiting is old: measure from now on.
    while commands.try_recv().is_some() {}
    let load = rt::Load::start();
    let measuring = rt::FifoWhileMeasuring::raise(40);
    let (mut latency, mut stamps) = (Vec::new(), Vec::new());
    let end = Instant::now() + Duration::from_secs(seconds);
    while Instant::now() < end {
        if let Ok((c, _)) = tokio::time::timeout(Duration::from_millis(200), commands.recv()).await {
            let now = acro_node::clock::wall_now().to_nanos();
            latency.push((now - c.header.stamp.to_nanos()) as f64 * 1e-3);
            stamps.push(c.header.stamp.to_nanos());
        }
    }
    drop(measuring);
    drop(load);
    feeding.store(false, Ordering::Relaxed);
    let mut scheduling = String::from("(no status)");
    while let Some((s, _)) = status.try_recv() {
        scheduling = format!("{}{}, {}; {} deadlines missed", s.loop_scheduling, if s.memory_locked { ", memory locked" } else { "" }, s.state_name, s.deadlines_missed);
    }
    let periods = rt::period_errors(&stamps, 5_000.0);
    println!("acro bridge as a process, fake robot and policy over DDS, under the same load, {seconds} s ({scheduling}):");
    println!("  {}", rt::Figures::of(periods).row("period error between the commands' stamps (the cycle)"));
    println!("  {}", rt::Figures::of(latency).row("cycle -> command at the robot (other process)"));
    feeding.store(false, Ordering::Relaxed);
    let _ = feeder.await;
    drop((commands, status));
    node.close().await;
}

fn main() {
    if std::env::args().any(|a| a == "--test" || a == "--list") {
        return;
    }
    if rt::part("loops") {
        cycles_under_load();
    }
    if !rt::part("node") {
        return;
    }
    // The fake robot and policy on real-time threads below the bridge's cycle.
    let runtime = rt::realtime_runtime(40);
    runtime.block_on(bridge_under_load(94));
}
