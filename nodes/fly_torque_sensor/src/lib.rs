//! Virtual body-torque sensor of the stand, modelled on the single-axis micro torque sensor the
//! Harvard lab built for this experiment: second-order dynamics, noise, bias drift, quantization,
//! saturation and tare, sampled at its own rate from the plant's instantaneous body wrench.
//!
//! [`core`] is the pure, deterministic part (seeded noise, time is an input); the DDS shell wraps it.

/// The pure core, its configuration and stage, from `fly_cores` (`cores/`).
pub use fly_cores::torque_sensor as core;
pub mod node;
