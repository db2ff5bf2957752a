//! The node layer: everything a node needs from ROS 2, and nothing about
//! what the node does. Nodes create an [`AcroNode`] from [`NodeSettings`],
//! then publishers and subscriptions with a [`qos`] preset, a [`Rate`] for
//! their loop and [`shutdown_signal`] to stop.

pub mod clock;
pub mod node;
pub mod params;
pub mod qos;
pub mod stats;
pub mod timer;

pub use clock::Clock;
pub use node::{AcroNode, NodeError, NodeSettings, Pub, Sub, domain_id_from_env};
pub use params::{ParamError, Params};
pub use qos::QosPreset;
pub use stats::{SubscriptionStats, StatsSnapshot};
pub use timer::{Rate, Tick};

/// Resolves on the first SIGINT or SIGTERM, so nodes can leave the graph
/// cleanly (RustDDS announces its departure when dropped).
pub async fn shutdown_signal() {
    use tokio::signal::unix::{SignalKind, signal};
    let mut interrupt = signal(SignalKind::interrupt()).expect("install SIGINT handler");
    let mut terminate = signal(SignalKind::terminate()).expect("install SIGTERM handler");
    tokio::select! {
        _ = interrupt.recv() => tracing::info!("SIGINT: shutting down"),
        _ = terminate.recv() => tracing::info!("SIGTERM: shutting down"),
    }
}
