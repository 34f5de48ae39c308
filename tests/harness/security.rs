//! A secured stand for the tests (#15, docs/security.md): a keystore made by
//! `flystand security generate-artifacts`, the environment that secures a process with it, and
//! flystand's tools run secured.

use std::path::{Path, PathBuf};
use std::time::Duration;

use super::{bin_path, Stand};

/// `flystand security generate-artifacts DIR` in the stand's domain (`DIR` = the stand's folder
/// joined with `name`): a keystore with every enclave of the stand's policy.
pub fn keystore(stand: &mut Stand, name: &str) -> PathBuf {
    let ks = stand.dir.path().join(name);
    let arg = ks.display().to_string();
    let (ok, out) = super::flystand_output(
        stand,
        &format!("make_{name}"),
        &["security", "generate-artifacts", &arg],
    );
    assert!(ok, "generate-artifacts failed: {out:?}");
    assert!(
        out.iter().any(|l| l == "enclave /fly/operator"),
        "generate-artifacts listed {out:?}"
    );
    ks
}

/// The folder of the keystore's enclave `/fly/<name>`.
pub fn enclave_dir(ks: &Path, name: &str) -> String {
    ks.join("enclaves/fly").join(name).display().to_string()
}

/// rcl's variables that secure a process with `ks` under Enforce, and the enclave override if
/// any.
pub fn env(ks: &Path, enclave_override: Option<&str>) -> Vec<(&'static str, String)> {
    let mut v = vec![
        ("ROS_SECURITY_KEYSTORE", ks.display().to_string()),
        ("ROS_SECURITY_ENABLE", "true".into()),
        ("ROS_SECURITY_STRATEGY", "Enforce".into()),
    ];
    if let Some(e) = enclave_override {
        v.push(("ROS_SECURITY_ENCLAVE_OVERRIDE", e.to_string()));
    }
    v
}

/// `flystand ARGS` secured with `ks` (as `enclave_override`, else the tool's own enclave) to
/// its exit (at most 90 s): whether it succeeded, and its whole output.
pub fn flystand(
    stand: &mut Stand,
    name: &str,
    ks: &Path,
    enclave_override: Option<&str>,
    args: &[&str],
) -> (bool, String) {
    let env = env(ks, enclave_override);
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let p = stand.spawn_env(name, bin_path("flystand"), args, &env);
    let st = p.wait_exit(Duration::from_secs(90)).unwrap();
    (st.success(), p.log())
}

/// One number `field` of the next message on `topic`, read secured (`flystand topic echo
/// --once --field`); panics with the tool's and the stand's logs if none arrives in 60 s.
pub fn echo_field(
    stand: &mut Stand,
    name: &str,
    ks: &Path,
    enclave_override: Option<&str>,
    topic: &str,
    field: &str,
) -> f64 {
    let (ok, log) = flystand(
        stand,
        name,
        ks,
        enclave_override,
        &[
            "topic",
            "echo",
            topic,
            "--once",
            "--field",
            field,
            "--timeout",
            "60",
        ],
    );
    assert!(
        ok,
        "reading {topic} secured failed:\n{log}\n{}",
        stand.logs()
    );
    log.lines()
        .filter(|l| !l.starts_with('['))
        .find_map(|l| l.trim().parse::<f64>().ok())
        .unwrap_or_else(|| panic!("no {field} in:\n{log}"))
}
