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
use flystand::replay::Manifest;
use harness::replay::{compare, stamp_of, Tolerance, TopicCheck};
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
    // Cycle means of body_torque (the tare offsets). The estimator waits for body_torque to
    // cover a cycle only `torque_wait_s` (0.1 s) of stand time, measured on the wing stream:
    // when the sensor process lags more (a loaded machine), the stroke goes out without its
    // torque means, so these fields may differ in up to 10% of the strokes (measured: none on
    // an idle machine, 6% with both cores busy). Every other field exact (the estimator waits
    // for the drive stream to pass a cycle's end before taking its phase).
    Tolerance {
        topic: "/fly/stroke",
        fields: &[
            ("lift_n", TARE_LIFT_N),
            ("torque_yaw_nm", TARE_TORQUE_NM),
            ("torque_pitch_nm", TARE_TORQUE_NM),
        ],
        racy: &["lift_n", "torque_yaw_nm", "torque_pitch_nm"],
        racy_fraction: 0.1,
        ..EXACT
    },
];

/// controller/status, compared for bags recorded with the controller in open loop only: in a
/// closed-loop recording the experiment restarts the controller (open loop, then closed loop
/// from a point the bag does not mark), so the PI state of a controller fed one pass of the
/// bag differs. In open loop a status reports the last actuator_setpoint received before the
/// stroke: one arriving during that stroke (wall-clock order of two processes) makes the
/// command fields of that one status differ; its measured torques are those of the stroke
/// (see there). Up to 20% of statuses may (both races together).
pub const CONTROLLER_OPEN_LOOP: Tolerance = Tolerance {
    topic: "/fly/controller/status",
    // The measured torques are the strokes' cycle means (the tare offsets).
    fields: &[
        ("measured_yaw_nm", TARE_TORQUE_NM),
        ("measured_pitch_nm", TARE_TORQUE_NM),
    ],
    racy: &["command_", "feedback_", "feedforward_", "measured_"],
    racy_fraction: 0.2,
    ..EXACT
};

/// Fields of `stroke` and `controller/status` that come from `body_torque`.
const FROM_SENSOR: &[&str] = &[
    "lift_n",
    "torque_yaw_nm",
    "torque_pitch_nm",
    "measured_yaw_nm",
    "measured_pitch_nm",
];

/// The tolerances of a bag whose controller ran in `mode`. With `sensor_late` (the recorded
/// torque sensor joined the plant's stream after its start: discovery), the sensor's seeded
/// noise sequence and dynamics started at a sample a replay cannot make it start at, so
/// `body_torque` and the fields computed from it are not compared (said in the output).
fn tolerances(mode: &str, sensor_late: bool) -> Vec<Tolerance> {
    let mut v = TOLERANCES.to_vec();
    if mode == "open_loop" {
        v.push(CONTROLLER_OPEN_LOOP);
    }
    if sensor_late {
        v.retain(|t| t.topic != "/fly/body_torque");
        for t in &mut v {
            if t.topic == "/fly/stroke" || t.topic == "/fly/controller/status" {
                t.skip = FROM_SENSOR;
            }
        }
    }
    v
}

/// How many wing_forces samples the recorded torque sensor missed at the start: those before
/// its first body_torque stamp (beyond one sensor period) after the first wing_forces stamp.
fn sensor_joined_late(golden: &Path) -> usize {
    let r = BagReader::open(golden).unwrap_or_else(|e| panic!("{}: {e}", golden.display()));
    let first = |topic: &str| -> Vec<i128> {
        let mut v: Vec<i128> = r
            .messages(&fly_recorder::MessageFilter::topics([topic]))
            .expect("messages")
            .filter_map(|m| m.ok().as_ref().and_then(stamp_of))
            .collect();
        v.sort();
        v
    };
    let (forces, torques) = (first("/fly/wing_forces"), first("/fly/body_torque"));
    let (Some(f0), Some(t0)) = (forces.first(), torques.first()) else {
        return 0;
    };
    let period_ns =
        (1e9 / stand_set::file_param_f64("fly_torque_sensor", "sample_rate_hz", 1000.0)) as i128;
    if t0 - f0 <= period_ns {
        0
    } else {
        forces.iter().filter(|s| *s < t0).count()
    }
}

/// The parameter file and namespace the golden bags were recorded with (bags/golden.yaml).
fn manifest() -> (PathBuf, String) {
    let m = Manifest::read(&repo_root()).unwrap_or_else(|e| panic!("{e}"));
    (repo_root().join(&m.params_file), m.namespace)
}

