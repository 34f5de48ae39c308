//! In-process replay of a recorded bag through the pure cores (issue #6, item 6a).
//!
//! Per node, the recorded inputs of that node are fed to its core (through the same pure
//! helpers its DDS shell uses) in the order the bag logged them, and the core's outputs are
//! compared with the recorded outputs field by field ([`fly_recorder::bless::compare_fields`]).
//! Each core is built from the parameter file the recording used (`bags/golden.yaml`), the
//! controller per process the experiment runner started (mode from its `controller/status`).
//!
//! What is compared, and how exactly (see also `bags/README.md`):
//! - fly_drive: `drive/command` -> `drive/samples`, `drive/state`: bit for bit. Each block's
//!   `commands_received` says how many commands the drive had handled before it.
//! - fly_plant: `drive/samples` -> `wing_angle`, `wing_forces`: bit for bit.
//! - fly_torque_sensor: `wing_forces` (+ tare) -> `body_torque`: bit for bit (seeded noise).
//!   Where the tare fell in the `wing_forces` stream is not in the bag: it is located from the
//!   recorded `torque_sensor/status` tare values (see [`sensor`]).
//! - fly_estimator: `wing_angle`, `body_torque`, `drive/samples` -> `stroke`: bit for bit.
//! - fly_controller: `torque_setpoint`, `stroke`, `actuator_setpoint` -> `controller/status`
//!   (bit for bit) and the distinct `drive/command` values (each recorded value must appear, in
//!   order, among the replayed ones: the keep-alive timer runs on the wall clock).
//!
//! Not compared (timed by the wall clock, not reproducible): `/clock`, `torque_sensor/status`,
//! `/rosout`, `/diagnostics`, `/parameter_events`, header stamps of `drive/command`.
//!
//! Outputs are aligned on the first recorded message (the recorder may join a stream a little
//! after its first message): replayed messages stamped before it are counted as `before`,
//! replayed messages after the last recorded one as `after` (nodes stop one by one).

pub mod controller;
pub mod drive;
pub mod estimator;
pub mod manifest;
pub mod plant;
pub mod sensor;

use std::collections::{HashMap, VecDeque};
use std::fmt;
use std::path::{Path, PathBuf};

use fly_msgs::RosMessage;
use fly_node::params::{ParamFile, ParamSpec, ParamValues};
use fly_recorder::bless::{compare_fields, FieldDiff};
use fly_recorder::{BagMessage, BagReader, MessageFilter};

pub use manifest::{GoldenBag, Manifest};

/// Why a replay could not run.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The bag could not be read.
    #[error(transparent)]
    Bag(#[from] fly_recorder::BagError),
    /// The parameter file or the manifest is unreadable or invalid.
    #[error("{path}: {message}")]
    Config { path: String, message: String },
    /// A node's parameters do not give a valid core.
    #[error("{node}: parameters: {message}")]
    Params { node: String, message: String },
    /// A recorded message could not be decoded as its topic's type.
    #[error("{topic} message #{index}: cannot decode: {message}")]
    Decode {
        topic: String,
        index: usize,
        message: String,
    },
    /// The recording needs something the replay cannot rebuild.
    #[error("{node}: cannot replay: {reason}")]
    Unsupported { node: String, reason: String },
}

/// What the recording used: the parameter file and the namespace.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The stand's parameter file (text as recorded).
    pub params: ParamFile,
    /// Namespace of the stand (`/fly`).
    pub namespace: String,
    /// Repository root, for relative paths inside the parameter file (e.g. a torque map).
    pub root: PathBuf,
}

