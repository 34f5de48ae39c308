//! `flystand bag reindex`: rebuilds a complete bag (summary, indexes, footer, metadata.yaml)
//! from whatever complete chunks a killed recording left. The original is replaced only when
//! asked (`in_place`). The rebuilt bag is MCAP: a sqlite3 bag comes out converted (never in
//! place, so the original stays as it was).

use std::path::{Path, PathBuf};

use crate::error::{BagError, BagResult};
use crate::reader::{BagReader, Damage, MessageFilter, OpenOptions};
use crate::writer::{BagWriter, TopicSpec, WriterOptions};

/// Where the rebuilt bag goes.
#[derive(Debug, Clone, Default)]
pub struct ReindexOptions {
    /// Output directory (default: `<bag>_reindexed`). Ignored with `in_place`.
    pub output: Option<PathBuf>,
    /// Replace the original bag with the rebuilt one.
    pub in_place: bool,
    /// Replace an existing output directory.
    pub force: bool,
}

/// What reindex found and wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct ReindexReport {
    /// The rebuilt bag.
    pub output: PathBuf,
    /// Messages written to the rebuilt bag.
    pub messages: u64,
    /// Messages metadata.yaml listed before (None: it was missing).
    pub metadata_listed: Option<u64>,
    /// Files that had no summary, and what of them was readable.
    pub damage: Vec<Damage>,
}

impl std::fmt::Display for ReindexReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "rebuilt {} with {} message(s)",
            self.output.display(),
            self.messages
        )?;
        match self.metadata_listed {
            Some(n) => writeln!(f, "old metadata.yaml listed {n} message(s)")?,
            None => writeln!(f, "old metadata.yaml was missing")?,
        }
        for d in &self.damage {
            writeln!(f, "recovered {d}")?;
        }
        Ok(())
    }
}

fn default_output(bag: &Path) -> PathBuf {
    // A bare `.mcap` file: `<stem>_reindexed` beside it.
    let name = if bag.is_file() {
        bag.file_stem()
    } else {
        bag.file_name()
    };
    let name = name
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "bag".into());
    bag.with_file_name(format!("{name}_reindexed"))
}

/// Rebuilds `bag` (see [`ReindexOptions`]).
pub fn reindex(bag: impl AsRef<Path>, opts: &ReindexOptions) -> BagResult<ReindexReport> {
    let bag = bag.as_ref();
    if opts.in_place && bag.is_file() {
        return Err(BagError::Io {
            path: bag.to_owned(),
            source: std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "--in-place replaces a bag directory; give --output DIR for a bare .mcap file",
            ),
        });
    }
    let reader = BagReader::open_with(
        bag,
        OpenOptions {
            allow_unindexed: true,
        },
    )?;
    if opts.in_place && reader.storage_id() != "mcap" {
        return Err(BagError::Io {
            path: bag.to_owned(),
            source: std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "--in-place would replace a {} bag by its MCAP rebuild; give --output DIR",
                    reader.storage_id()
                ),
            ),
        });
    }
    let name = bag
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "bag".into());
    let (out_dir, stem) = if opts.in_place {
        (
            bag.with_file_name(format!(".{name}.reindex-tmp")),
            name.clone(),
        )
    } else {
        let out = opts.output.clone().unwrap_or_else(|| default_output(bag));
        if out.exists() && !opts.force {
            return Err(BagError::OutputExists { path: out });
        }
        let stem = out
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "bag".into());
        (out, stem)
    };
    let meta = reader.metadata().cloned();
    let mut custom = meta
        .as_ref()
        .and_then(|m| m.custom_data.clone())
        .unwrap_or_default();
    for (k, v) in reader.run_parameters() {
        custom.entry(k.clone()).or_insert_with(|| v.clone());
    }
    let wopts = WriterOptions {
        overwrite: opts.force || opts.in_place,
        file_stem: Some(stem),
        custom_data: custom,
        ros_distro: meta
            .as_ref()
            .map(|m| m.ros_distro.clone())
            .unwrap_or_else(|| "jazzy".into()),
        relative_topic_names: true,
        ..WriterOptions::default()
    };
    let mut writer = BagWriter::create(&out_dir, wopts)?;
    let mut ids = std::collections::HashMap::new();
    for t in reader.topics() {
        let id = writer.add_topic(TopicSpec {
            name: t.name.clone(),
            type_name: t.type_name.clone(),
            definition: t.definition.clone(),
            type_hash: t.type_hash.clone(),
            offered_qos_profiles: t.offered_qos_profiles.clone(),
        })?;
        ids.insert(t.name.clone(), id);
    }
    for m in reader.messages(&MessageFilter::default())? {
        let m = m?;
        let id = ids[&*m.topic];
        writer.write(id, m.log_time_ns, m.publish_time_ns, &m.data)?;
    }
    let summary = writer.finish()?;
    let output = if opts.in_place {
        let backup = bag.with_file_name(format!(".{name}.reindex-orig"));
        if backup.exists() {
            std::fs::remove_dir_all(&backup).map_err(|e| BagError::io(&backup, e))?;
        }
        std::fs::rename(bag, &backup).map_err(|e| BagError::io(bag, e))?;
        std::fs::rename(&out_dir, bag).map_err(|e| BagError::io(&out_dir, e))?;
        std::fs::remove_dir_all(&backup).map_err(|e| BagError::io(&backup, e))?;
        bag.to_path_buf()
    } else {
        out_dir
    };
    Ok(ReindexReport {
        output,
        messages: summary.metadata.message_count,
        metadata_listed: meta.map(|m| m.message_count),
        damage: reader.damage().to_vec(),
    })
}