/// The plan that recorded bag `golden` (bags/golden.yaml), as YAML.
fn plan_of(golden: &Path) -> serde_yaml::Value {
    let name = golden
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or_default();
    let m = Manifest::read(&repo_root()).unwrap_or_else(|e| panic!("{e}"));
    let plan = &m.get(name).unwrap_or_else(|e| panic!("{e}")).plan;
    let text = std::fs::read_to_string(repo_root().join(plan))
        .unwrap_or_else(|e| panic!("read {}: {e}", plan.display()));
    serde_yaml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", plan.display()))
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

/// Writes the inputs to play into `out`: `golden`'s `topics`, each writer's messages in send
/// order (log time = send time, so the bag's order is the send order), and `drive/samples`
/// from the block the recorded plant started at: the plant in the recording joined the drive's
/// stream late (discovery) and started at rest with its first block, which its first
/// `wing_angle` stamp names; a plant fed earlier blocks would start differently.
fn inputs_bag(golden: &Path, topics: &[&str], out: &Path) -> PathBuf {
    let r = BagReader::open(golden).unwrap_or_else(|e| panic!("{}: {e}", golden.display()));
    let all: Vec<fly_recorder::BagMessage> = r
        .messages(&fly_recorder::MessageFilter::default())
        .expect("messages")
        .map(|m| m.expect("message"))
        .collect();
    let plant_start = all
        .iter()
        .filter(|m| &*m.topic == "/fly/wing_angle")
        .filter_map(stamp_of)
        .min()
        .unwrap_or_else(|| panic!("{} holds no wing_angle", golden.display()));
    let names: Vec<String> = topics.iter().map(|t| t.to_string()).collect();
    let specs = fly_recorder::topics::select(&names, stand_set::NS).expect("table topics");
    let mut w = fly_recorder::BagWriter::create(out, fly_recorder::WriterOptions::default())
        .expect("create the inputs bag");
    let ids: Vec<_> = specs
        .into_iter()
        .map(|s| (s.name.clone(), w.add_topic(s).expect("topic")))
        .collect();
    let mut msgs: Vec<&fly_recorder::BagMessage> = all
        .iter()
        .filter(|m| topics.contains(&&*m.topic))
        .filter(|m| {
            &*m.topic != "/fly/drive/samples" || stamp_of(m).is_some_and(|s| s >= plant_start)
        })
        .collect();
    msgs.sort_by_key(|m| m.publish_time_ns);
    let samples_id = ids
        .iter()
        .find(|(n, _)| n == "/fly/drive/samples")
        .expect("drive/samples")
        .1;
    for (t, data) in leading_blocks(&msgs, plant_start) {
        w.write(samples_id, t, t, &data).expect("write");
    }
    for m in msgs {
        let id = ids
            .iter()
            .find(|(n, _)| **n == *m.topic)
            .expect("topic id")
            .1;
        w.write(id, m.publish_time_ns, m.publish_time_ns, &m.data)
            .expect("write");
    }
    w.finish().expect("finish the inputs bag");
    out.to_path_buf()
}

/// The drive blocks between the plant's first one (`plant_start`, ns of stand time) and the
/// first one the recording holds (its recorder joined the drive even later than the plant):
/// reconstructed as copies of that first recorded block at earlier indices, which is exact
/// when it is constant (the drive at rest, as every recording starts: zero amplitude, controls
/// at neutral); otherwise none (the comparison then shows the plant's different start).
fn leading_blocks(msgs: &[&fly_recorder::BagMessage], plant_start: i128) -> Vec<(u64, Vec<u8>)> {
    use fly_msgs::fly::ActuatorSamples;
    let Some(first) = msgs.iter().find(|m| &*m.topic == "/fly/drive/samples") else {
        return Vec::new();
    };
    let b: ActuatorSamples = fly_msgs::cdr::decode(&first.data).expect("drive block");
    let constant = |v: &[f64]| v.windows(2).all(|w| w[0] == w[1]);
    let n = b.delta1_m.len() as u64;
    let block_ns = (n as f64 / b.sample_rate_hz * 1e9).round() as i128;
    let start = stamp_of(first).unwrap_or(plant_start);
    if !(constant(&b.delta1_m) && constant(&b.delta2_m) && constant(&b.delta3_m)) || block_ns <= 0 {
        return Vec::new();
    }
    let missing = ((start - plant_start) / block_ns).clamp(0, (b.first_index / n.max(1)) as i128);
    (1..=missing as u64)
        .rev()
        .map(|k| {
            let mut e = b.clone();
            e.first_index -= k * n;
            e.header.stamp = fly_msgs::builtin_interfaces::Time::from_secs_f64(
                e.first_index as f64 / e.sample_rate_hz,
            );
            let t = first.publish_time_ns - k * block_ns as u64;
            (t, fly_msgs::cdr::encode(&e).expect("encode"))
        })
        .collect()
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
    // Every output is recorded (the links below count the recorder), compared or not.
    let mut outputs: Vec<&str> = TOLERANCES.iter().map(|t| t.topic).collect();
    outputs.push(CONTROLLER_OPEN_LOOP.topic);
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
    let inputs = inputs_bag(golden, &played, &stand.dir.path().join("inputs"));
    let golden_s = inputs.display().to_string();
    let mut play: Vec<&str> = vec!["bag", "play", &golden_s, "--delay", "0"];
    play.push("--disable-keyboard-controls");
    // Already in send order (the golden recorder joined late: its bag holds the drive's first
    // blocks out of send order); kept explicit.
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
        let all = tolerances.iter().map(|t| t.topic).all(|t| {
            now.get(t).copied().unwrap_or(0) >= golden_counts.get(t).copied().unwrap_or(0)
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
    let late = sensor_joined_late(&golden);
    if late > 0 {
        eprintln!(
            "{name}: the recorded torque sensor joined {late} wing_forces sample(s) after the \
             plant's start: body_torque and the stroke/status fields from it are not compared"
        );
    }
    let tols = tolerances(controller_mode(&golden), late > 0);
    let out = replay(&mut stand, &golden, &tols);
    // A node's first outputs published before the replay's recorder was matched with it are
    // missing from the replay's bag (the recorder counts them: `before_match <topic>`): that
    // many golden messages may lack a partner; any other gap fails.
    let meta = fly_recorder::BagMetadata::read_dir(&out).expect("replayed metadata.yaml");
    let tols: Vec<Tolerance> = tols
        .into_iter()
        .map(|mut t| {
            let early = meta
                .custom_data
                .as_ref()
                .and_then(|c| c.get(&format!("before_match {}", t.topic)))
                .and_then(|v| v.parse::<usize>().ok())
                .unwrap_or(0);
            if early > 0 {
                eprintln!(
                    "{name}: {}: {early} published before the recorder matched",
                    t.topic
                );
            }
            t.unpaired += early;
            t
        })
        .collect();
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
