//! Comparing a bag re-recorded from a DDS replay with the golden bag it replayed, per topic and
//! field within stated tolerances (bags/README.md, "DDS replay tolerances").
//!
//! Stamped messages (those with `header.stamp`, all stand outputs: stand time) are paired by
//! their stamp, so a replay that starts or ends a message earlier or later is judged on what both
//! bags hold; the count of golden messages without a replayed partner is reported and bounded.
//! Unstamped ones are paired by their order on the topic. A mismatch names topic, field, the
//! golden message's time in the bag and both values.

use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::path::Path;

use fly_msgs::dynamic::{self, Value};
use fly_recorder::{BagMessage, BagReader, MessageFilter};

/// The tolerance of one topic: a value passes when `|g - r| <= abs + rel * |g|`.
#[derive(Debug, Clone, Copy)]
pub struct Tolerance {
    /// Resolved topic name, e.g. `/fly/wing_angle`.
    pub topic: &'static str,
    /// Absolute part, in the field's unit.
    pub abs: f64,
    /// Relative part.
    pub rel: f64,
    /// Golden messages allowed to lack a replayed partner (the replay's first or last ones).
    pub unpaired: usize,
    /// Fields not compared (path prefixes), each for a stated reason.
    pub skip: &'static [&'static str],
    /// Absolute tolerances of particular fields (path prefix, abs), overriding `abs`.
    pub fields: &'static [(&'static str, f64)],
    /// Fields (path prefixes) that a stated wall-clock race lets differ in a few messages:
    /// pairs differing only there count as `racy`, allowed up to `racy_fraction` of the pairs.
    pub racy: &'static [&'static str],
    pub racy_fraction: f64,
}

/// First mismatch of a topic.
#[derive(Debug, Clone, PartialEq)]
pub struct Mismatch {
    /// Field path (`position[1]`, `wrench.torque.z`).
    pub field: String,
    /// Golden message's log time since the golden bag's start, s.
    pub time_s: f64,
    pub golden: String,
    pub replayed: String,
}

/// The comparison of one topic.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TopicCheck {
    pub topic: String,
    pub golden: usize,
    pub replayed: usize,
    /// Pairs compared.
    pub paired: usize,
    /// Pairs with a field beyond the tolerance.
    pub differing: usize,
    /// Pairs differing only in the tolerance's racy fields.
    pub racy: usize,
    /// Allowed racy pairs.
    pub racy_allowed: usize,
    /// The first racy difference.
    pub first_racy: Option<Mismatch>,
    /// Largest |golden - replayed| over every compared numeric field.
    pub max_abs_diff: f64,
    /// Where the largest difference is.
    pub max_at: Option<Mismatch>,
    pub first: Option<Mismatch>,
    /// Golden messages beyond the allowed unpaired count.
    pub excess_unpaired: usize,
    /// Largest |golden - replayed| per numeric field path.
    pub field_max: BTreeMap<String, f64>,
}

impl TopicCheck {
    /// Whether the topic passes.
    pub fn passed(&self) -> bool {
        self.differing == 0
            && self.excess_unpaired == 0
            && self.paired > 0
            && self.racy <= self.racy_allowed
    }
}

impl fmt::Display for TopicCheck {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: golden {}, replayed {}, paired {}, differing {}, max |diff| {:.3e}",
            self.topic, self.golden, self.replayed, self.paired, self.differing, self.max_abs_diff
        )?;
        if let Some(m) = &self.max_at {
            write!(f, " ({} at t={:.6} s)", m.field, m.time_s)?;
        }
        if self.excess_unpaired > 0 {
            write!(
                f,
                "; {} golden message(s) unpaired beyond the allowance",
                self.excess_unpaired
            )?;
        }
        if self.paired == 0 {
            write!(f, "; nothing paired")?;
        }
        if let Some(m) = &self.first {
            write!(
                f,
                "; first difference: field {} at t={:.6} s: golden {} replayed {}",
                m.field, m.time_s, m.golden, m.replayed
            )?;
        }
        if let Some(m) = &self.first_racy {
            write!(
                f,
                "; {} racy pair(s) (allowed {}), first: field {} at t={:.6} s: golden {} replayed {}",
                self.racy, self.racy_allowed, m.field, m.time_s, m.golden, m.replayed
            )?;
        }
        Ok(())
    }
}

