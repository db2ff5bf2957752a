//! Taps DDS topics as they appear: for each new topic of a registered type,
//! a raw reader (CDR as it arrived) with a QoS every publisher can serve.
//! The recorder writes what it reads to a bag; `acro view` relays it to
//! Foxglove. Both see the same topics with the same QoS.

use crate::AcroNode;
use crate::NodeError;
use crate::graph::EndpointKind;
use crate::raw::{RawAdapter, RawCdr};
use acro_msgs::definition::MsgDef;
use acro_msgs::registry;
use ros2_client::dds::rustdds::no_key::SimpleDataReader;
use ros2_client::dds::rustdds::policy::{Durability, History, Reliability};
use ros2_client::dds::rustdds::{QosPolicyBuilder, Subscriber, TopicKind};
use std::collections::BTreeSet;

/// One tapped topic.
pub struct TappedTopic {
    pub name: String,
    pub definition: &'static MsgDef,
    /// Every publisher is reliable (the reader then asks for reliable too).
    pub reliable: bool,
    /// Every publisher is transient-local: a latched topic.
    pub transient_local: bool,
    pub reader: SimpleDataReader<RawCdr, RawAdapter>,
}

/// A topic seen in discovery that cannot be tapped: its type has no
/// registered definition, so there is no schema to go with its bytes.
pub struct Unregistered {
    pub topic: String,
    pub type_name: String,
}

pub struct Tap {
    subscriber: Subscriber,
    tapped: BTreeSet<String>,
    unregistered: BTreeSet<String>,
}

impl Tap {
    pub fn new(node: &AcroNode) -> Result<Tap, NodeError> {
        let subscriber = node.context().domain_participant().create_subscriber(&QosPolicyBuilder::new().build()).map_err(|e| NodeError::Dds(format!("subscriber: {e:?}")))?;
        Ok(Tap { subscriber, tapped: BTreeSet::new(), unregistered: BTreeSet::new() })
    }

    /// Topics that appeared since the last call and that `wanted` accepts,
    /// each with its reader; and the unregistered ones, each reported once.
    /// A topic with no publisher yet waits for a later call.
    pub fn discover(&mut self, node: &AcroNode, wanted: impl Fn(&str) -> bool) -> Result<(Vec<TappedTopic>, Vec<Unregistered>), NodeError> {
        let participant = node.context().domain_participant();
        let (mut new, mut unregistered) = (Vec::new(), Vec::new());
        for topic in node.discovered_topics() {
            if self.tapped.contains(&topic.name) || !wanted(&topic.name) {
                continue;
            }
            let Ok(definition) = registry::definition(&topic.type_name) else {
                if self.unregistered.insert(topic.name.clone()) {
                    unregistered.push(Unregistered { topic: topic.name, type_name: topic.type_name });
                }
                continue;
            };
            let publishers: Vec<_> = node.endpoints(&topic.name).into_iter().filter(|e| e.kind == EndpointKind::Publisher).collect();
            if publishers.is_empty() {
                continue;
            }
            let reliable = publishers.iter().all(|p| p.reliable);
            let transient_local = publishers.iter().all(|p| p.transient_local);
            let qos = QosPolicyBuilder::new()
                .reliability(if reliable { Reliability::Reliable { max_blocking_time: ros2_client::dds::rustdds::Duration::from_millis(100) } } else { Reliability::BestEffort })
                .durability(if transient_local { Durability::TransientLocal } else { Durability::Volatile })
                .history(History::KeepLast { depth: 1000 })
                .build();
            let dds_topic =
                participant.create_topic(format!("rt{}", topic.name), definition.dds_type_name(), &qos, TopicKind::NoKey).map_err(|e| NodeError::Dds(format!("topic {}: {e:?}", topic.name)))?;
            let reader = self.subscriber.create_simple_datareader_no_key::<RawCdr, RawAdapter>(&dds_topic, Some(qos)).map_err(|e| NodeError::Dds(format!("reader {}: {e:?}", topic.name)))?;
            self.tapped.insert(topic.name.clone());
            new.push(TappedTopic { name: topic.name, definition, reliable, transient_local, reader });
        }
        Ok((new, unregistered))
    }
}

/// RTPS time (seconds, 2^-32 fractions) in nanoseconds since the epoch.
pub fn rtps_nanos(t: ros2_client::dds::rustdds::Timestamp) -> u64 {
    let ticks = t.to_ticks();
    (ticks >> 32) * 1_000_000_000 + (((ticks & 0xFFFF_FFFF) * 1_000_000_000) >> 32)
}
