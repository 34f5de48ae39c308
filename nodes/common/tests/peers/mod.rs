//! What the Python-peer tests of this crate share: the repository root and the venv's python.

use std::{
    path::PathBuf,
    process::{Command, Stdio},
};

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The venv python with cyclonedds: `FLYSTAND_PYTHON`, or what `scripts/python-env` prints
/// (it creates the venv on first call).
pub fn python() -> String {
    if let Ok(p) = std::env::var("FLYSTAND_PYTHON") {
        return p;
    }
    let out = Command::new(repo().join("scripts/python-env"))
        .stderr(Stdio::inherit())
        .output()
        .expect("run scripts/python-env");
    assert!(out.status.success(), "scripts/python-env failed");
    String::from_utf8(out.stdout).unwrap().trim().to_string()
}
