//! `metadata.yaml` of a rosbag2 bag: writes version 9 (Jazzy), field for field and in rosbag2's
//! order; reads versions 1 to 9 as rosbag2's `yaml.hpp` does (a field a version lacks takes
//! rosbag2's default: empty string, list or map).

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{BagError, BagResult};

/// The metadata version this crate writes.
pub const METADATA_VERSION: u32 = 9;
/// File name of the bag's metadata inside the bag directory.
pub const METADATA_FILE: &str = "metadata.yaml";

/// Top level of metadata.yaml: one key.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct MetadataFile {
    pub rosbag2_bagfile_information: BagMetadata,
}

/// A duration in nanoseconds.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct Nanoseconds {
    pub nanoseconds: u64,
}

/// A time in nanoseconds since the Unix epoch.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct TimeSinceEpoch {
    pub nanoseconds_since_epoch: u64,
}

/// `rosbag2_bagfile_information` (rosbag2 `BagMetadata`, version 9).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct BagMetadata {
    pub version: u32,
    pub storage_identifier: String,
    pub duration: Nanoseconds,
    pub starting_time: TimeSinceEpoch,
    pub message_count: u64,
    pub topics_with_message_count: Vec<TopicWithCount>,
    /// Version 3 on.
    #[serde(default)]
    pub compression_format: String,
    /// Version 3 on.
    #[serde(default)]
    pub compression_mode: String,
    pub relative_file_paths: Vec<String>,
    /// Version 5 on.
    #[serde(default)]
    pub files: Vec<FileInformation>,
    /// Version 6 on; `~` when empty, as rosbag2 writes it.
    #[serde(default)]
    pub custom_data: Option<BTreeMap<String, String>>,
    /// Version 8 on.
    #[serde(default)]
    pub ros_distro: String,
}

/// One topic and its message count over the whole bag.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TopicWithCount {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

/// rosbag2 `TopicMetadata`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TopicMetadata {
    pub name: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub serialization_format: String,
    /// Version 9: a YAML list of QoS maps (versions 4 to 8: a YAML string; absent before 4).
    #[serde(default)]
    pub offered_qos_profiles: serde_norway::Value,
    /// Version 7 on.
    #[serde(default)]
    pub type_description_hash: String,
}

/// Per-file entry of `files`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FileInformation {
    pub path: String,
    pub starting_time: TimeSinceEpoch,
    pub duration: Nanoseconds,
    pub message_count: u64,
}

/// How rosbag2 compressed a bag (`compression_mode`, with `compression_format` zstd).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// Not compressed (MCAP's own chunk compression is inside the file).
    None,
    /// Each storage file compressed whole (`<file>.zstd`).
    File,
    /// Each message's serialized data compressed.
    Message,
}

impl BagMetadata {
    /// The bag's compression, or the (field, value) that is not rosbag2's zstd.
    pub fn compression(&self) -> Result<Compression, (&'static str, String)> {
        let mode = match self.compression_mode.to_ascii_lowercase().as_str() {
            "" | "none" => return Ok(Compression::None),
            "file" => Compression::File,
            "message" => Compression::Message,
            _ => return Err(("compression_mode", self.compression_mode.clone())),
        };
        if !self.compression_format.eq_ignore_ascii_case("zstd") {
            return Err(("compression_format", self.compression_format.clone()));
        }
        Ok(mode)
    }

    /// Renders the metadata as the `serialized_metadata` text of the MCAP `rosbag2` record
    /// (the map without the top-level key, as rosbag2 stores it).
    pub fn to_serialized(&self) -> String {
        serde_norway::to_string(self).unwrap_or_default()
    }

    /// Renders the whole metadata.yaml text.
    pub fn to_yaml(&self) -> String {
        serde_norway::to_string(&MetadataFile {
            rosbag2_bagfile_information: self.clone(),
        })
        .unwrap_or_default()
    }

