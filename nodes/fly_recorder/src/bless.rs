//! Comparing a recording with a golden bag message by message (what `bag bless` prints and
//! what a regression test asserts), and replacing the golden bag.
//!
//! Messages are paired per topic in log-time order; payloads are compared field by field
//! (decoded through the `fly_msgs` registry), numbers within a tolerance. A difference names
//! the topic, the message's time in the bag, the field and both values.

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use crate::error::BagResult;
use crate::reader::{BagMessage, BagReader, MessageFilter};
use crate::reindex::{reindex, ReindexOptions};

/// First difference of one message pair.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldDiff {
    /// Index of the message on its topic.
    pub index: usize,
    /// Golden message's log time since the golden bag's start, s.
    pub time_s: f64,
    /// Field path (`vector.z`, `position[1]`) or `(bytes)` for undecodable payloads.
    pub field: String,
    pub golden: String,
    pub recorded: String,
}

/// Differences on one topic.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TopicDiff {
    pub golden_count: usize,
    pub recorded_count: usize,
    /// Pairs that differ beyond the tolerance.
    pub differing: usize,
    /// The first of them.
    pub first: Option<FieldDiff>,
}

/// Differences between two bags, per topic (topics present in either).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BagDiff {
    pub topics: BTreeMap<String, TopicDiff>,
}

impl BagDiff {
    /// Whether the bags hold the same messages (within the tolerance).
    pub fn is_empty(&self) -> bool {
        self.topics
            .values()
            .all(|t| t.differing == 0 && t.golden_count == t.recorded_count)
    }
}

impl fmt::Display for BagDiff {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            return writeln!(f, "no change");
        }
        for (topic, d) in &self.topics {
            if d.differing == 0 && d.golden_count == d.recorded_count {
                continue;
            }
            write!(
                f,
                "{topic}: {} -> {} message(s), {} differ",
                d.golden_count, d.recorded_count, d.differing
            )?;
            match &d.first {
                Some(x) => writeln!(
                    f,
                    "; first #{} at t={:.6} s: {} golden {} recorded {}",
                    x.index, x.time_s, x.field, x.golden, x.recorded
                )?,
                None => writeln!(f)?,
            }
        }
        Ok(())
    }
}

fn by_topic(r: &BagReader) -> BagResult<BTreeMap<String, Vec<BagMessage>>> {
    let mut out: BTreeMap<String, Vec<BagMessage>> = BTreeMap::new();
    for t in r.topics() {
        out.entry(t.name.clone()).or_default();
    }
    for m in r.messages(&MessageFilter::default())? {
        let m = m?;
        out.entry(m.topic.to_string()).or_default().push(m);
    }
    Ok(out)
}

fn close(a: &str, b: &str, tol: f64) -> bool {
    if a == b {
        return true;
    }
    match (a.parse::<f64>(), b.parse::<f64>()) {
        (Ok(x), Ok(y)) if tol > 0.0 => (x - y).abs() <= tol * x.abs().max(y.abs()).max(1.0),
        _ => false,
    }
}

/// How one payload compares with the golden one, field by field.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PayloadComparison {
    /// First field beyond the tolerance: (field path, golden value, recorded value).
    pub first: Option<(String, String, String)>,
    /// Largest |golden - recorded| over the numeric fields compared (0 when identical).
    pub max_abs_diff: f64,
}

impl PayloadComparison {
    /// No field differs beyond the tolerance.
    pub fn matches(&self) -> bool {
        self.first.is_none()
    }
}

/// First field of `recorded` that differs from `golden` beyond `tol` (relative, at least
/// absolute for magnitudes below 1).
pub fn compare_payloads(
    type_name: &str,
    golden: &[u8],
    recorded: &[u8],
    tol: f64,
) -> Option<(String, String, String)> {
    compare_fields(type_name, golden, recorded, tol, &[]).first
}

