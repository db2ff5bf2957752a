//! Reading a bag that may be damaged: every message up to the damage (and
//! every intact chunk after it, when the damage leaves the record framing
//! readable), and where the damage is.
//!
//! The `mcap` crate parses each record and chunk (decompression, CRCs); we
//! walk the top-level framing (1-byte opcode, 8-byte length) ourselves only
//! because the crate's readers stop at the first error without saying at
//! which byte it is, and a user with a crashed recording wants to know that.

use std::collections::BTreeMap;
use std::path::Path;

/// The MCAP magic that opens and closes a file.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
const OP_FOOTER: u8 = 0x02;
const OP_DATA_END: u8 = 0x0F;

#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema_data: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct BagMessage {
    pub channel: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

/// Where a file stops being readable, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Damage {
    pub offset: u64,
    pub what: String,
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "at byte {}: {}", self.offset, self.what)
    }
}

/// What a file holds, in file order.
#[derive(Debug, Clone, Default)]
pub struct BagContents {
    pub size: u64,
    pub channels: BTreeMap<u16, ChannelInfo>,
    pub messages: Vec<BagMessage>,
    /// Compression of the chunks read ("" for none).
    pub compression: std::collections::BTreeSet<String>,
    /// Damage found; messages before it (and intact chunks after it) are kept.
    pub damage: Vec<Damage>,
    /// The data section ended properly (a DataEnd record was read).
    pub complete: bool,
    /// Chunks read, and those of them that carry no CRC (0: the writer did
    /// not compute one, as rosbags' does not), which no check can verify.
    pub chunks: usize,
    pub chunks_without_crc: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("cannot read {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path} is empty (0 bytes): not an MCAP file")]
    Empty { path: String },
    #[error("{path} is not an MCAP file: it does not start with the MCAP magic (first bytes {found:02x?})")]
    NotMcap { path: String, found: Vec<u8> },
    #[error("{path} holds no readable message: damaged {damage}")]
    NothingReadable { path: String, damage: Damage },
}

/// Schemas and channels seen so far, to resolve channels as they arrive.
#[derive(Default)]
struct Catalogue {
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
}

impl BagContents {
    pub fn read(path: &Path) -> Result<BagContents, BagError> {
        let bytes = std::fs::read(path).map_err(|source| BagError::Io { path: path.display().to_string(), source })?;
        BagContents::parse(&bytes, &path.display().to_string())
    }

