//! Errors of the bag storage layer. Every variant names the culprit (file, topic, field) and,
//! for damaged input, how much could be read.

use std::path::PathBuf;

/// What went wrong while writing, reading or repairing a bag.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// The output directory exists and overwriting was not asked for.
    #[error("output {path} already exists; choose another -o DIR or pass --force to replace it")]
    OutputExists { path: PathBuf },
    /// `--force` asked to replace something that is not a bag flystand wrote; nothing deleted.
    #[error(
        "--force refuses to replace {path}: {reason}; nothing was deleted (only a bag directory \
         flystand wrote is replaced: metadata.yaml with flystand_version, and .mcap files)"
    )]
    NotReplaceable { path: PathBuf, reason: String },
    /// The bag directory (or file) does not exist.
    #[error("bag {path} does not exist")]
    NotFound { path: PathBuf },
    /// The bag directory has no metadata.yaml.
    #[error(
        "{dir} has no metadata.yaml (not a rosbag2 bag, or the recorder died before its first \
         chunk); found {mcap_files} storage file(s) (.mcap, .db3): run `flystand bag reindex {dir}` to rebuild it"
    )]
    MissingMetadata { dir: PathBuf, mcap_files: usize },
    /// metadata.yaml is not valid YAML or lacks a field rosbag2 version 9 requires.
    #[error("{path}: invalid rosbag2 metadata: {reason}")]
    BadMetadata { path: PathBuf, reason: String },
    /// metadata.yaml declares a version, storage or serialization this reader does not handle.
    #[error("{path}: {field} is {value:?}, expected {expected}")]
    Unsupported {
        path: PathBuf,
        field: &'static str,
        value: String,
        expected: &'static str,
    },
    /// An MCAP file of the bag is missing.
    #[error("bag file {path} listed in metadata.yaml is missing")]
    MissingFile { path: PathBuf },
    /// An MCAP file is not a rosbag2 MCAP file (wrong profile, schema or message encoding).
    #[error("{path}: not a rosbag2 MCAP file: {field} is {value:?}, expected {expected}")]
    Foreign {
        path: PathBuf,
        field: &'static str,
        value: String,
        expected: &'static str,
    },
    /// An MCAP file is damaged; the messages before the damage were readable.
    #[error(
        "{path}: damaged MCAP ({reason}) after {messages_read} readable message(s) \
         ({bytes_read} of {file_bytes} bytes); run `flystand bag reindex` to salvage them"
    )]
    Damaged {
        path: PathBuf,
        reason: String,
        messages_read: u64,
        bytes_read: u64,
        file_bytes: u64,
    },
    /// An MCAP file has no footer or summary (recorder killed); it can only be streamed.
    #[error(
        "{path}: MCAP file has no summary (the recorder was killed or the disk filled); \
         run `flystand bag reindex` to rebuild it"
    )]
    Unindexed { path: PathBuf },
    /// A topic was registered twice or a message names an unknown topic.
    #[error("topic {topic:?}: {reason}")]
    Topic { topic: String, reason: String },
    /// A writer option is out of range.
    #[error("writer option {option} = {value} is out of range ({allowed})")]
    BadOption {
        option: &'static str,
        value: String,
        allowed: &'static str,
    },
    /// Writing failed (disk full, I/O error); the bag holds what was flushed before.
    #[error("writing {path} failed ({source}); the bag keeps at least the {messages_flushed} message(s) flushed before it")]
    Write {
        path: PathBuf,
        messages_flushed: u64,
        #[source]
        source: std::io::Error,
    },
    /// Reading or creating a file failed.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl BagError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        BagError::Io {
            path: path.into(),
            source,
        }
    }
}

/// Result alias of the storage layer.
pub type BagResult<T> = Result<T, BagError>;

/// Turns an mcap error into an `io::Error` (for write paths) keeping its text.
pub(crate) fn mcap_to_io(e: mcap::McapError) -> std::io::Error {
    match e {
        mcap::McapError::Io(io) => io,
        other => std::io::Error::other(other.to_string()),
    }
}
