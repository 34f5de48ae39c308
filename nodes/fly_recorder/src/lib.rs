//! rosbag2-compatible MCAP bags for the test stand: a pure storage layer (writer, reader,
//! reindex, info) plus the recording session that runs the writer off the receive path.
//!
//! Layout as rosbag2 (Jazzy) writes it: a directory with `metadata.yaml` (version 9) and
//! `<dir>_<i>.mcap` files with profile `ros2`, one `ros2msg` schema per type, CDR channels
//! carrying `offered_qos_profiles` and `topic_type_hash`, zstd chunks, message indexes and a
//! `rosbag2` metadata record.

pub mod bless;
pub mod cli;
pub mod dds;
pub mod error;
pub mod info;
pub mod metadata;
pub mod pacing;
pub mod qos;
pub mod reader;
pub mod reindex;
pub mod session;
mod sqlite;
pub mod stand;
pub mod topics;
pub mod writer;

pub use error::{BagError, BagResult};
pub use info::BagInfo;
pub use metadata::BagMetadata;
pub use reader::{BagMessage, BagReader, MessageFilter, OpenOptions, TopicInfo};
pub use reindex::{reindex, ReindexOptions, ReindexReport};
pub use session::{Recorder, TopicSink};
pub use writer::{BagSummary, BagWriter, TopicId, TopicSpec, WriterOptions};
