//! [`AcroNode`]: a ros2-client node with the spinner running, its domain
//! from `ROS_DOMAIN_ID`, its clock, parameters and per-topic counters.

use crate::clock::Clock;
use crate::params::Params;
use crate::qos::{PresetProfile, QosPreset};
use crate::stats::SubscriptionStats;
use acro_msgs::{RosMessage, builtin_interfaces::Time, rosgraph_msgs::Clock as ClockMsg};
use futures::StreamExt;
use ros2_client::{Context, ContextOptions, MessageInfo, MessageTypeName, Name, Node, NodeName, NodeOptions, ParameterValue, QosProfile};
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error("ROS_DOMAIN_ID='{0}' is not a domain id (an integer 0..=232)")]
    BadDomain(String),
    #[error("bad node name '{namespace}/{name}': {reason}")]
    BadName { namespace: String, name: String, reason: String },
    #[error("bad topic name '{topic}': {reason}")]
    BadTopic { topic: String, reason: String },
    #[error("DDS: {0}")]
    Dds(String),
}

/// Who a node is and how it runs; nodes build it from their launch section.
#[derive(Debug, Clone)]
pub struct NodeSettings {
    pub name: String,
    pub namespace: String,
    /// `None`: take `ROS_DOMAIN_ID` from the environment (0 when unset).
    pub domain_id: Option<u16>,
    /// Follow `/clock` instead of the wall clock.
    pub use_sim_time: bool,
    pub params: Params,
    /// Topic remaps (absolute names after resolution): from → to.
    pub remaps: Vec<(String, String)>,
}

impl NodeSettings {
    pub fn new(name: &str) -> NodeSettings {
        NodeSettings { name: name.to_string(), namespace: "/".to_string(), domain_id: None, use_sim_time: false, params: Params::default(), remaps: Vec::new() }
    }
}

/// `ROS_DOMAIN_ID` as ROS 2 reads it: unset or empty means 0.
pub fn domain_id_from_env() -> Result<u16, NodeError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(text) if text.trim().is_empty() => Ok(0),
        Ok(text) => match text.trim().parse::<u16>() {
            Ok(id) if id <= 232 => Ok(id),
            _ => Err(NodeError::BadDomain(text)),
        },
    }
}

pub struct AcroNode {
    // Field order matters: the node (and its spinner) go before the context.
    // An Option only so that `close` can drop it before awaiting the spinner.
    node: Option<Node>,
    context: Context,
    clock: Clock,
    settings: NodeSettings,
    stats: Arc<Mutex<BTreeMap<String, Arc<SubscriptionStats>>>>,
    tasks: Vec<tokio::task::JoinHandle<()>>,
}

impl AcroNode {
    /// Creates the node and starts its spinner (graph, parameter services)
    /// on the current tokio runtime. With `use_sim_time` it also subscribes
    /// to `/clock`.
    pub fn new(settings: NodeSettings) -> Result<AcroNode, NodeError> {
        let domain_id = match settings.domain_id {
            Some(id) => id,
            None => domain_id_from_env()?,
        };
        announce_ros2_user_data();
        let context = Context::with_options(ContextOptions::new().domain_id(domain_id)).map_err(|e| NodeError::Dds(format!("cannot create DDS participant on domain {domain_id}: {e}")))?;
        let node_name =
            NodeName::new(&settings.namespace, &settings.name).map_err(|e| NodeError::BadName { namespace: settings.namespace.clone(), name: settings.name.clone(), reason: format!("{e:?}") })?;
        // Every parameter is a config key, read once when the node starts:
        // a set over the parameter services would change the stored value and
        // nothing else, so it is refused with the way to change it.
        // (ros2-client checks use_sim_time itself, before this validator, and
        // runs the validator on the declarations too: those pass until the
        // node exists.)
        let started = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let declared = started.clone();
        let mut options = NodeOptions::new().enable_rosout(true).start_parameter_services(true).parameter_validator(Box::new(move |name: &str, _: &ParameterValue| {
            if !declared.load(std::sync::atomic::Ordering::SeqCst) {
                return Ok(());
            }
            Err(format!("parameter '{name}' is read when the node starts: restart it with --param {name}:=VALUE (or set it in the launch file)"))
        }));
        for (name, value) in settings.params.iter() {
            options = options.declare_parameter(name, value.clone());
        }
        let mut node = context.new_node(node_name, options).map_err(|e| NodeError::Dds(format!("cannot create node: {e:?}")))?;
        started.store(true, std::sync::atomic::Ordering::SeqCst);
        if settings.use_sim_time {
            node.set_parameter("use_sim_time", ParameterValue::Boolean(true)).map_err(|e| NodeError::Dds(format!("cannot set use_sim_time: {e}")))?;
        }
        crate::rosout::attach(ros2_client::RosoutRaw::rosout_writer(&node), &node.fully_qualified_name());
        let spinner = node.spinner().map_err(|e| NodeError::Dds(format!("cannot start spinner: {e}")))?;
        let mut tasks = vec![tokio::spawn(async move {
            if let Err(e) = spinner.spin().await {
                tracing::error!("node spinner stopped: {e:?}");
            }
        })];

        let mut this = AcroNode { node: Some(node), context, clock: Clock::Wall, settings, stats: Default::default(), tasks: Vec::new() };
        if this.settings.use_sim_time {
            let (tx, rx) = tokio::sync::watch::channel(Time::ZERO);
            let clock_sub = this.subscribe::<ClockMsg>("/clock", QosPreset::SensorData)?;
            tasks.push(tokio::spawn(async move {
                loop {
                    let (msg, _) = clock_sub.recv().await;
                    // Time only moves forward; a bag played with --loop restarts it, which
                    // we follow as ROS does (a jump back resets timers' notion of now).
                    if tx.send(msg.clock).is_err() {
                        break;
                    }
                }
            }));
            this.clock = Clock::Sim(rx);
        }
        this.tasks = tasks;
        Ok(this)
    }

