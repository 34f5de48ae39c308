//! A DDS participant that only watches discovery: how many writers and readers each topic has
//! in a stand's domain (to wait until a node set's links exist before feeding it).

use ros2_client::{Context, ContextOptions};

/// Discovery view of one domain.
pub struct Graph {
    ctx: Context,
}

impl Graph {
    /// Joins domain `domain_id` (no endpoints of its own on any stand topic).
    pub fn new(domain_id: u16) -> Graph {
        Graph {
            ctx: Context::with_options(ContextOptions::new().domain_id(domain_id))
                .expect("DDS context"),
        }
    }

    /// Writers discovered on ROS topic `topic` (absolute name).
    pub fn writers(&self, topic: &str) -> usize {
        fly_node::raw::discovered_writers(&self.ctx.domain_participant(), topic)
    }

    /// Readers discovered on ROS topic `topic`.
    pub fn readers(&self, topic: &str) -> usize {
        fly_node::raw::discovered_readers(&self.ctx.domain_participant(), topic)
    }
}
