//! Policy benchmark (prints figures; not a timed test).
//!
//! 1. Inference on one thread, 10 k single observations (a random-weight
//!    actor of the shipped shape), against the observation build in the same run.
//! 2. Sensor set in → joint target out over DDS, through a separate
//!    `acro policy --mode lockstep` process, 2000 round trips.
//! 3. 50 Hz period error of `acro policy` (periodic, wall time) against a
//!    running `acro sim`, from target arrival times over 60 s.
//!
//!   cargo bench --bench policy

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
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn percentiles(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[(v.len() - 1) * 99 / 100])
}

struct Child(std::process::Child);
impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn(domain: u16, args: &[&str]) -> Child {
    Child(Command::new(env!("CARGO_BIN_EXE_acro")).env("ROS_DOMAIN_ID", domain.to_string()).env("ACRO_LOG", "error").args(args).stdout(Stdio::null()).spawn().unwrap())
}

fn in_process(model: &std::path::Path) {
    let mut runtime = policy_node::PolicyRuntime::load(model, &ModelInfo::standard()).unwrap();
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
    let mut infer_us = Vec::new();
    for _ in 0..10_000 {
        let t = Instant::now();
        let obs = builder.build(&robot, &goals, &grid);
        build_us.push(t.elapsed().as_secs_f64() * 1e6);
        let t = Instant::now();
        let actions = runtime.infer(&obs).unwrap();
        infer_us.push(t.elapsed().as_secs_f64() * 1e6);
        builder.set_previous_action(actions);
    }
    let (b50, b99) = percentiles(build_us);
    let (i50, i99) = percentiles(infer_us);
    println!("observation build (GridMap heights)      p50 {b50:>7.1} us   p99 {b99:>7.1} us   (10 k)");
    println!("inference, 1 thread, batch 1 ({} params)  p50 {i50:>7.1} us   p99 {i99:>7.1} us   (10 k)", ActorWeights::random(1).parameter_count());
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
    let grid_msg = sim_driver::messages::grid_map(&grid, Time::ZERO);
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

async fn period_error(domain: u16, model: &std::path::Path, seconds: u64) {
    let _sim = spawn(domain, &["sim"]);
    let _policy = spawn(domain, &["policy", "--model", model.to_str().unwrap()]);
    let mut settings = NodeSettings::new("period_bench");
    settings.domain_id = Some(domain);
    let mut node = AcroNode::new(settings).unwrap();
    let targets = node.subscribe::<JointState>("/joint_targets", QosPreset::Command).unwrap();
    tokio::time::timeout(Duration::from_secs(30), targets.recv()).await.expect("targets");
    let mut arrivals = Vec::new();
    let end = Instant::now() + Duration::from_secs(seconds);
    while Instant::now() < end {
        if let Ok((t, _)) = tokio::time::timeout(Duration::from_millis(200), targets.recv()).await {
            arrivals.push((Instant::now(), t.header.stamp));
        }
    }
    let errors_us: Vec<f64> = arrivals.windows(2).map(|w| ((w[1].0 - w[0].0).as_secs_f64() - 0.02).abs() * 1e6).collect();
    let stamp_errors_us: Vec<f64> = arrivals.windows(2).map(|w| ((w[1].1.to_nanos() - w[0].1.to_nanos()) as f64 * 1e-3 - 20_000.0).abs()).collect();
    let (a50, a99) = percentiles(errors_us);
    let (s50, s99) = percentiles(stamp_errors_us);
    let rate = arrivals.len() as f64 / seconds as f64;
    println!("50 Hz period error over {seconds} s ({rate:.1} Hz received):");
    println!("  at the node (wake-up stamps)      p50 {s50:>7.0} us   p99 {s99:>7.0} us");
    println!("  at a subscriber (arrival times)   p50 {a50:>7.0} us   p99 {a99:>7.0} us");
    drop(targets);
    node.close().await;
}

#[tokio::main]
async fn main() {
    if std::env::args().any(|a| a == "--test" || a == "--list") {
        return;
    }
    let dir = std::env::temp_dir().join("acro_policy_bench");
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("random.onnx");
    acro_model::writer::save(&ActorWeights::random(3), &ModelInfo::standard(), &model).unwrap();
    in_process(&model);
    dds_latency(92, &model).await;
    let seconds = std::env::var("PERIOD_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(60);
    period_error(93, &model, seconds).await;
}
