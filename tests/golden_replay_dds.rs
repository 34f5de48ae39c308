//! Golden bags replayed over DDS (issue #6 item 6(b)): for each golden bag, the nodes downstream
//! of the drive run as separate processes (plant, torque sensor, estimator, controller, with the
//! parameters the recording used: bags/golden.yaml's parameter file and namespace), the recorder
//! records their outputs, `flystand bag play` plays the bag's inputs into them (the drive's
//! `drive/samples` and `drive/state` instead of a drive, and the experiment's tare, setpoints and
//! actuator commands) once every played topic's readers are matched, and the new recording's
//! outputs are compared with the golden bag's within the tolerances of bags/README.md ("DDS
//! replay tolerances", [`TOLERANCES`] here). A failure names topic, field, time and both values.
//!
//! Run inside a private network namespace (scripts/test does):
//! `unshare -n sh -c 'ip link set lo up && cargo test --offline --test golden_replay_dds'`.

mod harness;

use std::path::{Path, PathBuf};
use std::time::Duration;

use fly_recorder::BagReader;
use harness::replay::{compare, Tolerance, TopicCheck};
use harness::stand_set::{self, listed_counts};
use harness::{bin_path, repo_root, wait_until, Stand};

/// Inputs of the replayed nodes, played from the bag when it holds them.
const INPUTS: [&str; 5] = [
    "/fly/drive/samples",
    "/fly/drive/state",
    "/fly/torque_sensor/tare",
    "/fly/torque_setpoint",
    "/fly/actuator_setpoint",
];

/// Readers each played topic needs before the first message: drive/samples feeds the plant and
/// the estimator (`phase_from_drive`), every other input one node.
const WAIT_FOR: [&str; 2] = ["1", "/fly/drive/samples=2"];

/// The nodes started (the drive is replaced by the bag).
const NODES: [&str; 4] = [
    "fly_plant",
    "fly_torque_sensor",
    "fly_estimator",
    "fly_controller",
];

/// (topic, writers, readers) the set must show in discovery before playing: every link between
/// the nodes and from them to the recorder.
const LINKS: [(&str, usize, usize); 5] = [
    ("/fly/wing_angle", 1, 2),
    ("/fly/wing_forces", 1, 2),
    ("/fly/body_torque", 1, 2),
    ("/fly/stroke", 1, 2),
    ("/fly/controller/status", 1, 1),
];

/// A torque-sensor tare averages the `tare_samples` (100) raw readings after the tare message
/// arrives; in a replay it arrives a few samples earlier or later in the wing_forces stream
/// than in the recording (wall-clock arrival), so every reading after it is offset by the
/// difference of two 100-sample means of the resting sensor's noise: for a shift of up to 5
/// samples about 5 * 2 * 4 sigma / 100, plus one quantization step the offset can flip.
/// Torque: sigma 10 nN m, step 4.5 nN m -> 1e-8 N m. Lift: sigma 0.5 uN, step 0.1 uN -> 3e-7 N.
const TARE_TORQUE_NM: f64 = 1e-8;
const TARE_LIFT_N: f64 = 3e-7;

/// Nothing: an exact topic.
const EXACT: Tolerance = Tolerance {
    topic: "",
    abs: 0.0,
    rel: 0.0,
    unpaired: 0,
    skip: &[],
    fields: &[],
    racy: &[],
    racy_fraction: 0.0,
};

/// The compared outputs and their tolerances; the reasons are in bags/README.md.
pub const TOLERANCES: [Tolerance; 4] = [
    // A pure function of the drive/samples stream and the plant's parameters: exact.
    Tolerance {
        topic: "/fly/wing_angle",
        ..EXACT
    },
    Tolerance {
        topic: "/fly/wing_forces",
        ..EXACT
    },
    // The sensor model is a function of the wing_forces stream and its seed; the tare is not.
    Tolerance {
        topic: "/fly/body_torque",
        fields: &[
            ("wrench.force", TARE_LIFT_N),
            ("wrench.torque", TARE_TORQUE_NM),
        ],
        ..EXACT
    },
    // Cycle means of body_torque (the tare offsets), and the drive phase: computed when the
    // wing sample closing a stroke is handled, over the drive samples handled by then; the
    // estimator's biased select! handles a waiting wing sample before a waiting drive block,
    // so under load the block covering the stroke's end can come after it and the phase
    // differs (measured: 1-9% of strokes on an idle machine, 17% with both cores busy). Up to
    // 30% of strokes may: a systematic phase error would show in nearly all of them.
    Tolerance {
        topic: "/fly/stroke",
        fields: &[
            ("lift_n", TARE_LIFT_N),
            ("torque_yaw_nm", TARE_TORQUE_NM),
            ("torque_pitch_nm", TARE_TORQUE_NM),
        ],
        racy: &["left.phase_rad", "right.phase_rad"],
        racy_fraction: 0.3,
        ..EXACT
    },
];

