//! `fly_model`: the pure physics of the Harvard microrobotic fly's torque-sensor test stand
//! (Finio, Shang, Wood; paper eqs. 1-18): transmission kinematics, one-wing dynamics with passive
//! rotation and quasi-steady aerodynamics, both wings (independent, or coupled through the
//! central link the power actuator drives) and the body wrench.
//!
//! No DDS, threads, clock or OS randomness: time is an input (`step`'s `dt_s`), everything is
//! deterministic. SI units; REP-103 body axes (x toward the head, y left, z dorsal): the paper's
//! yaw torque is about z, its pitch torque about y, lift acts along x. The derivation, the
//! departures from the printed paper and the calibration are in `docs/model.md`.

pub mod calibrate;
pub mod dynamics;
pub mod kinematics;
pub mod params;
pub mod range;
pub mod reach;
pub mod reproduce;
pub mod rng;
pub mod steady;

pub use calibrate::Preset;
pub use dynamics::{
    central_link_lateral_m, output, step, ActuatorInput, FlyOutput, FlyState, ModelError, Side,
    WingOutput, WingState, Wrench,
};
pub use kinematics::{KinematicsError, StrokeStats};
pub use params::{Coupling, FlyParams, Losses, ParamError};
pub use steady::{steady_state, CycleAverage, DriveSetpoint, SteadyOptions};