    pub fn parse(bytes: &[u8], name: &str) -> Result<BagContents, BagError> {
        if bytes.is_empty() {
            return Err(BagError::Empty { path: name.into() });
        }
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(BagError::NotMcap { path: name.into(), found: bytes[..bytes.len().min(8)].to_vec() });
        }
        let mut contents = BagContents { size: bytes.len() as u64, ..Default::default() };
        let mut catalogue = Catalogue::default();
        let mut offset = MAGIC.len();
        while offset < bytes.len() {
            let rest = &bytes[offset..];
            if rest.len() < 9 {
                contents.damage.push(Damage { offset: offset as u64, what: format!("file ends {} bytes into a record header (truncated)", rest.len()) });
                break;
            }
            let op = rest[0];
            let len = u64::from_le_bytes(rest[1..9].try_into().expect("8 bytes"));
            if len == u64::MAX && op == 0x06 {
                // The writer puts the length in after the chunk's data.
                contents.damage.push(Damage { offset: offset as u64, what: "the last chunk is unfinished (truncated: the recording did not finish)".into() });
                break;
            }
            if len > (rest.len() - 9) as u64 {
                contents.damage.push(Damage { offset: offset as u64, what: format!("record {} claims {len} bytes but only {} remain (truncated)", op_name(op), rest.len() - 9) });
                break;
            }
            let body = &rest[9..9 + len as usize];
            let record_offset = offset as u64;
            offset += 9 + len as usize;
            match op {
                OP_DATA_END => {
                    contents.complete = true;
                    break;
                }
                OP_FOOTER => break,
                _ => {}
            }
            match parse_record(op, body) {
                Ok(record) => {
                    if let Err(what) = contents.take(record, &mut catalogue) {
                        contents.damage.push(Damage { offset: record_offset, what: format!("{} record: {what}", op_name(op)) });
                    }
                }
                Err(e) => contents.damage.push(Damage { offset: record_offset, what: format!("{} record does not parse: {e}", op_name(op)) }),
            }
        }
        if contents.messages.is_empty() && !contents.damage.is_empty() {
            return Err(BagError::NothingReadable { path: name.into(), damage: contents.damage[0].clone() });
        }
        Ok(contents)
    }

    /// Keeps one top-level record; a chunk counts only when all of it reads
    /// and its CRC matches.
    fn take(&mut self, record: mcap::records::Record<'_>, catalogue: &mut Catalogue) -> Result<(), String> {
        use mcap::records::Record;
        match record {
            Record::Chunk { header, data } => {
                let compression = header.compression.clone();
                // The decompressor allocates what the header claims: refuse
                // sizes no real chunk has (zstd and lz4 stay far below 1000:1).
                if header.compressed_size > data.len() as u64 || header.uncompressed_size > header.compressed_size.saturating_mul(1000).saturating_add(1 << 20) {
                    return Err(format!("chunk header is corrupted (compressed {} bytes of {} present, uncompressed {} bytes)", header.compressed_size, data.len(), header.uncompressed_size));
                }
                // Decompress and check the CRC before reading any record: a
                // record length inside a damaged chunk would otherwise be
                // believed (and allocated) by the crate's chunk reader.
                let uncompressed = decompress(&compression, &data, header.uncompressed_size as usize)?;
                self.chunks += 1;
                if header.uncompressed_crc == 0 {
                    self.chunks_without_crc += 1;
                }
                if header.uncompressed_crc != 0 && crc32fast::hash(&uncompressed) != header.uncompressed_crc {
                    return Err(format!("chunk ({}) is corrupted: its CRC does not match", if compression.is_empty() { "uncompressed" } else { &compression }));
                }
                // Record by record through `parse_record` (its attachment guard),
                // not mcap's LinearReader, which parses without it.
                let mut records = Vec::new();
                let mut at = 0;
                while at < uncompressed.len() {
                    let rest = &uncompressed[at..];
                    let len = rest.get(1..9).map(|l| u64::from_le_bytes(l.try_into().expect("8 bytes"))).ok_or("chunk is corrupted: it ends inside a record header")?;
                    if len > (rest.len() - 9) as u64 {
                        return Err(format!("chunk is corrupted: a record claims {len} bytes but only {} remain", rest.len() - 9));
                    }
                    let record = parse_record(rest[0], &rest[9..9 + len as usize]).map_err(|e| format!("chunk is corrupted: {e}"))?;
                    records.push(record.into_owned());
                    at += 9 + len as usize;
                }
                self.compression.insert(compression);
                for r in records {
                    self.take_inner(r, catalogue)?;
                }
                Ok(())
            }
            other => self.take_inner(other, catalogue),
        }
    }

    fn take_inner(&mut self, record: mcap::records::Record<'_>, catalogue: &mut Catalogue) -> Result<(), String> {
        use mcap::records::Record;
        match record {
            Record::Schema { header, data } => {
                catalogue.schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                let (schema_name, schema_encoding, schema_data) = catalogue.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                if c.schema_id != 0 && schema_name.is_empty() {
                    return Err(format!("channel {} names schema {}, which came before it in no record", c.topic, c.schema_id));
                }
                self.channels.insert(c.id, ChannelInfo { id: c.id, topic: c.topic, message_encoding: c.message_encoding, metadata: c.metadata, schema_name, schema_encoding, schema_data });
            }
            Record::Message { header, data } => {
                if !self.channels.contains_key(&header.channel_id) {
                    return Err(format!("message on unknown channel {}", header.channel_id));
                }
                self.messages.push(BagMessage { channel: header.channel_id, sequence: header.sequence, log_time: header.log_time, publish_time: header.publish_time, data: data.into_owned() });
            }
            _ => {}
        }
        Ok(())
    }

    pub fn topic(&self, message: &BagMessage) -> &str {
        self.channels.get(&message.channel).map(|c| c.topic.as_str()).unwrap_or("")
    }
}

/// `mcap::parse_record`, after checking that every length the record
/// claims fits in its body. mcap 0.24-0.26 (binrw underneath) allocates a
/// string's or a vector's claimed length before reading it, up to 4 GiB
/// from a u32, and slices an attachment shorter than its own fields out of
/// bounds (a panic). Both were found by the `mcap_bag` fuzz target; the
/// inputs are kept in fuzz/corpus/mcap_bag/ as crash_*. Written here
/// because the crate has no bounded reading mode.
fn parse_record(op: u8, body: &[u8]) -> Result<mcap::records::Record<'_>, String> {
    lengths_fit(op, body).map_err(|what| format!("{what} (record of {} bytes)", body.len()))?;
    mcap::parse_record(op, body).map_err(|e| e.to_string())
}