    /// Parses metadata.yaml text; `path` only names the culprit in errors.
    pub fn from_yaml(text: &str, path: &Path) -> BagResult<Self> {
        let bad = |reason: String| BagError::BadMetadata {
            path: path.to_owned(),
            reason,
        };
        let value: serde_norway::Value =
            serde_norway::from_str(text).map_err(|e| bad(e.to_string()))?;
        let info = &value["rosbag2_bagfile_information"];
        let version = info["version"].as_u64().unwrap_or(0);
        if version == 0 || version > u64::from(METADATA_VERSION) {
            return Err(BagError::Unsupported {
                path: path.to_owned(),
                field: "version",
                value: serde_norway::to_string(&info["version"])
                    .unwrap_or_default()
                    .trim()
                    .to_string(),
                expected: "1 to 9",
            });
        }
        let version = version as u32;
        if let Some(missing) = missing_field(info, version) {
            return Err(bad(format!(
                "missing field `{missing}` (version {version})"
            )));
        }
        let file: MetadataFile = serde_norway::from_value(value).map_err(|e| bad(e.to_string()))?;
        let m = file.rosbag2_bagfile_information;
        if m.storage_identifier != "mcap" && m.storage_identifier != "sqlite3" {
            return Err(BagError::Unsupported {
                path: path.to_owned(),
                field: "storage_identifier",
                value: m.storage_identifier.clone(),
                expected: "mcap or sqlite3",
            });
        }
        m.compression()
            .map_err(|(field, value)| BagError::Unsupported {
                path: path.to_owned(),
                field,
                value,
                expected: "compression_mode \"\", file or message, with compression_format zstd",
            })?;
        for t in &m.topics_with_message_count {
            if t.topic_metadata.serialization_format != "cdr" {
                return Err(BagError::Unsupported {
                    path: path.to_owned(),
                    field: "serialization_format",
                    value: format!(
                        "{} (topic {})",
                        t.topic_metadata.serialization_format, t.topic_metadata.name
                    ),
                    expected: "cdr",
                });
            }
        }
        let listed: u64 = m
            .topics_with_message_count
            .iter()
            .map(|t| t.message_count)
            .sum();
        if listed != m.message_count {
            return Err(BagError::BadMetadata {
                path: path.to_owned(),
                reason: format!(
                    "message_count {} differs from the sum of the topics' counts {listed}",
                    m.message_count
                ),
            });
        }
        Ok(m)
    }

    /// Reads `dir/metadata.yaml`.
    pub fn read_dir(dir: &Path) -> BagResult<Self> {
        let path = dir.join(METADATA_FILE);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(BagError::MissingMetadata {
                    dir: dir.to_owned(),
                    mcap_files: count_mcap_files(dir),
                })
            }
            Err(e) => return Err(BagError::io(path, e)),
        };
        Self::from_yaml(&text, &path)
    }

    /// End of the bag (start + duration), ns since the epoch.
    pub fn end_ns(&self) -> u64 {
        self.starting_time.nanoseconds_since_epoch + self.duration.nanoseconds
    }
}

/// Fields rosbag2's reader requires at the top level from the given version on.
const REQUIRED_FIELDS: [(u32, &str); 12] = [
    (1, "version"),
    (1, "storage_identifier"),
    (1, "relative_file_paths"),
    (1, "duration"),
    (1, "starting_time"),
    (1, "message_count"),
    (1, "topics_with_message_count"),
    (3, "compression_format"),
    (3, "compression_mode"),
    (5, "files"),
    (6, "custom_data"),
    (8, "ros_distro"),
];

/// Fields rosbag2's reader requires in each `topic_metadata` from the given version on.
const REQUIRED_TOPIC_FIELDS: [(u32, &str); 5] = [
    (1, "name"),
    (1, "type"),
    (1, "serialization_format"),
    (4, "offered_qos_profiles"),
    (7, "type_description_hash"),
];

/// The first field `version` requires that `info` (`rosbag2_bagfile_information`) lacks, as
/// rosbag2's `yaml.hpp` decodes it; later fields take rosbag2's defaults.
fn missing_field(info: &serde_norway::Value, version: u32) -> Option<&'static str> {
    let lacks = |node: &serde_norway::Value, table: &[(u32, &'static str)]| {
        table
            .iter()
            .find(|(since, key)| version >= *since && node.get(key).is_none())
            .map(|(_, key)| *key)
    };
    lacks(info, &REQUIRED_FIELDS).or_else(|| {
        info["topics_with_message_count"]
            .as_sequence()
            .into_iter()
            .flatten()
            .find_map(|t| lacks(&t["topic_metadata"], &REQUIRED_TOPIC_FIELDS))
    })
}

/// Number of `.mcap` files directly inside `dir` (0 if unreadable).
pub(crate) fn count_mcap_files(dir: &Path) -> usize {
    bag_files(dir).len()
}

