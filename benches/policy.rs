//! Policy benchmark (prints figures; not a timed test).
//!
//! 1. Inference on one thread, 10 k single observations (a random-weight
//!    actor of the shipped shape), against the observation build in the same run.
//! 2. Sensor set in → joint target out over DDS, through a separate
//!    `acro policy --mode lockstep` process, 2000 round trips.
//! 3. Under a load the bench starts on every core: the 50 Hz loop's period
//!    error on its real-time thread (the node's step, `periodic_step`, fed
//!    by a 200 Hz writer as the DDS side feeds it), beside the baseline of
//!    the same thread doing nothing but sleep to the same deadlines; at
//!    SCHED_FIFO 50 and at normal scheduling.
//! 4. Under the same load, `acro policy` as a process, fed over DDS at 200 Hz:
//!    tick → `/joint_targets` at a subscriber, and the period between the
//!    targets' stamps (taken on the loop's thread).
//!
//!   cargo bench --bench policy                  # 20 s per loop
//!   BENCH_SECONDS=600 BENCH_PARTS=loops BENCH_SCHEDULING=fifo cargo bench --bench policy   # the 10-minute drift check
//!   (BENCH_PARTS: a comma list of inference, lockstep, loops, node)

use acro_model::{ActorWeights, ModelInfo};
use acro_msgs::acrobotics_msgs::FootContacts;
use acro_msgs::builtin_interfaces::Time;
use acro_msgs::grid_map_msgs::GridMap;
use acro_msgs::nav_msgs::Odometry;
use acro_msgs::sensor_msgs::{Imu, JointState};
use acro_msgs::std_msgs::Header;
use acro_node::{AcroNode, NodeSettings, QosPreset};
use acro_obs::{GoalTracker, GridHeights, Layout, ObservationBuilder, RobotInput};
use acro_terrain::grid_map::ElevationGrid;
use policy_node::node::{PolicyCore, SensorSet, StepReport, periodic_step};

#[path = "common/rt.rs"]
mod rt;
use std::time::{Duration, Instant};

fn percentiles(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[(v.len() - 1) * 99 / 100])
}

use rt::spawn;

fn in_process(model: &std::path::Path) {
    // The portable engine (the default for this graph) against ONNX Runtime,
    // the baseline, on the same observations, interleaved in one loop.
    let mut portable = acro_policy::PolicyRuntime::load_with(model, &ModelInfo::standard(), acro_policy::Inference::Portable).unwrap();
    let mut onnxruntime = acro_policy::PolicyRuntime::load_with(model, &ModelInfo::standard(), acro_policy::Inference::Onnxruntime).unwrap();
    let terrain = acro_terrain::lanes::build_lane(acro_terrain::lanes::Category::Stairs, 10, 1).terrain;
    let grid = GridHeights { grid: ElevationGrid::sample(&terrain, [2.5, 0.0], 2.5, 0.04) };
    let mut builder = ObservationBuilder::new(Layout::standard());
    let goals = GoalTracker::new(vec![[4.0, 0.0, 0.0], [6.0, 0.0, 0.0]]);
    let robot = RobotInput {
        base_orientation: [0.0, 0.0, 0.0, 1.0],
        base_position: [2.5, 0.0, 0.7],
        joint_positions: acro_robot::DEFAULT_JOINT_POSITIONS,
        foot_contacts: [true; 4],
        velocity_command: 0.6,
        ..Default::default()
    };
    let mut build_us = Vec::new();
    let mut portable_us = Vec::new();
    let mut ort_us = Vec::new();
    for _ in 0..10_000 {
        let t = Instant::now();
        let obs = builder.build(&robot, &goals, &grid);
        build_us.push(t.elapsed().as_secs_f64() * 1e6);
        let t = Instant::now();
        let actions = portable.infer(&obs).unwrap();
        portable_us.push(t.elapsed().as_secs_f64() * 1e6);
        let t = Instant::now();
        std::hint::black_box(onnxruntime.infer(&obs).unwrap());
        ort_us.push(t.elapsed().as_secs_f64() * 1e6);
        builder.set_previous_action(actions);
    }
    let (b50, b99) = percentiles(build_us);
    let (p50, p99) = percentiles(portable_us);
    let (o50, o99) = percentiles(ort_us);
    let params = ActorWeights::random(1).parameter_count();
    println!("observation build (GridMap heights)      p50 {b50:>7.1} us   p99 {b99:>7.1} us   (10 k)");
    println!("inference, 1 thread, batch 1 ({params} params):");
    println!("  onnxruntime (baseline)                 p50 {o50:>7.1} us   p99 {o99:>7.1} us   (10 k)");
    println!("  portable (default: same bits on every CPU) p50 {p50:>7.1} us   p99 {p99:>7.1} us   (10 k; {:.2}x the baseline's median)", p50 / o50);
}

