//! Online stroke estimator of the stand (what the paper's video script did): per wing and per
//! stroke cycle the max, min, mean and total stroke angle, flapping frequency and phase, and the
//! cycle-averaged lift and yaw/pitch torque from the body-torque sensor.
//!
//! [`core`] is the pure, deterministic part (time is an input); the DDS shell wraps it.

/// The pure core, its configuration and stage, from `fly_cores` (`cores/`).
pub use fly_cores::estimator as core;
pub mod node;