    pub fn settings(&self) -> &NodeSettings {
        &self.settings
    }

    pub fn clock(&self) -> Clock {
        self.clock.clone()
    }

    pub fn now(&self) -> Time {
        self.clock.now()
    }

    /// With `use_sim_time`, waits for the first `/clock` message (until
    /// then sim time is zero); with wall time returns at once.
    pub async fn wait_for_clock(&self) {
        let mut clock = self.clock.clone();
        clock.wait_until(Time { sec: 0, nanosec: 1 }).await;
    }

    pub fn fully_qualified_name(&self) -> String {
        self.ros().fully_qualified_name()
    }

    pub fn domain_id(&self) -> u16 {
        self.context.domain_id()
    }

    pub fn context(&self) -> &Context {
        &self.context
    }

    pub fn ros_node(&mut self) -> &mut Node {
        self.node.as_mut().expect("node is open until close()")
    }

    pub(crate) fn ros(&self) -> &Node {
        self.node.as_ref().expect("node is open until close()")
    }

    /// Leaves the graph cleanly: drops the node (which tells the spinner to
    /// stop), waits for the spinner, and only then the DDS participant, so
    /// that peers hear of our departure and nothing is torn down twice.
    pub async fn close(mut self) {
        // RustDDS sends from its event loop: give reliable writers a moment to
        // put out what was just published before they are torn down.
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
        crate::rosout::detach();
        for task in self.tasks.iter().skip(1) {
            task.abort();
        }
        drop(self.node.take());
        if let Some(spinner) = self.tasks.first_mut() {
            let _ = tokio::time::timeout(std::time::Duration::from_secs(2), spinner).await;
        }
    }

    pub fn parameter(&self, name: &str) -> Option<ParameterValue> {
        self.ros().get_parameter(name)
    }

    /// The live counters of every subscription, by topic, to read from another thread.
    pub fn subscription_counters(&self) -> Vec<(String, Arc<SubscriptionStats>)> {
        self.stats.lock().unwrap_or_else(|p| p.into_inner()).iter().map(|(t, s)| (t.clone(), s.clone())).collect()
    }

    /// Counters of every subscription, by topic.
    pub fn subscription_stats(&self) -> BTreeMap<String, crate::stats::StatsSnapshot> {
        self.stats.lock().unwrap_or_else(|p| p.into_inner()).iter().map(|(t, s)| (t.clone(), s.snapshot())).collect()
    }

    /// The absolute name of `topic` under this node's namespace, after remaps.
    pub fn resolve(&self, topic: &str) -> Result<String, NodeError> {
        let full = absolute_topic(topic, &self.settings.namespace);
        let full = self.settings.remaps.iter().find(|(from, _)| absolute_topic(from, &self.settings.namespace) == full).map(|(_, to)| absolute_topic(to, &self.settings.namespace)).unwrap_or(full);
        parse_topic(&full, "/")?;
        Ok(full)
    }

