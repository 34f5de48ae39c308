//! Regression: every golden bag (recorded in lockstep) replayed in process through the pure
//! cores reproduces its recorded outputs bit for bit, message by message; a changed parameter
//! is caught and named (topic, message index, stamp, first differing field, both values). No
//! DDS.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use std::path::Path;

use flystand::replay::{check_golden, Manifest, Overrides, Report};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn replay(name: &str, overrides: &Overrides) -> Report {
    let m = Manifest::read(root()).expect("bags/golden.yaml");
    check_golden(root(), &m, name, overrides).unwrap_or_else(|e| panic!("replaying {name}: {e}"))
}

/// Every node's outputs are compared, and every recorded message is its replayed twin.
fn assert_reproduced(name: &str) {
    let r = replay(name, &Overrides::default());
    println!("{r}");
    assert!(
        r.joined_apart.is_empty(),
        "{name}: not a lockstep recording:\n{r}"
    );
    for topic in [
        "drive/samples",
        "drive/state",
        "wing_angle",
        "wing_forces",
        "body_torque",
        "stroke",
        "controller/status",
        "drive/command",
    ] {
        let t = format!("/fly/{topic}");
        let c = r
            .topic(&t)
            .unwrap_or_else(|| panic!("{name}: {t} not checked:\n{r}"));
        assert!(c.compared > 0, "{name}: nothing compared on {t}:\n{r}");
        assert_eq!(c.compared, c.recorded, "{name}: {t} not all compared:\n{r}");
        assert_eq!(c.identical, c.compared, "{name}: {t} not bit for bit:\n{r}");
        assert!(c.passed(), "{name}: {t} differs:\n{r}");
    }
    assert!(r.passed(), "{r}");
}

#[test]
fn nominal_80hz_is_reproduced_bit_for_bit() {
    assert_reproduced("nominal_80hz");
}

#[test]
fn delta2_sweep_is_reproduced_bit_for_bit() {
    assert_reproduced("delta2_sweep");
}

#[test]
fn yaw_step_closed_loop_is_reproduced_bit_for_bit() {
    assert_reproduced("yaw_step_closed_loop");
}

#[test]
fn every_manifest_entry_has_its_plan_and_bag() {
    let m = Manifest::read(root()).expect("manifest");
    assert_eq!(
        m.names(),
        ["nominal_80hz", "delta2_sweep", "yaw_step_closed_loop"],
        "the golden bag names are fixed (the DDS replay uses them)"
    );
    for g in &m.bags {
        assert!(
            root().join(&g.plan).is_file(),
            "{}: plan {:?}",
            g.name,
            g.plan
        );
        assert!(
            root().join(m.bag_dir(g)).join("metadata.yaml").is_file(),
            "{}: no bag",
            g.name
        );
    }
}

/// A changed model parameter changes the plant's output: the mismatch names the topic, the
/// message index, its stamp, the field and both values.
#[test]
fn a_changed_plant_parameter_is_named_with_topic_index_stamp_field_and_values() {
    let o = Overrides {
        params: vec![("fly_plant".into(), "model.aero_a:=1.9".into())],
    };
    let r = replay("nominal_80hz", &o);
    assert!(!r.passed());
    let c = r.topic("/fly/wing_forces").expect("wing_forces checked");
    assert!(!c.passed() && c.mismatches > 0, "{r}");
    let d = c.first.as_ref().expect("first mismatch");
    assert!(!d.field.is_empty() && !d.field.starts_with('('), "{d:?}");
    assert_ne!(d.recorded, d.replayed, "{d:?}");
    // The stamp is the recorded message's, at its index.
    let stamps: Vec<i64> = {
        let rec = flystand::replay::Recording::open(&root().join("bags/nominal_80hz")).unwrap();
        rec.topic("/fly/wing_forces")
            .map(|m| flystand::replay::stamp_ns(&m.type_name, &m.data).unwrap())
            .collect()
    };
    assert_eq!(stamps[d.index], d.stamp_ns, "{d:?}");
    assert!(d.stand_s() >= 0.0, "{d:?}");
    let text = r.to_string();
    assert!(
        text.contains("/fly/wing_forces (fly_plant)")
            && text.contains(&format!("first: message #{} stamped", d.index))
            && text.contains(&format!(
                "field {}: recorded {} replayed {}",
                d.field, d.recorded, d.replayed
            )),
        "{text}"
    );
    // The drive's outputs do not depend on the plant.
    assert!(
        r.topic("/fly/drive/samples").expect("drive").passed(),
        "{r}"
    );
}

/// A changed controller gain changes the closed-loop status and commands.
#[test]
fn a_changed_controller_gain_is_named_with_topic_field_and_values() {
    let o = Overrides {
        params: vec![("fly_controller".into(), "kp_yaw:=0.35".into())],
    };
    let r = replay("yaw_step_closed_loop", &o);
    let c = r.topic("/fly/controller/status").expect("status checked");
    assert!(c.mismatches > 0, "{r}");
    let d = c.first.as_ref().expect("first mismatch");
    assert!(
        d.field.starts_with("command_")
            || d.field.starts_with("feedback_")
            || d.field.starts_with("integral"),
        "{d:?}"
    );
    assert_ne!(d.recorded, d.replayed);
    assert!(
        !r.topic("/fly/drive/command").expect("commands").passed(),
        "{r}"
    );
    // Open-loop parts and the other nodes are untouched by the gain (each node is replayed
    // from its own recorded inputs).
    assert!(r.topic("/fly/wing_angle").expect("plant").passed(), "{r}");
}
