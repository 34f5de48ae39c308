//! `flystand bag info`: what `ros2 bag info` prints, from the files themselves (metadata.yaml
//! is cross-checked, and damage of a killed recording is listed).

use std::fmt;
use std::path::PathBuf;

use crate::reader::{BagReader, Damage};

/// One topic line.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicLine {
    pub name: String,
    pub type_name: String,
    pub count: u64,
    pub serialization_format: String,
}

/// Summary of a bag.
#[derive(Debug, Clone, PartialEq)]
pub struct BagInfo {
    pub dir: PathBuf,
    pub files: Vec<(String, u64)>,
    pub size_bytes: u64,
    pub storage_id: String,
    pub ros_distro: String,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    pub message_count: u64,
    pub topics: Vec<TopicLine>,
    pub damage: Vec<Damage>,
    /// Differences between metadata.yaml and the files (a killed recorder's stale counts).
    pub warnings: Vec<String>,
    /// Messages the recorder knew were lost before it (sequence gaps), per topic, from the
    /// bag's `custom_data` (`dropped <topic>`); only non-zero ones.
    pub lost: Vec<(String, u64)>,
    /// Messages published before the recorder was matched with their writer
    /// (`before_match <topic>`); only non-zero ones.
    pub before_match: Vec<(String, u64)>,
}

/// The non-zero `dropped <topic>` entries of a bag's custom_data.
pub fn lost_counts(
    custom: Option<&std::collections::BTreeMap<String, String>>,
) -> Vec<(String, u64)> {
    prefixed_counts(custom, "dropped ")
}

/// The non-zero `<prefix><topic>` counts of a bag's custom_data.
pub fn prefixed_counts(
    custom: Option<&std::collections::BTreeMap<String, String>>,
    prefix: &str,
) -> Vec<(String, u64)> {
    custom
        .into_iter()
        .flatten()
        .filter_map(|(k, v)| {
            let topic = k.strip_prefix(prefix)?;
            let n = v.parse::<u64>().ok()?;
            (n > 0).then(|| (topic.to_string(), n))
        })
        .collect()
}

impl BagInfo {
    /// Collects the summary of an open bag.
    pub fn of(reader: &BagReader) -> Self {
        let files: Vec<(String, u64)> = reader
            .files()
            .map(|(p, n)| {
                let name = p.file_name().map(|s| s.to_string_lossy().into_owned());
                (name.unwrap_or_default(), n)
            })
            .collect();
        let range = reader.time_range();
        let mut warnings = Vec::new();
        match reader.metadata() {
            None => warnings.push("metadata.yaml is missing".to_string()),
            Some(m) if m.message_count != reader.message_count() => warnings.push(format!(
                "metadata.yaml lists {} message(s), the files hold {} readable",
                m.message_count,
                reader.message_count()
            )),
            Some(_) => {}
        }
        BagInfo {
            dir: reader.dir().to_owned(),
            size_bytes: files.iter().map(|f| f.1).sum(),
            files,
            storage_id: reader.storage_id().into(),
            ros_distro: reader
                .metadata()
                .map(|m| m.ros_distro.clone())
                .unwrap_or_else(|| "(unknown)".into()),
            start_ns: range.map(|r| r.0),
            end_ns: range.map(|r| r.1),
            message_count: reader.message_count(),
            topics: reader
                .topics()
                .iter()
                .map(|t| TopicLine {
                    name: t.name.clone(),
                    type_name: t.type_name.clone(),
                    count: t.message_count,
                    serialization_format: t.serialization_format.clone(),
                })
                .collect(),
            damage: reader.damage().to_vec(),
            warnings,
            lost: lost_counts(reader.metadata().and_then(|m| m.custom_data.as_ref())),
            before_match: prefixed_counts(
                reader.metadata().and_then(|m| m.custom_data.as_ref()),
                "before_match ",
            ),
        }
    }

    /// Duration between first and last message, ns.
    pub fn duration_ns(&self) -> u64 {
        match (self.start_ns, self.end_ns) {
            (Some(s), Some(e)) => e - s,
            _ => 0,
        }
    }
}