fn sensor_set(stamp: Time) -> (JointState, Imu, Odometry, FootContacts) {
    let js = JointState {
        header: Header::new(stamp, ""),
        name: acro_robot::JOINT_NAMES.map(String::from).to_vec(),
        position: acro_robot::DEFAULT_JOINT_POSITIONS.to_vec(),
        velocity: vec![0.0; 12],
        effort: vec![0.0; 12],
    };
    let imu = Imu { header: Header::new(stamp, "base"), ..Default::default() };
    let mut odom = Odometry { header: Header::new(stamp, "odom"), child_frame_id: "base".into(), ..Default::default() };
    odom.pose.pose.position.z = 0.55;
    let feet =
        FootContacts { header: Header::new(stamp, "base"), names: acro_robot::FOOT_NAMES.map(String::from).to_vec(), in_contact: vec![true; 4], normal_force: vec![130.0; 4], body_contacts: vec![] };
    (js, imu, odom, feet)
}

async fn dds_latency(domain: u16, model: &std::path::Path) {
    let _policy = spawn(domain, &["policy", "--mode", "lockstep", "--model", model.to_str().unwrap()]);
    let mut settings = NodeSettings::new("policy_bench");
    settings.domain_id = Some(domain);
    let mut node = AcroNode::new(settings).unwrap();
    let js = node.publisher::<JointState>("/joint_states", QosPreset::SensorData).unwrap();
    let imu = node.publisher::<Imu>("/imu", QosPreset::SensorData).unwrap();
    let odom = node.publisher::<Odometry>("/odometry", QosPreset::SensorData).unwrap();
    let feet = node.publisher::<FootContacts>("/foot_contacts", QosPreset::SensorData).unwrap();
    let map = node.publisher::<GridMap>("/elevation_map", QosPreset::SensorData).unwrap();
    let targets = node.subscribe::<JointState>("/joint_targets", QosPreset::Command).unwrap();
    let grid = ElevationGrid::sample(&acro_terrain::Terrain::flat(), [0.0, 0.0], 2.5, 0.04);
    // The same message the sim driver publishes.
    let grid_msg = acro_robot_io::grid_to_message(&grid, Time::ZERO, "odom");
    let mut latencies = Vec::new();
    let mut k = 0i64;
    let warmup_until = Instant::now() + Duration::from_secs(20);
    while latencies.len() < 2000 {
        k += 1;
        let stamp = Time::from_nanos(k * 20_000_000);
        let (a, b, c, d) = sensor_set(stamp);
        map.publish(GridMap { header: Header::new(stamp, "odom"), ..grid_msg.clone() });
        let sent = Instant::now();
        imu.publish(b);
        odom.publish(c);
        feet.publish(d);
        js.publish(a);
        match tokio::time::timeout(Duration::from_millis(500), async {
            loop {
                let (t, _) = targets.recv().await;
                if t.header.stamp == stamp {
                    break;
                }
            }
        })
        .await
        {
            Ok(()) if Instant::now() > warmup_until || k > 50 => latencies.push(sent.elapsed().as_secs_f64() * 1e6),
            Ok(()) => {}
            Err(_) => assert!(Instant::now() < warmup_until, "policy never answered"),
        }
    }
    let (p50, p99) = percentiles(latencies);
    println!("sensor set in -> /joint_targets out (DDS, two processes, incl. inference)  p50 {p50:>7.0} us   p99 {p99:>7.0} us   (2000)");
    drop((js, imu, odom, feet, map, targets));
    node.close().await;
}

