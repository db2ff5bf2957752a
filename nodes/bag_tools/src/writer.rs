//! An MCAP writer in rosbag2's layout that can split a recording into
//! several files (by size or duration), each one complete on its own: every
//! file gets the schemas and channels it uses, its own summary and index.

use anyhow::{Context, Result};
use std::collections::BTreeMap;
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// A channel as the recorder registers it, to be declared in each file.
#[derive(Debug, Clone)]
pub struct ChannelSpec {
    pub topic: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema_data: Vec<u8>,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

#[derive(Debug, Clone, Copy, Default)]
pub struct SplitPolicy {
    /// Start a new file before this one grows past it (bytes) (0: never).
    pub max_bytes: u64,
    /// Start a new file after this much log time (ns) (0: never).
    pub max_duration_ns: u64,
}

/// A file position counter: the size checks read it without a syscall.
struct Counting<W> {
    inner: W,
    position: u64,
    length: Arc<AtomicU64>,
}

impl<W: Write> Write for Counting<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.position += n as u64;
        self.length.fetch_max(self.position, Ordering::Relaxed);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl<W: Seek> Seek for Counting<W> {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        self.position = self.inner.seek(to)?;
        Ok(self.position)
    }
}

type FileWriter = mcap::Writer<Counting<std::io::BufWriter<std::fs::File>>>;

struct OpenFile {
    path: PathBuf,
    writer: FileWriter,
    length: Arc<AtomicU64>,
    /// Our channel index → this file's channel id.
    channel_ids: BTreeMap<usize, u16>,
    schema_ids: BTreeMap<String, u16>,
    first_log_time: Option<u64>,
    messages: u64,
    /// Message bytes written since our last flush (the writer ends a chunk
    /// by itself each `chunk_size` of them).
    unflushed: u64,
}

pub struct BagWriter {
    base: PathBuf,
    split: SplitPolicy,
    chunk_size: u64,
    channels: Vec<ChannelSpec>,
    file: Option<OpenFile>,
    pub finished: Vec<(PathBuf, u64)>,
    index: usize,
}

impl BagWriter {
    /// `base` is the file name; with splitting on, files are named
    /// `<stem>_0.mcap`, `<stem>_1.mcap`, ... as rosbag2 numbers its files.
    pub fn new(base: &Path, split: SplitPolicy, chunk_size: u64) -> Result<BagWriter> {
        if let Some(dir) = base.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        }
        let mut writer = BagWriter { base: base.to_path_buf(), split, chunk_size, channels: Vec::new(), file: None, finished: Vec::new(), index: 0 };
        writer.open()?;
        Ok(writer)
    }

    fn splitting(&self) -> bool {
        self.split.max_bytes > 0 || self.split.max_duration_ns > 0
    }

    fn next_path(&self) -> PathBuf {
        if !self.splitting() {
            return self.base.clone();
        }
        let stem = self.base.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "bag".into());
        self.base.with_file_name(format!("{stem}_{}.mcap", self.index))
    }

    pub fn current_path(&self) -> Option<&Path> {
        self.file.as_ref().map(|f| f.path.as_path())
    }

    fn open(&mut self) -> Result<()> {
        let path = self.next_path();
        self.index += 1;
        let file = std::fs::File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        let length = Arc::new(AtomicU64::new(0));
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("acrobotics ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(self.chunk_size))
            .create(Counting { inner: std::io::BufWriter::new(file), position: 0, length: length.clone() })
            .with_context(|| format!("cannot start {}", path.display()))?;
        self.file = Some(OpenFile { path, writer, length, channel_ids: BTreeMap::new(), schema_ids: BTreeMap::new(), first_log_time: None, messages: 0, unflushed: 0 });
        Ok(())
    }

    /// Registers a channel; returns its index for `write`.
    pub fn add_channel(&mut self, spec: ChannelSpec) -> usize {
        self.channels.push(spec);
        self.channels.len() - 1
    }

    fn channel_id(file: &mut OpenFile, index: usize, spec: &ChannelSpec) -> Result<u16> {
        if let Some(id) = file.channel_ids.get(&index) {
            return Ok(*id);
        }
        let schema = match file.schema_ids.get(&spec.schema_name) {
            Some(id) => *id,
            None => {
                let id = file.writer.add_schema(&spec.schema_name, &spec.schema_encoding, &spec.schema_data)?;
                file.schema_ids.insert(spec.schema_name.clone(), id);
                id
            }
        };
        let id = file.writer.add_channel(schema, &spec.topic, &spec.message_encoding, &spec.metadata)?;
        file.channel_ids.insert(index, id);
        Ok(id)
    }

    pub fn write(&mut self, channel: usize, sequence: u32, log_time: u64, publish_time: u64, data: &[u8]) -> Result<()> {
        if self.split_due(log_time, data.len() as u64) {
            self.close_file()?;
            self.open()?;
        }
        let file = self.file.as_mut().expect("a file is open between calls");
        let id = BagWriter::channel_id(file, channel, &self.channels[channel])?;
        file.writer.write_to_known_channel(&mcap::records::MessageHeader { channel_id: id, sequence, log_time, publish_time }, data)?;
        file.first_log_time.get_or_insert(log_time);
        file.messages += 1;
        file.unflushed += data.len() as u64 + 31;
        Ok(())
    }

    fn split_due(&self, log_time: u64, incoming: u64) -> bool {
        let Some(file) = &self.file else { return false };
        if file.messages == 0 {
            return false;
        }
        let by_duration = self.split.max_duration_ns > 0 && file.first_log_time.is_some_and(|t| log_time.saturating_sub(t) >= self.split.max_duration_ns);
        // The chunk being filled is not on disk yet: count it at its
        // uncompressed size, so that a file stays under the limit.
        let written = file.writer_length() + file.unflushed % self.chunk_size.max(1) + incoming;
        let by_size = self.split.max_bytes > 0 && written >= self.split.max_bytes;
        by_duration || by_size
    }

    /// Ends the current chunk and puts it on disk: after a crash (kill -9)
    /// everything up to here can be recovered.
    pub fn flush(&mut self) -> Result<()> {
        if let Some(file) = &mut self.file {
            file.writer.flush()?;
            file.unflushed = 0;
        }
        Ok(())
    }

    fn close_file(&mut self) -> Result<()> {
        if let Some(mut file) = self.file.take() {
            file.writer.finish().with_context(|| format!("cannot finish {}", file.path.display()))?;
            let mut inner = file.writer.into_inner();
            inner.flush()?;
            self.finished.push((file.path, file.messages));
        }
        Ok(())
    }

    /// Finishes the last file (summary, index, footer); returns every file written.
    pub fn finish(mut self) -> Result<Vec<(PathBuf, u64)>> {
        self.close_file()?;
        Ok(self.finished)
    }
}

impl OpenFile {
    fn writer_length(&self) -> u64 {
        self.length.load(Ordering::Relaxed)
    }
}