/// `1.5 MiB`-style size.
pub fn human_bytes(n: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = n as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{n} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

/// ns since the epoch as `strftime`-style `format` (UTC), e.g. `%b %d %Y` for `Dec 13 2026`.
pub(crate) fn format_utc_as(ns: u64, format: &str) -> String {
    // u64 nanoseconds end in 2554, well within chrono's range: the fallback is never taken.
    let secs = (ns / 1_000_000_000) as i64;
    let frac = (ns % 1_000_000_000) as u32;
    match chrono::DateTime::from_timestamp(secs, frac) {
        Some(t) => t.format(format).to_string(),
        None => format!("{ns} ns"),
    }
}

/// `Dec 13 2026 09:49:43.123456789 UTC` for ns since the epoch, as `ros2 bag info` prints it.
pub fn format_utc(ns: u64) -> String {
    format_utc_as(ns, "%b %d %Y %H:%M:%S%.9f UTC")
}

impl fmt::Display for BagInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const W: usize = 19;
        let files: Vec<&str> = self.files.iter().map(|x| x.0.as_str()).collect();
        writeln!(f, "{:W$}{}", "Files:", files.join(&format!("\n{:W$}", "")))?;
        writeln!(f, "{:W$}{}", "Bag size:", human_bytes(self.size_bytes))?;
        writeln!(f, "{:W$}{}", "Storage id:", self.storage_id)?;
        writeln!(f, "{:W$}{}", "ROS Distro:", self.ros_distro)?;
        let d = self.duration_ns();
        writeln!(
            f,
            "{:W$}{}.{:09}s",
            "Duration:",
            d / 1_000_000_000,
            d % 1_000_000_000
        )?;
        for (label, t) in [("Start:", self.start_ns), ("End:", self.end_ns)] {
            match t {
                Some(t) => writeln!(
                    f,
                    "{label:W$}{} ({}.{:09})",
                    format_utc(t),
                    t / 1_000_000_000,
                    t % 1_000_000_000
                )?,
                None => writeln!(f, "{label:W$}-")?,
            }
        }
        writeln!(f, "{:W$}{}", "Messages:", self.message_count)?;
        let name_w = self.topics.iter().map(|t| t.name.len()).max().unwrap_or(0);
        let type_w = self
            .topics
            .iter()
            .map(|t| t.type_name.len())
            .max()
            .unwrap_or(0);
        for (i, t) in self.topics.iter().enumerate() {
            let label = if i == 0 { "Topic information:" } else { "" };
            writeln!(
                f,
                "{label:W$}Topic: {:name_w$} | Type: {:type_w$} | Count: {} | Serialization Format: {}",
                t.name, t.type_name, t.count, t.serialization_format
            )?;
        }
        if self.topics.is_empty() {
            writeln!(f, "{:W$}", "Topic information:")?;
        }
        for (topic, n) in &self.lost {
            writeln!(
                f,
                "{:W$}{topic}: {n} message(s) never reached the recorder (sequence gaps)",
                "Lost:"
            )?;
        }
        for (topic, n) in &self.before_match {
            writeln!(
                f,
                "{:W$}{topic}: {n} message(s) published before the recorder was matched",
                "Not recorded:"
            )?;
        }
        for d in &self.damage {
            writeln!(f, "{:W$}{d}", "Damaged:")?;
        }
        for w in &self.warnings {
            writeln!(f, "{:W$}{w}", "Warning:")?;
        }
        if !self.damage.is_empty() || self.warnings.iter().any(|w| w.contains("metadata.yaml")) {
            writeln!(
                f,
                "{:W$}run `flystand bag reindex {}`",
                "Repair:",
                self.dir.display()
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_formatting_matches_known_dates() {
        assert_eq!(format_utc(0), "Jan 01 1970 00:00:00.000000000 UTC");
        // 2026-12-13 09:49:43.5 UTC
        assert_eq!(
            format_utc(1_797_155_383_500_000_000),
            "Dec 13 2026 09:49:43.500000000 UTC"
        );
        assert_eq!(
            format_utc(951_782_400_000_000_000),
            "Feb 29 2000 00:00:00.000000000 UTC"
        );
        assert_eq!(
            format_utc(946_684_800_000_000_001),
            "Jan 01 2000 00:00:00.000000001 UTC"
        );
        assert_eq!(
            format_utc(4_107_542_399_999_999_999),
            "Feb 28 2100 23:59:59.999999999 UTC"
        );
        assert_eq!(format_utc(u64::MAX), "Jul 21 2554 23:34:33.709551615 UTC");
    }

    #[test]
    fn lost_counts_come_from_the_dropped_entries() {
        let mut c = std::collections::BTreeMap::new();
        c.insert("dropped /clock".to_string(), "7".to_string());
        c.insert("dropped /fly/wing_angle".to_string(), "0".to_string());
        c.insert("received /clock".to_string(), "93".to_string());
        assert_eq!(lost_counts(Some(&c)), vec![("/clock".to_string(), 7)]);
        assert!(lost_counts(None).is_empty());
        c.insert("before_match /diagnostics".to_string(), "5".to_string());
        assert_eq!(
            prefixed_counts(Some(&c), "before_match "),
            vec![("/diagnostics".to_string(), 5)]
        );
    }

    #[test]
    fn sizes_are_human() {
        assert_eq!(human_bytes(512), "512 B");
        assert_eq!(human_bytes(1536), "1.5 KiB");
        assert_eq!(human_bytes(5 * 1024 * 1024), "5.0 MiB");
    }
}
