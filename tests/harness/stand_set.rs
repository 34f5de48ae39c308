//! The real node set for the end-to-end tests and the stand benchmark: starting the nodes (one by
//! one, so a test can kill and restart any of them, or all through `flystand launch`), typed probes
//! and a test publisher on the topic table's names, the actuator limits the drive must enforce, and
//! per-process CPU and memory from `/proc`.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use fly_msgs::diagnostic_msgs::DiagnosticArray;
use fly_msgs::fly::{ActuatorSamples, DriveState};
use fly_msgs::topics::{self, Topic};
use fly_msgs::RosMessage;
use ros2_client::{MessageTypeName, Name};

use super::{bin_path, repo_root, wait_until, Probe, Proc, Stand};

/// The stand's nodes in `flystand launch`'s start order (the drive last: it is the clock).
pub const NODES: [&str; 6] = [
    "fly_plant",
    "fly_torque_sensor",
    "fly_estimator",
    "fly_controller",
    "fly_state_publisher",
    "fly_drive",
];

/// Panics unless every executable `flystand experiment` starts (the set and the recorder) is built.
pub fn assert_experiment_nodes_built() {
    for n in NODES.iter().chain(&["fly_recorder", "fly_container"]) {
        bin_path(n);
    }
}

/// The namespace the set runs in.
pub const NS: &str = topics::DEFAULT_NAMESPACE;

/// The stand's parameter file.
pub fn params_file() -> PathBuf {
    repo_root().join("config/stand.yaml")
}

/// Absolute name of a topic-table entry in [`NS`].
pub fn name(t: &Topic) -> String {
    t.resolve(NS)
}

/// ROS arguments every node gets: the parameter file, the namespace, then `extra`.
pub fn node_args(extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = vec![
        "--ros-args".into(),
        "-r".into(),
        format!("__ns:={NS}"),
        "--params-file".into(),
        params_file().display().to_string(),
    ];
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

/// Starts node executable `node` (a [`NODES`] entry) as child `name` with `extra` ROS arguments
/// (e.g. `["-p", "real_time_factor:=2.0"]`).
pub fn spawn_node<'a>(
    stand: &'a mut Stand,
    name: &str,
    node: &str,
    extra: &[&str],
) -> &'a mut Proc {
    let args = node_args(extra);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    stand.spawn(name, bin_path(node), &refs)
}

/// Starts the whole set, each node as its own child named after its executable; `extra(node)`
/// gives each node's extra ROS arguments.
pub fn spawn_set(stand: &mut Stand, extra: &dyn Fn(&str) -> Vec<String>) {
    for n in NODES {
        let e = extra(n);
        let refs: Vec<&str> = e.iter().map(String::as_str).collect();
        spawn_node(stand, n, n, &refs);
    }
}

/// Starts the set through `flystand launch` (child `launch`) with `extra` ROS arguments for every node.
pub fn launch<'a>(stand: &'a mut Stand, extra: &[&str]) -> &'a mut Proc {
    launch_with(stand, &[], extra)
}

/// Like [`launch`], with `options` for `flystand launch` itself (`--keystore DIR`,
/// `--nodes A,B`).
pub fn launch_with<'a>(stand: &'a mut Stand, options: &[&str], extra: &[&str]) -> &'a mut Proc {
    let exe_dir = bin_path("fly_drive")
        .parent()
        .expect("target/<profile>")
        .display()
        .to_string();
    let params = params_file().display().to_string();
    let mut args: Vec<&str> = vec![
        "launch",
        "--exe-dir",
        &exe_dir,
        "--params-file",
        &params,
        "--namespace",
        NS,
    ];
    args.extend_from_slice(options);
    args.push("--");
    args.extend_from_slice(extra);
    stand.spawn("launch", bin_path("flystand"), &args)
}

