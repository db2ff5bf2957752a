use acro_msgs::{RosMessage, registry};
use acro_node::AcroNode;
use anyhow::Result;
use clap::Args;
use std::io::Write;
use std::time::Duration;

#[derive(Debug, Clone, Args)]
pub struct EchoArgs {
    pub topic: String,
    /// Message type; discovered from the topic's publishers when left out.
    #[arg(long = "type")]
    pub type_name: Option<String>,
    /// Stop after this many messages.
    #[arg(long)]
    pub count: Option<u64>,
    /// Print one message and stop (same as --count 1).
    #[arg(long)]
    pub once: bool,
    /// Give up if the topic is not seen within this time (s).
    #[arg(long, default_value_t = 10.0)]
    pub wait: f64,
}

pub async fn run(node: &mut AcroNode, args: EchoArgs) -> Result<()> {
    super::check_positive("--wait", args.wait)?;
    let wait = Duration::from_secs_f64(args.wait);
    let type_name = super::resolve_type(node, &args.topic, args.type_name.clone(), wait).await?;
    // Give endpoint discovery a moment so the QoS matches the publishers.
    tokio::time::sleep(Duration::from_millis(200)).await;
    let count = if args.once { Some(1) } else { args.count };
    struct Echo<'a> {
        node: &'a mut AcroNode,
        topic: &'a str,
        count: Option<u64>,
    }
    impl<'a> registry::MessageVisitor for Echo<'a> {
        type Output = futures::future::LocalBoxFuture<'a, Result<()>>;
        fn visit<M: RosMessage>(self) -> Self::Output {
            Box::pin(async move {
                let qos = self.node.compatible_subscription_qos(self.topic);
                let sub = self.node.subscribe_with_profile::<M>(self.topic, qos)?;
                let mut printed = 0u64;
                let stdout = std::io::stdout();
                while self.count.is_none_or(|n| printed < n) {
                    tokio::select! {
                        (message, _) = sub.recv() => {
                            let mut out = stdout.lock();
                            writeln!(out, "{}---", registry::to_yaml(&message))?;
                            out.flush()?;
                            printed += 1;
                        }
                        _ = acro_node::shutdown_signal() => break,
                    }
                }
                let stats = sub.stats().snapshot();
                if stats.malformed > 0 || stats.lost > 0 {
                    eprintln!("{}: {} malformed samples dropped, {} lost in transit", self.topic, stats.malformed, stats.lost);
                }
                Ok(())
            })
        }
    }
    registry::dispatch(&type_name, Echo { node, topic: &args.topic, count })?.await
}
