//! The node layer: everything a node needs from ROS 2, and nothing about
//! what the node does. Nodes create an [`AcroNode`] from [`NodeSettings`],
//! then publishers and subscriptions with a [`qos`] preset, a [`Rate`] for
//! their loop and [`shutdown_signal`] to stop.

pub mod alloc_count;
pub mod clock;
pub mod config;
pub mod events;
pub mod graph;
pub mod node;
pub mod params;
pub mod qos;
pub mod raw;
pub mod rosout;
pub mod rt;
pub mod stats;
pub mod tap;
pub mod timer;

pub use clock::Clock;
pub use events::{Delivered, Events, Origin, Source};
pub use node::{AcroNode, NodeError, NodeSettings, Pub, Sub, domain_id_from_env};
pub use params::{ParamError, Params};
pub use qos::{PresetProfile, QosPreset, SENSOR_WRITER_DEPTH, preset_named};
pub use rosout::RosoutLayer;
pub use rt::{RealtimeConfig, RealtimeReport, RtLoop, RtTick, Wake};
pub use stats::{StatsSnapshot, SubscriptionStats};
pub use timer::{Rate, Tick};

/// Resolves once SIGINT or SIGTERM has arrived, so nodes can leave the
/// graph cleanly (RustDDS announces its departure when dropped). Cheap to
/// call in a loop: one process-wide listener latches the signal, so none is
/// lost between two calls.
pub async fn shutdown_signal() {
    let mut requested = shutdown_receiver();
    let _ = requested.wait_for(|stop| *stop).await;
}

/// True once SIGINT or SIGTERM has arrived.
pub fn shutdown_requested() -> bool {
    *shutdown_receiver().borrow()
}

fn shutdown_receiver() -> tokio::sync::watch::Receiver<bool> {
    use std::sync::OnceLock;
    use tokio::signal::unix::{SignalKind, signal};
    static RECEIVER: OnceLock<tokio::sync::watch::Receiver<bool>> = OnceLock::new();
    RECEIVER
        .get_or_init(|| {
            let (tx, rx) = tokio::sync::watch::channel(false);
            let mut interrupt = signal(SignalKind::interrupt()).expect("install SIGINT handler");
            let mut terminate = signal(SignalKind::terminate()).expect("install SIGTERM handler");
            tokio::spawn(async move {
                tokio::select! {
                    _ = interrupt.recv() => tracing::info!("SIGINT: shutting down"),
                    _ = terminate.recv() => tracing::info!("SIGTERM: shutting down"),
                }
                let _ = tx.send(true);
            });
            rx
        })
        .clone()
}
