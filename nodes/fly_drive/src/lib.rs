//! Actuator drive of the stand: the power sinusoid and the two control channels, with ramps,
//! slew-rate limits, the actuator limits of Table I and a command watchdog.
//!
//! [`core`] is the pure, deterministic part (time is an input; commands at given samples); the
//! DDS shell ([`node`]) wraps it and is the stand's lockstep clock (docs/stand-time.md).

pub mod core;
pub mod node;
