//! Helpers shared by the integration tests.
pub mod stand_sim;
