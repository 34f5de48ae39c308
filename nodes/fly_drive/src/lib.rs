//! Actuator drive of the stand: the power sinusoid and the two control channels, with ramps,
//! slew-rate limits, the actuator limits of Table I and a command watchdog.
//!
//! [`core`] is the pure, deterministic part (time is an input; commands at given samples); the
//! DDS shell ([`node`]) wraps it and is the stand's lockstep clock (docs/stand-time.md).

/// The pure core, its configuration and stage, from `fly_cores` (`cores/`).
pub use fly_cores::drive as core;
pub mod node;