/// Compares two payloads of `type_name` field by field within `tol` (as [`compare_payloads`]),
/// skipping fields whose path starts with one of `skip` (e.g. `header.stamp` of a wall-clock
/// stamp), and measures the largest numeric difference.
pub fn compare_fields(
    type_name: &str,
    golden: &[u8],
    recorded: &[u8],
    tol: f64,
    skip: &[&str],
) -> PayloadComparison {
    let mut out = PayloadComparison::default();
    if golden == recorded {
        return out;
    }
    match (
        fly_msgs::dynamic::decode(type_name, golden),
        fly_msgs::dynamic::decode(type_name, recorded),
    ) {
        (Ok(g), Ok(r)) => {
            let (g, r) = (g.flatten(), r.flatten());
            for i in 0..g.len().max(r.len()) {
                let (gp, gv) = g
                    .get(i)
                    .map_or(("", "(none)"), |(p, v)| (p.as_str(), v.as_str()));
                let (rp, rv) = r
                    .get(i)
                    .map_or(("", "(none)"), |(p, v)| (p.as_str(), v.as_str()));
                let path = if gp.is_empty() { rp } else { gp };
                if gp == rp && skip.iter().any(|s| path.starts_with(s)) {
                    continue;
                }
                if let (Ok(x), Ok(y)) = (gv.parse::<f64>(), rv.parse::<f64>()) {
                    let d = (x - y).abs();
                    if d > out.max_abs_diff {
                        out.max_abs_diff = d;
                    }
                }
                if out.first.is_none() && (gp != rp || !close(gv, rv, tol)) {
                    out.first = Some((path.to_string(), gv.to_string(), rv.to_string()));
                }
            }
        }
        _ => {
            let at = golden
                .iter()
                .zip(recorded)
                .position(|(a, b)| a != b)
                .unwrap_or(golden.len().min(recorded.len()));
            out.first = Some((
                format!("(bytes, offset {at})"),
                format!("{} bytes", golden.len()),
                format!("{} bytes", recorded.len()),
            ));
        }
    }
    out
}

/// Compares every message of `recorded` with `golden` (exact).
pub fn diff(golden: &Path, recorded: &Path) -> BagResult<BagDiff> {
    diff_with(golden, recorded, 0.0)
}

/// Compares with a numeric tolerance `tol` (see [`compare_payloads`]).
pub fn diff_with(golden: &Path, recorded: &Path, tol: f64) -> BagResult<BagDiff> {
    let g = BagReader::open(golden)?;
    let r = BagReader::open(recorded)?;
    let start = g.time_range().map_or(0, |t| t.0);
    let (gm, rm) = (by_topic(&g)?, by_topic(&r)?);
    let mut out = BagDiff::default();
    let names: std::collections::BTreeSet<&String> = gm.keys().chain(rm.keys()).collect();
    for name in names {
        let empty = Vec::new();
        let (a, b) = (
            gm.get(name).unwrap_or(&empty),
            rm.get(name).unwrap_or(&empty),
        );
        let mut d = TopicDiff {
            golden_count: a.len(),
            recorded_count: b.len(),
            ..Default::default()
        };
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            if let Some((field, gv, rv)) = compare_payloads(&x.type_name, &x.data, &y.data, tol) {
                d.differing += 1;
                d.first.get_or_insert(FieldDiff {
                    index: i,
                    time_s: x.log_time_ns.saturating_sub(start) as f64 * 1e-9,
                    field,
                    golden: gv,
                    recorded: rv,
                });
            }
        }
        out.topics.insert(name.clone(), d);
    }
    Ok(out)
}

/// Replaces the golden bag with a clean copy of `recorded` (file names follow the golden's).
pub fn replace(recorded: &Path, golden: &Path) -> BagResult<()> {
    reindex(
        recorded,
        &ReindexOptions {
            output: Some(golden.to_path_buf()),
            in_place: false,
            force: true,
        },
    )
    .map(|_| ())
}
