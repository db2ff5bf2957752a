//! `acro bag record`, `play` and `info`: MCAP bags in rosbag2's `ros2`
//! profile (ros2msg schemas with their dependencies, `cdr` messages,
//! `offered_qos_profiles` channel metadata, zstd chunks, summary and message
//! index), written with the `mcap` crate. Messages are stored as the CDR
//! bytes that arrived, never decoded and re-encoded.

pub mod info;
pub mod play;
pub mod raw;
pub mod record;

use clap::Subcommand;

#[derive(Debug, Clone, Subcommand)]
pub enum BagCommand {
    /// Record topics into an MCAP bag (Ctrl-C finishes the file).
    Record(record::RecordArgs),
    /// Play a bag: recorded timing scaled by --rate, recorded QoS.
    Play(play::PlayArgs),
    /// What a bag holds, as `ros2 bag info` shows it.
    Info { file: std::path::PathBuf },
}

pub async fn run(command: BagCommand, node: &mut acro_node::AcroNode) -> anyhow::Result<()> {
    match command {
        BagCommand::Record(args) => record::record(node, args).await,
        BagCommand::Play(args) => play::play(node, args).await,
        BagCommand::Info { file } => {
            print!("{}", info::describe(&file)?);
            Ok(())
        }
    }
}
