//! `acro bag play`: every message at its recorded time scaled by the rate,
//! on absolute deadlines from the start of playback, with the QoS the bag
//! recorded; optionally `/clock` from the bag's time. Plays any ros2-profile
//! MCAP, ours or rosbag2's: registered types are decoded first (a malformed
//! message is counted and not sent), any other type goes out as the CDR bytes
//! the bag holds, under ROS 2's DDS name for it, as rosbag2 plays.

use crate::bag_file::{BagContents, ChannelInfo};
use acro_msgs::registry::{self, MessageVisitor};
use acro_msgs::{RosMessage, rosgraph_msgs::Clock};
use acro_node::{AcroNode, Pub, QosPreset};
use anyhow::{Result, bail};
use clap::Args;
use std::collections::BTreeMap;
use std::time::Duration;

#[derive(Debug, Clone, Args)]
pub struct PlayArgs {
    pub file: std::path::PathBuf,
    /// Playback speed (2.0: twice as fast).
    #[arg(long, default_value_t = 1.0)]
    pub rate: f64,
    /// Start again from the beginning at the end.
    #[arg(long = "loop")]
    pub repeat: bool,
    /// Skip the first S seconds of the bag.
    #[arg(long, default_value_t = 0.0)]
    pub start_offset: f64,
    /// Only these topics (default: all).
    #[arg(long, num_args = 1..)]
    pub topics: Vec<String>,
    /// Publish /clock from the bag's time, for nodes with use_sim_time.
    #[arg(long)]
    pub clock: bool,
    /// Wait up to this long for a subscriber on every topic before the first message (s).
    #[arg(long, default_value_t = 2.0)]
    pub wait: f64,
}

/// Publishes CDR bytes of one channel's type with the recorded QoS.
pub(crate) type Sender = Box<dyn Fn(&[u8]) -> Result<()>>;

/// One message to play, with its channel.
struct Played<'a> {
    channel: &'a ChannelInfo,
    log_time: u64,
    data: &'a [u8],
}

pub(crate) fn recorded_qos(metadata: &BTreeMap<String, String>) -> ros2_client::QosProfile {
    // rosbag2's offered_qos_profiles YAML: reliability 1 = reliable, durability 1 = transient local.
    let yaml = metadata.get("offered_qos_profiles").map(String::as_str).unwrap_or("");
    let field = |name: &str| yaml.lines().find_map(|l| l.trim().trim_start_matches("- ").strip_prefix(name)).map(|v| v.trim().to_string());
    let preset = match (field("reliability:").as_deref(), field("durability:").as_deref()) {
        (Some("2"), _) => QosPreset::SensorData,
        (_, Some("1")) => QosPreset::Latched,
        _ => QosPreset::Default,
    };
    acro_node::PresetProfile::publisher_profile(preset)
}

/// A typed writer for a registered type, else a raw one (`first` is a
/// message of the channel: it names the byte order).
pub(crate) fn sender(node: &mut AcroNode, type_name: &str, topic: &str, qos: ros2_client::QosProfile, first: &[u8]) -> Result<Sender> {
    if registry::definition(type_name).is_ok() { typed_sender(node, type_name, topic, qos) } else { raw_sender(node, type_name, topic, qos, first) }
}

fn typed_sender(node: &mut AcroNode, type_name: &str, topic: &str, qos: ros2_client::QosProfile) -> Result<Sender> {
    struct Make<'a> {
        node: &'a mut AcroNode,
        topic: &'a str,
        qos: ros2_client::QosProfile,
    }
    impl MessageVisitor for Make<'_> {
        type Output = Result<Sender>;
        fn visit<M: RosMessage>(self) -> Result<Sender> {
            let publisher: Pub<M> = self.node.publisher_with_profile(self.topic, self.qos)?;
            Ok(Box::new(move |bytes: &[u8]| {
                publisher.publish(acro_msgs::decode::<M>(bytes)?);
                Ok(())
            }))
        }
    }
    registry::dispatch(type_name, Make { node, topic, qos })?
}

