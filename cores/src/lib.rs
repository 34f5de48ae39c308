//! The stand's node cores as one pure library: per node its configuration, its deterministic
//! core and its stage (what the node does with one input message, without DDS). No DDS,
//! threads, clocks or files: time is an input, randomness a seeded generator. The node crates
//! (`nodes/fly_*`) wrap these in their DDS shells; the replay and the stand simulation drive
//! them directly.

pub mod controller;
pub mod drive;
pub mod estimator;
pub mod plant;
pub mod torque_sensor;