impl Setup {
    /// Reads the parameter file at `path` (relative to `root`).
    pub fn new(root: &Path, params_file: &Path, namespace: &str) -> Result<Setup, ReplayError> {
        let path = root.join(params_file);
        let params = ParamFile::read(&path).map_err(|e| ReplayError::Config {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Ok(Setup {
            params,
            namespace: namespace.to_string(),
            root: root.to_path_buf(),
        })
    }

    /// A node's parameters as it resolved them at start-up: defaults, the file, then `extra`
    /// (`name:=value`, as after `-p`).
    pub fn resolve(
        &self,
        node: &str,
        specs: &[ParamSpec],
        extra: &[String],
    ) -> Result<ParamValues, ReplayError> {
        let bad = |message: String| ReplayError::Params {
            node: node.to_string(),
            message,
        };
        let mut args = vec!["--ros-args".to_string()];
        for e in extra {
            args.push("-p".into());
            args.push(e.clone());
        }
        let overrides = fly_node::args::RosArgs::parse(args)
            .map_err(|e| bad(e.to_string()))?
            .params;
        let fqn = format!("{}/{node}", self.namespace.trim_end_matches('/'));
        fly_node::params::resolve(
            specs,
            std::slice::from_ref(&self.params),
            &overrides,
            &fqn,
            node,
            node,
        )
        .map_err(|e| bad(e.to_string()))
    }

    /// The resolved name of a topic of the table.
    pub fn topic(&self, t: &fly_msgs::topics::Topic) -> String {
        t.resolve(&self.namespace)
    }
}

/// The bag's messages in log-time order.
pub struct Recording {
    /// Bag directory.
    pub dir: PathBuf,
    /// First log time [ns].
    pub start_ns: u64,
    /// Every message, log-time order.
    pub messages: Vec<BagMessage>,
    /// The bag's custom_data (run parameters, per-topic counts).
    pub custom: std::collections::BTreeMap<String, String>,
}

impl Recording {
    /// Reads every message of a complete bag.
    pub fn open(dir: &Path) -> Result<Recording, ReplayError> {
        let r = BagReader::open(dir)?;
        let start_ns = r.time_range().map_or(0, |t| t.0);
        let messages = r
            .messages(&MessageFilter::default())?
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Recording {
            dir: dir.to_path_buf(),
            start_ns,
            messages,
            custom: r
                .metadata()
                .and_then(|m| m.custom_data.clone())
                .unwrap_or_default(),
        })
    }

    /// Messages the recorder counted as lost on `topic` (`dropped <topic>` in custom_data).
    pub fn dropped(&self, topic: &str) -> u64 {
        self.custom
            .get(&format!("dropped {topic}"))
            .and_then(|v| v.parse().ok())
            .unwrap_or(0)
    }

    /// Messages of `topics` in the order a node subscribed to them receives them: the bag's
    /// interleaving of the topics (log time), each topic's own messages in publication order
    /// (header stamp; a recorder that joins late may log a writer's first messages out of
    /// order while the writer repairs them).
    pub fn inputs<'a>(&'a self, topics: &[String]) -> Vec<&'a BagMessage> {
        let mut merged: Vec<&BagMessage> = self
            .messages
            .iter()
            .filter(|m| topics.iter().any(|t| **t == *m.topic))
            .collect();
        for t in topics {
            let slots: Vec<usize> = (0..merged.len())
                .filter(|&i| *merged[i].topic == **t)
                .collect();
            let mut own: Vec<&BagMessage> = slots.iter().map(|&i| merged[i]).collect();
            own.sort_by_key(|m| stamp_ns(&m.type_name, &m.data).unwrap_or(i64::MIN));
            for (slot, m) in slots.into_iter().zip(own) {
                merged[slot] = m;
            }
        }
        merged
    }

    /// The messages of one topic in publication order, decoded as `T`.
    pub fn inputs_of<T: RosMessage>(
        &self,
        topic: &str,
    ) -> Result<Vec<(&BagMessage, T)>, ReplayError> {
        self.inputs(&[topic.to_string()])
            .into_iter()
            .enumerate()
            .map(|(i, m)| decode::<T>(m, i).map(|v| (m, v)))
            .collect()
    }

    /// Seconds since the bag's start of a log time.
    pub fn time_s(&self, log_ns: u64) -> f64 {
        log_ns.saturating_sub(self.start_ns) as f64 * 1e-9
    }
}

/// Decodes one recorded message (`index` only names it in the error).
pub fn decode<T: RosMessage>(m: &BagMessage, index: usize) -> Result<T, ReplayError> {
    fly_msgs::cdr::decode::<T>(&m.data).map_err(|e| ReplayError::Decode {
        topic: m.topic.to_string(),
        index,
        message: e.to_string(),
    })
}

/// One replayed output message: its stamp (for the alignment) and its CDR bytes.
#[derive(Debug, Clone)]
pub struct Replayed {
    /// Header stamp [ns].
    pub stamp_ns: i64,
    /// CDR bytes with the encapsulation header.
    pub data: Vec<u8>,
}

impl Replayed {
    /// Encodes a replayed message.
    pub fn of<T: RosMessage>(stamp: &fly_msgs::builtin_interfaces::Time, msg: &T) -> Replayed {
        Replayed {
            stamp_ns: stamp.to_nanos(),
            // Our own generated types always encode.
            data: fly_msgs::cdr::encode(msg).unwrap_or_default(),
        }
    }
}