/// controller/status, compared for bags recorded with the controller in open loop only: in a
/// closed-loop recording the experiment restarts the controller (open loop, then closed loop
/// from a point the bag does not mark), so the PI state of a controller fed one pass of the
/// bag differs. In open loop a status reports the last actuator_setpoint received before the
/// stroke: one arriving during that stroke (wall-clock order of two processes) makes the
/// command fields of that one status differ. Up to 10% of statuses may.
pub const CONTROLLER_OPEN_LOOP: Tolerance = Tolerance {
    topic: "/fly/controller/status",
    racy: &["command_", "feedback_", "feedforward_"],
    racy_fraction: 0.1,
    ..EXACT
};

/// The tolerances of a bag whose controller ran in `mode`.
fn tolerances(mode: &str) -> Vec<Tolerance> {
    let mut v = TOLERANCES.to_vec();
    if mode == "open_loop" {
        v.push(CONTROLLER_OPEN_LOOP);
    }
    v
}

/// The parameter file and namespace the golden bags were recorded with (bags/golden.yaml).
fn manifest() -> (PathBuf, String) {
    let path = repo_root().join("bags/golden.yaml");
    let text =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    let doc: serde_yaml::Value =
        serde_yaml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let params = doc
        .get("params_file")
        .and_then(|v| v.as_str())
        .unwrap_or("config/stand.yaml");
    let ns = doc
        .get("namespace")
        .and_then(|v| v.as_str())
        .unwrap_or(stand_set::NS);
    (repo_root().join(params), ns.to_string())
}

/// The plan that recorded bag `golden` (bags/golden.yaml), as YAML.
fn plan_of(golden: &Path) -> serde_yaml::Value {
    let name = golden
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or_default();
    let text = std::fs::read_to_string(repo_root().join("bags/golden.yaml")).expect("golden.yaml");
    let doc: serde_yaml::Value = serde_yaml::from_str(&text).expect("golden.yaml is YAML");
    let plan = doc
        .get("bags")
        .and_then(|b| b.as_sequence())
        .and_then(|b| {
            b.iter()
                .find(|e| e.get("name").and_then(|n| n.as_str()) == Some(name))
        })
        .and_then(|e| e.get("plan"))
        .and_then(|p| p.as_str())
        .unwrap_or_else(|| panic!("bags/golden.yaml has no plan for {name}"));
    let text = std::fs::read_to_string(repo_root().join(plan))
        .unwrap_or_else(|e| panic!("read {plan}: {e}"));
    serde_yaml::from_str(&text).unwrap_or_else(|e| panic!("{plan}: {e}"))
}

/// The controller mode of the recording: the experiment runs it `open_loop` for sweeps and
/// restarts it `closed_loop` for a closed-loop section.
fn controller_mode(golden: &Path) -> &'static str {
    let closed = plan_of(golden)
        .get("sections")
        .and_then(|s| s.as_sequence())
        .is_some_and(|s| s.iter().any(|x| x.get("closed_loop").is_some()));
    if closed {
        "closed_loop"
    } else {
        "open_loop"
    }
}

