//! The top-level tests' harness: the test kit (`fly_testkit`: processes, waits, probes,
//! discovery) and what only these tests need, the real node set ([`stand_set`]), the stand's
//! expected behaviour from the physics ([`expect`]) and the lockstep golden replay over DDS
//! ([`replay`]).
#![allow(dead_code)] // each test binary uses a different part of the harness

pub use fly_testkit::*;

pub mod expect;
pub mod replay;
pub mod stand_set;
