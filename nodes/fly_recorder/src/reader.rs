//! Reading bags: metadata, topics, and every message in log-time order with a topic filter.
//!
//! Files with a summary are read through their indexes (log-time order inside the file); with
//! [`OpenOptions::allow_unindexed`] a file without footer (killed recorder, full disk) is
//! streamed up to its last complete record, and what was lost is reported.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::read::Options as McapOptions;
use mcap::records::Record;
use mcap::sans_io::indexed_reader::{
    IndexedReadEvent, IndexedReader, IndexedReaderOptions, ReadOrder,
};

use crate::error::{BagError, BagResult};
use crate::metadata::{bag_files, BagMetadata, Compression};
use crate::sqlite::{SqliteCursor, SqliteFile};
use crate::writer::{MESSAGE_ENCODING, PROFILE, ROSBAG2_RECORD, SCHEMA_ENCODING};

/// One message of a bag.
#[derive(Debug, Clone, PartialEq)]
pub struct BagMessage {
    /// Topic name.
    pub topic: Arc<str>,
    /// ROS 2 type name.
    pub type_name: Arc<str>,
    /// Receive time, ns since the epoch.
    pub log_time_ns: u64,
    /// Send time, ns since the epoch.
    pub publish_time_ns: u64,
    /// Per-topic sequence number.
    pub sequence: u32,
    /// CDR bytes including the encapsulation header.
    pub data: Vec<u8>,
}

/// A topic as the bag's MCAP channel (and metadata.yaml) describe it.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    pub name: String,
    pub type_name: String,
    /// Full `ros2msg` definition from the schema.
    pub definition: String,
    pub type_hash: String,
    pub offered_qos_profiles: String,
    pub serialization_format: String,
    /// Messages on this topic (from the file summaries, or counted while streaming).
    pub message_count: u64,
}

/// How strictly to open a bag.
#[derive(Debug, Clone, Copy, Default)]
pub struct OpenOptions {
    /// Read files without summary by streaming their complete chunks (else: an error).
    pub allow_unindexed: bool,
}

/// What could not be read of a damaged file.
#[derive(Debug, Clone, PartialEq)]
pub struct Damage {
    pub path: PathBuf,
    pub reason: String,
    /// Messages read before the damage.
    pub messages_read: u64,
    /// Bytes of the file held in complete records.
    pub bytes_readable: u64,
    pub file_bytes: u64,
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {}; {} message(s) readable in {} of {} bytes",
            self.path.display(),
            self.reason,
            self.messages_read,
            self.bytes_readable,
            self.file_bytes
        )
    }
}

/// One storage file of a bag: MCAP, or rosbag2's sqlite3 (`.db3`).
enum BagFile {
    Mcap(McapFile),
    Sqlite(SqliteFile),
}

struct McapFile {
    path: PathBuf,
    bytes: Vec<u8>,
    summary: Option<mcap::Summary>,
    /// Streamed messages of an unindexed file (already in log-time order).
    streamed: Option<Vec<BagMessage>>,
}

impl BagFile {
    fn path(&self) -> &Path {
        match self {
            BagFile::Mcap(f) => &f.path,
            BagFile::Sqlite(f) => &f.path,
        }
    }
    fn len(&self) -> u64 {
        match self {
            BagFile::Mcap(f) => f.bytes.len() as u64,
            BagFile::Sqlite(f) => f.file_bytes,
        }
    }
}

/// Whether `path` names a sqlite3 file (`.db3`, or SQLite's magic).
fn is_sqlite(path: &Path) -> bool {
    if path.extension().is_some_and(|x| x == "db3") {
        return true;
    }
    let mut head = [0u8; 16];
    std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head))
        .is_ok_and(|()| &head == crate::sqlite::MAGIC)
}