/// Replays `golden` into the node set; returns the recording of their outputs.
fn replay(stand: &mut Stand, golden: &Path, tolerances: &[Tolerance]) -> PathBuf {
    let (params, ns) = manifest();
    assert_eq!(
        ns,
        stand_set::NS,
        "the tolerances name topics in {}",
        stand_set::NS
    );
    let reader = BagReader::open(golden).unwrap_or_else(|e| panic!("{}: {e}", golden.display()));
    let in_bag: Vec<String> = reader.topics().iter().map(|t| t.name.clone()).collect();
    let played: Vec<&str> = INPUTS
        .iter()
        .copied()
        .filter(|t| in_bag.iter().any(|n| n == t))
        .collect();
    assert!(
        played.contains(&"/fly/drive/samples"),
        "{} holds no drive/samples; topics: {in_bag:?}",
        golden.display()
    );
    let bag_s = reader
        .time_range()
        .map_or(0.0, |(a, b)| (b - a) as f64 * 1e-9);
    drop(reader);

    let node_args = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = vec![
            "--ros-args".into(),
            "-r".into(),
            format!("__ns:={ns}"),
            "--params-file".into(),
            params.display().to_string(),
        ];
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let mode = format!("mode:={}", controller_mode(golden));
    for n in NODES {
        let args = if n == "fly_controller" {
            node_args(&["-p", &mode])
        } else {
            node_args(&[])
        };
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        stand.spawn(n, bin_path(n), &refs);
    }
    let out = stand.dir.path().join("replayed");
    let mut outputs: Vec<&str> = tolerances.iter().map(|t| t.topic).collect();
    outputs.push(CONTROLLER_OPEN_LOOP.topic);
    outputs.dedup();
    let mut rec_args: Vec<String> = vec!["-o".into(), out.display().to_string()];
    rec_args.extend(outputs.iter().map(|s| s.to_string()));
    rec_args.extend(node_args(&[]));
    let refs: Vec<&str> = rec_args.iter().map(String::as_str).collect();
    stand
        .spawn("fly_recorder", bin_path("fly_recorder"), &refs)
        .wait_log(Duration::from_secs(30), "recording ")
        .unwrap();

    // Every link between the nodes and to the recorder discovered (from this process).
    let graph = harness::graph::Graph::new(stand.domain_id);
    wait_until(Duration::from_secs(30), "the node set's links", || {
        LINKS
            .iter()
            .all(|(t, w, r)| graph.writers(t) >= *w && graph.readers(t) >= *r)
    })
    .unwrap_or_else(|e| {
        panic!(
            "{e}: {:?}",
            LINKS
                .iter()
                .map(|(t, _, _)| (t, graph.writers(t), graph.readers(t)))
                .collect::<Vec<_>>()
        )
    });
    stand.assert_all_running();

    // Play the inputs once their readers are matched.
    let golden_s = golden.display().to_string();
    let mut play: Vec<&str> = vec!["bag", "play", &golden_s, "--delay", "0"];
    play.push("--disable-keyboard-controls");
    // The golden recorder joined late: its bag holds the drive's first blocks out of send order.
    play.extend(["--message-order", "sent"]);
    play.push("--topics");
    play.extend(played.iter().copied());
    play.push("--wait-for-subscribers");
    play.extend(WAIT_FOR);
    let player = stand.spawn("player", bin_path("flystand"), &play);
    let st = player
        .wait_exit(Duration::from_secs_f64(bag_s * 3.0 + 60.0))
        .unwrap();
    assert!(st.success(), "bag play exited with {st}:\n{}", player.log());

    // The recorder has the outputs once it lists as many as the golden holds (or they stop).
    let golden_counts = listed_counts(golden);
    let mut last = (listed_counts(&out), std::time::Instant::now());
    let _ = wait_until(Duration::from_secs(30), "the replayed outputs", || {
        let now = listed_counts(&out);
        let all = outputs.iter().all(|t| {
            now.get(*t).copied().unwrap_or(0) >= golden_counts.get(*t).copied().unwrap_or(0)
        });
        if now != last.0 {
            last = (now, std::time::Instant::now());
        }
        // Nothing new for 3 s after the player ended: the nodes have said everything.
        all || last.1.elapsed() > Duration::from_secs(3)
    });
    let rec = stand.proc("fly_recorder");
    rec.signal(libc::SIGINT);
    let st = rec.wait_exit(Duration::from_secs(30)).unwrap();
    assert!(st.success(), "fly_recorder exited with {st}");
    out
}