/// How one output topic of one node compares.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicCheck {
    /// Node whose core produced the output.
    pub node: String,
    /// Resolved topic name.
    pub topic: String,
    /// Messages in the bag.
    pub recorded: usize,
    /// Messages the replay produced.
    pub replayed: usize,
    /// Replayed messages stamped before the first recorded one (recorder joined later).
    pub before: usize,
    /// Replayed messages after the last recorded one (the node outlived the recording).
    pub after: usize,
    /// Pairs compared.
    pub compared: usize,
    /// Pairs equal bit for bit.
    pub identical: usize,
    /// Pairs that differ beyond the tolerance.
    pub mismatches: usize,
    /// Recorded messages without a replayed partner.
    pub unmatched: usize,
    /// Replayed messages within the recording's span that the bag lacks.
    pub not_recorded: usize,
    /// Messages the recorder knows it lost on this topic (its `dropped` count).
    pub dropped: u64,
    /// Largest |recorded - replayed| over all numeric fields compared.
    pub max_abs_diff: f64,
    /// Tolerance (relative, absolute below 1; 0 = bit for bit).
    pub tolerance: f64,
    /// The first mismatch: field, message time, recorded (`golden`) and replayed values.
    pub first: Option<FieldDiff>,
    /// How the topic was compared, if not message by message.
    pub note: Option<String>,
}

impl TopicCheck {
    /// Every recorded message found its replayed partner within the tolerance.
    pub fn passed(&self) -> bool {
        self.mismatches == 0 && self.unmatched == 0 && self.not_recorded as u64 <= self.dropped
    }

    fn new(node: &str, topic: &str, tolerance: f64) -> TopicCheck {
        TopicCheck {
            node: node.to_string(),
            topic: topic.to_string(),
            recorded: 0,
            replayed: 0,
            before: 0,
            after: 0,
            compared: 0,
            identical: 0,
            mismatches: 0,
            unmatched: 0,
            not_recorded: 0,
            dropped: 0,
            max_abs_diff: 0.0,
            tolerance,
            first: None,
            note: None,
        }
    }
}

/// Compares the replayed outputs of one topic with the recorded ones: each recorded message
/// with the replayed message of the same header stamp (in order among equal stamps).
/// `skip`: field path prefixes not compared.
pub fn compare_topic(
    rec: &Recording,
    node: &str,
    topic: &str,
    type_name: &str,
    replayed: &[Replayed],
    tolerance: f64,
    skip: &[&str],
) -> TopicCheck {
    let recorded: Vec<&BagMessage> = rec.messages.iter().filter(|m| &*m.topic == topic).collect();
    let mut c = TopicCheck::new(node, topic, tolerance);
    c.recorded = recorded.len();
    c.replayed = replayed.len();
    let mut by_stamp: HashMap<i64, VecDeque<usize>> = HashMap::new();
    for (i, r) in replayed.iter().enumerate() {
        by_stamp.entry(r.stamp_ns).or_default().push_back(i);
    }
    let (mut lo, mut hi) = (i64::MAX, i64::MIN);
    let mut paired = vec![false; replayed.len()];
    for (i, g) in recorded.iter().enumerate() {
        let stamp = stamp_ns(type_name, &g.data);
        if let Some(s) = stamp {
            lo = lo.min(s);
            hi = hi.max(s);
        }
        let Some(j) = stamp.and_then(|s| by_stamp.get_mut(&s).and_then(VecDeque::pop_front)) else {
            c.unmatched += 1;
            c.first.get_or_insert(FieldDiff {
                index: i,
                time_s: rec.time_s(g.log_time_ns),
                field: "header.stamp".into(),
                golden: stamp.map_or("(none)".into(), |s| format!("{:.9}", s as f64 * 1e-9)),
                recorded: "(no replayed message with this stamp)".into(),
            });
            continue;
        };
        paired[j] = true;
        c.compared += 1;
        let r = &replayed[j];
        if g.data == r.data {
            c.identical += 1;
            continue;
        }
        let cmp = compare_fields(type_name, &g.data, &r.data, tolerance, skip);
        if cmp.matches() && cmp.max_abs_diff == 0.0 {
            c.identical += 1;
            continue;
        }
        c.max_abs_diff = c.max_abs_diff.max(cmp.max_abs_diff);
        if let Some((field, golden, replayed)) = cmp.first {
            c.mismatches += 1;
            c.first.get_or_insert(FieldDiff {
                index: i,
                time_s: rec.time_s(g.log_time_ns),
                field,
                golden,
                recorded: replayed,
            });
        }
    }
    for (r, _) in replayed.iter().zip(&paired).filter(|(_, p)| !**p) {
        if r.stamp_ns < lo {
            c.before += 1;
        } else if r.stamp_ns > hi {
            c.after += 1;
        } else {
            c.not_recorded += 1;
        }
    }
    c.dropped = rec.dropped(topic);
    c
}