/// An open bag.
pub struct BagReader {
    dir: PathBuf,
    metadata: Option<BagMetadata>,
    files: Vec<BagFile>,
    topics: Vec<TopicInfo>,
    damage: Vec<Damage>,
    custom: BTreeMap<String, String>,
    /// rosbag2's compression of the bag (metadata.yaml's `compression_mode`).
    compression: Compression,
}

/// Which messages to yield.
#[derive(Debug, Clone, Default)]
pub struct MessageFilter {
    /// Only these topics (empty: all).
    pub topics: Vec<String>,
    /// Only messages with log time >= this, ns.
    pub start_ns: Option<u64>,
    /// Only messages with log time < this, ns.
    pub end_ns: Option<u64>,
}

impl MessageFilter {
    /// All messages of the given topics.
    pub fn topics<S: Into<String>>(topics: impl IntoIterator<Item = S>) -> Self {
        MessageFilter {
            topics: topics.into_iter().map(Into::into).collect(),
            ..Default::default()
        }
    }
    pub(crate) fn accepts(&self, topic: &str, log_time: u64) -> bool {
        (self.topics.is_empty() || self.topics.iter().any(|t| t == topic))
            && self.start_ns.is_none_or(|s| log_time >= s)
            && self.end_ns.is_none_or(|e| log_time < e)
    }
}

/// Length of the prefix of an MCAP file made of complete top-level records (magic included).
pub fn complete_prefix_len(buf: &[u8]) -> u64 {
    if buf.len() < 8 || &buf[..8] != mcap::MAGIC {
        return 0;
    }
    let mut pos = 8usize;
    loop {
        if buf.len() - pos < 9 {
            return pos as u64;
        }
        let mut len_bytes = [0u8; 8];
        len_bytes.copy_from_slice(&buf[pos + 1..pos + 9]);
        let len = u64::from_le_bytes(len_bytes);
        let end = (pos as u64 + 9).saturating_add(len);
        if end > buf.len() as u64 {
            return pos as u64;
        }
        pos = end as usize;
        // The footer magic after the footer record.
        if buf.len() - pos == 8 && &buf[pos..] == mcap::MAGIC {
            return buf.len() as u64;
        }
    }
}

fn foreign(path: &Path, field: &'static str, value: &str, expected: &'static str) -> BagError {
    BagError::Foreign {
        path: path.to_owned(),
        field,
        value: value.to_owned(),
        expected,
    }
}

/// Checks the header profile, and the schemas' and channels' encodings, of one file.
fn check_ros2(path: &Path, bytes: &[u8]) -> BagResult<()> {
    if bytes.len() < 8 || &bytes[..8] != mcap::MAGIC {
        return Err(foreign(path, "magic", "(not MCAP)", "MCAP magic bytes"));
    }
    let mut records =
        mcap::read::LinearReader::new_with_options(bytes, McapOptions::IgnoreEndMagic.into())
            .map_err(|e| damaged(path, e.to_string(), 0, bytes))?;
    match records.next() {
        Some(Ok(Record::Header(h))) => {
            if h.profile != PROFILE {
                return Err(foreign(path, "header profile", &h.profile, "ros2"));
            }
        }
        Some(Ok(_)) | None => {
            return Err(damaged(path, "no header record".into(), 0, bytes));
        }
        Some(Err(e)) => return Err(damaged(path, e.to_string(), 0, bytes)),
    }
    Ok(())
}

fn check_channel(path: &Path, ch: &mcap::Channel<'_>) -> BagResult<()> {
    if ch.message_encoding != MESSAGE_ENCODING {
        return Err(foreign(
            path,
            "message encoding",
            &format!("{} (topic {})", ch.message_encoding, ch.topic),
            "cdr",
        ));
    }
    match &ch.schema {
        Some(s) if s.encoding == SCHEMA_ENCODING => Ok(()),
        Some(s) => Err(foreign(
            path,
            "schema encoding",
            &format!("{} (type {})", s.encoding, s.name),
            "ros2msg",
        )),
        None => Err(foreign(
            path,
            "schema",
            &format!("none (topic {})", ch.topic),
            "a ros2msg schema",
        )),
    }
}

