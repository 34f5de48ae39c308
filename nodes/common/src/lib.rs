//! fly_node: the ROS 2 plumbing every flystand node shares (command line, parameters, node
//! builder, typed topics, logging, diagnostics, clock, shutdown). See `README.md` beside this crate.
pub mod args;
pub mod names;
pub mod params;
