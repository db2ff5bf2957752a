//! The recorder: topics and types from DDS discovery, a raw reader per
//! topic with a QoS every publisher can serve, an MCAP file in rosbag2's
//! layout, finished properly on Ctrl-C.

use crate::raw::{RawAdapter, RawCdr};
use acro_msgs::registry;
use acro_node::AcroNode;
use acro_node::graph::EndpointKind;
use anyhow::{Context, Result, bail};
use clap::Args;
use ros2_client::dds::rustdds::no_key::SimpleDataReader;
use ros2_client::dds::rustdds::policy::{Durability, History, Reliability};
use ros2_client::dds::rustdds::{QosPolicyBuilder, TopicKind};
use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Args)]
pub struct RecordArgs {
    /// Output file (default: bags/acro_<unix time>.mcap).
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
    /// zstd chunk size [bytes].
    #[arg(long, default_value_t = 1 << 20)]
    pub chunk_size: u64,
}

struct Channel {
    id: u16,
    reader: SimpleDataReader<RawCdr, RawAdapter>,
    count: u64,
    sequence: u32,
}

/// rosbag2's `offered_qos_profiles` YAML for one compatible profile.
fn qos_yaml(reliable: bool, transient_local: bool) -> String {
    format!(
        "- history: 3\n  depth: 0\n  reliability: {}\n  durability: {}\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n",
        if reliable { 1 } else { 2 },
        if transient_local { 1 } else { 2 }
    )
}

/// RTPS time (seconds, 2^-32 fractions) in nanoseconds since the epoch.
fn rtps_nanos(t: ros2_client::dds::rustdds::Timestamp) -> u64 {
    let ticks = t.to_ticks();
    (ticks >> 32) * 1_000_000_000 + (((ticks & 0xFFFF_FFFF) * 1_000_000_000) >> 32)
}

pub async fn record(node: &mut AcroNode, args: RecordArgs) -> Result<()> {
    if !args.all && args.topics.is_empty() {
        bail!("name the topics to record, or pass --all");
    }
    let output = args.output.clone().unwrap_or_else(|| {
        let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default().as_secs();
        std::path::PathBuf::from(format!("bags/acro_{now}.mcap"))
    });
    if let Some(dir) = output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let file = std::fs::File::create(&output).with_context(|| format!("cannot create {}", output.display()))?;
    let mut writer = mcap::WriteOptions::new()
        .profile("ros2")
        .library(concat!("acrobotics ", env!("CARGO_PKG_VERSION")))
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(args.chunk_size))
        .create(std::io::BufWriter::new(file))?;
    let participant = node.context().domain_participant();
    let subscriber = participant.create_subscriber(&QosPolicyBuilder::new().build()).map_err(|e| anyhow::anyhow!("DDS subscriber: {e:?}"))?;
    let mut schemas: BTreeMap<String, u16> = BTreeMap::new();
    let mut channels: BTreeMap<String, Channel> = BTreeMap::new();
    let wanted: BTreeSet<String> = args.topics.iter().map(|t| node.resolve(t)).collect::<Result<_, _>>()?;
    let started = Instant::now();
    let stop_at = args.duration.map(|d| started + Duration::from_secs_f64(d));
    let mut last_discovery = Instant::now() - Duration::from_secs(10);
    let mut last_status = Instant::now();
    tracing::info!("recording to {}", output.display());
    loop {
        if acro_node::shutdown_requested() || stop_at.is_some_and(|t| Instant::now() >= t) {
            break;
        }
        // New topics: look every half second.
        if last_discovery.elapsed() > Duration::from_millis(500) {
            last_discovery = Instant::now();
            for topic in node.discovered_topics() {
                if channels.contains_key(&topic.name) || !(args.all || wanted.contains(&topic.name)) {
                    continue;
                }
                let Ok(def) = registry::definition(&topic.type_name) else {
                    if wanted.contains(&topic.name) {
                        tracing::warn!("{}: type {} is not registered; not recorded", topic.name, topic.type_name);
                    }
                    continue;
                };
                let publishers: Vec<_> = node.endpoints(&topic.name).into_iter().filter(|e| e.kind == EndpointKind::Publisher).collect();
                if publishers.is_empty() {
                    continue;
                }
                let reliable = publishers.iter().all(|p| p.reliable);
                let transient = publishers.iter().all(|p| p.transient_local);
                let qos = QosPolicyBuilder::new()
                    .reliability(if reliable { Reliability::Reliable { max_blocking_time: ros2_client::dds::rustdds::Duration::from_millis(100) } } else { Reliability::BestEffort })
                    .durability(if transient { Durability::TransientLocal } else { Durability::Volatile })
                    .history(History::KeepLast { depth: 1000 })
                    .build();
                let dds_topic = participant
                    .create_topic(format!("rt{}", topic.name), def.dds_type_name(), &qos, TopicKind::NoKey)
                    .map_err(|e| anyhow::anyhow!("topic {}: {e:?}", topic.name))?;
                let reader = subscriber
                    .create_simple_datareader_no_key::<RawCdr, RawAdapter>(&dds_topic, Some(qos))
                    .map_err(|e| anyhow::anyhow!("reader {}: {e:?}", topic.name))?;
                let ros_name = def.ros_name();
                let schema_id = match schemas.get(&ros_name) {
                    Some(id) => *id,
                    None => {
                        let id = writer.add_schema(&ros_name, "ros2msg", def.ros2msg_schema().as_bytes())?;
                        schemas.insert(ros_name.clone(), id);
                        id
                    }
                };
                let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), qos_yaml(reliable, transient))]);
                let id = writer.add_channel(schema_id, &topic.name, "cdr", &metadata)?;
                tracing::info!("recording {} [{}]", topic.name, ros_name);
                channels.insert(topic.name.clone(), Channel { id, reader, count: 0, sequence: 0 });
            }
        }
        let mut took = 0;
        for channel in channels.values_mut() {
            while let Ok(Some(sample)) = channel.reader.try_take_one() {
                let log_time = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default().as_nanos() as u64;
                let publish_time = sample.source_timestamp().map(rtps_nanos).unwrap_or(log_time);
                let data = sample.into_value().0;
                channel.sequence = channel.sequence.wrapping_add(1);
                writer.write_to_known_channel(&mcap::records::MessageHeader { channel_id: channel.id, sequence: channel.sequence, log_time, publish_time }, &data)?;
                channel.count += 1;
                took += 1;
            }
        }
        if last_status.elapsed() > Duration::from_secs(1) {
            last_status = Instant::now();
            let counts: Vec<String> = channels.iter().map(|(t, c)| format!("{t} {}", c.count)).collect();
            eprint!("\r{:.0} s: {}    ", started.elapsed().as_secs_f64(), counts.join(", "));
        }
        if took == 0 {
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
    }
    writer.finish()?;
    eprintln!();
    let total: u64 = channels.values().map(|c| c.count).sum();
    println!("wrote {} ({total} messages on {} topics)", output.display(), channels.len());
    Ok(())
}
