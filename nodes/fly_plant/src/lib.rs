//! `fly_plant`: both wings of the fly model driven by the actuator drive's sample blocks.
//!
//! [`core`] is the pure deterministic core (`Plant::push_block`): its output is a function of the
//! sample stream, the model parameters and the noise seed only. The DDS shell that subscribes
//! to `drive/samples` and publishes `wing_angle` and `wing_forces` wraps it.

/// The pure core, its configuration and stage, from `fly_cores` (`cores/`).
pub use fly_cores::plant as core;
pub mod node;
