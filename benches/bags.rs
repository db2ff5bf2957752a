//! Bag benchmark (prints figures; not a timed test).
//!
//! Record: this process publishes a 12-joint JointState stream at a rising
//! rate plus a 63 x 63 GridMap at a tenth of it (sensor QoS, as the sim),
//! a child `acro bag record` writes them; its closing table gives what was
//! recorded and lost (by writer sequence numbers).
//! Play: a bag of 1000 JointStates 5 ms apart, written here, is played by a
//! child `acro bag play`; arrival spacing is compared with the recorded
//! spacing. Baseline in the same run: this process sleeping to the same
//! absolute deadlines (the machine's own wake-up error).
//!
//!   cargo bench --bench bags            (ROS_DOMAIN_ID defaults to 91)

use acro_msgs::builtin_interfaces::Time;
use acro_msgs::grid_map_msgs::GridMap;
use acro_msgs::sensor_msgs::JointState;
use acro_msgs::std_msgs;
use acro_node::{AcroNode, NodeSettings, QosPreset};
use bag_tools::writer::{BagWriter, ChannelSpec};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn joint_state(k: u32) -> JointState {
    JointState {
        header: std_msgs::Header::new(Time::from_nanos(k as i64 * 1000), "base"),
        name: acro_robot::JOINT_NAMES.iter().map(|s| s.to_string()).collect(),
        position: vec![0.1; 12],
        velocity: vec![0.2; 12],
        effort: vec![0.3; 12],
    }
}

fn grid_map() -> GridMap {
    let grid = acro_terrain::grid_map::ElevationGrid { center: [0.0, 0.0], resolution: 0.04, rows: 63, cols: 63, data: vec![0.1; 63 * 63] };
    acro_robot_io::grid_to_message(&grid, Time::ZERO, "odom")
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() as f64 - 1.0) * p).round() as usize]
}

fn acro(domain: u16) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_acro"));
    command.env("ROS_DOMAIN_ID", domain.to_string()).env("ACRO_LOG", "error");
    command
}

