//! fly_estimator: the recorded `wing_angle`, `body_torque` and (with `phase_from_drive`)
//! `drive/samples` through the shell's pure [`Stage`]; `stroke` bit for bit (through the
//! shell's `stroke_msg`, which sends values it could not estimate as 0 in an invalid cycle).
//!
//! Order: the bag's interleaving (log time), except that a drive block is fed no later than the
//! first wing or torque sample stamped at or after its first sample. Those samples are computed
//! from that very block by the plant, so the estimator (one hop from the drive, where the
//! recorder is another) normally has the block first; the recorder may log it a little after.
//!
//! Not bit-for-bit reproducible from a bag: whether a cycle's drive block had reached the
//! estimator when the cycle's last wing sample did. The shell's `select!` is biased toward
//! `wing_angle`, so under load it may handle wing samples before a drive block that arrived
//! with them; the cycle then has no (or a partial) drive phase and `phase_rad` falls back to the
//! phase relative to the cycle start. The replay therefore also runs the estimator with each
//! drive block held back by a quarter block up to three blocks ([`DRIVE_LAG_QUARTERS`]), and a recorded stroke that differs
//! from the prompt replay counts as reproduced when one of those replays gives it bit for bit
//! (the report counts them). Any other difference fails.

use fly_estimator::node::{self, Settings, Stage};
use fly_msgs::fly::{ActuatorSamples, StrokeEstimate};
use fly_msgs::geometry_msgs::WrenchStamped;
use fly_msgs::sensor_msgs::JointState;
use fly_msgs::topics;
use fly_msgs::RosMessage;

use super::{
    compare_topic_with, decode, params_error, Overrides, Recording, ReplayError, Replayed, Report,
    Setup,
};

/// Lags of the alternate replays, in quarter drive blocks (1 to 12: a quarter block to three
/// blocks): a block is fed only once the wing samples reached that far past its start. Three
/// blocks late no drive sample of the cycle is there any more, so longer lags change nothing.
pub const DRIVE_LAG_QUARTERS: u32 = 12;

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
    let block_ns = rec
        .inputs_of::<ActuatorSamples>(&samples)?
        .first()
        .map_or(0, |(_, b)| {
            (b.delta1_m.len() as f64 / b.sample_rate_hz.max(1.0) * 1e9).round() as i64
        });
    let run = |lag_ns: i64| -> Result<Vec<Replayed>, ReplayError> {
        let mut stage = Stage::new(s.estimator.clone()).map_err(|e| params_error(name, e))?;
        let mut out = Vec::new();
        for (i, m) in causal(merged.clone(), &samples, lag_ns)
            .into_iter()
            .enumerate()
        {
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
        Ok(out)
    };
    let prompt = run(0)?;
    let lagged = if s.phase_from_drive {
        (1..=DRIVE_LAG_QUARTERS)
            .map(|k| run(i64::from(k) * block_ns / 4))
            .collect::<Result<Vec<_>, _>>()?
    } else {
        Vec::new()
    };
    let (mut c, by_lag) = compare_topic_with(
        rec,
        name,
        &setup.topic(&topics::STROKE),
        StrokeEstimate::TYPE_NAME,
        &prompt,
        &lagged,
        0.0,
        &[],
    );
    if by_lag.iter().any(|&n| n > 0) {
        c.note = Some(format!(
            "{} stroke(s) reproduced only with the drive block arriving late (per quarter block of lag: {:?})",
            by_lag.iter().sum::<usize>(),
            by_lag
        ));
    }
    report.checks.push(c);
    Ok(())
}

/// Moves each message of `leader` (in its own order) before the first other message stamped at
/// or after its stamp plus `lag_ns`.
fn causal<'a>(
    merged: Vec<&'a fly_recorder::BagMessage>,
    leader: &str,
    lag_ns: i64,
) -> Vec<&'a fly_recorder::BagMessage> {
    let stamp =
        |m: &fly_recorder::BagMessage| super::stamp_ns(&m.type_name, &m.data).unwrap_or(i64::MIN);
    let lead: Vec<(&fly_recorder::BagMessage, i64)> = merged
        .iter()
        .filter(|m| *m.topic == *leader)
        .map(|m| (*m, stamp(m).saturating_add(lag_ns)))
        .collect();
    let (mut next, mut slot) = (0usize, 0usize);
    let mut out = Vec::with_capacity(merged.len());
    for m in merged {
        if *m.topic == *leader {
            // With a lag, a block is held until the samples pass it (never before its slot).
            if slot >= next && lag_ns == 0 {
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
    out.extend(lead[next..].iter().map(|(m, _)| *m));
    out
}
