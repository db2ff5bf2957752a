//! The recorder: topics and types from DDS discovery, a raw reader per
//! topic with a QoS every publisher can serve (`crate::tap`), an MCAP file in rosbag2's
//! layout, finished properly on Ctrl-C.

use crate::writer::{BagWriter, ChannelSpec, SplitPolicy};
use acro_node::AcroNode;
use acro_node::raw::{RawAdapter, RawCdr};
use acro_node::tap::{Tap, rtps_nanos};
use anyhow::{Result, bail};
use clap::Args;
use ros2_client::dds::rustdds::no_key::SimpleDataReader;
use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Args)]
pub struct RecordArgs {
    /// Output file (default: `bags/acro_<unix time>.mcap`).
    #[arg(short, long)]
    pub output: Option<std::path::PathBuf>,
    /// Record every topic of a registered type as it appears.
    #[arg(short, long)]
    pub all: bool,
    /// Topics to record.
    pub topics: Vec<String>,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long)]
    pub duration: Option<f64>,
    /// zstd chunk size (bytes).
    #[arg(long, default_value_t = 1 << 20)]
    pub chunk_size: u64,
    /// Put the open chunk on disk at least this often (s): after a crash
    /// (kill -9) at most this much is lost.
    #[arg(long, default_value_t = 1.0)]
    pub flush_interval: f64,
    /// Split into files of at most this many bytes (as rosbag2's -b); files are `<stem>_N.mcap`.
    #[arg(long, default_value_t = 0)]
    pub max_bag_size: u64,
    /// Split into files of at most this many seconds (as rosbag2's -d).
    #[arg(long, default_value_t = 0.0)]
    pub max_bag_duration: f64,
}

struct Channel {
    index: usize,
    reader: SimpleDataReader<RawCdr, RawAdapter>,
    count: u64,
    bytes: u64,
    sequence: u32,
    /// Samples the writers sent that never arrived (gaps in each writer's sequence numbers).
    lost: u64,
    /// The first writer sequence number recorded (1: nothing was missed before recording started).
    first_sequence: Option<i64>,
    last_sequence: BTreeMap<ros2_client::dds::rustdds::GUID, i64>,
}

/// rosbag2's `offered_qos_profiles` YAML for one compatible profile.
fn qos_yaml(reliable: bool, transient_local: bool) -> String {
    format!(
        "- history: 3\n  depth: 0\n  reliability: {}\n  durability: {}\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n",
        if reliable { 1 } else { 2 },
        if transient_local { 1 } else { 2 }
    )
}

