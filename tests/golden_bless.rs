//! `flystand bag bless` end to end, inside the private network namespace: re-recording a golden
//! bag into a temporary copy of the repository prints the replay of the new recording (all
//! outputs reproduced), the replay of the current golden through the current cores (no change)
//! and the message-by-message differences; `--dry-run` leaves the golden untouched, without it
//! the golden is replaced by a bag that replays. The scratch golden is another bag (so the
//! replacement shows); the lockstep recording that replaces it holds exactly the committed
//! golden's messages on every topic the stand computes.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::path::{Path, PathBuf};
use std::time::Duration;

use harness::{bin_path, repo_root, stand_set, Stand};

/// A repository copy with what bless reads: the manifest, golden bag `name` holding the files of
/// the committed `from`, its plan, the stand's parameters.
fn scratch_repo(dir: &Path, name: &str, from: &str) -> PathBuf {
    let root = repo_root();
    let copy = |rel: &str| {
        let to = dir.join(rel);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(root.join(rel), &to).unwrap_or_else(|e| panic!("{rel}: {e}"));
    };
    copy("bags/golden.yaml");
    copy("config/stand.yaml");
    copy(&format!("config/experiments/golden_{name}.yaml"));
    let bag = dir.join(format!("bags/{name}"));
    std::fs::create_dir_all(&bag).unwrap();
    for e in std::fs::read_dir(root.join("bags").join(from)).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), bag.join(e.file_name())).unwrap();
    }
    bag
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().to_string(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

fn bless(stand: &mut Stand, name: &str, root: &Path, extra: &[&str]) -> String {
    let exe_dir = bin_path("flystand").parent().unwrap().display().to_string();
    let root_s = root.display().to_string();
    let mut args = vec![
        "bag",
        "bless",
        "nominal_80hz",
        "--root",
        &root_s,
        "--exe-dir",
        &exe_dir,
    ];
    args.extend_from_slice(extra);
    let p = stand.spawn(name, bin_path("flystand"), &args);
    let status = p.wait_exit(Duration::from_secs(240)).unwrap();
    let log = p.log();
    assert!(status.success(), "bless failed:\n{log}");
    log
}

#[test]
fn bless_re_records_reports_and_replaces_only_without_dry_run() {
    stand_set::assert_experiment_nodes_built();
    let mut stand = Stand::new("golden_bless");
    let tmp = tempfile::tempdir().unwrap();
    let golden = scratch_repo(tmp.path(), "nominal_80hz", "delta2_sweep");
    let before = files(&golden);

    let log = bless(&mut stand, "bless_dry", tmp.path(), &["--dry-run"]);
    // The new recording replays through the current cores.
    assert!(
        log.contains("through the pure cores: all outputs match"),
        "{log}"
    );
    // The current golden replayed through the same code: no behaviour change.
    let golden_part = log
        .split("the current golden replayed through the current cores:")
        .nth(1)
        .unwrap_or_else(|| panic!("no golden replay printed:\n{log}"));
    assert!(
        golden_part.contains("all outputs match"),
        "the committed golden no longer replays:\n{log}"
    );
    // The message-by-message comparison names what differs (another plan's bag).
    assert!(
        log.contains("message by message against the current golden:"),
        "{log}"
    );
    assert!(log.contains("dry run"), "{log}");
    assert_eq!(files(&golden), before, "--dry-run changed the golden bag");

    let log = bless(&mut stand, "bless", tmp.path(), &[]);
    assert!(log.contains("blessed "), "{log}");
    let after = files(&golden);
    assert_ne!(after, before, "the golden bag was not replaced");
    assert!(after.iter().any(|(n, _)| n == "metadata.yaml"), "{after:?}");

    // Lockstep: the new recording is the committed golden, message for message, on every topic
    // the stand computes (the wall-clock ones, /diagnostics and /rosout, aside).
    let d = fly_recorder::bless::diff(&repo_root().join("bags/nominal_80hz"), &golden).unwrap();
    for t in [
        "drive/samples",
        "drive/state",
        "wing_angle",
        "wing_forces",
        "body_torque",
        "torque_sensor/status",
        "stroke",
        "controller/status",
        "drive/command",
        "torque_setpoint",
        "actuator_setpoint",
        "experiment/event",
    ] {
        let t = format!("/fly/{t}");
        let c = d
            .topics
            .get(&t)
            .unwrap_or_else(|| panic!("{t} in neither bag"));
        assert!(
            c.differing == 0 && c.golden_count == c.recorded_count,
            "{t}: golden {} recorded {}, {} differing; first: {:?}",
            c.golden_count,
            c.recorded_count,
            c.differing,
            c.first
        );
    }

    // The blessed bag replays.
    let root_s = tmp.path().display().to_string();
    let p = stand.spawn(
        "check",
        bin_path("flystand"),
        &["bag", "check", "nominal_80hz", "--root", &root_s],
    );
    let status = p.wait_exit(Duration::from_secs(120)).unwrap();
    assert!(
        status.success(),
        "check of the blessed bag failed:\n{}",
        p.log()
    );
}