fn damaged(path: &Path, reason: String, messages_read: u64, bytes: &[u8]) -> BagError {
    BagError::Damaged {
        path: path.to_owned(),
        reason,
        messages_read,
        bytes_read: complete_prefix_len(bytes),
        file_bytes: bytes.len() as u64,
    }
}

fn topic_info_of(ch: &mcap::Channel<'_>, count: u64) -> TopicInfo {
    let schema = ch.schema.as_ref();
    TopicInfo {
        name: ch.topic.clone(),
        type_name: schema.map(|s| s.name.clone()).unwrap_or_default(),
        definition: schema
            .map(|s| String::from_utf8_lossy(&s.data).into_owned())
            .unwrap_or_default(),
        type_hash: ch
            .metadata
            .get("topic_type_hash")
            .cloned()
            .unwrap_or_default(),
        offered_qos_profiles: ch
            .metadata
            .get("offered_qos_profiles")
            .cloned()
            .unwrap_or_default(),
        serialization_format: ch.message_encoding.clone(),
        message_count: count,
    }
}

impl BagReader {
    /// Opens a complete bag strictly (metadata.yaml and every file's summary required).
    pub fn open(dir: impl AsRef<Path>) -> BagResult<Self> {
        Self::open_with(dir, OpenOptions::default())
    }

    /// Opens a bag whose files may lack their summary (a killed recording): their complete
    /// chunks are streamed and the damage listed in [`BagReader::damage`].
    pub fn open_salvage(dir: impl AsRef<Path>) -> BagResult<Self> {
        Self::open_with(
            dir,
            OpenOptions {
                allow_unindexed: true,
            },
        )
    }

    /// Opens a bag with the given leniency: a bag directory, a directory of `.mcap` files
    /// without metadata.yaml, or one bare `.mcap` file (as rosbag2's MCAP plugin opens them).
    pub fn open_with(dir: impl AsRef<Path>, opts: OpenOptions) -> BagResult<Self> {
        let dir = dir.as_ref().to_path_buf();
        if !dir.exists() {
            return Err(BagError::NotFound { path: dir });
        }
        if dir.is_file() {
            if dir.extension().is_none_or(|x| x != "mcap" && x != "db3") {
                return Err(BagError::BadMetadata {
                    path: dir,
                    reason: "a bag is a directory (holding metadata.yaml), a .mcap or a .db3 file"
                        .into(),
                });
            }
            let parent = match dir.parent() {
                Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
                _ => PathBuf::from("."),
            };
            return Self::open_files(parent, None, vec![dir], opts);
        }
        let (metadata, paths) = match BagMetadata::read_dir(&dir) {
            Ok(m) => {
                let paths: Vec<PathBuf> = m
                    .relative_file_paths
                    .iter()
                    .map(|p| dir.join(Path::new(p).file_name().unwrap_or(std::ffi::OsStr::new(p))))
                    .collect();
                (Some(m), paths)
            }
            Err(BagError::MissingMetadata { .. }) => {
                let paths = bag_files(&dir);
                if paths.is_empty() {
                    return Err(BagError::MissingMetadata { dir, mcap_files: 0 });
                }
                (None, paths)
            }
            Err(e) => return Err(e),
        };
        Self::open_files(dir, metadata, paths, opts)
    }

    fn open_files(
        dir: PathBuf,
        metadata: Option<BagMetadata>,
        paths: Vec<PathBuf>,
        opts: OpenOptions,
    ) -> BagResult<Self> {
        let compression = metadata
            .as_ref()
            .and_then(|m| m.compression().ok())
            .unwrap_or(Compression::None);
        let mut reader = BagReader {
            dir,
            metadata,
            files: Vec::new(),
            topics: Vec::new(),
            damage: Vec::new(),
            custom: BTreeMap::new(),
            compression,
        };
        for path in paths {
            reader.load_file(path, opts)?;
        }
        reader.check_against_metadata()?;
        Ok(reader)
    }