/// Recorded messages compared when a node's start is located ([`find_start`]).
pub const START_MATCH_MESSAGES: usize = 50;

/// Where a node started in its input stream. A node (like the recorder) joins each stream when
/// discovery matches it, so its first input is not in the bag: the first of `candidates` (input
/// positions) from which `run(position, until_stamp_ns)` reproduces the first
/// [`START_MATCH_MESSAGES`] recorded outputs of `topic` bit for bit.
pub fn find_start(
    rec: &Recording,
    topic: &str,
    candidates: impl Iterator<Item = usize>,
    mut run: impl FnMut(usize, i64) -> Result<Vec<Replayed>, ReplayError>,
) -> Result<Option<usize>, ReplayError> {
    let first: Vec<(&BagMessage, i64)> = rec
        .inputs(&[topic.to_string()])
        .into_iter()
        .take(START_MATCH_MESSAGES)
        .filter_map(|m| stamp_ns(&m.type_name, &m.data).map(|s| (m, s)))
        .collect();
    let Some(&(_, until)) = first.last() else {
        return Ok(None);
    };
    for j in candidates {
        let out = run(j, until)?;
        let by: HashMap<i64, &[u8]> = out
            .iter()
            .map(|r| (r.stamp_ns, r.data.as_slice()))
            .collect();
        if first
            .iter()
            .all(|(m, s)| by.get(s).is_some_and(|d| *d == m.data.as_slice()))
        {
            return Ok(Some(j));
        }
    }
    Ok(None)
}

/// `header.stamp` of a payload of `type_name`, ns (None if it has none).
pub fn stamp_ns(type_name: &str, data: &[u8]) -> Option<i64> {
    let v = fly_msgs::dynamic::decode(type_name, data).ok()?;
    let sec = v.select("header.stamp.sec").ok()?.as_f64()? as i64;
    let nsec = v.select("header.stamp.nanosec").ok()?.as_f64()? as i64;
    Some(sec * 1_000_000_000 + nsec)
}

/// The replay of one bag: every output topic of every node.
#[derive(Debug, Clone)]
pub struct Report {
    /// Bag directory.
    pub bag: PathBuf,
    /// One entry per node and output topic.
    pub checks: Vec<TopicCheck>,
    /// What the replay had to infer or leave out.
    pub notes: Vec<String>,
    /// Nodes that did not start on the bag's first message of their input stream (the recorder
    /// and the node joined it at different messages): the in-process replay infers their start,
    /// a replay that plays the bag from its start into a fresh node cannot.
    pub joined_apart: Vec<String>,
}

impl Report {
    /// No checks yet.
    pub fn new(bag: &Path) -> Report {
        Report {
            bag: bag.to_path_buf(),
            checks: Vec::new(),
            notes: Vec::new(),
            joined_apart: Vec::new(),
        }
    }

    /// Every output matched.
    pub fn passed(&self) -> bool {
        self.checks.iter().all(TopicCheck::passed)
    }

    /// The check of one topic (resolved name).
    pub fn topic(&self, topic: &str) -> Option<&TopicCheck> {
        self.checks.iter().find(|c| c.topic == topic)
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "replay of {} through the pure cores: {}",
            self.bag.display(),
            if self.passed() {
                "all outputs match"
            } else {
                "MISMATCH"
            }
        )?;
        writeln!(
            f,
            "{:<18} {:<26} {:>8} {:>8} {:>8} {:>9} {:>10} {:>9}  result",
            "node",
            "topic",
            "recorded",
            "replayed",
            "compared",
            "identical",
            "max|diff|",
            "tolerance"
        )?;
        for c in &self.checks {
            writeln!(
                f,
                "{:<18} {:<26} {:>8} {:>8} {:>8} {:>9} {:>10.3e} {:>9}  {}",
                c.node,
                c.topic,
                c.recorded,
                c.replayed,
                c.compared,
                c.identical,
                c.max_abs_diff,
                if c.tolerance == 0.0 {
                    "bit".to_string()
                } else {
                    format!("{:.0e}", c.tolerance)
                },
                if c.passed() { "ok" } else { "FAIL" }
            )?;
        }
        for c in &self.checks {
            if let Some(n) = &c.note {
                writeln!(f, "  {}: {n}", c.topic)?;
            }
            if c.before > 0 || c.after > 0 || c.not_recorded > 0 {
                writeln!(
                    f,
                    "  {}: {} replayed before the recording's first message, {} after its last, {} between not in the bag (recorder dropped {})",
                    c.topic, c.before, c.after, c.not_recorded, c.dropped
                )?;
            }
            if let (false, Some(d)) = (c.passed(), &c.first) {
                writeln!(
                    f,
                    "  {} ({}): {} mismatching, {} unmatched; first: message #{} at t={:.6} s, field {}: recorded {} replayed {}",
                    c.topic, c.node, c.mismatches, c.unmatched, d.index, d.time_s, d.field, d.golden, d.recorded
                )?;
            }
        }
        for n in &self.notes {
            writeln!(f, "  note: {n}")?;
        }
        Ok(())
    }
}