/// Starts Python peer `tests/python/<script>` (the venv's python, [`super::python`]) as child
/// `name` in the stand's domain and [`NS`] (`--domain D --ns NS`), with `args` after those.
pub fn spawn_python_peer<'a>(
    stand: &'a mut Stand,
    name: &str,
    script: &str,
    args: &[&str],
) -> &'a mut Proc {
    let script = repo_root().join("tests/python").join(script);
    let domain = stand.domain_id.to_string();
    let mut all = vec![
        script.to_str().expect("utf-8 path"),
        "--domain",
        &domain,
        "--ns",
        NS,
    ];
    all.extend_from_slice(args);
    stand.spawn(name, super::python(), &all)
}

/// A probe of a topic-table entry with its generated message type.
pub fn probe<T>(stand: &Stand, t: &Topic) -> Probe<T>
where
    T: RosMessage,
{
    assert!(
        t.carries::<T>(),
        "{} does not carry {}",
        t.name,
        T::TYPE_NAME
    );
    stand.probe::<T>(&name(t), T::PACKAGE, T::NAME)
}

/// The value of parameter `param` of node `node` in the parameter file: the node's own section
/// (`fly_drive:`, `/fly/fly_drive:`, `/**/fly_drive:`) over the `/**:` wildcard.
pub fn file_param(node: &str, param: &str) -> Option<serde_norway::Value> {
    let text = std::fs::read_to_string(params_file()).ok()?;
    let doc: serde_norway::Value = serde_norway::from_str(&text).ok()?;
    let map = doc.as_mapping()?;
    let mut found = None;
    for key in [
        "/**".to_string(),
        format!("/**/{node}"),
        node.to_string(),
        format!("{NS}/{node}"),
    ] {
        if let Some(v) = map
            .get(serde_norway::Value::String(key))
            .and_then(|s| s.get("ros__parameters"))
            .and_then(|p| p.get(param))
        {
            found = Some(v.clone());
        }
    }
    found
}

/// A numeric parameter of the file, or `default` when the file does not set it.
pub fn file_param_f64(node: &str, param: &str, default: f64) -> f64 {
    file_param(node, param)
        .and_then(|v| v.as_f64().or_else(|| v.as_i64().map(|i| i as f64)))
        .unwrap_or(default)
}

/// The actuator limits the drive enforces: Table I, narrowed by the drive's configured ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest |delta1| = amplitude + |offset| [m].
    pub power_m: f64,
    /// Largest |delta2|, |delta3| [m].
    pub control_m: f64,
    /// Power drive frequency range [Hz].
    pub frequency_min_hz: f64,
    pub frequency_max_hz: f64,
}

impl Limits {
    /// The limits of `config/stand.yaml`'s drive (core defaults where the file sets none), never
    /// wider than Table I.
    pub fn of_drive() -> Limits {
        let d = fly_cores::drive::Config::default();
        Limits {
            power_m: file_param_f64("fly_drive", "power_limit_m", d.power_limit_m)
                .min(fly_cores::drive::TABLE_I_POWER_LIMIT_M),
            control_m: file_param_f64("fly_drive", "control_limit_m", d.control_limit_m)
                .min(fly_cores::drive::TABLE_I_CONTROL_LIMIT_M),
            frequency_min_hz: file_param_f64("fly_drive", "frequency_min_hz", d.frequency_min_hz),
            frequency_max_hz: file_param_f64("fly_drive", "frequency_max_hz", d.frequency_max_hz),
        }
    }

    /// Every sample of a block within the limits (a relative 1e-12 for rounding), and the block
    /// well formed; the first violation otherwise.
    pub fn check_block(&self, b: &ActuatorSamples) -> Result<(), String> {
        let n = b.delta1_m.len();
        if b.delta2_m.len() != n || b.delta3_m.len() != n || n == 0 {
            return Err(format!(
                "block {} malformed: {} / {} / {} samples",
                b.first_index,
                n,
                b.delta2_m.len(),
                b.delta3_m.len()
            ));
        }
        let (p, c) = (self.power_m * (1.0 + 1e-12), self.control_m * (1.0 + 1e-12));
        for i in 0..n {
            let (d1, d2, d3) = (b.delta1_m[i], b.delta2_m[i], b.delta3_m[i]);
            if !(d1.abs() <= p && d2.abs() <= c && d3.abs() <= c) {
                return Err(format!(
                    "sample {} (block {} + {i}) outside the limits: delta1 {d1:e} m (|.| <= {:e}), \
                     delta2 {d2:e} m, delta3 {d3:e} m (|.| <= {:e})",
                    b.first_index + i as u64,
                    b.first_index,
                    self.power_m,
                    self.control_m
                ));
            }
        }
        Ok(())
    }