/// A type we do not know: its bytes go out unchanged on a plain DDS writer.
fn raw_sender(node: &mut AcroNode, type_name: &str, topic: &str, qos: ros2_client::QosProfile, first: &[u8]) -> Result<Sender> {
    use acro_node::raw::{RawBigEndian, RawCdr, RawLittleEndian};
    use ros2_client::dds::rustdds::{QosPolicies, TopicKind};
    let dds_type = acro_node::raw::dds_type_name(type_name).ok_or_else(|| anyhow::anyhow!("'{type_name}' is not a ROS 2 message type name"))?;
    let little_endian = acro_node::raw::is_little_endian(first).ok_or_else(|| anyhow::anyhow!("the first message is not CDR (encapsulation header {:02x?})", &first[..first.len().min(4)]))?;
    let name = node.resolve(topic)?;
    let qos: QosPolicies = qos.into();
    let participant = node.context().domain_participant();
    let dds = |e: &dyn std::fmt::Debug| anyhow::anyhow!("DDS writer for {name}: {e:?}");
    let publisher = participant.create_publisher(&qos).map_err(|e| dds(&e))?;
    let dds_topic = participant.create_topic(format!("rt{name}"), dds_type, &qos, TopicKind::NoKey).map_err(|e| dds(&e))?;
    tracing::info!("{name}: type {type_name} is not registered; playing its CDR bytes as recorded");
    // Fails on a message whose header names another byte order than the first one.
    let write_failed = |e| anyhow::anyhow!("not written (not CDR in the channel's byte order?): {e:?}");
    Ok(if little_endian {
        let writer = publisher.create_datawriter_no_key::<RawCdr, RawLittleEndian>(&dds_topic, Some(qos)).map_err(|e| dds(&e))?;
        Box::new(move |bytes: &[u8]| writer.write(RawCdr(bytes.to_vec()), None).map_err(write_failed))
    } else {
        let writer = publisher.create_datawriter_no_key::<RawCdr, RawBigEndian>(&dds_topic, Some(qos)).map_err(|e| dds(&e))?;
        Box::new(move |bytes: &[u8]| writer.write(RawCdr(bytes.to_vec()), None).map_err(write_failed))
    })
}

pub async fn play(node: &mut AcroNode, args: PlayArgs) -> Result<()> {
    if !(args.rate > 0.0 && args.rate.is_finite()) {
        bail!("--rate must be positive, got {}", args.rate);
    }
    let contents = BagContents::read(&args.file)?;
    for d in &contents.damage {
        tracing::warn!("{} is damaged {d}; playing what can be read", args.file.display());
    }
    let mut messages: Vec<Played> = Vec::new();
    for m in &contents.messages {
        let channel = &contents.channels[&m.channel];
        if args.topics.is_empty() || args.topics.contains(&channel.topic) {
            messages.push(Played { channel, log_time: m.log_time, data: &m.data });
        }
    }
    if messages.is_empty() {
        bail!("{} has no messages to play", args.file.display());
    }
    messages.sort_by_key(|m| m.log_time);
    let first = messages[0].log_time + (args.start_offset * 1e9) as u64;
    let mut senders: BTreeMap<u16, Option<Sender>> = BTreeMap::new();
    for m in &messages {
        if senders.contains_key(&m.channel.id) {
            continue;
        }
        let type_name = m.channel.schema_name.clone();
        let made = if m.channel.message_encoding != "cdr" {
            tracing::warn!("{}: encoding {} is not cdr; skipped", m.channel.topic, m.channel.message_encoding);
            None
        } else {
            match sender(node, &type_name, &m.channel.topic, recorded_qos(&m.channel.metadata), m.data) {
                Ok(s) => Some(s),
                Err(e) => {
                    tracing::warn!("{}: {e}; skipped", m.channel.topic);
                    None
                }
            }
        };
        senders.insert(m.channel.id, made);
    }
    let clock: Option<Pub<Clock>> = if args.clock { Some(node.publisher("/clock", QosPreset::SensorData)?) } else { None };
    // Wait (bounded) until every played topic has a subscriber, so that the
    // first messages are not sent into the void; then let matching settle.
    let topics: std::collections::BTreeSet<String> = messages.iter().filter(|m| matches!(senders.get(&m.channel.id), Some(Some(_)))).map(|m| m.channel.topic.clone()).collect();
    let give_up = tokio::time::Instant::now() + Duration::from_secs_f64(args.wait.max(0.0));
    while tokio::time::Instant::now() < give_up && !topics.iter().all(|t| node.endpoints(t).iter().any(|e| e.kind == acro_node::graph::EndpointKind::Subscription)) {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let mut malformed = 0u64;
    loop {
        let start = tokio::time::Instant::now();
        for m in messages.iter().filter(|m| m.log_time >= first) {
            let due = start + Duration::from_nanos(((m.log_time - first) as f64 / args.rate) as u64);
            tokio::select! {
                _ = tokio::time::sleep_until(due) => {}
                _ = acro_node::shutdown_signal() => return Ok(()),
            }
            if let Some(clock) = &clock {
                clock.publish(Clock { clock: acro_msgs::builtin_interfaces::Time::from_nanos(m.log_time as i64) });
            }
            if let Some(Some(send)) = senders.get(&m.channel.id)
                && let Err(e) = send(m.data)
            {
                malformed += 1;
                if malformed.is_power_of_two() {
                    tracing::warn!("{}: message not sent ({malformed} so far): {e}", m.channel.topic);
                }
            }
        }
        if !args.repeat {
            break;
        }
    }
    // Let reliable writers deliver the tail before leaving.
    tokio::time::sleep(Duration::from_millis(300)).await;
    Ok(())
}