/// Storage files (`.mcap`, or sqlite3's `.db3`) directly inside `dir`, sorted by their split
/// index (`<stem>_<i>.mcap`), then name.
pub(crate) fn bag_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut files: Vec<_> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap" || x == "db3") && p.is_file())
        .collect();
    files.sort_by_key(|p| {
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let idx = stem
            .rsplit_once('_')
            .and_then(|(_, i)| i.parse::<u64>().ok())
            .unwrap_or(u64::MAX);
        (idx, stem)
    });
    files
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> BagMetadata {
        BagMetadata {
            version: 9,
            storage_identifier: "mcap".into(),
            duration: Nanoseconds { nanoseconds: 5 },
            starting_time: TimeSinceEpoch {
                nanoseconds_since_epoch: 10,
            },
            message_count: 3,
            topics_with_message_count: vec![TopicWithCount {
                topic_metadata: TopicMetadata {
                    name: "/a".into(),
                    type_name: "std_msgs/msg/String".into(),
                    serialization_format: "cdr".into(),
                    offered_qos_profiles: serde_norway::from_str("- depth: 1").unwrap(),
                    type_description_hash: "RIHS01_00".into(),
                },
                message_count: 3,
            }],
            compression_format: String::new(),
            compression_mode: String::new(),
            relative_file_paths: vec!["b_0.mcap".into()],
            files: vec![],
            custom_data: None,
            ros_distro: "jazzy".into(),
        }
    }

    #[test]
    fn round_trips_and_keeps_rosbag2_field_order() {
        let m = sample();
        let text = m.to_yaml();
        let keys: Vec<&str> = text
            .lines()
            .filter(|l| {
                l.starts_with("  ")
                    && !l.starts_with("   ")
                    && !l.starts_with("  -")
                    && l.contains(':')
            })
            .map(|l| l.trim().split(':').next().unwrap())
            .collect();
        assert_eq!(
            keys,
            [
                "version",
                "storage_identifier",
                "duration",
                "starting_time",
                "message_count",
                "topics_with_message_count",
                "compression_format",
                "compression_mode",
                "relative_file_paths",
                "files",
                "custom_data",
                "ros_distro"
            ]
        );
        assert_eq!(BagMetadata::from_yaml(&text, Path::new("m")).unwrap(), m);
    }

    #[test]
    fn missing_field_is_named() {
        let text = sample().to_yaml().replace("  ros_distro: jazzy\n", "");
        let e = BagMetadata::from_yaml(&text, Path::new("x/metadata.yaml")).unwrap_err();
        assert!(e.to_string().contains("ros_distro"), "{e}");
    }

    /// `text` without the lines of `keys`, and with `version: 9` replaced by `version`.
    fn as_version(text: &str, version: u32, keys: &[&str]) -> String {
        text.lines()
            .filter(|l| {
                !keys
                    .iter()
                    .any(|k| l.trim_start().starts_with(&format!("{k}:")))
            })
            .map(|l| l.replace("version: 9", &format!("version: {version}")) + "\n")
            .collect()
    }

    #[test]
    fn older_versions_take_rosbag2_defaults_and_name_what_they_require() {
        let v9 = sample().to_yaml();
        let older = [
            "ros_distro",
            "custom_data",
            "files",
            "type_description_hash",
        ];
        let v4 = as_version(&v9, 4, &older);
        assert!(!v4.contains("ros_distro") && !v4.contains("type_description_hash"));
        let m = BagMetadata::from_yaml(&v4, Path::new("m")).unwrap();
        assert_eq!((m.version, m.ros_distro.as_str()), (4, ""));
        assert_eq!(
            m.topics_with_message_count[0]
                .topic_metadata
                .type_description_hash,
            ""
        );
        assert!(
            BagMetadata::from_yaml(&as_version(&v9, 7, &["ros_distro"]), Path::new("m")).is_ok()
        );
        for (version, key) in [
            (8, "ros_distro"),
            (7, "type_description_hash"),
            (5, "files"),
        ] {
            let e = BagMetadata::from_yaml(&as_version(&v9, version, &[key]), Path::new("m"))
                .unwrap_err();
            let want = format!("`{key}` (version {version})");
            assert!(e.to_string().contains(&want), "{e}");
        }
    }

    #[test]
    fn wrong_storage_and_count_mismatch_are_rejected() {
        let text = sample()
            .to_yaml()
            .replace("storage_identifier: mcap", "storage_identifier: rocksdb");
        let e = BagMetadata::from_yaml(&text, Path::new("m")).unwrap_err();
        assert!(
            e.to_string().contains("rocksdb") && e.to_string().contains("mcap or sqlite3"),
            "{e}"
        );
        let text = sample()
            .to_yaml()
            .replace("message_count: 3\n  topics", "message_count: 4\n  topics");
        let e = BagMetadata::from_yaml(&text, Path::new("m")).unwrap_err();
        assert!(e.to_string().contains("differs"), "{e}");
    }
}