/// A complete, fresh sensor set through the node's own intake (`SensorSet::apply`).
fn fresh_sensors(sensors: &mut SensorSet, grid: &GridMap) {
    let now = acro_node::clock::wall_now();
    let (js, imu, odom, feet) = sensor_set(now);
    use policy_node::node::Arrival;
    for arrival in
        [Arrival::JointStates(js), Arrival::Imu(imu), Arrival::Odometry(odom), Arrival::FootContacts(feet), Arrival::ElevationMap(GridMap { header: Header::new(now, "odom"), ..grid.clone() })]
    {
        sensors.apply(now, arrival).expect("a valid sensor set");
    }
}

fn loops_under_load(model: &std::path::Path) {
    let duration = Duration::from_secs(rt::seconds());
    let period = Duration::from_millis(20);
    let load = rt::Load::start();
    println!("under load (a busy thread on each of {} cores), {} s per loop, 50 Hz:", load.cores(), duration.as_secs());
    let grid = acro_robot_io::grid_to_message(&ElevationGrid::sample(&acro_terrain::Terrain::flat(), [0.0, 0.0], 2.5, 0.04), Time::ZERO, "odom");
    for (label, config) in rt::schedulings() {
        let baseline = rt::measure_loop("baseline", period, config, duration, |_| {});
        // The DDS side's stand-in: a 200 Hz writer of fresh sensor sets into the handoff.
        let (mut sensors_in, mut sensors_out) = acro_node::rt::latest(SensorSet::new(0.6));
        let feeding = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
        let feeder = {
            let (feeding, grid) = (feeding.clone(), grid.clone());
            std::thread::spawn(move || {
                let mut sensors = SensorSet::new(0.6);
                while feeding.load(std::sync::atomic::Ordering::Relaxed) {
                    fresh_sensors(&mut sensors, &grid);
                    sensors_in.write(sensors.clone());
                    std::thread::sleep(Duration::from_millis(5));
                }
            })
        };
        let mut core = PolicyCore::new(acro_policy::PolicyRuntime::load(model, &ModelInfo::standard()).unwrap());
        let mut report = StepReport { inactive_reason: String::with_capacity(256), ..Default::default() };
        let steps_before = core.step.steps;
        let counted = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
        let published = counted.clone();
        let policy = rt::measure_loop("policy-rt", period, config, duration, move |_| {
            periodic_step(&mut core, sensors_out.read(), acro_node::clock::wall_now(), 0.1, &mut report);
            if report.targets.is_some() {
                published.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
            let _ = steps_before;
        });
        feeding.store(false, std::sync::atomic::Ordering::Relaxed);
        feeder.join().unwrap();
        let (b, p) = (baseline.lateness, policy.lateness);
        println!("  {label} (the thread got: {}{})", policy.report.scheduling, if policy.report.memory_locked { ", memory locked" } else { "" });
        println!("    {}", b.row("baseline: the thread only sleeping to the deadlines"));
        println!("    {}", p.row("policy loop (observation + inference + handoff)"));
        println!(
            "    p99 {:.2}x the baseline's; {} of {} ticks gave targets; drift after {} s: {:+.0} us (baseline {:+.0} us)",
            p.p99 / b.p99.max(1.0),
            counted.load(std::sync::atomic::Ordering::Relaxed),
            p.n,
            duration.as_secs(),
            policy.drift_us,
            baseline.drift_us
        );
    }
    drop(load);
}

/// `acro policy` as a process on its real-time loop, fed over DDS at 200 Hz, under load.
async fn node_under_load(domain: u16, model: &std::path::Path) {
    let seconds = rt::seconds();
    let _policy = spawn(domain, &["policy", "--model", model.to_str().unwrap()]);
    let mut settings = NodeSettings::new("policy_bench");
    settings.domain_id = Some(domain);
    // The bench's DDS threads below the node's loop, as a robot-side consumer's would be.
    let mut node = acro_node::rt::spawning_threads_at(40, || AcroNode::new(settings)).unwrap();
    let js = node.publisher::<JointState>("/joint_states", QosPreset::SensorData).unwrap();
    let imu = node.publisher::<Imu>("/imu", QosPreset::SensorData).unwrap();
    let odom = node.publisher::<Odometry>("/odometry", QosPreset::SensorData).unwrap();
    let feet = node.publisher::<FootContacts>("/foot_contacts", QosPreset::SensorData).unwrap();
    let map = node.publisher::<GridMap>("/elevation_map", QosPreset::SensorData).unwrap();
    let targets = node.subscribe::<JointState>("/joint_targets", QosPreset::Command).unwrap();
    let status = node.subscribe::<acro_msgs::acrobotics_msgs::PolicyStatus>("/policy/status", QosPreset::Latched).unwrap();
    let grid_msg = acro_robot_io::grid_to_message(&ElevationGrid::sample(&acro_terrain::Terrain::flat(), [0.0, 0.0], 2.5, 0.04), Time::ZERO, "odom");
    let feeding = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let feeder = {
        let feeding = feeding.clone();
        tokio::spawn(async move {
            let mut k = 0u64;
            let mut rate = acro_node::Rate::new(acro_node::Clock::Wall, Duration::from_millis(5));
            while feeding.load(std::sync::atomic::Ordering::Relaxed) {
                rate.tick().await;
                let stamp = acro_node::clock::wall_now();
                let (a, b, c, d) = sensor_set(stamp);
                if k.is_multiple_of(4) {
                    map.publish(GridMap { header: Header::new(stamp, "odom"), ..grid_msg.clone() });
                }
                imu.publish(b);
                odom.publish(c);
                feet.publish(d);
                js.publish(a);
                k += 1;
            }
            drop((js, imu, odom, feet, map));
        })
    };
    tokio::time::timeout(Duration::from_secs(30), targets.recv()).await.expect("the policy node published no targets");
    // What queued while waiting is old: measure from now on.
    while targets.try_recv().is_some() {}
    let load = rt::Load::start();
    let measuring = rt::FifoWhileMeasuring::raise(40);
    let mut latency = Vec::new();
    let mut stamps: Vec<i64> = Vec::new();
    let end = Instant::now() + Duration::from_secs(seconds);
    while Instant::now() < end {
        if let Ok((t, _)) = tokio::time::timeout(Duration::from_millis(200), targets.recv()).await {
            let now = acro_node::clock::wall_now().to_nanos();
            latency.push((now - t.header.stamp.to_nanos()) as f64 * 1e-3);
            stamps.push(t.header.stamp.to_nanos());
        }
    }
    drop(measuring);
    drop(load);
    let mut scheduling = String::from("(no status)");
    while let Some((s, _)) = status.try_recv() {
        scheduling = format!("{}{}; {} deadlines missed", s.loop_scheduling, if s.memory_locked { ", memory locked" } else { "" }, s.deadlines_missed);
    }
    let periods = rt::period_errors(&stamps, 20_000.0);
    println!("acro policy as a process, fed over DDS at 200 Hz, under the same load, {seconds} s ({scheduling}):");
    println!("  {}", rt::Figures::of(periods).row("period error between the targets' stamps (the loop)"));
    println!("  {}", rt::Figures::of(latency).row("tick -> /joint_targets at a subscriber (other process)"));
    feeding.store(false, std::sync::atomic::Ordering::Relaxed);
    let _ = feeder.await;
    drop((targets, status));
    node.close().await;
}

fn main() {
    if std::env::args().any(|a| a == "--test" || a == "--list") {
        return;
    }
    let dir = std::env::temp_dir().join("acro_policy_bench");
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("random.onnx");
    acro_model::writer::save(&ActorWeights::random(3), &ModelInfo::standard(), &model).unwrap();
    if rt::part("inference") {
        in_process(&model);
    }
    if rt::part("lockstep") {
        tokio::runtime::Runtime::new().unwrap().block_on(dds_latency(92, &model));
    }
    if rt::part("loops") {
        loops_under_load(&model);
    }
    if rt::part("node") {
        // The bench's feeding and receiving below the node's loop, as a robot's driver would run.
        rt::realtime_runtime(40).block_on(node_under_load(93, &model));
    }
}
