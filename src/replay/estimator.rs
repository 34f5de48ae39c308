//! fly_estimator: the recorded `wing_angle`, `body_torque` and (with `phase_from_drive`)
//! `drive/samples` through the shell's pure [`Stage`]; `stroke` bit for bit (through the
//! shell's `stroke_msg`, which sends values it could not estimate as 0 in an invalid cycle).
//!
//! Order: the bag's interleaving (log time), except that a drive block is fed no later than the
//! first wing or torque sample stamped at or after its first sample. Those samples are computed
//! from that very block by the plant, so the estimator (one hop from the drive, where the
//! recorder is another) normally has the block first; the recorder may log it a little after.
//!
//! (Since the estimator waits for the drive stream to pass a cycle's end before it takes the
//! cycle's phase, the order of drive blocks and wing samples no longer changes its output; the
//! order above is kept as the natural one.)

use fly_estimator::node::{self, Settings, Stage};
use fly_msgs::fly::{ActuatorSamples, StrokeEstimate};
use fly_msgs::geometry_msgs::WrenchStamped;
use fly_msgs::sensor_msgs::JointState;
use fly_msgs::topics;
use fly_msgs::RosMessage;

use super::{
    compare_topic, decode, params_error, Overrides, Recording, ReplayError, Replayed, Report, Setup,
};

/// The estimator's settings as the recording's parameter file gives them.
pub fn settings(setup: &Setup, overrides: &Overrides) -> Result<Settings, ReplayError> {
    let name = node::NODE_NAME;
    let p = setup.resolve(name, &node::param_specs(), &overrides.of(name))?;
    Settings::from_params(&p).map_err(|e| params_error(name, e))
}

/// Replays the estimator and adds its checks to `report`.
pub fn replay(
    rec: &Recording,
    setup: &Setup,
    overrides: &Overrides,
    report: &mut Report,
) -> Result<(), ReplayError> {
    let name = node::NODE_NAME;
    let s = settings(setup, overrides)?;
    let (angle, torque, samples) = (
        setup.topic(&topics::WING_ANGLE),
        setup.topic(&topics::BODY_TORQUE),
        setup.topic(&topics::DRIVE_SAMPLES),
    );
    let mut inputs = vec![angle.clone(), torque.clone()];
    if s.phase_from_drive {
        inputs.push(samples.clone());
    }
    let merged = rec.inputs(&inputs);
    let mut stage = Stage::new(s.estimator.clone()).map_err(|e| params_error(name, e))?;
    let mut out = Vec::new();
    for (i, m) in causal(merged, &samples).into_iter().enumerate() {
        if *m.topic == *angle {
            // A message without the joints is counted and skipped by the shell too.
            if let Ok(w) = node::wing_sample(&decode::<JointState>(m, i)?) {
                let _ = stage.wing(w);
            }
        } else if *m.topic == *torque {
            let _ = stage.torque(node::torque_sample(&decode::<WrenchStamped>(m, i)?));
        } else {
            stage.drive(&decode::<ActuatorSamples>(m, i)?);
        }
        for e in stage.out.drain(..) {
            let msg = node::stroke_msg(&e);
            out.push(Replayed::of(&msg.header.stamp, &msg));
        }
    }
    report.checks.push(compare_topic(
        rec,
        name,
        &setup.topic(&topics::STROKE),
        StrokeEstimate::TYPE_NAME,
        &out,
        0.0,
        &[],
    ));
    Ok(())
}

/// Moves each message of `leader` (in its own order) before the first other message stamped at
/// or after its stamp.
fn causal<'a>(
    merged: Vec<&'a fly_recorder::BagMessage>,
    leader: &str,
) -> Vec<&'a fly_recorder::BagMessage> {
    let stamp =
        |m: &fly_recorder::BagMessage| super::stamp_ns(&m.type_name, &m.data).unwrap_or(i64::MIN);
    let lead: Vec<(&fly_recorder::BagMessage, i64)> = merged
        .iter()
        .filter(|m| *m.topic == *leader)
        .map(|m| (*m, stamp(m)))
        .collect();
    let (mut next, mut slot) = (0usize, 0usize);
    let mut out = Vec::with_capacity(merged.len());
    for m in merged {
        if *m.topic == *leader {
            if slot >= next {
                out.push(lead[slot].0);
                next = slot + 1;
            }
            slot += 1;
        } else {
            let t = stamp(m);
            while next < lead.len() && lead[next].1 <= t {
                out.push(lead[next].0);
                next += 1;
            }
            out.push(m);
        }
    }
    out
}
