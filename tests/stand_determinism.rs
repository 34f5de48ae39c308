//! One stand time (docs/stand-time.md): `flystand experiment` in lockstep (the default) run twice
//! on the real node set, the second time with both cores kept busy by two other processes,
//! records the same messages on every stand topic, byte for byte and at the same log times, and
//! writes the same report. So does the stand composed into one process (`--composed`,
//! docs/composition.md) against the stand as separate processes. Run inside a private network
//! namespace:
//! `unshare -n sh -c 'ip link set lo up && cargo test --test stand_determinism'`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use harness::stand_set;

/// The stand's topics whose records must agree (resolved in `/fly`).
const TOPICS: [&str; 14] = [
    "/fly/drive/samples",
    "/fly/drive/command",
    "/fly/wing_angle",
    "/fly/wing_forces",
    "/fly/body_torque",
    "/fly/stroke",
    "/fly/controller/status",
    "/fly/drive/state",
    "/fly/torque_sensor/status",
    "/fly/experiment/event",
    "/fly/torque_setpoint",
    "/fly/actuator_setpoint",
    "/tf",
    "/tf_static",
];

/// Processes that keep the cores busy; killed when dropped.
struct Busy(Vec<Child>);

impl Busy {
    fn start(n: usize) -> Busy {
        Busy(
            (0..n)
                .map(|_| {
                    Command::new("sh")
                        .args(["-c", "while :; do :; done"])
                        .stdin(Stdio::null())
                        .spawn()
                        .expect("busy loop")
                })
                .collect(),
        )
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Runs `plan` with `flystand experiment [extra]` into `out` (each run well under 3 min).
fn run(plan: &str, out: &Path, name: &str, extra: &[&str]) {
    let params = stand_set::params_file();
    stand_set::run_experiment(name, plan, out, &params, extra, Duration::from_secs(170));
}

/// Per topic: the (log time, CDR bytes) of every message, in bag order.
type Record = BTreeMap<String, Vec<(u64, Vec<u8>)>>;

/// A recorded message as `flystand bag echo` shows it (for a failure's message).
fn shown(topic: &str, m: Option<&(u64, Vec<u8>)>) -> String {
    let Some((t, data)) = m else {
        return "(none)".to_string();
    };
    let ty = fly_msgs::topics::ALL
        .iter()
        .find(|x| x.name == topic || topic.ends_with(&format!("/{}", x.name)))
        .map(|x| x.type_name);
    let text = ty
        .and_then(|ty| fly_msgs::dynamic::decode(ty, data).ok())
        .map(|v| v.to_json().to_string())
        .unwrap_or_else(|| format!("{data:?}"));
    format!("[log {t}] {text}")
}

fn record(bag: &Path) -> Record {
    let reader = fly_recorder::BagReader::open(bag).expect("open bag");
    let mut r: Record = TOPICS.iter().map(|t| (t.to_string(), Vec::new())).collect();
    let filter = fly_recorder::MessageFilter::topics(TOPICS);
    for m in reader.messages(&filter).expect("messages") {
        let m = m.expect("message");
        if let Some(v) = r.get_mut(&*m.topic) {
            v.push((m.log_time_ns, m.data.to_vec()));
        }
    }
    for v in r.values_mut() {
        // Messages at one log time keep their publisher's order; the bag's order among
        // topics is the recorder's (per topic it is the writer's order).
        v.sort_by_key(|(t, _)| *t);
    }
    r
}

fn assert_same_record(a: &Record, b: &Record) {
    for t in TOPICS {
        let (x, y) = (&a[t], &b[t]);
        assert!(!x.is_empty(), "{t}: nothing recorded");
        let first_diff = x.iter().zip(y.iter()).position(|(p, q)| p != q);
        let first_diff = first_diff.or((x.len() != y.len()).then(|| x.len().min(y.len())));
        if let Some(i) = first_diff {
            panic!(
                "{t}: the runs differ ({} vs {} messages); first difference at #{i}:\n  one: {}\n  two: {}\n  next one: {}\n  next two: {}",
                x.len(),
                y.len(),
                shown(t, x.get(i)),
                shown(t, y.get(i)),
                shown(t, x.get(i + 1)),
                shown(t, y.get(i + 1)),
            );
        }
    }
}

fn assert_same_file(a: &Path, b: &Path) {
    let x = std::fs::read(a).unwrap_or_else(|e| panic!("{}: {e}", a.display()));
    let y = std::fs::read(b).unwrap_or_else(|e| panic!("{}: {e}", b.display()));
    assert!(
        x == y,
        "{} and {} differ:\n{}\n---\n{}",
        a.display(),
        b.display(),
        String::from_utf8_lossy(&x),
        String::from_utf8_lossy(&y)
    );
}

fn twice_alike(plan: &str, name: &str) {
    alike(plan, name, &[], &[]);
}

/// Runs `plan` with `one` (idle machine), then with `two` (both cores kept busy): the same
/// record and report.
fn alike(plan: &str, name: &str, one_args: &[&str], two_args: &[&str]) {
    // Kept after a failure (target/tmp/NAME) for `flystand bag info`/`echo`; removed after a pass.
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).unwrap();
    // Both runs write to the same folder (the controller names its torque map file by path in
    // controller/status), moved aside after each.
    let (out, one, two) = (tmp.join("run"), tmp.join("one"), tmp.join("two"));
    run(plan, &out, &format!("{name}_idle"), one_args);
    std::fs::rename(&out, &one).unwrap();
    {
        let _busy = Busy::start(2);
        run(plan, &out, &format!("{name}_busy"), two_args);
    }
    std::fs::rename(&out, &two).unwrap();
    assert_same_record(&record(&one.join("bag")), &record(&two.join("bag")));
    assert_same_file(&one.join("report.md"), &two.join("report.md"));
    assert_same_file(&one.join("analysis.json"), &two.join("analysis.json"));
    let report = std::fs::read_to_string(one.join("report.md")).unwrap();
    assert!(report.contains("Clock mode `lockstep`"), "{report}");
    // The wall time goes to timing.json, apart from the report.
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(two.join("timing.json")).unwrap()).unwrap();
    for k in ["wall_s", "stand_s", "real_time_factor_achieved"] {
        assert!(timing[k].as_f64().is_some_and(|v| v > 0.0), "{k}: {timing}");
    }
    if two_args.contains(&"--composed") {
        // In process nothing can be lost: no setpoint needed sending again (the experiment
        // sends the first once the controller's own readers are there, not just any reader).
        assert_eq!(timing["setpoints_resent"], 0, "{timing}");
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn the_smoke_plan_records_alike_on_an_idle_and_a_busy_machine() {
    twice_alike("config/experiments/smoke.yaml", "determinism_smoke");
}

#[test]
fn a_closed_loop_plan_records_alike_on_an_idle_and_a_busy_machine() {
    twice_alike(
        "config/experiments/closed_loop_short.yaml",
        "determinism_closed_loop",
    );
}

#[test]
fn a_composed_stand_records_what_separate_processes_record() {
    // The nodes, the recorder and the experiment in one process (fly_container), on a busy
    // machine, against the node processes on an idle one.
    alike(
        "config/experiments/closed_loop_short.yaml",
        "determinism_composed",
        &[],
        &["--composed"],
    );
}
