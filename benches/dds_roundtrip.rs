//! DDS transport benchmark (prints figures; not a timed test).
//!
//! Round trip between two of our processes: this process publishes on
//! /ping, a child `acro topic relay /ping /pong` republishes, we time the
//! return. Messages: a 12-joint JointState and a 2.5 m x 2.5 m / 4 cm GridMap
//! (63 x 63 floats). Baseline in the same run: the same round trip between
//! two nodes inside this process. Then the rate at which loss starts:
//! best-effort bursts at rising rates through the relay, counted on return.
//!
//!   cargo bench --bench dds_roundtrip            (ROS_DOMAIN_ID defaults to 90)

use acro_msgs::{RosMessage, builtin_interfaces::Time, grid_map_msgs::GridMap, sensor_msgs::JointState, std_msgs};
use acro_node::{AcroNode, NodeSettings, QosPreset};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

trait Stamped: RosMessage {
    fn set_id(&mut self, id: u32);
    fn id(&self) -> u32;
}
impl Stamped for JointState {
    fn set_id(&mut self, id: u32) {
        self.header.stamp = Time { sec: id as i32, nanosec: 0 };
    }
    fn id(&self) -> u32 {
        self.header.stamp.sec as u32
    }
}
impl Stamped for GridMap {
    fn set_id(&mut self, id: u32) {
        self.header.stamp = Time { sec: id as i32, nanosec: 0 };
    }
    fn id(&self) -> u32 {
        self.header.stamp.sec as u32
    }
}

fn joint_state() -> JointState {
    JointState {
        header: std_msgs::Header::new(Time::ZERO, "base"),
        name: ["LF_HAA", "LF_HFE", "LF_KFE", "RF_HAA", "RF_HFE", "RF_KFE", "LH_HAA", "LH_HFE", "LH_KFE", "RH_HAA", "RH_HFE", "RH_KFE"].map(String::from).to_vec(),
        position: vec![0.1; 12],
        velocity: vec![0.2; 12],
        effort: vec![0.3; 12],
    }
}

fn grid_map() -> GridMap {
    let cells = 63u32;
    let mut map = GridMap { layers: vec!["elevation".into()], ..Default::default() };
    map.info.resolution = 0.04;
    map.info.length_x = 2.52;
    map.info.length_y = 2.52;
    map.data.push(std_msgs::Float32MultiArray {
        layout: std_msgs::MultiArrayLayout {
            dim: vec![
                std_msgs::MultiArrayDimension { label: "column_index".into(), size: cells, stride: cells * cells },
                std_msgs::MultiArrayDimension { label: "row_index".into(), size: cells, stride: cells },
            ],
            data_offset: 0,
        },
        data: (0..cells * cells).map(|i| i as f32 * 1e-3).collect(),
    });
    map
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() as f64 - 1.0) * p).round() as usize]
}

fn report(label: &str, mut rtts_us: Vec<f64>, sent: usize) {
    rtts_us.sort_by(f64::total_cmp);
    if rtts_us.is_empty() {
        println!("{label:<44} no replies of {sent}");
        return;
    }
    println!("{label:<44} p50 {:>8.1} us   p99 {:>8.1} us   max {:>8.1} us   ({} of {sent} returned)", percentile(&rtts_us, 0.5), percentile(&rtts_us, 0.99), rtts_us.last().unwrap(), rtts_us.len());
}

/// Ping-pong: one message in flight at a time.
async fn round_trips<M: Stamped>(node: &mut AcroNode, ping: &str, pong: &str, template: M, count: u32) -> Vec<f64> {
    let publisher = node.publisher::<M>(ping, QosPreset::Default).unwrap();
    let subscription = node.subscribe::<M>(pong, QosPreset::Default).unwrap();
    // Warm up until the path works end to end.
    let mut warm = template.clone();
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        warm.set_id(u32::MAX);
        publisher.publish(warm.clone());
        if tokio::time::timeout(Duration::from_millis(100), subscription.recv()).await.is_ok() {
            break;
        }
        assert!(Instant::now() < deadline, "relay never answered on {pong}");
    }
    while subscription.try_recv().is_some() {}
    let mut rtts = Vec::with_capacity(count as usize);
    for id in 0..count {
        let mut message = template.clone();
        message.set_id(id);
        let sent = Instant::now();
        publisher.publish(message);
        loop {
            match tokio::time::timeout(Duration::from_millis(200), subscription.recv()).await {
                Ok((reply, _)) if reply.id() == id => {
                    rtts.push(sent.elapsed().as_secs_f64() * 1e6);
                    break;
                }
                Ok(_) => continue,
                Err(_) => break, // lost; counted as missing
            }
        }
    }
    rtts
}