    fn topic<M: RosMessage>(&mut self, topic: &str, qos: &QosProfile) -> Result<ros2_client::dds::rustdds::Topic, NodeError> {
        let name = parse_topic(&self.resolve(topic)?, "/")?;
        let def = M::definition();
        self.ros_node().create_topic(&name, MessageTypeName::new(def.package, def.name), qos).map_err(|e| NodeError::Dds(format!("cannot create topic {topic}: {e}")))
    }

    pub fn publisher<M: RosMessage>(&mut self, topic: &str, qos: QosPreset) -> Result<Pub<M>, NodeError> {
        self.publisher_with_profile(topic, qos.publisher_profile())
    }

    pub fn publisher_with_profile<M: RosMessage>(&mut self, topic: &str, qos: QosProfile) -> Result<Pub<M>, NodeError> {
        let dds_topic = self.topic::<M>(topic, &qos)?;
        let inner = self.ros_node().create_publisher(&dds_topic, Some(qos)).map_err(|e| NodeError::Dds(format!("cannot publish {topic}: {e}")))?;
        Ok(Pub { inner, topic: topic.to_string(), resolved: self.resolve(topic)?, failures: Default::default(), published: Default::default() })
    }

    /// A subscription to a topic of the table (`acro_robot_io::topics`): its
    /// name, message type and QoS preset from the entry.
    pub fn subscribe_to<M: RosMessage>(&mut self, topic: &acro_robot_io::topics::Topic<M>) -> Result<Sub<M>, NodeError> {
        self.subscribe(topic.name, topic.qos)
    }

    /// A publisher on a topic of the table.
    pub fn publisher_for<M: RosMessage>(&mut self, topic: &acro_robot_io::topics::Topic<M>) -> Result<Pub<M>, NodeError> {
        self.publisher(topic.name, topic.qos)
    }

    pub fn subscribe<M: RosMessage>(&mut self, topic: &str, qos: QosPreset) -> Result<Sub<M>, NodeError> {
        self.subscribe_with_profile(topic, qos.profile())
    }

    pub fn subscribe_with_profile<M: RosMessage>(&mut self, topic: &str, qos: QosProfile) -> Result<Sub<M>, NodeError> {
        let dds_topic = self.topic::<M>(topic, &qos)?;
        let inner = self.ros_node().create_subscription(&dds_topic, Some(qos)).map_err(|e| NodeError::Dds(format!("cannot subscribe {topic}: {e}")))?;
        let stats = Arc::new(SubscriptionStats::default());
        self.stats.lock().unwrap_or_else(|p| p.into_inner()).insert(topic.to_string(), stats.clone());
        Ok(Sub { inner, topic: topic.to_string(), resolved: self.resolve(topic)?, stats })
    }
}

impl Drop for AcroNode {
    fn drop(&mut self) {
        // The first task is the spinner: ros2-client's Node stops it when
        // dropped (a second stop request would fail); the rest are ours.
        for task in self.tasks.iter().skip(1) {
            task.abort();
        }
    }
}

/// Resolves a topic name the way rcl does: absolute names stay, relative
/// ones go under the node's namespace.
pub fn parse_topic(topic: &str, namespace: &str) -> Result<Name, NodeError> {
    let full = absolute_topic(topic, namespace);
    Name::parse(&full).map_err(|e| NodeError::BadTopic { topic: topic.to_string(), reason: format!("{e:?}") })
}

fn absolute_topic(topic: &str, namespace: &str) -> String {
    if topic.starts_with('/') {
        topic.to_string()
    } else if namespace == "/" {
        format!("/{topic}")
    } else {
        format!("{}/{topic}", namespace.trim_end_matches('/'))
    }
}

/// A typed publisher; failed writes are counted and logged, not fatal.
pub struct Pub<M: RosMessage> {
    inner: ros2_client::Publisher<M>,
    topic: String,
    resolved: String,
    failures: std::sync::atomic::AtomicU64,
    published: std::sync::atomic::AtomicU64,
}

impl<M: RosMessage> Pub<M> {
    pub fn publish(&self, message: M) {
        self.published.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        if let Err(e) = self.inner.publish(message) {
            let n = self.failures.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if n.is_power_of_two() {
                tracing::warn!("publish on {} failed ({n} so far): {e:?}", self.topic);
            }
        }
    }

    /// The topic's full name (namespace and remaps applied).
    pub fn resolved(&self) -> &str {
        &self.resolved
    }

