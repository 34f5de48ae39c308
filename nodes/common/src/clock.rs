//! Node time: the wall clock, or with `use_sim_time` the latest `/clock` (rosgraph_msgs/Clock)
//! received (ros2-client's own follower subscribes with the wrong type, `builtin_interfaces/Time`).

use std::sync::{
    atomic::{AtomicBool, AtomicI64, Ordering},
    Arc,
};

use fly_msgs::{builtin_interfaces::Time, rosgraph_msgs::Clock};

use crate::node::{FlyNode, NodeError};

/// Wall-clock time now.
pub fn wall_now() -> Time {
    let ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0);
    Time::from_nanos(ns)
}

/// The node's clock; cheap to clone.
#[derive(Clone, Debug)]
pub struct NodeClock {
    sim: Option<Arc<SimTime>>,
}

#[derive(Debug)]
struct SimTime {
    ns: AtomicI64,
    received: AtomicBool,
    changed: tokio::sync::Notify,
}

impl NodeClock {
    /// The wall clock.
    pub fn wall() -> NodeClock {
        NodeClock { sim: None }
    }

    /// Follow `/clock` (spawns a task receiving it). Before the first message time is 0.
    pub fn follow(node: &mut FlyNode) -> Result<NodeClock, NodeError> {
        let sub = node.subscription::<Clock>(&fly_msgs::topics::CLOCK)?;
        let sim = Arc::new(SimTime {
            ns: AtomicI64::new(0),
            received: AtomicBool::new(false),
            changed: tokio::sync::Notify::new(),
        });
        let s = Arc::clone(&sim);
        crate::exec::spawn(async move {
            while let Ok((c, _)) = sub.recv().await {
                s.ns.store(c.clock.to_nanos(), Ordering::SeqCst);
                s.received.store(true, Ordering::SeqCst);
                s.changed.notify_waiters();
            }
        });
        Ok(NodeClock { sim: Some(sim) })
    }

    /// A clock its owner sets with [`NodeClock::set_ns`] (fly_drive: the stand clock it
    /// generates), reading `ns` until then.
    pub fn manual(ns: i64) -> NodeClock {
        NodeClock {
            sim: Some(Arc::new(SimTime {
                ns: AtomicI64::new(ns),
                received: AtomicBool::new(true),
                changed: tokio::sync::Notify::new(),
            })),
        }
    }

    /// Sets a manual (or `/clock`-following) clock to `ns`; no effect on the wall clock.
    pub fn set_ns(&self, ns: i64) {
        if let Some(s) = &self.sim {
            s.ns.store(ns, Ordering::SeqCst);
            s.received.store(true, Ordering::SeqCst);
            s.changed.notify_waiters();
        }
    }

    /// Whether this clock follows `/clock`.
    pub fn is_sim(&self) -> bool {
        self.sim.is_some()
    }

    /// Whether a `/clock` message has arrived (always true for the wall clock).
    pub fn has_time(&self) -> bool {
        self.sim
            .as_ref()
            .is_none_or(|s| s.received.load(Ordering::SeqCst))
    }

    /// Current time in ns since the epoch.
    pub fn now_ns(&self) -> i64 {
        match &self.sim {
            Some(s) => s.ns.load(Ordering::SeqCst),
            None => wall_now().to_nanos(),
        }
    }

    /// Current time as a message stamp.
    pub fn now(&self) -> Time {
        Time::from_nanos(self.now_ns())
    }

    /// Wait until the clock reads at least `t_ns` (sim: until such a `/clock` arrives).
    pub async fn wait_until(&self, t_ns: i64) {
        match &self.sim {
            None => {
                let dt = t_ns - self.now_ns();
                if dt > 0 {
                    tokio::time::sleep(std::time::Duration::from_nanos(dt as u64)).await;
                }
            }
            Some(s) => loop {
                let notified = s.changed.notified();
                tokio::pin!(notified);
                // Register before checking, so a /clock arriving in between is not missed.
                notified.as_mut().enable();
                if s.ns.load(Ordering::SeqCst) >= t_ns {
                    return;
                }
                notified.await;
            },
        }
    }
}