    fn load_file(&mut self, path: PathBuf, opts: OpenOptions) -> BagResult<()> {
        if self.compression != Compression::File && is_sqlite(&path) {
            return self.add_sqlite(SqliteFile::open(path)?);
        }
        let mut bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(BagError::MissingFile { path })
            }
            Err(e) => return Err(BagError::io(path, e)),
        };
        if self.compression == Compression::File {
            bytes = zstd::decode_all(bytes.as_slice()).map_err(|e| BagError::Damaged {
                path: path.clone(),
                reason: format!("zstd (compression_mode file): {e}"),
                messages_read: 0,
                bytes_read: 0,
                file_bytes: bytes.len() as u64,
            })?;
            if bytes.starts_with(crate::sqlite::MAGIC) {
                return self.add_sqlite(SqliteFile::open_decompressed(path, &bytes)?);
            }
        }
        check_ros2(&path, &bytes)?;
        let summary = match mcap::Summary::read(&bytes) {
            Ok(Some(s)) => Some(s),
            Ok(None) => None,
            // No footer (killed, disk full) or a damaged summary: stream what is there.
            Err(_) => None,
        };
        match summary {
            Some(summary) => {
                let counts = summary
                    .stats
                    .as_ref()
                    .map(|s| s.channel_message_counts.clone())
                    .unwrap_or_default();
                let mut channels: Vec<_> = summary.channels.values().cloned().collect();
                channels.sort_by_key(|c| c.id);
                for ch in channels {
                    check_channel(&path, &ch)?;
                    let n = counts.get(&ch.id).copied().unwrap_or(0);
                    self.merge_topic(topic_info_of(&ch, n));
                }
                for idx in &summary.metadata_indexes {
                    if let Ok(m) = mcap::read::metadata(&bytes, idx) {
                        if m.name != ROSBAG2_RECORD {
                            self.custom.extend(m.metadata);
                        }
                    }
                }
                self.files.push(BagFile::Mcap(McapFile {
                    path,
                    bytes,
                    summary: Some(summary),
                    streamed: None,
                }));
            }
            None if opts.allow_unindexed => {
                let streamed = self.stream_file(&path, &bytes)?;
                self.files.push(BagFile::Mcap(McapFile {
                    path,
                    bytes,
                    summary: None,
                    streamed: Some(streamed),
                }));
            }
            None => return Err(BagError::Unindexed { path }),
        }
        Ok(())
    }

    /// Streams an unindexed file: every message of its complete chunks, sorted by log time.
    fn stream_file(&mut self, path: &Path, bytes: &[u8]) -> BagResult<Vec<BagMessage>> {
        let mut out = Vec::new();
        let mut counts: BTreeMap<String, (TopicInfo, u64)> = BTreeMap::new();
        let mut failure = None;
        let stream =
            mcap::MessageStream::new_with_options(bytes, McapOptions::IgnoreEndMagic.into())
                .map_err(|e| damaged(path, e.to_string(), 0, bytes))?;
        for m in stream {
            match m {
                Ok(m) => {
                    check_channel(path, &m.channel)?;
                    let entry = counts
                        .entry(m.channel.topic.clone())
                        .or_insert_with(|| (topic_info_of(&m.channel, 0), 0));
                    entry.1 += 1;
                    out.push(BagMessage {
                        topic: Arc::from(m.channel.topic.as_str()),
                        type_name: Arc::from(entry.0.type_name.as_str()),
                        log_time_ns: m.log_time,
                        publish_time_ns: m.publish_time,
                        sequence: m.sequence,
                        data: m.data.into_owned(),
                    });
                }
                Err(e) => {
                    failure = Some(e.to_string());
                    break;
                }
            }
        }
        // Channels declared but without messages still name their topic.
        if let Ok(records) =
            mcap::read::ChunkFlattener::new_with_options(bytes, McapOptions::IgnoreEndMagic.into())
        {
            let mut schemas: BTreeMap<u16, (String, String, String)> = BTreeMap::new();
            for r in records {
                match r {
                    Ok(Record::Schema { header, data }) => {
                        schemas.insert(
                            header.id,
                            (
                                header.name.clone(),
                                header.encoding.clone(),
                                String::from_utf8_lossy(&data).into_owned(),
                            ),
                        );
                    }
                    Ok(Record::Channel(c)) => {
                        if let Some((name, encoding, def)) = schemas.get(&c.schema_id) {
                            counts.entry(c.topic.clone()).or_insert_with(|| {
                                let ch = mcap::Channel {
                                    id: c.id,
                                    topic: c.topic.clone(),
                                    schema: Some(Arc::new(mcap::Schema {
                                        id: c.schema_id,
                                        name: name.clone(),
                                        encoding: encoding.clone(),
                                        data: std::borrow::Cow::Owned(def.clone().into_bytes()),
                                    })),
                                    message_encoding: c.message_encoding.clone(),
                                    metadata: c.metadata.clone(),
                                };
                                (topic_info_of(&ch, 0), 0)
                            });
                        }
                    }
                    Ok(Record::Metadata(m)) if m.name != ROSBAG2_RECORD => {
                        self.custom.extend(m.metadata);
                    }
                    Ok(_) => {}
                    Err(_) => break,
                }
            }
        }
        for (_, (mut info, n)) in counts {
            info.message_count = n;
            self.merge_topic(info);
        }
        let readable = complete_prefix_len(bytes);
        let reason = if readable < bytes.len() as u64 {
            format!(
                "no footer: truncated after {readable} bytes{}",
                failure.map(|f| format!(" ({f})")).unwrap_or_default()
            )
        } else {
            format!(
                "no summary{}",
                failure.map(|f| format!(" ({f})")).unwrap_or_default()
            )
        };
        self.damage.push(Damage {
            path: path.to_owned(),
            reason,
            messages_read: out.len() as u64,
            bytes_readable: readable,
            file_bytes: bytes.len() as u64,
        });
        out.sort_by_key(|m| m.log_time_ns);
        Ok(out)
    }

    fn add_sqlite(&mut self, file: SqliteFile) -> BagResult<()> {
        for t in &file.topics {
            self.merge_topic(t.clone());
        }
        self.files.push(BagFile::Sqlite(file));
        Ok(())
    }

    fn merge_topic(&mut self, info: TopicInfo) {
        match self.topics.iter_mut().find(|t| t.name == info.name) {
            Some(t) => t.message_count += info.message_count,
            None => self.topics.push(info),
        }
    }

    /// A complete bag's file summaries must agree with metadata.yaml.
    fn check_against_metadata(&mut self) -> BagResult<()> {
        let Some(m) = &self.metadata else {
            return Ok(());
        };
        if !self.damage.is_empty() {
            return Ok(());
        }
        let path = self.dir.join(crate::metadata::METADATA_FILE);
        for t in &m.topics_with_message_count {
            let found = self.topics.iter().find(|x| x.name == t.topic_metadata.name);
            let actual = found.map_or(0, |x| x.message_count);
            if actual != t.message_count {
                return Err(BagError::BadMetadata {
                    path,
                    reason: format!(
                        "topic {} has {} message(s) in metadata.yaml but {actual} in the MCAP files",
                        t.topic_metadata.name, t.message_count
                    ),
                });
            }
        }
        Ok(())
    }

    /// The bag directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// metadata.yaml, if the bag has one.
    pub fn metadata(&self) -> Option<&BagMetadata> {
        self.metadata.as_ref()
    }

    /// Topics in the order of the files' channels.
    pub fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    /// The MCAP files, in bag order.
    pub fn files(&self) -> impl Iterator<Item = (&Path, u64)> {
        self.files.iter().map(|f| (f.path(), f.len()))
    }

    /// rosbag2's storage identifier of the bag's files: `mcap` or `sqlite3`.
    pub fn storage_id(&self) -> &'static str {
        match self.files.first() {
            Some(BagFile::Sqlite(_)) => "sqlite3",
            _ => "mcap",
        }
    }

    /// Damage found in unindexed files (empty for a complete bag).
    pub fn damage(&self) -> &[Damage] {
        &self.damage
    }

    /// Run parameters and software version (the `flystand` MCAP metadata record).
    pub fn run_parameters(&self) -> &BTreeMap<String, String> {
        &self.custom
    }

    /// Total messages readable.
    pub fn message_count(&self) -> u64 {
        self.topics.iter().map(|t| t.message_count).sum()
    }

    /// First and last log time over all readable messages, ns (None for an empty bag).
    pub fn time_range(&self) -> Option<(u64, u64)> {
        let mut range: Option<(u64, u64)> = None;
        let mut add = |a: u64, b: u64| {
            range = Some(range.map_or((a, b), |(s, e)| (s.min(a), e.max(b))));
        };
        // metadata.yaml's start too: some writers' statistics skip a message at log time 0
        // (rosbag2's `convert_a` test bag: statistics start 1 ms, first message at 0).
        if let Some(m) = self.metadata.as_ref().filter(|m| m.message_count > 0) {
            let t = m.starting_time.nanoseconds_since_epoch;
            add(t, t);
        }
        for f in &self.files {
            let f = match f {
                BagFile::Mcap(f) => f,
                BagFile::Sqlite(f) => {
                    if let Some((a, b)) = f.range {
                        add(a, b);
                    }
                    continue;
                }
            };
            if let Some(s) = f.summary.as_ref().and_then(|s| s.stats.as_ref()) {
                if s.message_count > 0 {
                    add(s.message_start_time, s.message_end_time);
                }
            }
            if let Some(ms) = &f.streamed {
                if let (Some(a), Some(b)) = (ms.first(), ms.last()) {
                    add(a.log_time_ns, b.log_time_ns);
                }
            }
        }
        range
    }

    /// Every message matching `filter`, in log-time order over all files.
    pub fn messages(&self, filter: &MessageFilter) -> BagResult<Messages<'_>> {
        let mut cursors = Vec::new();
        for f in &self.files {
            cursors.push(FileCursor::new(f, filter)?);
        }
        let heads = cursors.iter().map(|_| None).collect();
        Ok(Messages {
            cursors,
            heads,
            primed: false,
            decompress: self.compression == Compression::Message,
        })
    }
}