/// Leaves of a decoded message: (path, value) in field order.
fn leaves(v: &Value, path: String, out: &mut Vec<(String, Value)>) {
    match v {
        Value::Message(fields) => {
            for (k, x) in fields {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                leaves(x, p, out);
            }
        }
        Value::Array(items) => {
            for (i, x) in items.iter().enumerate() {
                leaves(x, format!("{path}[{i}]"), out);
            }
        }
        leaf => out.push((path, leaf.clone())),
    }
}

fn text(v: &Value) -> String {
    match v {
        Value::Float(f) => format!("{f:e}"),
        Value::String(s) => format!("{s:?}"),
        other => format!("{other:?}"),
    }
}

/// The header stamp in ns, if the message has one.
fn stamp_ns(v: &Value) -> Option<i128> {
    let s = v.select("header.stamp.sec").ok()?.as_f64()? as i128;
    let n = v.select("header.stamp.nanosec").ok()?.as_f64()? as i128;
    Some(s * 1_000_000_000 + n)
}

/// The header stamp of a bag message in ns, if its type has one.
pub fn stamp_of(m: &BagMessage) -> Option<i128> {
    flystand::replay::stamp_ns(&m.type_name, &m.data).map(i128::from)
}

struct Decoded {
    log_ns: u64,
    value: Value,
}

fn decode_topic(msgs: &[BagMessage]) -> Result<Vec<Decoded>, String> {
    msgs.iter()
        .map(|m| {
            dynamic::decode(&m.type_name, &m.data)
                .map(|value| Decoded {
                    log_ns: m.log_time_ns,
                    value,
                })
                .map_err(|e| format!("{}: cannot decode a message: {e}", m.topic))
        })
        .collect()
}

fn by_topic(
    bag: &Path,
    topics: &[&str],
) -> Result<(BTreeMap<String, Vec<BagMessage>>, u64), String> {
    let r = BagReader::open(bag).map_err(|e| format!("open {}: {e}", bag.display()))?;
    let start = r.time_range().map_or(0, |t| t.0);
    let mut out: BTreeMap<String, Vec<BagMessage>> =
        topics.iter().map(|t| (t.to_string(), Vec::new())).collect();
    let filter = MessageFilter::topics(topics.iter().copied());
    for m in r.messages(&filter).map_err(|e| e.to_string())? {
        let m = m.map_err(|e| e.to_string())?;
        out.entry(m.topic.to_string()).or_default().push(m);
    }
    Ok((out, start))
}

