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

/// One reader or writer of a topic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Endpoint {
    pub kind: EndpointKind,
    pub type_name: String,
    pub reliable: bool,
    pub transient_local: bool,
    /// The endpoint's GID as ROS 2 prints it (16 bytes, dotted hex).
    pub gid: String,
    /// (namespace, name) of the node that announced it on
    /// `ros_discovery_info`; None for a bare DDS endpoint (or one whose
    /// node was not announced yet).
    pub node: Option<(String, String)>,
    /// The RIHS01 type hash its USER_DATA announces (`typehash=…;`), as
    /// Jazzy and later write it; None where it announces none.
    pub type_hash: Option<String>,
}

/// The `typehash=RIHS01_…;` entry of a USER_DATA value (a CDR octet
/// sequence: its length prefix and padding hold no `typehash=`).
pub fn type_hash_in(user_data: &[u8]) -> Option<String> {
    let text = String::from_utf8_lossy(user_data);
    let start = text.find("typehash=")? + "typehash=".len();
    let hash: String = text[start..].chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
    hash.starts_with("RIHS01_").then_some(hash)
}

/// `01.0f.ba.ec…`, as `ros2 topic info -v` prints a GID.
fn gid_text(gid: &ros2_client::Gid) -> String {
    gid.as_bytes().iter().take(16).map(|b| format!("{b:02x}")).collect::<Vec<_>>().join(".")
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

    /// Publishers and subscriptions of `topic` (a ROS name), each with its
    /// GID and, where its participant announced it, its node.
    pub fn endpoints(&self, topic: &str) -> Vec<Endpoint> {
        let dds_name = format!("rt{topic}");
        let participant = self.context().domain_participant();
        let nodes = self.ros().discovered_nodes();
        let owner = |gid: &ros2_client::Gid, writer: bool| {
            nodes.iter().find(|n| if writer { n.writer_gids().contains(gid) } else { n.reader_gids().contains(gid) }).map(|n| (n.namespace().to_string(), n.name().to_string()))
        };
        let writers = participant.discovered_writers().into_iter().filter(|w| w.publication_topic_data.topic_name == dds_name).map(|w| {
            let (d, gid) = (&w.publication_topic_data, ros2_client::Gid::from(w.writer_proxy.remote_writer_guid));
            Endpoint {
                kind: EndpointKind::Publisher,
                type_name: ros_type_name(&d.type_name),
                reliable: matches!(d.reliability, Some(Reliability::Reliable { .. })),
                transient_local: matches!(d.durability, Some(Durability::TransientLocal | Durability::Transient | Durability::Persistent)),
                gid: gid_text(&gid),
                node: owner(&gid, true),
                type_hash: type_hash_in(&w.user_data),
            }
        });
        let readers = participant.discovered_readers().into_iter().filter(|r| r.subscription_topic_data.topic_name() == &dds_name).map(|r| {
            let (d, gid) = (&r.subscription_topic_data, ros2_client::Gid::from(r.reader_proxy.remote_reader_guid));
            Endpoint {
                kind: EndpointKind::Subscription,
                type_name: ros_type_name(d.type_name()),
                reliable: matches!(d.qos().reliability(), Some(Reliability::Reliable { .. })),
                transient_local: matches!(d.qos().durability(), Some(Durability::TransientLocal | Durability::Transient | Durability::Persistent)),
                gid: gid_text(&gid),
                node: owner(&gid, false),
                type_hash: type_hash_in(&r.user_data),
            }
        });
        writers.chain(readers).collect()
    }

    /// The endpoints of `topic` once discovery has settled: until the set,
    /// and the nodes they belong to, have not changed for `quiet` and every
    /// endpoint has its node, at most until `deadline` (endpoints that appear
    /// late are found; a node's name can come seconds after its endpoints,
    /// and a bare DDS endpoint never gets one).
    pub async fn settled_endpoints(&self, topic: &str, quiet: std::time::Duration, deadline: tokio::time::Instant) -> Vec<Endpoint> {
        let mut last = self.endpoints(topic);
        let mut since = tokio::time::Instant::now();
        while tokio::time::Instant::now() < deadline && (since.elapsed() < quiet || last.iter().any(|e| e.node.is_none()) || self.announced_endpoints_not_discovered() > 0) {
            tokio::time::sleep(std::time::Duration::from_millis(100)).await;
            let now = self.endpoints(topic);
            if now != last {
                last = now;
                since = tokio::time::Instant::now();
            }
        }
        last
    }

    /// Endpoints that another participant's nodes list on
    /// `ros_discovery_info` but whose own announcement (SEDP) has not come
    /// yet: while there are any, the graph is known to be incomplete.
    pub fn announced_endpoints_not_discovered(&self) -> usize {
        let participant = self.context().domain_participant();
        let writers: std::collections::HashSet<ros2_client::Gid> = participant.discovered_writers().into_iter().map(|w| ros2_client::Gid::from(w.writer_proxy.remote_writer_guid)).collect();
        let readers: std::collections::HashSet<ros2_client::Gid> = participant.discovered_readers().into_iter().map(|r| ros2_client::Gid::from(r.reader_proxy.remote_reader_guid)).collect();
        let nodes = self.ros().discovered_nodes();
        fn missing<'a>(
            n: &'a ros2_client::entities_info::NodeEntitiesInfo,
            writers: &'a std::collections::HashSet<ros2_client::Gid>,
            readers: &'a std::collections::HashSet<ros2_client::Gid>,
        ) -> impl Iterator<Item = (&'a ros2_client::Gid, &'static str)> + 'a {
            let w = n.writer_gids().iter().filter(|g| !writers.contains(g)).map(|g| (g, "writer"));
            w.chain(n.reader_gids().iter().filter(|g| !readers.contains(g)).map(|g| (g, "reader")))
        }
        let count = nodes.iter().map(|n| missing(n, &writers, &readers).count()).sum();
        if count > 0 && tracing::enabled!(tracing::Level::DEBUG) {
            let listed: Vec<String> = nodes.iter().flat_map(|n| missing(n, &writers, &readers).map(move |(g, kind)| format!("{} {kind} {}", n.name(), gid_text(g)))).collect();
            tracing::debug!("announced, not yet discovered: {listed:?}");
        }
        count
    }

    /// The topics once discovery has settled: the set has not changed for
    /// `quiet` and every endpoint the nodes announce is known, at most
    /// until `deadline`.
    pub async fn settled_topics(&self, quiet: std::time::Duration, deadline: tokio::time::Instant) -> Vec<TopicInfo> {
        let mut last = self.discovered_topics();
        let mut since = tokio::time::Instant::now();
        while tokio::time::Instant::now() < deadline && (since.elapsed() < quiet || self.announced_endpoints_not_discovered() > 0) {
            tokio::time::sleep(std::time::Duration::from_millis(50)).await;
            let now = self.discovered_topics();
            if now != last {
                last = now;
                since = tokio::time::Instant::now();
            }
        }
        last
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_type_hash_is_read_from_an_octet_sequence_of_user_data() {
        let hash = format!("RIHS01_{}", "ab".repeat(32));
        let mut user_data = vec![0x4f, 0, 0, 0];
        user_data.extend_from_slice(format!("typehash={hash};").as_bytes());
        user_data.push(0);
        assert_eq!(type_hash_in(&user_data), Some(hash));
        assert_eq!(type_hash_in(b"\x0a\0\0\0enclave=/;"), None);
        assert_eq!(type_hash_in(b""), None);
    }
}