async fn record_at(node: &mut AcroNode, domain: u16, rate: f64, seconds: f64, dir: &std::path::Path) {
    let js_topic = format!("/bench_js_{}", rate as u64);
    let map_topic = format!("/bench_map_{}", rate as u64);
    let js = node.publisher::<JointState>(&js_topic, QosPreset::SensorData).unwrap();
    let map = node.publisher::<GridMap>(&map_topic, QosPreset::SensorData).unwrap();
    let bag = dir.join(format!("record_{}.mcap", rate as u64));
    let recorder = acro(domain).args(["bag", "record", "-o", bag.to_str().unwrap(), &js_topic, &map_topic]).stdout(Stdio::piped()).spawn().unwrap();
    // Wait until the recorder has subscribed to both.
    let give_up = Instant::now() + Duration::from_secs(10);
    while (js.subscription_count(node) == 0 || map.subscription_count(node) == 0) && Instant::now() < give_up {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    let message = joint_state(0);
    let map_message = grid_map();
    let map_bytes = acro_msgs::encode(&map_message).unwrap().len() as f64;
    let js_bytes = acro_msgs::encode(&message).unwrap().len() as f64;
    let total = (rate * seconds) as u64;
    let start = tokio::time::Instant::now();
    let (mut sent_js, mut sent_map) = (0u64, 0u64);
    while sent_js < total {
        // Batches per millisecond: tokio's timer has 1 ms resolution.
        let due = ((start.elapsed().as_secs_f64() + 1e-3) * rate) as u64;
        while sent_js < due.min(total) {
            js.publish(message.clone());
            sent_js += 1;
            if sent_js % 10 == 0 {
                map.publish(map_message.clone());
                sent_map += 1;
            }
        }
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    let elapsed = start.elapsed().as_secs_f64();
    tokio::time::sleep(Duration::from_millis(500)).await;
    unsafe { kill(recorder.id() as i32, 2) };
    let output = recorder.wait_with_output().unwrap();
    let table = String::from_utf8_lossy(&output.stdout);
    let row = |topic: &str| -> (u64, u64) {
        table
            .lines()
            .find(|l| l.starts_with(topic))
            .map(|l| {
                let f: Vec<&str> = l.split_whitespace().collect();
                (f[1].parse().unwrap_or(0), f[3].parse().unwrap_or(0))
            })
            .unwrap_or((0, 0))
    };
    let (got_js, lost_js) = row(&js_topic);
    let (got_map, lost_map) = row(&map_topic);
    let messages = (got_js + got_map) as f64 / elapsed;
    let megabytes = (got_js as f64 * js_bytes + got_map as f64 * map_bytes) / elapsed / 1e6;
    println!(
        "  {rate:>6.0} JointState/s + {:>5.0} GridMap/s: recorded {got_js}/{sent_js} + {got_map}/{sent_map} (gaps {lost_js} + {lost_map}), {messages:>7.0} msg/s, {megabytes:>6.2} MB/s, bag {:.1} MB",
        rate / 10.0,
        std::fs::metadata(&bag).map(|m| m.len() as f64 / 1e6).unwrap_or(0.0)
    );
}

unsafe extern "C" {
    fn kill(pid: i32, signal: i32) -> i32;
}

async fn play_timing(node: &mut AcroNode, domain: u16, dir: &std::path::Path) {
    let period_ns = 5_000_000u64;
    let count = 1000u32;
    let bag = dir.join("play.mcap");
    let mut writer = BagWriter::new(&bag, Default::default(), 1 << 20).unwrap();
    let def = acro_msgs::registry::definition("sensor_msgs/msg/JointState").unwrap();
    let qos = "- history: 1\n  depth: 100\n  reliability: 1\n  durability: 2\n";
    let channel = writer.add_channel(ChannelSpec {
        topic: "/bench_play".into(),
        schema_name: def.ros_name(),
        schema_encoding: "ros2msg".into(),
        schema_data: def.ros2msg_schema().into_bytes(),
        message_encoding: "cdr".into(),
        metadata: [("offered_qos_profiles".to_string(), qos.to_string())].into(),
    });
    let t0 = 1_700_000_000_000_000_000u64;
    for k in 0..count {
        writer.write(channel, k, t0 + k as u64 * period_ns, t0, &acro_msgs::encode(&joint_state(k)).unwrap()).unwrap();
    }
    writer.finish().unwrap();
    let subscription = node.subscribe::<JointState>("/bench_play", QosPreset::Default).unwrap();
    let mut player = acro(domain).args(["bag", "play", bag.to_str().unwrap(), "--wait", "10"]).spawn().unwrap();
    let mut arrivals = Vec::with_capacity(count as usize);
    while arrivals.len() < count as usize {
        match tokio::time::timeout(Duration::from_secs(15), subscription.recv()).await {
            Ok((m, _)) => arrivals.push((m.header.stamp.to_nanos() / 1000, Instant::now())),
            Err(_) => break,
        }
    }
    let _ = player.wait();
    // Error of each arrival against its recorded time, the constant
    // transport latency (the median offset) taken out.
    let errors_ms = |arrivals: &[(i64, Instant)]| -> Vec<f64> {
        let (k0, first) = arrivals[0];
        let offsets: Vec<f64> = arrivals.iter().map(|(k, t)| (t.duration_since(first).as_secs_f64() - (k - k0) as f64 * 5e-3) * 1e3).collect();
        let mut sorted = offsets.clone();
        sorted.sort_by(f64::total_cmp);
        let median = percentile(&sorted, 0.5);
        let mut e: Vec<f64> = offsets.iter().map(|o| (o - median).abs()).collect();
        e.sort_by(f64::total_cmp);
        e
    };
    let played = errors_ms(&arrivals);
    // Baseline: this process sleeping to the same absolute deadlines.
    let start = tokio::time::Instant::now();
    let mut local = Vec::with_capacity(count as usize);
    for k in 0..count as i64 {
        tokio::time::sleep_until(start + Duration::from_nanos(k as u64 * period_ns)).await;
        local.push((k, Instant::now()));
    }
    let baseline = errors_ms(&local);
    println!("\nPlay timing, {} of {count} JointStates recorded 5 ms apart, error of each arrival against the recorded time", arrivals.len());
    println!("  baseline (this process sleeping to the same deadlines): p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms", percentile(&baseline, 0.5), percentile(&baseline, 0.99), baseline.last().unwrap());
    println!("  acro bag play -> DDS -> this process:                    p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms", percentile(&played, 0.5), percentile(&played, 0.99), played.last().unwrap());
}

#[tokio::main]
async fn main() {
    if std::env::args().any(|a| a == "--test" || a == "--list") {
        return; // `cargo test --benches` only checks that this builds
    }
    let domain: u16 = std::env::var("ROS_DOMAIN_ID").ok().and_then(|d| d.parse().ok()).unwrap_or(91);
    let dir = std::env::temp_dir().join(format!("acro_bag_bench_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut settings = NodeSettings::new("bag_bench");
    settings.domain_id = Some(domain);
    let mut node = AcroNode::new(settings).unwrap();
    println!("Record throughput, 3 s per rate, best effort (domain {domain})");
    for rate in [1000.0, 2000.0, 3000.0, 5000.0, 10000.0] {
        record_at(&mut node, domain, rate, 3.0, &dir).await;
    }
    play_timing(&mut node, domain, &dir).await;
    let _ = std::fs::remove_dir_all(&dir);
    node.close().await;
}