/// Best-effort burst at `rate` msg/s for `seconds`; returns (fraction lost,
/// rate actually sent). Replies are matched by a per-burst tag, so stragglers
/// of an earlier burst do not count.
async fn loss_at_rate(publisher: &acro_node::Pub<JointState>, subscription: &acro_node::Sub<JointState>, rate: f64, seconds: f64) -> (f64, f64) {
    let tag = format!("burst_{rate}");
    let total = (rate * seconds) as u32;
    let mut received = 0u32;
    let mut count = |subscription: &acro_node::Sub<JointState>| {
        while let Some((m, _)) = subscription.try_recv() {
            if m.header.frame_id == tag {
                received += 1;
            }
        }
    };
    // Every millisecond, publish what is due by then (no busy wait: on two
    // cores a spinning sender would starve the relay it measures).
    let start = Instant::now();
    let mut next = 0u32;
    let mut tick = tokio::time::interval(Duration::from_millis(1));
    while next < total {
        tick.tick().await;
        let due = ((start.elapsed().as_secs_f64() * rate) as u32).min(total);
        while next < due {
            let mut m = joint_state();
            m.header.frame_id = tag.clone();
            m.set_id(next);
            publisher.publish(m);
            next += 1;
        }
        count(subscription);
    }
    let sent_rate = total as f64 / start.elapsed().as_secs_f64();
    let drain_until = Instant::now() + Duration::from_millis(500);
    while Instant::now() < drain_until {
        count(subscription);
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    (1.0 - received as f64 / total as f64, sent_rate)
}

struct Relay(std::process::Child);
impl Drop for Relay {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn relay(domain: u16, from: &str, to: &str, type_name: &str, qos: &str) -> Relay {
    Relay(
        Command::new(env!("CARGO_BIN_EXE_acro"))
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("ACRO_LOG", "error")
            .args(["topic", "relay", from, to, "--type", type_name, "--qos", qos])
            .stdout(Stdio::null())
            .spawn()
            .expect("start acro topic relay"),
    )
}

#[tokio::main]
async fn main() {
    if std::env::args().any(|a| a == "--test" || a == "--list") {
        return; // `cargo test --benches` only checks that this builds
    }
    let domain: u16 = std::env::var("ROS_DOMAIN_ID").ok().and_then(|d| d.parse().ok()).unwrap_or(90);
    let count = 2000;
    let mut settings = NodeSettings::new("dds_bench");
    settings.domain_id = Some(domain);
    let mut node = AcroNode::new(settings).unwrap();
    println!("DDS round trip, {count} messages each, one in flight, reliable keep-last-10 (domain {domain})");

    // Baseline: two nodes in this process (same machine, no second process).
    let mut echo_settings = NodeSettings::new("dds_bench_echo");
    echo_settings.domain_id = Some(domain);
    let mut echo = AcroNode::new(echo_settings).unwrap();
    let echo_sub = echo.subscribe::<JointState>("/base_ping", QosPreset::Default).unwrap();
    let echo_pub = echo.publisher::<JointState>("/base_pong", QosPreset::Default).unwrap();
    let echo_task = tokio::spawn(async move {
        loop {
            let (m, _) = echo_sub.recv().await;
            echo_pub.publish(m);
        }
    });
    let rtts = round_trips(&mut node, "/base_ping", "/base_pong", joint_state(), count).await;
    report("baseline JointState, in-process nodes", rtts, count as usize);
    echo_task.abort();

    let _relay = relay(domain, "/js_ping", "/js_pong", "sensor_msgs/msg/JointState", "default");
    let rtts = round_trips(&mut node, "/js_ping", "/js_pong", joint_state(), count).await;
    report("JointState (12 joints), two processes", rtts, count as usize);

    let bytes = acro_msgs::encode(&grid_map()).unwrap().len();
    let _relay_map = relay(domain, "/map_ping", "/map_pong", "grid_map_msgs/msg/GridMap", "default");
    let rtts = round_trips(&mut node, "/map_ping", "/map_pong", grid_map(), count / 4).await;
    report(&format!("GridMap 63x63 ({bytes} B), two processes"), rtts, (count / 4) as usize);

    println!("\nLoss vs rate, best effort, JointState through the relay (two hops), 1 s bursts");
    let _relay_be = relay(domain, "/be_ping", "/be_pong", "sensor_msgs/msg/JointState", "sensor");
    let publisher = node.publisher::<JointState>("/be_ping", QosPreset::SensorData).unwrap();
    let subscription = node.subscribe::<JointState>("/be_pong", QosPreset::SensorData).unwrap();
    tokio::time::sleep(Duration::from_secs(1)).await;
    let mut loss_starts = None;
    for rate in [200.0, 1000.0, 2000.0, 5000.0, 10000.0, 20000.0, 40000.0] {
        let (lost, sent_rate) = loss_at_rate(&publisher, &subscription, rate, 1.0).await;
        println!("  {rate:>7.0} msg/s (sent {sent_rate:>7.0}/s): {:>6.2} % lost", lost * 100.0);
        if lost > 0.001 && loss_starts.is_none() {
            loss_starts = Some(rate);
        }
    }
    match loss_starts {
        Some(rate) => println!("loss starts (> 0.1 %) at about {rate:.0} msg/s"),
        None => println!("no loss (> 0.1 %) up to 40000 msg/s"),
    }
    node.close().await;
}
