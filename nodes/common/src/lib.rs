//! fly_node: the ROS 2 plumbing every flystand node shares (command line, parameters, node
//! builder, typed topics, logging, diagnostics, clock, shutdown). Usage: `README.md` beside
//! this crate.
pub mod args;
pub mod clock;
pub mod dds_health;
pub mod diagnostics;
pub mod exec;
pub mod graph;
pub mod intra;
pub mod lockstep;
pub mod logging;
pub mod names;
pub mod node;
pub mod pacing;
pub mod param_tool;
pub mod params;
pub mod process;
pub mod qos;
pub mod raw;
pub mod security;
pub mod shutdown;
pub mod testing;
pub mod tool;
pub mod topic;
pub mod torque_map;

pub use node::{Discovery, DiscoveryRange, FlyNode, NodeBuilder, NodeConfig, NodeError};
pub use params::{ParamSpec, ParamValue, ParamValues};
pub use shutdown::Shutdown;
pub use topic::{
    deliver_before_exit, Acknowledged, Batcher, Pub, Sub, TopicStats, DELIVER_AT_EXIT,
};
