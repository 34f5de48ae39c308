//! The layering of issue 13: `fly_cores` (the node cores) links no tokio, DDS or node plumbing
//! and does no file, network, thread or clock work; no node crate depends on another; the
//! `flystand` library and CLI (experiment, replay) build on the cores and the bag library
//! (`fly_recorder`), no other node crate.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use std::path::Path;
use std::process::Command;

const NODES: [&str; 7] = [
    "fly_drive",
    "fly_plant",
    "fly_torque_sensor",
    "fly_estimator",
    "fly_controller",
    "fly_state_publisher",
    "fly_recorder",
];

/// Every package in `cargo tree -p <package>` over the given edge kinds (one name a line).
fn tree(package: &str, edges: &str) -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "tree",
            "--offline",
            "--prefix",
            "none",
            "-e",
            edges,
            "-p",
            package,
        ])
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree -p {package}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .map(str::to_string)
        .collect()
}

#[test]
fn the_cores_link_no_tokio_dds_or_node_plumbing() {
    let deps = tree("fly_cores", "normal,build");
    assert!(deps.iter().any(|d| d == "fly_model"), "{deps:?}");
    for bad in [
        "tokio",
        "rustdds",
        "ros2-client",
        "fly_node",
        "mio",
        "futures",
    ]
    .iter()
    .chain(NODES.iter())
    {
        assert!(
            !deps.iter().any(|d| d == bad),
            "fly_cores depends on {bad}: {deps:?}"
        );
    }
}

#[test]
fn the_cores_source_does_no_file_network_thread_or_clock_work() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("cores/src");
    let mut files = vec![root.clone()];
    let mut n = 0;
    while let Some(p) = files.pop() {
        if p.is_dir() {
            files.extend(std::fs::read_dir(&p).unwrap().map(|e| e.unwrap().path()));
            continue;
        }
        n += 1;
        let text = std::fs::read_to_string(&p).unwrap();
        for bad in [
            "std::fs",
            "std::net",
            "std::thread",
            "std::process",
            "time::Instant",
            "Instant::now",
            "SystemTime",
            "std::env",
        ] {
            assert!(!text.contains(bad), "{} uses {bad}", p.display());
        }
    }
    assert!(n >= 10, "only {n} files under cores/src");
}

#[test]
fn no_node_crate_depends_on_another() {
    for node in NODES {
        let deps = tree(node, "normal,build,dev");
        for other in NODES.iter().filter(|o| **o != node) {
            assert!(
                !deps.iter().any(|d| d == other),
                "{node} depends on {other}: {deps:?}"
            );
        }
    }
}

#[test]
fn only_the_container_links_node_crates_and_nothing_links_the_container() {
    // fly_container runs each node crate's library (its shell), as a ROS 2 container loads
    // component libraries; it is the top of the graph: no node crate, nor flystand, uses it.
    let deps = tree("fly_container", "normal,build");
    for node in NODES {
        assert!(
            deps.iter().any(|d| d == node),
            "fly_container lacks {node}: {deps:?}"
        );
    }
    for user in NODES.iter().chain(&["flystand", "fly_node", "fly_cores"]) {
        let deps = tree(user, "normal,build,dev");
        assert!(
            !deps.iter().any(|d| d == "fly_container"),
            "{user} depends on fly_container: {deps:?}"
        );
    }
}

#[test]
fn flystand_builds_on_the_cores_and_the_bag_library_not_on_node_crates() {
    let deps = tree("flystand", "normal,build");
    assert!(deps.iter().any(|d| d == "fly_cores"), "{deps:?}");
    for node in NODES.iter().filter(|n| **n != "fly_recorder") {
        assert!(
            !deps.iter().any(|d| d == node),
            "flystand depends on {node}: {deps:?}"
        );
    }
}
