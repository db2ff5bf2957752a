//! `acro bag info`: what `ros2 bag info` shows, from the MCAP summary.

use anyhow::{Context, Result};
use std::fmt::Write;

pub fn describe(path: &std::path::Path) -> Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let summary = mcap::Summary::read(&bytes)?.with_context(|| format!("{} has no summary (unfinished recording?)", path.display()))?;
    let stats = summary.stats.clone().unwrap_or_default();
    let (start, end) = (stats.message_start_time, stats.message_end_time);
    let duration = end.saturating_sub(start) as f64 * 1e-9;
    let compression: std::collections::BTreeSet<String> = summary.chunk_indexes.iter().map(|c| if c.compression.is_empty() { "none".into() } else { c.compression.clone() }).collect();
    let mut out = String::new();
    writeln!(out, "Files:             {}", path.display())?;
    writeln!(out, "Bag size:          {:.1} KiB", bytes.len() as f64 / 1024.0)?;
    writeln!(out, "Storage id:        mcap")?;
    writeln!(out, "Duration:          {duration:.3}s")?;
    writeln!(out, "Start:             {:.9} (ns since epoch / 1e9)", start as f64 * 1e-9)?;
    writeln!(out, "End:               {:.9}", end as f64 * 1e-9)?;
    writeln!(out, "Messages:          {}", stats.message_count)?;
    writeln!(out, "Compression:       {}", compression.into_iter().collect::<Vec<_>>().join(", "))?;
    writeln!(out, "Topic information:")?;
    let mut channels: Vec<_> = summary.channels.values().collect();
    channels.sort_by(|a, b| a.topic.cmp(&b.topic));
    for channel in channels {
        let count = stats.channel_message_counts.get(&channel.id).copied().unwrap_or(0);
        let type_name = channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
        let rate = if duration > 0.0 { count as f64 / duration } else { 0.0 };
        writeln!(out, "  Topic: {} | Type: {} | Count: {count} | Rate: {rate:.1} Hz | Serialization Format: {}", channel.topic, type_name, channel.message_encoding)?;
    }
    Ok(out)
}