/// Compares one pair of messages field by field; updates `check`.
fn compare_pair(tol: &Tolerance, g: &Decoded, r: &Decoded, start_ns: u64, check: &mut TopicCheck) {
    let (mut gl, mut rl) = (Vec::new(), Vec::new());
    leaves(&g.value, String::new(), &mut gl);
    leaves(&r.value, String::new(), &mut rl);
    let time_s = g.log_ns.saturating_sub(start_ns) as f64 * 1e-9;
    let mut bad: Option<Mismatch> = None;
    let mut racy: Option<Mismatch> = None;
    for i in 0..gl.len().max(rl.len()) {
        let (gp, gv) = gl
            .get(i)
            .map_or(("(none)", None), |(p, v)| (p.as_str(), Some(v)));
        let (rp, rv) = rl
            .get(i)
            .map_or(("(none)", None), |(p, v)| (p.as_str(), Some(v)));
        if tol.skip.iter().any(|s| gp.starts_with(s)) {
            continue;
        }
        let mismatch = |g: String, r: String| Mismatch {
            field: if gp == "(none)" {
                rp.to_string()
            } else {
                gp.to_string()
            },
            time_s,
            golden: g,
            replayed: r,
        };
        let m = match (gv, rv) {
            _ if gp != rp => Some(mismatch(
                gv.map_or("(none)".into(), |v| format!("{gp} = {}", text(v))),
                rv.map_or("(none)".into(), |v| format!("{rp} = {}", text(v))),
            )),
            (Some(a), Some(b)) => match (a.as_f64(), b.as_f64()) {
                (Some(x), Some(y)) => {
                    let both_nan = x.is_nan() && y.is_nan();
                    let d = if both_nan { 0.0 } else { (x - y).abs() };
                    let e = check.field_max.entry(gp.to_string()).or_insert(0.0);
                    *e = e.max(if d.is_nan() { f64::INFINITY } else { d });
                    if d > check.max_abs_diff || (x.is_nan() != y.is_nan()) {
                        check.max_abs_diff = if d.is_nan() { f64::INFINITY } else { d };
                        check.max_at = Some(mismatch(text(a), text(b)));
                    }
                    let abs = tol
                        .fields
                        .iter()
                        .find(|(p, _)| gp.starts_with(p))
                        .map_or(tol.abs, |(_, a)| *a);
                    let ok = both_nan || x == y || d <= abs + tol.rel * x.abs();
                    (!ok).then(|| mismatch(text(a), text(b)))
                }
                _ => (a != b).then(|| mismatch(text(a), text(b))),
            },
            _ => Some(mismatch(
                gv.map_or("(none)".into(), text),
                rv.map_or("(none)".into(), text),
            )),
        };
        let is_racy = tol.racy.iter().any(|s| gp.starts_with(s));
        match m {
            Some(m) if is_racy => {
                racy.get_or_insert(m);
            }
            Some(m) => {
                bad.get_or_insert(m);
            }
            None => {}
        }
    }
    check.paired += 1;
    if let Some(m) = bad {
        check.differing += 1;
        check.first.get_or_insert(m);
    } else if let Some(m) = racy {
        check.racy += 1;
        check.first_racy.get_or_insert(m);
    }
}

/// Compares every topic of `tolerances` between `golden` and `replayed`.
pub fn compare(
    golden: &Path,
    replayed: &Path,
    tolerances: &[Tolerance],
) -> Result<Vec<TopicCheck>, String> {
    let names: Vec<&str> = tolerances.iter().map(|t| t.topic).collect();
    let (gm, start) = by_topic(golden, &names)?;
    let (rm, _) = by_topic(replayed, &names)?;
    let mut out = Vec::new();
    for tol in tolerances {
        let g = decode_topic(&gm[tol.topic])?;
        let r = decode_topic(&rm[tol.topic])?;
        let mut check = TopicCheck {
            topic: tol.topic.to_string(),
            golden: g.len(),
            replayed: r.len(),
            ..Default::default()
        };
        let stamped = g.first().and_then(|m| stamp_ns(&m.value)).is_some();
        let mut unpaired = 0usize;
        if stamped {
            // Pair the k-th message of each stamp with the k-th of the same stamp.
            let mut index: HashMap<i128, Vec<usize>> = HashMap::new();
            for (i, m) in r.iter().enumerate() {
                if let Some(s) = stamp_ns(&m.value) {
                    index.entry(s).or_default().push(i);
                }
            }
            let mut used: HashMap<i128, usize> = HashMap::new();
            for m in &g {
                let s = stamp_ns(&m.value).unwrap_or(i128::MIN);
                let k = used.entry(s).or_insert(0);
                match index.get(&s).and_then(|v| v.get(*k)) {
                    Some(&j) => {
                        *k += 1;
                        compare_pair(tol, m, &r[j], start, &mut check);
                    }
                    None => unpaired += 1,
                }
            }
        } else {
            for (a, b) in g.iter().zip(&r) {
                compare_pair(tol, a, b, start, &mut check);
            }
            unpaired = g.len().saturating_sub(r.len());
        }
        check.excess_unpaired = unpaired.saturating_sub(tol.unpaired);
        check.racy_allowed = (tol.racy_fraction * check.paired as f64).floor() as usize;
        out.push(check);
    }
    Ok(out)
}