/// Iterator over one file's messages in log-time order.
enum FileCursor<'a> {
    Indexed {
        file: &'a McapFile,
        reader: Box<IndexedReader>,
        types: BTreeMap<u16, (Arc<str>, Arc<str>)>,
        filter: MessageFilter,
    },
    Streamed {
        iter: std::slice::Iter<'a, BagMessage>,
        filter: MessageFilter,
    },
    Sqlite(SqliteCursor<'a>),
}

impl<'a> FileCursor<'a> {
    fn new(file: &'a BagFile, filter: &MessageFilter) -> BagResult<Self> {
        let file = match file {
            BagFile::Mcap(f) => f,
            BagFile::Sqlite(f) => return Ok(FileCursor::Sqlite(f.cursor(filter))),
        };
        if let Some(ms) = &file.streamed {
            return Ok(FileCursor::Streamed {
                iter: ms.iter(),
                filter: filter.clone(),
            });
        }
        let summary = file.summary.as_ref().ok_or_else(|| BagError::Unindexed {
            path: file.path.clone(),
        })?;
        let mut opts = IndexedReaderOptions::new().with_order(ReadOrder::LogTime);
        if !filter.topics.is_empty() {
            opts = opts.include_topics(filter.topics.clone());
        }
        if let Some(s) = filter.start_ns {
            opts = opts.starting_at(s);
        }
        if let Some(e) = filter.end_ns {
            opts = opts.ending_before(e);
        }
        let reader = IndexedReader::new_with_options(summary, opts)
            .map_err(|e| damaged(&file.path, e.to_string(), 0, &file.bytes))?;
        let types = summary
            .channels
            .iter()
            .map(|(id, ch)| {
                let ty = ch.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("");
                (*id, (Arc::from(ch.topic.as_str()), Arc::from(ty)))
            })
            .collect();
        Ok(FileCursor::Indexed {
            file,
            reader: Box::new(reader),
            types,
            filter: filter.clone(),
        })
    }