    /// Present and target values of a drive state within the limits.
    pub fn check_state(&self, s: &DriveState) -> Result<(), String> {
        let (p, c) = (self.power_m * (1.0 + 1e-12), self.control_m * (1.0 + 1e-12));
        let f_ok = |f: f64| {
            f >= self.frequency_min_hz * (1.0 - 1e-12) && f <= self.frequency_max_hz * (1.0 + 1e-12)
        };
        let checks = [
            (
                "power_amplitude_m + |power_offset_m|",
                s.power_amplitude_m + s.power_offset_m.abs() <= p,
            ),
            ("power_amplitude_m >= 0", s.power_amplitude_m >= 0.0),
            ("delta2_m", s.delta2_m.abs() <= c),
            ("delta3_m", s.delta3_m.abs() <= c),
            ("power_frequency_hz", f_ok(s.power_frequency_hz)),
            (
                "target amplitude + |offset|",
                s.target_power_amplitude_m + s.target_power_offset_m.abs() <= p,
            ),
            ("target_delta2_m", s.target_delta2_m.abs() <= c),
            ("target_delta3_m", s.target_delta3_m.abs() <= c),
            (
                "target_power_frequency_hz",
                f_ok(s.target_power_frequency_hz),
            ),
        ];
        for (what, ok) in checks {
            if !ok {
                return Err(format!(
                    "drive state outside the limits {self:?} ({what}): {s:?}"
                ));
            }
        }
        Ok(())
    }
}

/// Asserts that every block and drive state received so far is within `limits`; returns how many
/// of each were checked.
pub fn assert_within_limits(
    limits: &Limits,
    samples: &Probe<ActuatorSamples>,
    states: &Probe<DriveState>,
) -> (usize, usize) {
    let nb = samples.with(|m| {
        for (_, b) in m {
            if let Err(e) = limits.check_block(b) {
                panic!("{e}");
            }
        }
        m.len()
    });
    let ns = states.with(|m| {
        for (_, s) in m {
            if let Err(e) = limits.check_state(s) {
                panic!("{e}");
            }
        }
        m.len()
    });
    (nb, ns)
}

/// The latest value of key `key` in the `/diagnostics` status whose name contains `node`.
pub fn diagnostic_value(diag: &Probe<DiagnosticArray>, node: &str, key: &str) -> Option<String> {
    diag.with(|m| {
        m.iter().rev().find_map(|(_, a)| {
            a.status
                .iter()
                .filter(|s| s.name.contains(node))
                .find_map(|s| {
                    s.values
                        .iter()
                        .find(|kv| kv.key == key)
                        .map(|kv| kv.value.clone())
                })
        })
    })
}

/// Every key/value of the latest `/diagnostics` status of `node` (for messages on failure).
pub fn diagnostic_values(diag: &Probe<DiagnosticArray>, node: &str) -> BTreeMap<String, String> {
    diag.with(|m| {
        m.iter()
            .rev()
            .find_map(|(_, a)| a.status.iter().find(|s| s.name.contains(node)).cloned())
            .map(|s| s.values.into_iter().map(|kv| (kv.key, kv.value)).collect())
            .unwrap_or_default()
    })
}

