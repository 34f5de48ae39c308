//! Torque controller of the stand: yaw and pitch torque tracking by feedforward from a torque map
//! plus PI feedback on the measured cycle-averaged torque, with anti-windup; open-loop forwarding
//! for characterization sweeps.
//!
//! [`core`] is the pure, deterministic part (time is an input); [`torque_map`] the feedforward map
//! and its file format. The DDS shell wraps them.

/// The pure core, its configuration and stage, from `fly_cores` (`cores/`).
pub use fly_cores::controller as core;
pub mod node;
pub mod torque_map;
