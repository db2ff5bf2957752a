//! `acro topic`: list, echo, hz, info, pub and relay, for users without a
//! ROS 2 install and for our own tests. Types are looked up by name in the
//! message registry, so every registered type works in every command.

pub mod echo;
pub mod hz;
pub mod publish;

use acro_msgs::{RosMessage, registry};
use acro_node::AcroNode;
use anyhow::{Context as _, Result, bail};
use clap::{Args, Subcommand};
use std::time::Duration;

#[derive(Debug, Clone, Subcommand)]
pub enum TopicCommand {
    /// Topics seen on the DDS domain.
    List {
        /// Show each topic's type.
        #[arg(short = 't', long)]
        show_types: bool,
        /// How long to listen for discovery at most (s); it ends earlier
        /// once the graph has settled.
        #[arg(long, default_value_t = 2.0)]
        spin_time: f64,
    },
    /// Print messages of a topic as YAML, as `ros2 topic echo` does.
    Echo(echo::EchoArgs),
    /// Measure a topic's publishing rate, as `ros2 topic hz` does.
    Hz(hz::HzArgs),
    /// A topic's type, publishers and subscriptions with their QoS (with
    /// -v each endpoint's node, GID and QoS, as `ros2 topic info -v`).
    Info {
        topic: String,
        /// How long to listen for discovery at most (s).
        #[arg(long, default_value_t = 5.0)]
        spin_time: f64,
        #[arg(short, long)]
        verbose: bool,
    },
    /// Publish a message given as YAML, as `ros2 topic pub` does.
    Pub(publish::PubArgs),
    /// Republish every message of one topic on another.
    Relay(RelayArgs),
    /// The message types this build knows.
    Types,
}

#[derive(Debug, Clone, Args)]
pub struct RelayArgs {
    pub input: String,
    pub output: String,
    /// Message type; discovered from the input's publishers when left out.
    #[arg(long = "type")]
    pub type_name: Option<String>,
    /// QoS of both sides: sensor, command, latched or default.
    #[arg(long, default_value = "sensor")]
    pub qos: String,
}

/// Runs one topic command on `node` until it finishes or Ctrl-C.
pub async fn run(command: TopicCommand, node: &mut AcroNode) -> Result<()> {
    match command {
        TopicCommand::List { show_types, spin_time } => {
            // Until the topics have not changed for a second and every
            // endpoint the graph's nodes announce has come, at most spin_time.
            let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(spin_time);
            for topic in node.settled_topics(Duration::from_secs(1), deadline).await {
                if show_types {
                    println!("{} [{}]", topic.name, topic.type_name);
                } else {
                    println!("{}", topic.name);
                }
            }
            Ok(())
        }
        TopicCommand::Info { topic, spin_time, verbose } => info(node, &topic, spin_time, verbose).await,
        TopicCommand::Echo(args) => echo::run(node, args).await,
        TopicCommand::Hz(args) => hz::run(node, args).await,
        TopicCommand::Pub(args) => publish::run(node, args).await,
        TopicCommand::Relay(args) => relay(node, args).await,
        TopicCommand::Types => {
            for def in registry::all() {
                println!("{}", def.ros_name());
            }
            Ok(())
        }
    }
}

async fn info(node: &AcroNode, topic: &str, spin_time: f64, verbose: bool) -> Result<()> {
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(spin_time);
    let type_name = node.wait_for_topic(topic, Duration::from_secs_f64(spin_time)).await.with_context(|| format!("topic {topic} not seen on domain {} within {spin_time} s", node.domain_id()))?;
    // Until the endpoints and their nodes stop changing for a second: late
    // endpoints are found, and node names (which can follow their endpoints) are in.
    let endpoints = node.settled_endpoints(topic, Duration::from_secs(1), deadline).await;
    use acro_node::graph::EndpointKind;
    println!("Type: {type_name}\n");
    for (kind, title, word) in [(EndpointKind::Publisher, "Publisher", "PUBLISHER"), (EndpointKind::Subscription, "Subscription", "SUBSCRIPTION")] {
        let of_kind: Vec<_> = endpoints.iter().filter(|e| e.kind == kind).collect();
        println!("{title} count: {}\n", of_kind.len());
        if !verbose {
            continue;
        }
        for e in of_kind {
            let (namespace, name) = e.node.clone().unwrap_or_else(|| ("_NODE_NAMESPACE_UNKNOWN_".into(), "_NODE_NAME_UNKNOWN_".into()));
            println!("Node name: {name}");
            println!("Node namespace: {namespace}");
            println!("Topic type: {}", e.type_name);
            println!("Topic type hash: {}", e.type_hash.as_deref().unwrap_or("INVALID"));
            println!("Endpoint type: {word}");
            println!("GID: {}", e.gid);
            println!("QoS profile:");
            println!("  Reliability: {}", if e.reliable { "RELIABLE" } else { "BEST_EFFORT" });
            println!("  Durability: {}\n", if e.transient_local { "TRANSIENT_LOCAL" } else { "VOLATILE" });
        }
    }
    Ok(())
}

/// The type of `topic`: the one given, or the one its publishers announce.
pub(crate) async fn resolve_type(node: &AcroNode, topic: &str, given: Option<String>, wait: Duration) -> Result<String> {
    let type_name = match given {
        Some(t) => t,
        None => node
            .wait_for_topic(topic, wait)
            .await
            .with_context(|| format!("topic {topic} not seen on domain {} within {:.1} s; pass --type to subscribe anyway", node.domain_id(), wait.as_secs_f64()))?,
    };
    registry::definition(&type_name)?;
    Ok(type_name)
}

async fn relay(node: &mut AcroNode, args: RelayArgs) -> Result<()> {
    let qos = acro_node::preset_named(&args.qos).with_context(|| format!("unknown --qos '{}'", args.qos))?;
    let type_name = resolve_type(node, &args.input, args.type_name.clone(), Duration::from_secs(10)).await?;
    struct Relay<'a> {
        node: &'a mut AcroNode,
        args: &'a RelayArgs,
        qos: acro_node::QosPreset,
    }
    impl<'a> registry::MessageVisitor for Relay<'a> {
        type Output = futures::future::LocalBoxFuture<'a, Result<()>>;
        fn visit<M: RosMessage>(self) -> Self::Output {
            Box::pin(async move {
                let sub = self.node.subscribe::<M>(&self.args.input, self.qos)?;
                let publisher = self.node.publisher::<M>(&self.args.output, self.qos)?;
                loop {
                    tokio::select! {
                        (message, _) = sub.recv() => publisher.publish(message),
                        _ = acro_node::shutdown_signal() => return Ok(()),
                    }
                }
            })
        }
    }
    registry::dispatch(&type_name, Relay { node, args: &args, qos })?.await
}

pub(crate) fn check_positive(name: &str, value: f64) -> Result<()> {
    if !(value.is_finite() && value > 0.0) {
        bail!("{name} must be a positive number, got {value}");
    }
    Ok(())
}
