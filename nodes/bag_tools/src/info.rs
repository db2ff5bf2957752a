//! `acro bag info`: what `ros2 bag info` shows, from the MCAP summary; for
//! a file without one (a crashed recording) or a damaged one, from a scan
//! of what can be read, with where the damage is.

use crate::bag_file::BagContents;
use anyhow::{Context, Result};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;

/// The figures `ros2 bag info` prints.
struct Overview {
    size: u64,
    start: u64,
    end: u64,
    messages: u64,
    compression: BTreeSet<String>,
    /// topic → (type, encoding, count)
    topics: BTreeMap<String, (String, String, u64)>,
    damage: Vec<String>,
    /// From a scan: (chunks read, of them without a CRC).
    chunks: Option<(usize, usize)>,
}

fn from_summary(bytes: &[u8]) -> Option<Overview> {
    let summary = mcap::Summary::read(bytes).ok()??;
    let stats = summary.stats.clone()?;
    let mut topics = BTreeMap::new();
    for channel in summary.channels.values() {
        let count = stats.channel_message_counts.get(&channel.id).copied().unwrap_or(0);
        let type_name = channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
        let entry = topics.entry(channel.topic.clone()).or_insert((type_name, channel.message_encoding.clone(), 0));
        entry.2 += count;
    }
    Some(Overview {
        size: bytes.len() as u64,
        start: stats.message_start_time,
        end: stats.message_end_time,
        messages: stats.message_count,
        compression: summary.chunk_indexes.iter().map(|c| c.compression.clone()).collect(),
        topics,
        damage: Vec::new(),
        chunks: None,
    })
}

fn from_scan(contents: &BagContents) -> Overview {
    let mut topics = BTreeMap::new();
    for channel in contents.channels.values() {
        topics.entry(channel.topic.clone()).or_insert((channel.schema_name.clone(), channel.message_encoding.clone(), 0));
    }
    for m in &contents.messages {
        if let Some(entry) = topics.get_mut(contents.topic(m)) {
            entry.2 += 1;
        }
    }
    let mut damage: Vec<String> = contents.damage.iter().map(|d| d.to_string()).collect();
    if !contents.complete && contents.damage.is_empty() {
        damage.push("the file ends without its data-end record and summary (recording did not finish)".into());
    }
    Overview {
        size: contents.size,
        start: contents.messages.iter().map(|m| m.log_time).min().unwrap_or(0),
        end: contents.messages.iter().map(|m| m.log_time).max().unwrap_or(0),
        messages: contents.messages.len() as u64,
        compression: contents.compression.clone(),
        topics,
        damage,
        chunks: Some((contents.chunks, contents.chunks_without_crc)),
    }
}

/// `check`: read every chunk (decompressed, its CRC verified) and every
/// record, even when the file has a summary; otherwise the summary is trusted.
pub fn describe(path: &std::path::Path, check: bool) -> Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let summary = if check { None } else { from_summary(&bytes) };
    let checked = summary.is_none();
    let overview = match summary {
        Some(o) => o,
        None => from_scan(&BagContents::parse(&bytes, &path.display().to_string())?),
    };
    let duration = overview.end.saturating_sub(overview.start) as f64 * 1e-9;
    let compression: Vec<&str> = overview.compression.iter().map(|c| if c.is_empty() { "none" } else { c.as_str() }).collect();
    let mut out = String::new();
    writeln!(out, "Files:             {}", path.display())?;
    writeln!(out, "Bag size:          {:.1} KiB", overview.size as f64 / 1024.0)?;
    writeln!(out, "Storage id:        mcap")?;
    writeln!(out, "Duration:          {duration:.3}s")?;
    writeln!(out, "Start:             {:.9} (ns since epoch / 1e9)", overview.start as f64 * 1e-9)?;
    writeln!(out, "End:               {:.9}", overview.end as f64 * 1e-9)?;
    writeln!(out, "Messages:          {}", overview.messages)?;
    writeln!(out, "Compression:       {}", if compression.is_empty() { "none".to_string() } else { compression.join(", ") })?;
    if checked {
        let (chunks, without_crc) = overview.chunks.unwrap_or_default();
        let damage = if overview.damage.is_empty() { "no damage".to_string() } else { format!("{} damaged", overview.damage.len()) };
        writeln!(out, "Checked:           every chunk ({chunks}) and record read, chunk CRCs verified: {damage}")?;
        if without_crc > 0 {
            writeln!(out, "Unverifiable:      {without_crc} of {chunks} chunks carry no CRC (their writer recorded none): damage inside their messages cannot be seen")?;
        }
    } else {
        writeln!(out, "Checked:           no (figures from the summary; --check reads every chunk and verifies its CRC)")?;
    }
    for d in &overview.damage {
        writeln!(out, "Damaged:           {d} (the counts are what can be recovered; `acro bag recover` writes them to a new file)")?;
    }
    writeln!(out, "Topic information:")?;
    for (topic, (type_name, encoding, count)) in &overview.topics {
        let rate = if duration > 0.0 { *count as f64 / duration } else { 0.0 };
        writeln!(out, "  Topic: {topic} | Type: {type_name} | Count: {count} | Rate: {rate:.1} Hz | Serialization Format: {encoding}")?;
    }
    Ok(out)
}

/// `acro bag recover`: what can be read from a damaged file, into a new, complete one.
pub fn recover(input: &std::path::Path, output: &std::path::Path) -> Result<String> {
    let contents = BagContents::read(input)?;
    let mut writer = crate::writer::BagWriter::new(output, Default::default(), 1 << 20)?;
    let mut index = BTreeMap::new();
    for (id, c) in &contents.channels {
        let spec = crate::writer::ChannelSpec {
            topic: c.topic.clone(),
            schema_name: c.schema_name.clone(),
            schema_encoding: c.schema_encoding.clone(),
            schema_data: c.schema_data.clone(),
            message_encoding: c.message_encoding.clone(),
            metadata: c.metadata.clone(),
        };
        index.insert(*id, writer.add_channel(spec));
    }
    for m in &contents.messages {
        writer.write(index[&m.channel], m.sequence, m.log_time, m.publish_time, &m.data)?;
    }
    writer.finish()?;
    let mut out = format!("recovered {} messages on {} channels into {}\n", contents.messages.len(), contents.channels.len(), output.display());
    for d in &contents.damage {
        writeln!(out, "damage {d}")?;
    }
    Ok(out)
}
