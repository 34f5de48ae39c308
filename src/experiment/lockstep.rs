//! The experiment as a lockstep node (docs/stand-time.md, "The experiment"): it takes strokes
//! and drive states in stamp order up to their watermark, decides at a taken input stamped `s`,
//! stamps what it decides `T = s + lead`, and holds the stand (its progress `horizon`) at most
//! `lead` ahead of the last input it took, and at `T + margin` while the controller has not
//! taken a setpoint stamped `T`. [`Schedule`] is the pure part; [`Lock`] adds the link.

use std::collections::BTreeMap;

use fly_msgs::fly::{DriveState, StrokeEstimate};
use fly_node::lockstep::{self, Inbox, Link, Progress};

/// The node name the experiment announces on `stand/progress` (the drive and the controller
/// wait for it).
pub const NODE_NAME: &str = "experiment";
/// The controller's node name (the target of setpoints).
pub const CONTROLLER: &str = "fly_controller";
/// The torque sensor's node name (the target of the tare).
pub const TORQUE_SENSOR: &str = "fly_torque_sensor";

/// An input of the experiment.
#[derive(Debug, Clone)]
pub enum Input {
    Stroke(StrokeEstimate),
    Drive(DriveState),
}

/// The experiment's place in stand time (pure). Times in ns on the wire.
#[derive(Debug, Clone)]
pub struct Schedule {
    /// Everything stamped at or before this is taken and decided on.
    pub anchor_ns: i64,
    /// How far ahead of `anchor_ns` actions are stamped and the stand may run.
    pub lead_ns: i64,
    /// How far past a pending action's stamp the stand may run until its target took it (the
    /// target's progress can reach the stamp only once samples past it exist).
    pub margin_ns: i64,
    /// Actions not yet taken by their target: (target node, stamp).
    pub pending: Vec<(String, i64)>,
    /// An explicit hold (controller restart): the stand may not pass it.
    pub hold_ns: Option<i64>,
}

impl Schedule {
    /// At the stand's start.
    pub fn new(lead_ns: i64, margin_ns: i64) -> Schedule {
        Schedule {
            anchor_ns: fly_msgs::stand_time::EPOCH_NS,
            lead_ns,
            margin_ns,
            pending: Vec::new(),
            hold_ns: None,
        }
    }

    /// The stamp of an action decided now.
    pub fn action_ns(&self) -> i64 {
        self.anchor_ns + self.lead_ns
    }

    /// The horizon: `lead` past the anchor, `margin` past the earliest pending action, and no
    /// further than an explicit hold.
    pub fn horizon_ns(&self) -> i64 {
        let mut h = self.anchor_ns + self.lead_ns;
        for (_, t) in &self.pending {
            h = h.min(t + self.margin_ns);
        }
        if let Some(t) = self.hold_ns {
            h = h.min(t + self.margin_ns);
        }
        h.max(1)
    }

    /// Drops the pending actions whose target's progress is at or past their stamp.
    pub fn settle(&mut self, progress_of: impl Fn(&str) -> Option<i64>) {
        self.pending
            .retain(|(node, t)| progress_of(node).is_none_or(|p| p < *t));
    }
}

/// The lead for the present stroke frequency: two stroke periods and two drive blocks, so the
/// next stroke completes inside it (at least `min_ns`).
pub fn lead_ns(frequency_hz: f64, block_s: f64, min_ns: i64) -> i64 {
    let f = if frequency_hz.is_finite() && frequency_hz > 0.0 {
        frequency_hz
    } else {
        1.0
    };
    (((2.0 / f + 2.0 * block_s) * 1e9).ceil() as i64).max(min_ns)
}

/// The schedule with the link, the inbox and the last stamp of each output topic.
pub struct Lock {
    pub link: Link,
    pub inbox: Inbox<Input>,
    pub schedule: Schedule,
    /// The resolved input topics (stroke, drive/state).
    pub inputs: Vec<String>,
    /// Last stamp published per output topic (resolved).
    pub outputs: BTreeMap<String, i64>,
    /// The stand's drive block [s] (for the lead).
    pub block_s: f64,
    /// Announced on `stand/progress` (after the tare): nothing is published before.
    pub announced: bool,
}