/// A record's fields in order, as far as lengths go (the MCAP spec's layouts).
#[derive(Clone, Copy)]
enum Field {
    /// Fixed-size fields, this many bytes.
    Fixed(usize),
    /// A u32 length, then that many bytes of text.
    Str,
    /// A u32 byte length, then string → string pairs.
    StrMap,
    /// A u32 byte length, then entries of this many bytes (mcap reads a
    /// map whose length is not a whole number of entries past its end,
    /// misreading every field after it).
    Bytes32(usize),
    /// A u64 byte length, then the bytes.
    Bytes64,
}

fn layout(op: u8) -> &'static [Field] {
    use Field::*;
    match op {
        0x01 => &[Str, Str],
        0x03 => &[Fixed(2), Str, Str, Bytes32(1)],
        0x04 => &[Fixed(4), Str, Str, StrMap],
        0x06 => &[Fixed(28), Str, Bytes64],
        0x07 => &[Fixed(2), Bytes32(16)],
        0x08 => &[Fixed(32), Bytes32(10), Fixed(8), Str, Fixed(16)],
        0x09 => &[Fixed(16), Str, Str, Bytes64, Fixed(4)],
        0x0A => &[Fixed(40), Str, Str],
        0x0B => &[Fixed(42), Bytes32(10)],
        0x0C => &[Str, StrMap],
        0x0D => &[Fixed(16), Str],
        _ => &[],
    }
}

fn lengths_fit(op: u8, body: &[u8]) -> Result<(), String> {
    let mut at = 0usize;
    for field in layout(op) {
        let need = |at: usize, n: usize| if body.len().saturating_sub(at) >= n { Ok(()) } else { Err(format!("{} ends inside a field at byte {at}", op_name(op))) };
        let u32_at = |at: usize| u32::from_le_bytes(body[at..at + 4].try_into().expect("4 bytes")) as usize;
        match field {
            Field::Fixed(n) => {
                need(at, *n)?;
                at += n;
            }
            Field::Str | Field::Bytes32(_) | Field::StrMap => {
                need(at, 4)?;
                let len = u32_at(at);
                need(at + 4, len).map_err(|_| format!("{} claims a field of {len} bytes at byte {at}, past its end", op_name(op)))?;
                if let Field::Bytes32(entry) = field
                    && len % entry != 0
                {
                    return Err(format!("{} has a list of {len} bytes at byte {at}, not a whole number of {entry}-byte entries", op_name(op)));
                }
                if matches!(field, Field::StrMap) {
                    // Each key and value is a string inside the map's bytes.
                    let (mut k, end, mut strings) = (at + 4, at + 4 + len, 0);
                    while k < end {
                        if end - k < 4 || u32_at(k) > end - k - 4 {
                            return Err(format!("{} has a map entry longer than its map at byte {k}", op_name(op)));
                        }
                        k += 4 + u32_at(k);
                        strings += 1;
                    }
                    if strings % 2 != 0 {
                        return Err(format!("{} has a map with a key and no value at byte {at}", op_name(op)));
                    }
                }
                at += 4 + len;
            }
            Field::Bytes64 => {
                need(at, 8)?;
                let len = u64::from_le_bytes(body[at..at + 8].try_into().expect("8 bytes"));
                if len > (body.len() - at - 8) as u64 {
                    return Err(format!("{} claims {len} bytes of data at byte {at}, past its end", op_name(op)));
                }
                at += 8 + len as usize;
            }
        }
    }
    Ok(())
}

fn decompress(compression: &str, data: &[u8], size: usize) -> Result<Vec<u8>, String> {
    let out = match compression {
        "" => data.to_vec(),
        "zstd" => zstd::bulk::decompress(data, size).map_err(|e| format!("zstd chunk is corrupted: {e}"))?,
        "lz4" => {
            let mut out = Vec::with_capacity(size);
            let mut decoder = lz4::Decoder::new(data).map_err(|e| format!("lz4 chunk is corrupted: {e}"))?;
            std::io::Read::read_to_end(&mut std::io::Read::take(&mut decoder, size as u64 + 1), &mut out).map_err(|e| format!("lz4 chunk is corrupted: {e}"))?;
            out
        }
        other => return Err(format!("chunk compression '{other}' is not zstd, lz4 or none")),
    };
    if out.len() != size {
        return Err(format!("chunk decompresses to {} bytes, its header says {size}", out.len()));
    }
    Ok(out)
}

