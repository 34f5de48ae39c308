//! ROS 2's keystores and flystand's are interchangeable (#15), checked with sros2 0.13.0's own
//! keystore code (`tests/python/vendor/README.md`, run by `tests/python/sros2_keystore.py`, the
//! code `ros2 security` runs):
//! - a keystore sros2 makes from the stand's policy (its own governance: every topic encrypted,
//!   RTPS messages signed) runs the secured stand, the controller answering a secured operator;
//! - sros2 reads a keystore `flystand security generate-artifacts` made (valid, the same
//!   enclaves as `flystand security list-enclaves`) and adds an enclave to it that a flystand
//!   tool then reads the stand with.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::path::Path;
use std::time::Duration;

use harness::{repo_root, security, stand_set, Stand};
use serde_json::Value;

/// `sros2_keystore.py ARGS` in the stand's domain; its JSON report.
fn sros2(stand: &mut Stand, name: &str, args: &[&str]) -> Value {
    let script = repo_root().join("tests/python/sros2_keystore.py");
    let mut all = vec![script.to_str().unwrap()];
    all.extend_from_slice(args);
    let p = stand.spawn(name, harness::python(), &all);
    let st = p.wait_exit(Duration::from_secs(120)).unwrap();
    let log = p.log();
    assert!(st.success(), "sros2 {args:?} failed:\n{log}");
    let line = log
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no report from sros2:\n{log}"));
    serde_json::from_str(line).unwrap()
}

fn list_enclaves(stand: &mut Stand, ks: &Path) -> Vec<String> {
    let (ok, out) = harness::flystand_output(
        stand,
        "list_enclaves",
        &["security", "list-enclaves", ks.to_str().unwrap()],
    );
    assert!(ok, "{out:?}");
    out
}

fn launch(stand: &mut Stand, ks: &Path) {
    let ks = ks.display().to_string();
    stand_set::launch_with(stand, &["--keystore", &ks], &[]);
}

#[test]
fn a_keystore_sros2_made_runs_the_secured_stand() {
    let mut stand = Stand::new("sros2_keystore");
    let ks = stand.dir.path().join("sros2_keystore");
    let policy = repo_root().join("config/security/policy.xml");
    let r = sros2(
        &mut stand,
        "sros2_create",
        &[
            "create",
            ks.to_str().unwrap(),
            "--policy",
            policy.to_str().unwrap(),
        ],
    );
    assert_eq!(r["valid"], true, "{r}");
    let sros2_list: Vec<String> = r["list"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    assert_eq!(list_enclaves(&mut stand, &ks), sros2_list);
    launch(&mut stand, &ks);
    // The controller's status reaches the operator: the whole loop runs under sros2's keys.
    let yaw = security::echo_field(
        &mut stand,
        "echo",
        &ks,
        Some("/fly/operator"),
        "/fly/controller/status",
        "setpoint_yaw_nm",
    );
    assert!(yaw.is_finite());
}

#[test]
fn sros2_reads_a_flystand_keystore_and_adds_an_enclave_that_works() {
    let mut stand = Stand::new("sros2_reads_flystand");
    let ks = stand.dir.path().join("keystore");
    let (ok, out) = harness::flystand_output(
        &mut stand,
        "generate",
        &["security", "generate-artifacts", ks.to_str().unwrap()],
    );
    assert!(ok, "{out:?}");
    let ours = list_enclaves(&mut stand, &ks);
    let r = sros2(&mut stand, "sros2_list", &["list", ks.to_str().unwrap()]);
    assert_eq!(
        r["valid"], true,
        "sros2 does not take flystand's keystore: {r}"
    );
    let theirs: Vec<String> = r["list"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    assert_eq!(theirs, ours);
    // `ros2 security create-enclave` on flystand's keystore: sros2's default permissions.
    let r = sros2(
        &mut stand,
        "sros2_add",
        &["add-enclave", ks.to_str().unwrap(), "/fly/operator2"],
    );
    assert!(
        r["list"]
            .as_array()
            .unwrap()
            .iter()
            .any(|v| v == "/fly/operator2"),
        "{r}"
    );
    launch(&mut stand, &ks);
    let a = security::echo_field(
        &mut stand,
        "echo",
        &ks,
        Some("/fly/operator2"),
        "/fly/wing_angle",
        "position[0]",
    );
    assert!(a.is_finite());
}