impl Lock {
    /// Publishes the experiment's progress (its anchor, horizon and outputs).
    pub fn publish(&mut self) -> Result<(), fly_node::topic::PublishError> {
        if !self.announced {
            return Ok(());
        }
        let tracker = &self.link.tracker;
        self.schedule
            .settle(|n| tracker.latest(n).map(|p| p.stamp_ns));
        let p = Progress {
            stamp_ns: self.schedule.anchor_ns,
            horizon_ns: self.schedule.horizon_ns(),
            last_stamps: self.outputs.iter().map(|(k, v)| (k.clone(), *v)).collect(),
            ..Progress::default()
        };
        self.link.publish(p).map(|_| ())
    }

    /// The input watermark; `None` while no lockstep node publishes the inputs.
    pub fn limit_ns(&self) -> Option<i64> {
        lockstep::input_limit_ns(&self.link.tracker, self.inputs.iter().map(String::as_str))
    }

    /// The next input at or before the watermark (the anchor moves to its stamp); when none is
    /// held, the anchor moves to the watermark and `None` is returned.
    pub fn next_input(&mut self) -> Option<Input> {
        self.next_until(i64::MAX)
    }

    /// As [`Lock::next_input`], taking nothing stamped after `cap` and moving the anchor no further.
    pub fn next_until(&mut self, cap: i64) -> Option<Input> {
        let limit = self.limit_ns()?.min(cap);
        if let Some((s, m)) = self.inbox.pop_until(limit) {
            self.schedule.anchor_ns = self.schedule.anchor_ns.max(s);
            return Some(m);
        }
        if limit > self.schedule.anchor_ns {
            self.schedule.anchor_ns = limit;
        }
        None
    }

    /// Sets the lead for a stroke frequency.
    pub fn set_frequency(&mut self, frequency_hz: f64) {
        self.schedule.lead_ns = lead_ns(frequency_hz, self.block_s, self.schedule.margin_ns);
    }

    /// The stamp for a message on `topic` decided now; noted as its last stamp.
    pub fn stamp_output(&mut self, topic: &str) -> i64 {
        let t = self.schedule.action_ns();
        let last = self.outputs.entry(topic.to_string()).or_insert(0);
        *last = (*last).max(t);
        *last
    }

    /// Holds the stand until `CONTROLLER` took the action stamped `t`.
    pub fn await_controller(&mut self, t: i64) {
        self.schedule.pending.push((CONTROLLER.to_string(), t));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_horizon_is_lead_past_the_anchor_and_held_at_pending_actions() {
        let e = fly_msgs::stand_time::EPOCH_NS;
        let mut s = Schedule::new(100, 10);
        assert_eq!(s.horizon_ns(), e + 100);
        s.anchor_ns = e + 50;
        let t = s.action_ns();
        assert_eq!(t, e + 150);
        s.pending.push((CONTROLLER.into(), t));
        s.anchor_ns = e + 120;
        assert_eq!(s.horizon_ns(), e + 160, "held at T + margin");
        s.settle(|_| Some(e + 149));
        assert_eq!(s.pending.len(), 1, "the controller has not taken it yet");
        s.settle(|_| Some(e + 150));
        assert!(s.pending.is_empty());
        assert_eq!(s.horizon_ns(), e + 220);
        s.hold_ns = Some(e + 130);
        assert_eq!(s.horizon_ns(), e + 140);
    }

    #[test]
    fn the_lead_covers_two_strokes_and_two_blocks() {
        assert_eq!(lead_ns(10.0, 0.01, 0), 220_000_000);
        assert_eq!(lead_ns(f64::NAN, 0.01, 0), 2_020_000_000);
        assert_eq!(lead_ns(200.0, 0.01, 50_000_000), 50_000_000);
    }
}
