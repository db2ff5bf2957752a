use acro_msgs::{RosMessage, registry};
use acro_node::{AcroNode, QosPreset, Rate};
use anyhow::{Context, Result};
use clap::Args;
use std::time::Duration;

#[derive(Debug, Clone, Args)]
pub struct PubArgs {
    pub topic: String,
    /// Message type, e.g. sensor_msgs/msg/JointState.
    pub type_name: String,
    /// The message as YAML (fields left out keep their defaults).
    #[arg(default_value = "{}")]
    pub values: String,
    /// Publishing rate (Hz).
    #[arg(short, long, default_value_t = 1.0)]
    pub rate: f64,
    /// Publish this many messages, then stop (default: until Ctrl-C).
    #[arg(short, long)]
    pub times: Option<u64>,
    /// Set header.stamp (or a Header's own stamp) to the node's time on every message.
    #[arg(long)]
    pub stamp: bool,
    /// QoS: sensor, command, latched or default.
    #[arg(long, default_value = "default")]
    pub qos: String,
    /// Wait up to this long for a subscriber before the first message (s).
    #[arg(long, default_value_t = 0.0)]
    pub wait_for_subscriber: f64,
}

pub async fn run(node: &mut AcroNode, args: PubArgs) -> Result<()> {
    super::check_positive("--rate", args.rate)?;
    let qos = acro_node::preset_named(&args.qos).with_context(|| format!("unknown --qos '{}'", args.qos))?;
    let values: serde_yaml_ng::Value = serde_yaml_ng::from_str(&args.values).context("VALUES is not YAML")?;
    struct Publish<'a> {
        node: &'a mut AcroNode,
        args: &'a PubArgs,
        qos: QosPreset,
        values: serde_yaml_ng::Value,
    }
    impl<'a> registry::MessageVisitor for Publish<'a> {
        type Output = futures::future::LocalBoxFuture<'a, Result<()>>;
        fn visit<M: RosMessage>(self) -> Self::Output {
            Box::pin(async move {
                let mut template = registry::to_value(&registry::from_value::<M>(&self.values)?)?;
                let publisher = self.node.publisher::<M>(&self.args.topic, self.qos)?;
                let wait_until = tokio::time::Instant::now() + Duration::from_secs_f64(self.args.wait_for_subscriber.max(0.0));
                while publisher.subscription_count(self.node) == 0 && tokio::time::Instant::now() < wait_until {
                    tokio::time::sleep(Duration::from_millis(20)).await;
                }
                if self.args.wait_for_subscriber > 0.0 && publisher.subscription_count(self.node) > 0 {
                    // Discovered is not yet matched on both sides: without this
                    // grace the first sample can reach a reader that does not
                    // know the writer yet, which drops it.
                    tokio::time::sleep(Duration::from_millis(500)).await;
                }
                self.node.wait_for_clock().await;
                let mut rate = Rate::new(self.node.clock(), Duration::from_secs_f64(1.0 / self.args.rate));
                let mut sent = 0u64;
                while self.args.times.is_none_or(|n| sent < n) {
                    if self.args.stamp {
                        let stamp = registry::to_value(&self.node.now())?;
                        // header.stamp, or the stamp of a message that is itself a Header.
                        let holder = if template.get("header").is_some() { template.get_mut("header") } else { Some(&mut template) };
                        if let Some(map) = holder.and_then(|h| h.as_mapping_mut()).filter(|m| m.contains_key("stamp")) {
                            map.insert("stamp".into(), stamp);
                        }
                    }
                    publisher.publish(registry::from_value::<M>(&template)?);
                    sent += 1;
                    if self.args.times.is_some_and(|n| sent >= n) {
                        break;
                    }
                    tokio::select! {
                        _ = rate.tick() => {}
                        _ = acro_node::shutdown_signal() => break,
                    }
                }
                // Let a reliable writer deliver the last sample before we leave the graph.
                tokio::time::sleep(Duration::from_millis(200)).await;
                Ok(())
            })
        }
    }
    registry::dispatch(&args.type_name, Publish { node, args: &args, qos, values })?.await
}
