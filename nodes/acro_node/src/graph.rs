//! What DDS discovery has seen: topics with their ROS types, and the QoS of
//! each endpoint (for `acro topic list/info` and QoS-matching subscribers).

use crate::node::AcroNode;
use ros2_client::dds::rustdds::policy::{Durability, Reliability};

/// A topic in ROS terms: `/joint_states`, `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct TopicInfo {
    pub name: String,
    pub type_name: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndpointKind {
    Publisher,
    Subscription,
}

/// One remote reader or writer of a topic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Endpoint {
    pub kind: EndpointKind,
    pub type_name: String,
    pub reliable: bool,
    pub transient_local: bool,
}

/// `rt/joint_states` → `/joint_states`; DDS-only topics (no `rt/`) → None.
pub fn ros_topic_name(dds_name: &str) -> Option<String> {
    dds_name.strip_prefix("rt").filter(|rest| rest.starts_with('/')).map(str::to_string)
}

/// `sensor_msgs::msg::dds_::JointState_` → `sensor_msgs/msg/JointState`.
pub fn ros_type_name(dds_type: &str) -> String {
    match acro_msgs::registry::split_type_name(dds_type) {
        Some((package, name)) => format!("{package}/msg/{name}"),
        None => dds_type.to_string(),
    }
}

impl AcroNode {
    /// ROS topics seen so far (ours included), sorted, each once.
    pub fn discovered_topics(&self) -> Vec<TopicInfo> {
        let mut topics: Vec<TopicInfo> =
            self.context().discovered_topics().into_iter().filter_map(|t| Some(TopicInfo { name: ros_topic_name(&t.name)?, type_name: ros_type_name(&t.type_name) })).collect();
        topics.sort();
        topics.dedup();
        topics
    }

    /// Remote publishers and subscriptions of `topic` (a ROS name).
    pub fn endpoints(&self, topic: &str) -> Vec<Endpoint> {
        let dds_name = format!("rt{topic}");
        let participant = self.context().domain_participant();
        let writers = participant.discovered_writers().into_iter().map(|w| w.publication_topic_data).filter(|d| d.topic_name == dds_name).map(|d| Endpoint {
            kind: EndpointKind::Publisher,
            type_name: ros_type_name(&d.type_name),
            reliable: matches!(d.reliability, Some(Reliability::Reliable { .. })),
            transient_local: matches!(d.durability, Some(Durability::TransientLocal | Durability::Transient | Durability::Persistent)),
        });
        let readers = participant.discovered_readers().into_iter().map(|r| r.subscription_topic_data).filter(|d| d.topic_name() == &dds_name).map(|d| Endpoint {
            kind: EndpointKind::Subscription,
            type_name: ros_type_name(d.type_name()),
            reliable: matches!(d.qos().reliability(), Some(Reliability::Reliable { .. })),
            transient_local: matches!(d.qos().durability(), Some(Durability::TransientLocal | Durability::Transient | Durability::Persistent)),
        });
        writers.chain(readers).collect()
    }

    /// Waits up to `timeout` for `topic` to be discovered; returns its type.
    pub async fn wait_for_topic(&self, topic: &str, timeout: std::time::Duration) -> Option<String> {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            if let Some(found) = self.discovered_topics().into_iter().find(|t| t.name == topic) {
                return Some(found.type_name);
            }
            if tokio::time::Instant::now() >= deadline {
                return None;
            }
            tokio::time::sleep(std::time::Duration::from_millis(50)).await;
        }
    }

    /// A subscription profile every current publisher of `topic` can serve,
    /// as `ros2 topic echo` picks one: reliable only if all publishers are,
    /// transient-local only if all are (so latched values arrive).
    pub fn compatible_subscription_qos(&self, topic: &str) -> ros2_client::QosProfile {
        use ros2_client::qos::{Durability as D, History, Reliability as R, WhenFull};
        let publishers: Vec<Endpoint> = self.endpoints(topic).into_iter().filter(|e| e.kind == EndpointKind::Publisher).collect();
        let reliable = !publishers.is_empty() && publishers.iter().all(|p| p.reliable);
        let transient = !publishers.is_empty() && publishers.iter().all(|p| p.transient_local);
        ros2_client::QosProfile::subscription_default()
            .reliability(if reliable { R::Reliable { when_full: WhenFull::DEFAULT } } else { R::BestEffort })
            .durability(if transient { D::TransientLocal } else { D::Volatile })
            .history(History::KeepLast { depth: 10 })
    }
}
