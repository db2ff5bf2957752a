//! Per-subscription counters: what arrived, what was malformed, what went
//! missing on the way (sequence-number gaps) and what the node dropped.

use std::collections::HashMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

#[derive(Debug, Default)]
pub struct SubscriptionStats {
    received: AtomicU64,
    malformed: AtomicU64,
    lost: AtomicU64,
    dropped: AtomicU64,
    last_sequence: Mutex<HashMap<ros2_client::Gid, i64>>,
}

/// A copy of the counters at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StatsSnapshot {
    /// Messages decoded and handed to the node.
    pub received: u64,
    /// Samples that did not decode as the topic's type.
    pub malformed: u64,
    /// Samples a publisher sent that never arrived (gaps in its sequence numbers).
    pub lost: u64,
    /// Messages the node received but refused (e.g. unknown joint names).
    pub dropped: u64,
}

impl SubscriptionStats {
    pub(crate) fn note_received(&self, info: &ros2_client::MessageInfo) {
        self.received.fetch_add(1, Ordering::Relaxed);
        let sequence = info.sequence_number();
        let mut last = self.last_sequence.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(previous) = last.insert(info.publisher_gid(), sequence)
            && sequence > previous + 1
        {
            self.lost.fetch_add((sequence - previous - 1) as u64, Ordering::Relaxed);
        }
    }

    pub(crate) fn note_malformed(&self) {
        self.malformed.fetch_add(1, Ordering::Relaxed);
    }

    /// The node refused a message it received; counted, never silent.
    pub fn note_dropped(&self) {
        self.dropped.fetch_add(1, Ordering::Relaxed);
    }

    pub fn snapshot(&self) -> StatsSnapshot {
        StatsSnapshot {
            received: self.received.load(Ordering::Relaxed),
            malformed: self.malformed.load(Ordering::Relaxed),
            lost: self.lost.load(Ordering::Relaxed),
            dropped: self.dropped.load(Ordering::Relaxed),
        }
    }
}