/// A ros2-client publisher in a background thread (reliable, volatile, keep-last `depth`).
pub struct TestPublisher<T> {
    pub topic: String,
    tx: tokio::sync::mpsc::UnboundedSender<T>,
    matched: Arc<AtomicUsize>,
    published: Arc<AtomicUsize>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl<T: RosMessage> TestPublisher<T> {
    /// A publisher of topic-table entry `t` in `stand`'s domain with `t`'s depth.
    pub fn on(stand: &Stand, t: &Topic) -> TestPublisher<T> {
        assert!(
            t.carries::<T>(),
            "{} does not carry {}",
            t.name,
            T::TYPE_NAME
        );
        let depth = match t.qos.history {
            topics::History::KeepLast(d) => d as usize,
            _ => 100,
        };
        TestPublisher::new(stand.domain_id, &name(t), depth)
    }

    /// A publisher of absolute topic `topic`.
    pub fn new(domain_id: u16, topic: &str, depth: usize) -> TestPublisher<T> {
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<T>();
        let matched = Arc::new(AtomicUsize::new(0));
        let published = Arc::new(AtomicUsize::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let (m, p, s) = (matched.clone(), published.clone(), stop.clone());
        let topic_s = topic.to_string();
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let thread = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .expect("tokio runtime");
            rt.block_on(async move {
                let (_ctx, mut node) = super::probe::test_node(domain_id, "test_pub");
                let (ns, base) = super::probe::split_topic(&topic_s);
                let qos = ros2_client::QosProfile::publisher_default()
                    .reliability_reliable(ros2_client::qos::WhenFull::DEFAULT)
                    .history(ros2_client::qos::History::KeepLast { depth });
                let t = node
                    .create_topic(
                        &Name::new(&ns, &base).expect("topic name"),
                        MessageTypeName::new(T::PACKAGE, T::NAME),
                        &qos,
                    )
                    .expect("topic");
                let publisher = node
                    .create_publisher::<T>(&t, Some(qos))
                    .expect("publisher");
                tokio::spawn(node.spinner().expect("spinner").spin());
                let _ = ready_tx.send(());
                while !s.load(Ordering::Relaxed) {
                    m.store(publisher.get_subscription_count(&node), Ordering::Relaxed);
                    match tokio::time::timeout(Duration::from_millis(10), rx.recv()).await {
                        Ok(Some(msg)) => {
                            if publisher.async_publish(msg).await.is_ok() {
                                p.fetch_add(1, Ordering::SeqCst);
                            }
                        }
                        Ok(None) => break,
                        Err(_) => {}
                    }
                }
            });
        });
        ready_rx
            .recv_timeout(Duration::from_secs(10))
            .expect("test publisher did not start");
        TestPublisher {
            topic: topic.to_string(),
            tx,
            matched,
            published,
            stop,
            thread: Some(thread),
        }
    }

    /// Waits until at least `n` DDS readers are matched.
    pub fn wait_matched(&self, n: usize, timeout: Duration) -> Result<Duration, String> {
        let what = format!("{n} reader(s) of {}", self.topic);
        wait_until(timeout, &what, || self.matched.load(Ordering::Relaxed) >= n)
    }

    /// Queues `msg` and waits (up to 5 s) until it has been written.
    pub fn publish(&self, msg: T) {
        let before = self.published.load(Ordering::SeqCst);
        self.tx.send(msg).expect("test publisher thread gone");
        wait_until(
            Duration::from_secs(5),
            &format!("a write on {}", self.topic),
            || self.published.load(Ordering::SeqCst) > before,
        )
        .unwrap_or_else(|e| panic!("{e}"));
    }
}

impl<T> Drop for TestPublisher<T> {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// CPU time and memory of one process, from `/proc/<pid>/stat` and `/proc/<pid>/status`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcSample {
    /// utime + stime of the process and its threads [s].
    pub cpu_s: f64,
    /// Resident set size [bytes].
    pub rss_bytes: u64,
}