fn op_name(op: u8) -> String {
    let name = match op {
        0x01 => "Header",
        0x02 => "Footer",
        0x03 => "Schema",
        0x04 => "Channel",
        0x05 => "Message",
        0x06 => "Chunk",
        0x07 => "MessageIndex",
        0x08 => "ChunkIndex",
        0x09 => "Attachment",
        0x0A => "AttachmentIndex",
        0x0B => "Statistics",
        0x0C => "Metadata",
        0x0D => "MetadataIndex",
        0x0E => "SummaryOffset",
        0x0F => "DataEnd",
        _ => return format!("with opcode {op:#04x}"),
    };
    name.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bag with `chunks` zstd chunks of 50 messages each on one channel.
    fn bag(chunks: usize) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        let mut writer = mcap::WriteOptions::new().profile("ros2").compression(Some(mcap::Compression::Zstd)).create(&mut out).unwrap();
        let schema = writer.add_schema("std_msgs/msg/String", "ros2msg", b"string data").unwrap();
        let channel = writer.add_channel(schema, "/chatter", "cdr", &BTreeMap::new()).unwrap();
        let mut sequence = 0;
        for _ in 0..chunks {
            for _ in 0..50 {
                sequence += 1;
                let header = mcap::records::MessageHeader { channel_id: channel, sequence, log_time: sequence as u64 * 1000, publish_time: 0 };
                writer.write_to_known_channel(&header, format!("message {sequence} with some text to compress").as_bytes()).unwrap();
            }
            writer.flush().unwrap();
        }
        writer.finish().unwrap();
        drop(writer);
        out.into_inner()
    }

    /// Offsets of the top-level chunk records.
    fn chunk_offsets(bytes: &[u8]) -> Vec<usize> {
        let mut offsets = Vec::new();
        let mut at = 8;
        while at + 9 <= bytes.len() {
            let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
            if bytes[at] == 0x06 {
                offsets.push(at);
            }
            at += 9 + len;
        }
        offsets
    }

    #[test]
    fn an_intact_bag_reads_completely() {
        let contents = BagContents::parse(&bag(3), "intact").unwrap();
        assert!(contents.complete);
        assert!(contents.damage.is_empty());
        assert_eq!(contents.messages.len(), 150);
        assert_eq!(contents.compression, ["zstd".to_string()].into());
    }

    #[test]
    fn empty_and_foreign_files_are_refused_with_the_reason() {
        let e = BagContents::parse(&[], "x.mcap").unwrap_err().to_string();
        assert!(e.contains("empty (0 bytes)"), "{e}");
        let e = BagContents::parse(b"PK\x03\x04 a zip file", "x.mcap").unwrap_err().to_string();
        assert!(e.contains("does not start with the MCAP magic"), "{e}");
    }

    #[test]
    fn a_truncated_bag_keeps_every_finished_chunk_and_says_where_it_ends() {
        let bytes = bag(3);
        let offsets = chunk_offsets(&bytes);
        // Cut in the middle of the third chunk: two chunks survive.
        let cut = offsets[2] + 40;
        let contents = BagContents::parse(&bytes[..cut], "cut").unwrap();
        assert_eq!(contents.messages.len(), 100);
        assert!(!contents.complete);
        assert_eq!(contents.damage.len(), 1);
        assert_eq!(contents.damage[0].offset, offsets[2] as u64);
        assert!(contents.damage[0].what.contains("truncated"), "{}", contents.damage[0]);
        // Every cut anywhere: no panic, messages only from whole chunks.
        for cut in 0..bytes.len() {
            match BagContents::parse(&bytes[..cut], "cut") {
                Ok(c) => assert_eq!(c.messages.len() % 50, 0),
                Err(e) => assert!(!e.to_string().is_empty()),
            }
        }
    }

    #[test]
    fn a_corrupted_chunk_is_reported_and_the_chunks_after_it_are_kept() {
        let mut bytes = bag(3);
        let offsets = chunk_offsets(&bytes);
        // Flip bytes inside the compressed data of the second chunk.
        let inside = offsets[1] + 80;
        for b in &mut bytes[inside..inside + 8] {
            *b ^= 0xA5;
        }
        let contents = BagContents::parse(&bytes, "corrupt").unwrap();
        assert_eq!(contents.messages.len(), 100, "chunks 1 and 3 survive");
        assert_eq!(contents.damage.len(), 1);
        assert_eq!(contents.damage[0].offset, offsets[1] as u64);
        assert!(contents.damage[0].what.contains("corrupted"), "{}", contents.damage[0]);
        // Random corruption anywhere: never a panic.
        let clean = bag(2);
        let mut state = 0x2545F4914F6CDD1Du64;
        for _ in 0..2000 {
            let mut bytes = clean.clone();
            for _ in 0..4 {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let at = (state % bytes.len() as u64) as usize;
                bytes[at] = (state >> 32) as u8;
            }
            let _ = BagContents::parse(&bytes, "random");
        }
    }
}