pub async fn record(node: &mut AcroNode, args: RecordArgs) -> Result<()> {
    if !args.all && args.topics.is_empty() {
        bail!("name the topics to record, or pass --all");
    }
    let output = args.output.clone().unwrap_or_else(|| {
        let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default().as_secs();
        std::path::PathBuf::from(format!("bags/acro_{now}.mcap"))
    });
    if !(args.flush_interval > 0.0 && args.max_bag_duration >= 0.0) {
        bail!("--flush-interval must be positive and --max-bag-duration not negative");
    }
    let split = SplitPolicy { max_bytes: args.max_bag_size, max_duration_ns: (args.max_bag_duration * 1e9) as u64 };
    let mut writer = BagWriter::new(&output, split, args.chunk_size)?;
    let mut tap = Tap::new(node)?;
    let mut channels: BTreeMap<String, Channel> = BTreeMap::new();
    let wanted: BTreeSet<String> = args.topics.iter().map(|t| node.resolve(t)).collect::<Result<_, _>>()?;
    let started = Instant::now();
    let stop_at = args.duration.map(|d| started + Duration::from_secs_f64(d));
    let mut last_discovery = Instant::now() - Duration::from_secs(10);
    let mut last_status = Instant::now();
    let mut last_flush = Instant::now();
    let live = live_line();
    tracing::info!("recording to {}", writer.current_path().unwrap_or(&output).display());
    loop {
        if acro_node::shutdown_requested() || stop_at.is_some_and(|t| Instant::now() >= t) {
            break;
        }
        // New topics: look every half second.
        if last_discovery.elapsed() > Duration::from_millis(500) {
            last_discovery = Instant::now();
            let (tapped, unregistered) = tap.discover(node, |topic| args.all || wanted.contains(topic))?;
            for topic in unregistered {
                // No schema to write for it: said once (the tap reports each once).
                live.suspend(|| tracing::warn!("{}: type {} is not registered (no ros2msg schema to write); not recorded", topic.topic, topic.type_name));
            }
            for topic in tapped {
                let ros_name = topic.definition.ros_name();
                let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), qos_yaml(topic.reliable, topic.transient_local))]);
                let index = writer.add_channel(ChannelSpec {
                    topic: topic.name.clone(),
                    schema_name: ros_name.clone(),
                    schema_encoding: "ros2msg".into(),
                    schema_data: topic.definition.ros2msg_schema().into_bytes(),
                    message_encoding: "cdr".into(),
                    metadata,
                });
                live.suspend(|| tracing::info!("recording {} [{}]", topic.name, ros_name));
                channels.insert(topic.name, Channel { index, reader: topic.reader, count: 0, bytes: 0, sequence: 0, lost: 0, first_sequence: None, last_sequence: BTreeMap::new() });
            }
        }
        let mut took = 0;
        for channel in channels.values_mut() {
            while let Ok(Some(sample)) = channel.reader.try_take_one() {
                // Log time is when DDS received the sample, not when this loop took it:
                // the order across topics is then the order of arrival.
                let log_time = rtps_nanos(sample.receive_instant);
                let publish_time = sample.source_timestamp().map(rtps_nanos).unwrap_or(log_time);
                let sequence = i64::from(sample.sequence_number);
                channel.first_sequence.get_or_insert(sequence);
                if let Some(last) = channel.last_sequence.insert(sample.writer_guid, sequence) {
                    channel.lost += (sequence - last - 1).max(0) as u64;
                }
                let data = sample.into_value().0;
                channel.sequence = channel.sequence.wrapping_add(1);
                writer.write(channel.index, channel.sequence, log_time, publish_time, &data)?;
                channel.count += 1;
                channel.bytes += data.len() as u64;
                took += 1;
            }
        }
        if last_flush.elapsed().as_secs_f64() >= args.flush_interval {
            last_flush = Instant::now();
            writer.flush()?;
        }
        if last_status.elapsed() > Duration::from_millis(500) {
            last_status = Instant::now();
            live.set_message(status_line(started.elapsed().as_secs_f64(), &channels, writer.current_path()));
        }
        if took == 0 {
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
    }
    live.finish_and_clear();
    let files = writer.finish()?;
    let seconds = started.elapsed().as_secs_f64();
    let total: u64 = channels.values().map(|c| c.count).sum();
    for (path, count) in &files {
        println!("wrote {} ({count} messages)", path.display());
    }
    println!("{total} messages on {} topics in {seconds:.1} s", channels.len());
    // lost: gaps in the writers' sequence numbers while recording;
    // first_seq: the first one recorded (earlier ones predate the subscription).
    println!("{:<32} {:>9} {:>9} {:>6} {:>9}", "topic", "messages", "rate_hz", "lost", "first_seq");
    for (topic, c) in &channels {
        println!("{topic:<32} {:>9} {:>9.1} {:>6} {:>9}", c.count, c.count as f64 / seconds.max(1e-9), c.lost, c.first_sequence.unwrap_or(0));
    }
    Ok(())
}

/// A spinner line on stderr (drawn only on a terminal).
fn live_line() -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(indicatif::ProgressStyle::with_template("{spinner} {elapsed} {msg}").expect("a valid template"));
    bar.enable_steady_tick(Duration::from_millis(250));
    bar
}

/// "file | /imu 2000 (200 Hz) | /odometry ... | lost 0".
fn status_line(seconds: f64, channels: &BTreeMap<String, Channel>, file: Option<&std::path::Path>) -> String {
    let mut parts: Vec<String> = vec![file.map(|f| f.display().to_string()).unwrap_or_default()];
    let megabytes = channels.values().map(|c| c.bytes).sum::<u64>() as f64 / 1e6;
    parts.push(format!("{megabytes:.1} MB"));
    for (topic, c) in channels {
        let lost = if c.lost > 0 { format!(", {} lost", c.lost) } else { String::new() };
        parts.push(format!("{topic} {} ({:.0} Hz{lost})", c.count, c.count as f64 / seconds.max(1e-9)));
    }
    parts.join(" | ")
}
