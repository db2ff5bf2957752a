//! `acro`: the one user-facing binary. Each subcommand is a node or tool
//! from the crates under `nodes/`; this file only parses the command line
//! and hands over.

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(name = "acro", version, about = "Acrobotics: ANYmal C parkour stack on ROS 2")]
struct Cli {
    /// DDS domain (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, global = true)]
    domain_id: Option<u16>,
    /// Node name of the tool (default: acro_topic_<pid>).
    #[arg(long, global = true)]
    node_name: Option<String>,
    /// Namespace of the node and of relative topic names.
    #[arg(long, global = true, default_value = "/")]
    namespace: String,
    /// Follow /clock instead of the wall clock.
    #[arg(long, global = true)]
    use_sim_time: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Inspect and publish topics (list, echo, hz, info, pub, relay, types).
    #[command(subcommand)]
    Topic(topic_tools::TopicCommand),
}

#[tokio::main]
async fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("ACRO_LOG").unwrap_or_else(|_| "info,rustdds=warn,ros2_client=warn,ros2_client::distributions=error".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Topic(command) => {
            let name = cli.node_name.clone().unwrap_or_else(|| format!("acro_topic_{}", std::process::id()));
            let mut settings = acro_node::NodeSettings::new(&name);
            settings.namespace = cli.namespace.clone();
            settings.domain_id = cli.domain_id;
            settings.use_sim_time = cli.use_sim_time;
            let mut node = acro_node::AcroNode::new(settings)?;
            let result = topic_tools::run(command, &mut node).await;
            node.close().await;
            result
        }
    }
}
