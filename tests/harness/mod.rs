//! The top-level tests' harness: the test kit (`fly_testkit`: processes, waits, probes,
//! discovery) and what only these tests need, the real node set ([`stand_set`]), the stand's
//! expected behaviour from the physics ([`expect`]) and the lockstep golden replay over DDS
//! ([`replay`]).
#![allow(dead_code)] // each test binary uses a different part of the harness

pub use fly_testkit::*;

pub mod capture;
pub mod expect;
pub mod fastdds;
pub mod multihost;
pub mod params;
pub mod replay;
pub mod security;
pub mod stand_set;
pub mod view;

/// `flystand ARGS` as child `name` of `stand`, on its domain, to its exit (at most 60 s):
/// whether it succeeded, and its output lines without the log lines (which start with `[`; an
/// error line starts with `flystand: error`).
pub fn flystand_output(stand: &mut Stand, name: &str, args: &[&str]) -> (bool, Vec<String>) {
    let p = stand.spawn(name, bin_path("flystand"), args);
    let st = p.wait_exit(std::time::Duration::from_secs(60)).unwrap();
    let lines = p
        .log()
        .lines()
        .filter(|l| !l.starts_with('['))
        .map(str::to_string)
        .collect();
    (st.success(), lines)
}
