//! The torque-sensor experiment: plans, the runner that drives the stand over topics, the
//! analysis of its bag, plots and the report (`flystand experiment`, `flystand report`).

pub mod analysis;
pub mod lockstep;
pub mod plan;
pub mod report;
pub mod runner;