/// What to change before replaying (to show that a changed parameter is caught).
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// Extra `name:=value` parameters per node name (`fly_plant` -> `model.aero_a:=...`).
    pub params: Vec<(String, String)>,
}

impl Overrides {
    /// The extra parameters of `node`.
    pub fn of(&self, node: &str) -> Vec<String> {
        self.params
            .iter()
            .filter(|(n, _)| n == node)
            .map(|(_, p)| p.clone())
            .collect()
    }
}

/// The fly the experiment put on the stand: the runner starts fly_plant with
/// `model_preset:=` the plan's `plant.model_preset` (default `paper`), over the parameter file.
/// The plan is the text of the bag's PLAN_START mark; None without one.
pub fn plan_plant_preset(rec: &Recording, setup: &Setup) -> Result<Option<String>, ReplayError> {
    use fly_msgs::fly::ExperimentEvent;
    let topic = setup.topic(&fly_msgs::topics::EXPERIMENT_EVENT);
    for (_, e) in rec.inputs_of::<ExperimentEvent>(&topic)? {
        if e.kind == ExperimentEvent::KIND_PLAN_START {
            return plant_preset_of(&e.detail)
                .map(Some)
                .map_err(|err| ReplayError::Config {
                    path: format!("{} (PLAN_START mark)", rec.dir.display()),
                    message: err.to_string(),
                });
        }
    }
    Ok(None)
}

/// `plant.model_preset` of a plan's YAML text (`paper` when the plan does not set it).
pub fn plant_preset_of(plan_yaml: &str) -> Result<String, serde_yaml::Error> {
    let plan: serde_yaml::Value = serde_yaml::from_str(plan_yaml)?;
    Ok(plan
        .get("plant")
        .and_then(|p| p.get("model_preset"))
        .and_then(serde_yaml::Value::as_str)
        .unwrap_or("paper")
        .to_string())
}

/// Replays every node of the recording in `dir` and compares its outputs.
pub fn check(dir: &Path, setup: &Setup, overrides: &Overrides) -> Result<Report, ReplayError> {
    let rec = Recording::open(dir)?;
    // The plan's plant first, so that an explicit override still wins.
    let mut with_plan = Overrides::default();
    if let Some(p) = plan_plant_preset(&rec, setup)? {
        with_plan
            .params
            .push(("fly_plant".into(), format!("model_preset:={p}")));
    }
    with_plan.params.extend(overrides.params.iter().cloned());
    let overrides = &with_plan;
    let mut report = Report::new(dir);
    // The controller first: its commands fill in those the bag lacks for the drive.
    let mut ctl = Report::new(dir);
    let commands = controller::replay(&rec, setup, overrides, &mut ctl)?;
    let blocks = drive::replay(&rec, setup, overrides, &mut report, &commands)?;
    let forces = plant::replay(&rec, setup, overrides, &mut report, &blocks)?;
    sensor::replay(&rec, setup, overrides, &mut report, &forces)?;
    estimator::replay(&rec, setup, overrides, &mut report)?;
    report.checks.extend(ctl.checks);
    report.notes.extend(ctl.notes);
    Ok(report)
}

/// Replays a golden bag of the manifest (paths relative to `root`).
pub fn check_golden(
    root: &Path,
    manifest: &Manifest,
    name: &str,
    overrides: &Overrides,
) -> Result<Report, ReplayError> {
    let g = manifest.get(name)?;
    let setup = Setup::new(root, &manifest.params_file, &manifest.namespace)?;
    check(&root.join(manifest.bag_dir(g)), &setup, overrides)
}

fn params_error(node: &str, e: impl fmt::Display) -> ReplayError {
    ReplayError::Params {
        node: node.to_string(),
        message: format!("{e:#}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plans_plant_preset_defaults_to_paper() {
        assert_eq!(
            plant_preset_of("name: a\nplant: {model_preset: fig9}\n").unwrap(),
            "fig9"
        );
        assert_eq!(plant_preset_of("name: a\n").unwrap(), "paper");
        assert!(plant_preset_of("name: [").is_err());
    }
}