/// Reads `/proc/<pid>`; `None` if the process is gone.
pub fn proc_sample(pid: u32) -> Option<ProcSample> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the parenthesised command (which may contain spaces): state is field 3.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime are fields 14 and 15 (1-based, counting pid and comm): indices 11, 12 here.
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    let tck = nix::unistd::sysconf(nix::unistd::SysconfVar::CLK_TCK)
        .ok()
        .flatten()
        .unwrap_or(100) as f64;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let rss_kb: u64 = status
        .lines()
        .find(|l| l.starts_with("VmRSS:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())?;
    Some(ProcSample {
        cpu_s: (utime + stime) / tck,
        rss_bytes: rss_kb * 1024,
    })
}

/// Starts `fly_recorder` as child `fly_recorder`, recording `topics` (every topic of the table
/// when empty) into `bag`, in [`NS`]; waits until its subscriptions exist (its "recording" line).
pub fn spawn_recorder<'a>(
    stand: &'a mut Stand,
    bag: &std::path::Path,
    topics: &[&str],
) -> &'a mut Proc {
    let mut args: Vec<String> = vec!["-o".into(), bag.display().to_string()];
    if topics.is_empty() {
        args.push("-a".into());
    } else {
        args.extend(topics.iter().map(|t| t.to_string()));
    }
    args.extend(node_args(&[]));
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let p = stand.spawn("fly_recorder", bin_path("fly_recorder"), &refs);
    p.wait_log(Duration::from_secs(30), "recording ")
        .unwrap_or_else(|e| panic!("{e}\n{}", p.log()));
    p
}

/// Per-topic totals of the `published N on TOPIC` lines a node logs at shutdown (summed over
/// the lines, so several logs can be concatenated).
pub fn published_counts(log: &str) -> BTreeMap<String, u64> {
    let mut out = BTreeMap::new();
    for line in log.lines() {
        let Some(rest) = line.split("]: published ").nth(1) else {
            continue;
        };
        if let Some((n, topic)) = rest.split_once(" on ") {
            if let Ok(n) = n.trim().parse::<u64>() {
                *out.entry(topic.trim().to_string()).or_insert(0) += n;
            }
        }
    }
    out
}

/// Message count per topic listed in a bag's metadata.yaml (rewritten while recording).
pub fn listed_counts(bag: &std::path::Path) -> BTreeMap<String, u64> {
    fly_recorder::BagMetadata::read_dir(bag).map_or_else(
        |_| BTreeMap::new(),
        |m| {
            m.topics_with_message_count
                .iter()
                .map(|t| (t.topic_metadata.name.clone(), t.message_count))
                .collect()
        },
    )
}