    /// Messages handed to DDS so far (failed ones included).
    pub fn published(&self) -> u64 {
        self.published.load(std::sync::atomic::Ordering::Relaxed)
    }

    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Subscriptions discovered on this topic (other processes' included).
    pub fn subscription_count(&self, node: &AcroNode) -> usize {
        node.ros().subscription_count(&self.resolved)
    }

    /// Waits, at most `timeout`, until every matched reliable subscription
    /// has acknowledged everything published so far: what a request that
    /// must arrive before the next one (the course's speed before its
    /// reset) waits on. False on a timeout.
    pub async fn wait_for_acknowledgments(&self, timeout: Duration) -> bool {
        matches!(tokio::time::timeout(timeout, self.inner.wait_for_acknowledgments()).await, Ok(Ok(true)))
    }
}

/// A typed subscription that never fails on what arrives: malformed samples
/// are counted and skipped.
pub struct Sub<M: RosMessage> {
    inner: ros2_client::Subscription<M>,
    topic: String,
    resolved: String,
    stats: Arc<SubscriptionStats>,
}

impl<M: RosMessage> Sub<M> {
    /// The next well-formed message.
    pub async fn recv(&self) -> (M, MessageInfo) {
        loop {
            match self.inner.async_take().await {
                Ok((message, info)) => {
                    self.stats.note_received(&info);
                    return (message, info);
                }
                Err(e) => self.note_error(e),
            }
        }
    }

    /// A message if one is waiting, without blocking.
    pub fn try_recv(&self) -> Option<(M, MessageInfo)> {
        loop {
            match self.inner.take() {
                Ok(Some((message, info))) => {
                    self.stats.note_received(&info);
                    return Some((message, info));
                }
                Ok(None) => return None,
                Err(e) => self.note_error(e),
            }
        }
    }

    /// Every well-formed message, as a stream.
    pub fn stream(&self) -> impl futures::Stream<Item = (M, MessageInfo)> + '_ {
        self.inner.async_stream().filter_map(move |item| {
            let out = match item {
                Ok((message, info)) => {
                    self.stats.note_received(&info);
                    Some((message, info))
                }
                Err(e) => {
                    self.note_error(e);
                    None
                }
            };
            futures::future::ready(out)
        })
    }

    fn note_error(&self, error: ros2_client::ReadError) {
        self.stats.note_malformed();
        let n = self.stats.snapshot().malformed;
        if n.is_power_of_two() {
            tracing::warn!("{}: dropped a sample that does not decode ({n} so far): {error}", self.topic);
        }
    }

    pub fn topic(&self) -> &str {
        &self.topic
    }

    pub fn stats(&self) -> &SubscriptionStats {
        &self.stats
    }

    /// The counters, shared: to read them from another thread.
    pub fn shared_stats(&self) -> Arc<SubscriptionStats> {
        self.stats.clone()
    }

    /// Counts a message the node could not use and says why (at the 1st,
    /// 2nd, 4th, ... such message, so a flood does not flood the log).
    pub fn refuse(&self, reason: impl std::fmt::Display) {
        self.stats.note_dropped();
        let n = self.stats.snapshot().dropped;
        if n.is_power_of_two() {
            tracing::warn!("{}: refused a message that {reason} ({n} so far)", self.topic());
        }
    }

    /// Publishers discovered on this topic (other processes' included).
    pub fn publisher_count(&self, node: &AcroNode) -> usize {
        node.ros().publisher_count(&self.resolved)
    }
}

/// What ROS 2 reads from discovery's USER_DATA (our vendored RustDDS
/// announces it): the enclave `/` of every participant, each registered
/// message type's RIHS01 hash on its endpoints (and `/rosout`'s and
/// `/parameter_events`', which ros2-client writes), computed from our `.msg`
/// texts, and on the parameter services' request readers and reply writers
/// the hash of the request and of the response, as rmw_fastrtps announces
/// them. Set once per process, before the first endpoint.
fn announce_ros2_user_data() {
    use ros2_client::dds::rustdds::discovery::user_data;
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        user_data::set_participant_user_data(b"enclave=/;".to_vec());
        for def in acro_msgs::registry::all().into_iter().chain(acro_msgs::services::node_topic_types()) {
            user_data::set_type_user_data(&def.dds_type_name(), format!("typehash={};", acro_msgs::type_hash::type_hash(def)).into_bytes());
        }
        for srv in acro_msgs::services::all() {
            for half in [acro_msgs::services::Half::Request, acro_msgs::services::Half::Response] {
                user_data::set_type_user_data(&srv.dds_type_name(half), format!("typehash={};", acro_msgs::type_hash::service_half_hash(srv, half)).into_bytes());
            }
        }
    });
}
