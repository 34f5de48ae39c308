//! The experiment's lead follows the drive's present stroke frequency for every decision,
//! inside the private network namespace: closed-loop torque steps after a slow open-loop point
//! (2 Hz) take effect one 80 Hz lead after their marks and settle. With the lead kept from the
//! slow point (1 s, longer than a step's hold), every step took effect after its own window
//! and the settled error was the whole step (the default plan's model-feedforward steps after
//! its 1 Hz quasi-static run: 0.91 mN mm settled instead of 0.02).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::Duration;

use harness::{bin_path, repo_root, stand_set, Stand};

const PLAN: &str = r#"
name: lead_after_slow_point
plant: {model_preset: fig9}
drive: {frequency_hz: 80.0, amplitude_m: 300.0e-6, offset_m: 0.0}
settle: {window_strokes: 6, stroke_tol_rad: 0.0087, torque_tol_nm: 0.1e-6, max_strokes: 300}
measure_strokes: 20
sections:
  - name: slow
    measure_strokes: 2
    settle: {window_strokes: 2, stroke_tol_rad: 0.0087, torque_tol_nm: 0.2e-6, max_strokes: 12}
    sweep:
      frequency_hz: 2.0
      delta2_m: [100.0e-6]
  - name: steps_model
    measure_strokes: 20
    closed_loop:
      feedforward: model
      hold_strokes: 50
      steps:
        - {yaw_nm: 0.0, pitch_nm: 0.0}
        - {yaw_nm: 1.0e-6, pitch_nm: 0.0}
"#;

#[test]
fn closed_loop_steps_after_a_slow_point_settle() {
    stand_set::assert_experiment_nodes_built();
    let mut stand = Stand::new("experiment_lead");
    let tmp = tempfile::tempdir().unwrap();
    let plan = tmp.path().join("plan.yaml");
    std::fs::write(&plan, PLAN).unwrap();
    let out = tmp.path().join("run");
    let params = repo_root().join("config/stand.yaml");
    let args = [
        "experiment",
        plan.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--params-file",
        params.to_str().unwrap(),
    ];
    let p = stand.spawn("flystand", bin_path("flystand"), &args);
    let status = p.wait_exit(Duration::from_secs(300)).unwrap();
    let log = p.log();
    assert!(status.success(), "experiment failed:\n{log}");
    let text = std::fs::read_to_string(out.join("analysis.json")).unwrap();
    let a: serde_json::Value = serde_json::from_str(&text).unwrap();
    let lp = &a["loops"][0];
    assert_eq!(lp["section"], "steps_model", "{lp}");
    let settled = lp["rms_settled_yaw_nm"].as_f64().unwrap();
    // Settled, the loop is at the sensor's floor (~0.02 mN mm); a step that took effect after
    // its window leaves about the step (1 mN mm) or half of it.
    assert!(
        settled < 0.1e-6,
        "settled yaw RMS {settled:e} N m: the steps did not take effect inside their holds"
    );
}