/// Runs `flystand experiment PLAN --out OUT --params-file PARAMS EXTRA...` in a stand of its own
/// (`name`); panics with its log unless it completes within `timeout`.
pub fn run_experiment(
    name: &str,
    plan: &str,
    out: &std::path::Path,
    params_file: &std::path::Path,
    extra: &[&str],
    timeout: Duration,
) {
    assert_experiment_nodes_built();
    let mut stand = Stand::new(name);
    let mut args = vec![
        "experiment".to_string(),
        repo_root().join(plan).display().to_string(),
        "--out".into(),
        out.display().to_string(),
        "--params-file".into(),
        params_file.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let p = stand.spawn("flystand", bin_path("flystand"), &args);
    let status = p
        .wait_exit(timeout)
        .unwrap_or_else(|e| panic!("{name}: {e}\n{}", p.log()));
    let log = p.log();
    assert!(status.success(), "{name} failed:\n{log}");
    assert!(log.contains("experiment complete"), "{name}:\n{log}");
}

/// `config/stand.yaml` with fly_drive's `name: value` set, written into `dir`.
pub fn params_with_drive(dir: &std::path::Path, name: &str, value: &str) -> PathBuf {
    let text = std::fs::read_to_string(params_file()).expect("config/stand.yaml");
    let head = "fly_drive:\n  ros__parameters:\n";
    assert!(
        text.contains(head),
        "config/stand.yaml has no fly_drive section"
    );
    // Any line of the file setting it already goes (the parameter is fly_drive's alone).
    let key = format!("    {name}:");
    let text: String = text
        .lines()
        .filter(|l| !l.starts_with(&key))
        .map(|l| format!("{l}\n"))
        .collect();
    let text = text.replacen(head, &format!("{head}    {name}: {value}\n"), 1);
    let p = dir.join(format!("stand_{name}_{value}.yaml"));
    std::fs::write(&p, text).expect("write parameter file");
    p
}

/// The reliable topics of the table that `published` (summed `published N on TOPIC` lines)
/// names, with their counts; `stand/progress` is left out (not recorded by `-a`).
pub fn reliable_published(published: &BTreeMap<String, u64>) -> Vec<(String, u64)> {
    topics::ALL
        .iter()
        .filter(|t| t.qos.reliability == topics::Reliability::Reliable)
        // Not recorded by `-a` (fly_recorder::topics::select): its batching is scheduling.
        .filter(|t| t.name != topics::STAND_PROGRESS.name)
        .filter_map(|t| {
            let n = name(t);
            published.get(&n).map(|c| (n, *c))
        })
        .collect()
}

/// `before_match TOPIC` of the bag's custom_data: messages published before the recorder was
/// matched with their writer.
fn before_match(meta: &fly_recorder::BagMetadata, topic: &str) -> Option<u64> {
    meta.custom_data
        .as_ref()
        .and_then(|d| d.get(&format!("before_match {topic}")))
        .and_then(|v| v.parse::<u64>().ok())
}

/// Waits (up to `timeout`) until the live bag lists every message of `reliable` but those
/// published before the recorder matched their writer.
pub fn wait_bag_lists_all(
    bag: &std::path::Path,
    reliable: &[(String, u64)],
    timeout: Duration,
) -> Result<Duration, String> {
    wait_until(timeout, "the bag to list every message", || {
        let Ok(m) = fly_recorder::BagMetadata::read_dir(bag) else {
            return false;
        };
        let l = listed_counts(bag);
        reliable
            .iter()
            .all(|(t, c)| l.get(t).copied().unwrap_or(0) + before_match(&m, t).unwrap_or(0) >= *c)
    })
}

/// Messages per topic in a finished bag's MCAP files, read back.
pub fn mcap_counts(bag: &std::path::Path) -> BTreeMap<String, u64> {
    let r = fly_recorder::BagReader::open(bag)
        .unwrap_or_else(|e| panic!("open {}: {e}", bag.display()));
    let mut out = BTreeMap::new();
    for m in r
        .messages(&fly_recorder::MessageFilter::default())
        .expect("messages")
    {
        let m = m.expect("message");
        *out.entry(m.topic.to_string()).or_insert(0u64) += 1;
    }
    out
}

/// Per reliable topic of a finished bag: a report line, and a failure line unless the bag's
/// count (metadata.yaml and the messages read back) plus those published before the recorder
/// matched equals the publishers' count with no sequence gap.
pub fn reliable_count_report(
    bag: &std::path::Path,
    reliable: &[(String, u64)],
) -> (Vec<String>, Vec<String>) {
    let meta = fly_recorder::BagMetadata::read_dir(bag).expect("metadata.yaml");
    let listed = listed_counts(bag);
    let read = mcap_counts(bag);
    let (mut report, mut bad) = (Vec::new(), Vec::new());
    for (t, c) in reliable {
        let (l, r) = (
            listed.get(t).copied().unwrap_or(0),
            read.get(t).copied().unwrap_or(0),
        );
        let early = before_match(&meta, t)
            .unwrap_or_else(|| panic!("no `before_match {t}` in the bag's custom_data"));
        let gaps = meta
            .custom_data
            .as_ref()
            .and_then(|m| m.get(&format!("dropped {t}")))
            .and_then(|v| v.parse().ok())
            .unwrap_or(u64::MAX);
        report.push(format!(
            "  {t}: published {c}, metadata.yaml {l}, read {r}, published before the recorder \
             matched {early}, sequence gaps {gaps}"
        ));
        if l != r || r + early != *c || gaps != 0 {
            bad.push(format!(
                "{t}: publishers sent {c} ({early} before the recorder was matched), the bag \
                 lists {l} and holds {r} readable, sequence gaps {gaps}"
            ));
        }
    }
    (report, bad)
}
