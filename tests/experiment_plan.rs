//! `flystand experiment PLAN --check`: every shipped plan validates; bad plans are rejected
//! before anything moves, naming the line and the reason (no DDS: nothing is started).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use std::path::{Path, PathBuf};
use std::process::Command;

fn flystand() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_flystand"))
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs `--check` on `plan`, returning (success, stdout + stderr).
fn check(plan: &Path, params: &Path) -> (bool, String) {
    let out = Command::new(flystand())
        .args(["experiment"])
        .arg(plan)
        .arg("--check")
        .arg("--params-file")
        .arg(params)
        .current_dir(repo())
        .output()
        .expect("run flystand");
    (
        out.status.success(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
    )
}

const PLAN: &str = "\
name: t
measure_strokes: 10
sections:
  - name: yaw
    sweep:
      delta2_m: {from: -100.0e-6, to: 100.0e-6, steps: 5}
  - name: pitch
    sweep:
      offset_m: [-50.0e-6, 0.0, 50.0e-6]
  - name: steps
    closed_loop:
      feedforward: measured
      hold_strokes: 30
      steps: [{yaw_nm: 1.0e-6}]
";

fn rejected(text: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("plan.yaml");
    std::fs::write(&p, text).unwrap();
    let (ok, out) = check(&p, &repo().join("config/stand.yaml"));
    assert!(!ok, "plan should be rejected:\n{text}\n{out}");
    for n in needles {
        assert!(out.contains(n), "expected `{n}` in:\n{out}");
    }
}

#[test]
fn shipped_plans_validate() {
    let dir = repo().join("config/experiments");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "yaml") {
            let (ok, out) = check(&p, &repo().join("config/stand.yaml"));
            assert!(ok, "{}: {out}", p.display());
            assert!(out.contains("points"), "{out}");
            n += 1;
        }
    }
    assert!(n >= 7, "expected the seven shipped plans, found {n}");
}

#[test]
fn good_plan_passes_and_prints_its_schedule() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("plan.yaml");
    std::fs::write(&p, PLAN).unwrap();
    let (ok, out) = check(&p, &repo().join("config/stand.yaml"));
    assert!(ok, "{out}");
    assert!(out.contains("3 sections, 9 points"), "{out}");
}

#[test]
fn unknown_key_is_rejected_with_its_line() {
    rejected(
        &PLAN.replace("      offset_m: [", "      ofset_m: ["),
        &["unknown field `ofset_m`", "line 9"],
    );
    rejected(&format!("{PLAN}colour: red\n"), &["unknown field `colour`"]);
}

#[test]
fn out_of_range_values_are_rejected_with_line_and_limit() {
    rejected(
        &PLAN.replace("to: 100.0e-6, steps: 5", "to: 120.0e-6, steps: 5"),
        &["line 6", "120.0 um", "+-100.0 um"],
    );
    rejected(
        &PLAN.replace("{yaw_nm: 1.0e-6}", "{yaw_nm: 9.0e-6}"),
        &["line 14", "torque setpoint"],
    );
}

#[test]
fn the_drives_configured_limits_apply() {
    let dir = tempfile::tempdir().unwrap();
    let params = dir.path().join("stand.yaml");
    std::fs::write(
        &params,
        "fly_drive:\n  ros__parameters:\n    control_limit_m: 5.0e-5\n",
    )
    .unwrap();
    let p = dir.path().join("plan.yaml");
    std::fs::write(&p, PLAN).unwrap();
    let (ok, out) = check(&p, &params);
    assert!(
        !ok && out.contains("line 6") && out.contains("+-50.0 um"),
        "{out}"
    );
}

#[test]
fn impossible_schedules_are_rejected() {
    rejected(
        &PLAN.replace("measure_strokes: 10", "measure_strokes: 0"),
        &["measure_strokes", "line 2"],
    );
    rejected(
        &PLAN.replace("hold_strokes: 30", "hold_strokes: 4"),
        &[
            "hold_strokes = 4 is shorter than measure_strokes = 10",
            "line 10",
        ],
    );
    rejected(
        &PLAN.replace("offset_m: [-50.0e-6, 0.0, 50.0e-6]", "offset_m: []"),
        &["empty sweep", "line 9"],
    );
    rejected(
        &PLAN.replace("steps: 5}", "steps: 0}"),
        &["steps = 0", "line 6"],
    );
    rejected(
        &PLAN.replace(
            "      delta2_m: {from",
            "      frequency_hz: 500.0\n      delta2_m: {from",
        ),
        &["500 Hz", "[1, 200] Hz", "line 6"],
    );
}

/// Plan and section names become file names (plots, report): `/`, `\`, `..`, NUL and a leading
/// `.` are refused by `--check`, naming the line (a section `a/b` passed and the run then failed
/// at its plots).
#[test]
fn names_with_path_characters_are_rejected_with_their_line() {
    for name in ["a/b", "..", ".hidden", "a\\\\b"] {
        rejected(
            &PLAN.replace("  - name: pitch", &format!("  - name: \"{name}\"")),
            &["section `", "line 7"],
        );
    }
    rejected(
        &PLAN.replace("name: t\n", "name: runs/t\n"),
        &["plan name `runs/t`", "path separator", "line 1"],
    );
}
