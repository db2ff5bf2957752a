//! `acro bag record`, `play` and `info`: MCAP bags in rosbag2's `ros2`
//! profile (ros2msg schemas with their dependencies, `cdr` messages,
//! `offered_qos_profiles` channel metadata, zstd chunks, summary and message
//! index), written with the `mcap` crate. Messages are stored as the CDR
//! bytes that arrived, never decoded and re-encoded.

pub mod bag_file;
pub mod check;
pub mod info;
pub mod play;
pub mod record;
pub mod writer;

use clap::Subcommand;

#[derive(Debug, Clone, Subcommand)]
pub enum BagCommand {
    /// Record topics into an MCAP bag (Ctrl-C finishes the file).
    Record(record::RecordArgs),
    /// Play a bag: recorded timing scaled by --rate, recorded QoS.
    Play(play::PlayArgs),
    /// What a bag holds, as `ros2 bag info` shows it (damage included).
    Info {
        file: std::path::PathBuf,
        /// Read every chunk and verify its CRC (and every record) instead of trusting the summary.
        #[arg(long)]
        check: bool,
    },
    /// Drive a lock-step policy node with a lock-step recording and compare its targets with the recorded ones.
    CheckReplay(check::CheckReplayArgs),
    /// Copy what can be read from a damaged bag (a crashed recording) into a complete file.
    Recover {
        file: std::path::PathBuf,
        #[arg(short, long)]
        output: std::path::PathBuf,
    },
}

/// `acro bag ...` arguments parsed on their own (the launcher checks a
/// launch file's bag sections with this before starting anything).
#[derive(Debug, clap::Parser)]
#[command(name = "bag")]
struct BagCli {
    #[command(subcommand)]
    command: BagCommand,
}

pub fn parse_args(args: &[String]) -> Result<BagCommand, clap::Error> {
    use clap::Parser;
    BagCli::try_parse_from(std::iter::once("bag".to_string()).chain(args.iter().cloned())).map(|cli| cli.command)
}

/// Checks `acro bag` arguments before a launch starts anything: they parse,
/// and the bag a player or replay check reads exists.
pub fn check_args(args: &[String]) -> anyhow::Result<()> {
    let command = parse_args(args).map_err(|e| anyhow::anyhow!("{}", e.render().to_string().lines().next().unwrap_or_default()))?;
    let file = match &command {
        BagCommand::Play(a) => Some(&a.file),
        BagCommand::CheckReplay(a) => Some(&a.file),
        _ => None,
    };
    if let Some(file) = file.filter(|f| !f.exists()) {
        anyhow::bail!("bag file {} does not exist", file.display());
    }
    Ok(())
}

/// The subcommands that need no DDS node, run here; None for the others.
pub fn run_offline(command: &BagCommand) -> Option<anyhow::Result<()>> {
    match command {
        BagCommand::Info { file, check } => Some(info::describe(file, *check).map(|text| print!("{text}"))),
        BagCommand::Recover { file, output } => Some(info::recover(file, output).map(|text| print!("{text}"))),
        _ => None,
    }
}

pub async fn run(command: BagCommand, node: &mut acro_node::AcroNode) -> anyhow::Result<()> {
    if let Some(result) = run_offline(&command) {
        return result;
    }
    match command {
        BagCommand::Record(args) => record::record(node, args).await,
        BagCommand::Play(args) => play::play(node, args).await,
        BagCommand::CheckReplay(args) => check::check_replay(node, args).await,
        BagCommand::Info { .. } | BagCommand::Recover { .. } => unreachable!("handled by run_offline"),
    }
}