fn check(name: &str) -> Vec<TopicCheck> {
    // FLYSTAND_GOLDEN_DIR: another folder of bags with the golden names (e.g. fresh recordings).
    let dir = std::env::var_os("FLYSTAND_GOLDEN_DIR")
        .map_or_else(|| repo_root().join("bags"), PathBuf::from);
    let golden = dir.join(name);
    assert!(
        golden.join("metadata.yaml").exists(),
        "golden bag {} is missing (bags/golden.yaml; `flystand bag bless` records it)",
        golden.display()
    );
    let mut stand = Stand::new(&format!("replay_{name}"));
    let tols = tolerances(controller_mode(&golden));
    let out = replay(&mut stand, &golden, &tols);
    let checks = compare(&golden, &out, &tols).unwrap_or_else(|e| panic!("{e}"));
    let text: Vec<String> = checks.iter().map(|c| c.to_string()).collect();
    eprintln!("{name}:\n  {}", text.join("\n  "));
    for c in &checks {
        let nonzero: Vec<String> = c
            .field_max
            .iter()
            .filter(|(_, d)| **d > 0.0)
            .map(|(f, d)| format!("{f} {d:.3e}"))
            .collect();
        if !nonzero.is_empty() {
            eprintln!("  {} max |diff| per field: {}", c.topic, nonzero.join(", "));
        }
    }
    let failed: Vec<&String> = checks
        .iter()
        .zip(&text)
        .filter(|(c, _)| !c.passed())
        .map(|(_, t)| t)
        .collect();
    assert!(
        failed.is_empty(),
        "DDS replay of bags/{name} differs from the golden outputs beyond the tolerances \
         (bags/README.md):\n  {}",
        failed
            .iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>()
            .join("\n  ")
    );
    checks
}

/// One stand at a time (2 cores).
static ONE_STAND: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn nominal_80hz_replays_over_dds() {
    let _one = ONE_STAND.lock().unwrap_or_else(|e| e.into_inner());
    check("nominal_80hz");
}

#[test]
fn delta2_sweep_replays_over_dds() {
    let _one = ONE_STAND.lock().unwrap_or_else(|e| e.into_inner());
    check("delta2_sweep");
}

#[test]
fn yaw_step_closed_loop_replays_over_dds() {
    let _one = ONE_STAND.lock().unwrap_or_else(|e| e.into_inner());
    check("yaw_step_closed_loop");
}

/// Writes a bag with one body_torque message per `yaw` value (stamps 1 ms apart).
fn torque_bag(dir: &Path, yaw: &[f64]) {
    use fly_msgs::geometry_msgs::{Vector3, Wrench, WrenchStamped};
    let spec = fly_recorder::topics::select(&["body_torque".into()], stand_set::NS)
        .expect("table topic")
        .remove(0);
    let mut w = fly_recorder::BagWriter::create(dir, fly_recorder::WriterOptions::default())
        .expect("create bag");
    let id = w.add_topic(spec).expect("topic");
    for (i, z) in yaw.iter().enumerate() {
        let m = WrenchStamped {
            header: fly_msgs::std_msgs::Header {
                stamp: fly_msgs::builtin_interfaces::Time::from_secs_f64(i as f64 * 1e-3),
                frame_id: "body".into(),
            },
            wrench: Wrench {
                force: Vector3::default(),
                torque: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: *z,
                },
            },
        };
        let t = 1_000_000_000 + i as u64 * 1_000_000;
        w.write(id, t, t, &fly_msgs::cdr::encode(&m).expect("encode"))
            .expect("write");
    }
    w.finish().expect("finish");
}

#[test]
fn a_difference_beyond_the_tolerance_names_topic_field_time_and_both_values() {
    let tmp = tempfile::tempdir().unwrap();
    let (g, r) = (tmp.path().join("golden"), tmp.path().join("replayed"));
    torque_bag(&g, &[1e-6, 2e-6, 3e-6]);
    // Within the tare bound on message 0, beyond it on message 2; message 1 equal.
    torque_bag(
        &r,
        &[
            1e-6 + 0.5 * TARE_TORQUE_NM,
            2e-6,
            3e-6 + 3.0 * TARE_TORQUE_NM,
        ],
    );
    let checks = compare(&g, &r, &TOLERANCES[2..3]).unwrap();
    let c = &checks[0];
    assert!(!c.passed(), "{c}");
    assert_eq!((c.paired, c.differing), (3, 1), "{c}");
    let text = c.to_string();
    for part in [
        "/fly/body_torque",
        "wrench.torque.z",
        "t=0.002000 s",
        "golden 3e-6",
        "replayed 3.03",
    ] {
        assert!(text.contains(part), "{part:?} missing from: {text}");
    }
    // The same bag passes, and a message missing from the replay is counted.
    torque_bag(&tmp.path().join("short"), &[1e-6, 2e-6]);
    assert!(compare(&g, &g, &TOLERANCES[2..3]).unwrap()[0].passed());
    let short = compare(&g, &tmp.path().join("short"), &TOLERANCES[2..3]).unwrap();
    assert_eq!(short[0].excess_unpaired, 1, "{}", short[0]);
}