    fn next_message(&mut self) -> Option<BagResult<BagMessage>> {
        match self {
            FileCursor::Sqlite(c) => c.next_message(),
            FileCursor::Streamed { iter, filter } => iter
                .find(|m| filter.accepts(&m.topic, m.log_time_ns))
                .map(|m| Ok(m.clone())),
            FileCursor::Indexed {
                file,
                reader,
                types,
                filter,
            } => loop {
                let event = match reader.next_event()? {
                    Ok(e) => e,
                    Err(e) => return Some(Err(damaged(&file.path, e.to_string(), 0, &file.bytes))),
                };
                match event {
                    IndexedReadEvent::ReadChunkRequest { offset, length } => {
                        let start = offset as usize;
                        let Some(chunk) = file.bytes.get(start..start + length) else {
                            return Some(Err(damaged(
                                &file.path,
                                format!("chunk at {offset} (+{length}) lies past the end"),
                                0,
                                &file.bytes,
                            )));
                        };
                        if let Err(e) = reader.insert_chunk_record_data(offset, chunk) {
                            return Some(Err(damaged(&file.path, e.to_string(), 0, &file.bytes)));
                        }
                    }
                    IndexedReadEvent::Message { header, data } => {
                        let Some((topic, ty)) = types.get(&header.channel_id) else {
                            continue;
                        };
                        if !filter.accepts(topic, header.log_time) {
                            continue;
                        }
                        return Some(Ok(BagMessage {
                            topic: topic.clone(),
                            type_name: ty.clone(),
                            log_time_ns: header.log_time,
                            publish_time_ns: header.publish_time,
                            sequence: header.sequence,
                            data: data.to_vec(),
                        }));
                    }
                }
            },
        }
    }
}

/// Messages of a bag in log-time order (a merge over its files).
pub struct Messages<'a> {
    cursors: Vec<FileCursor<'a>>,
    heads: Vec<Option<BagMessage>>,
    primed: bool,
    /// rosbag2's `compression_mode: message`: each message's data is zstd-compressed.
    decompress: bool,
}

impl Iterator for Messages<'_> {
    type Item = BagResult<BagMessage>;

    fn next(&mut self) -> Option<Self::Item> {
        if !self.primed {
            self.primed = true;
            for i in 0..self.cursors.len() {
                match self.cursors[i].next_message() {
                    Some(Ok(m)) => self.heads[i] = Some(m),
                    Some(Err(e)) => return Some(Err(e)),
                    None => {}
                }
            }
        }
        let (i, _) = self
            .heads
            .iter()
            .enumerate()
            .filter_map(|(i, h)| h.as_ref().map(|m| (i, m.log_time_ns)))
            .min_by_key(|&(i, t)| (t, i))?;
        let mut out = self.heads[i].take()?;
        match self.cursors[i].next_message() {
            Some(Ok(m)) => self.heads[i] = Some(m),
            Some(Err(e)) => return Some(Err(e)),
            None => {}
        }
        if self.decompress {
            match zstd::decode_all(out.data.as_slice()) {
                Ok(data) => out.data = data,
                Err(e) => {
                    return Some(Err(BagError::Topic {
                        topic: out.topic.to_string(),
                        reason: format!(
                            "message at log time {} ns is not zstd (compression_mode message): {e}",
                            out.log_time_ns
                        ),
                    }))
                }
            }
        }
        Some(Ok(out))
    }
}
