//! fly_estimator: the recorded `wing_angle`, `body_torque` and (with `phase_from_drive`)
//! `drive/samples` through the shell's pure [`Stage`]; `stroke` bit for bit (through the
//! shell's `stroke_msg`, which sends values it could not estimate as 0 in an invalid cycle).
//!
//! Order: the bag's interleaving (log time). The estimator waits for the torque and drive
//! streams to pass a cycle's end before it closes the cycle, so the order in which the
//! streams' messages arrive does not change its output.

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
    for (i, m) in merged.into_iter().enumerate() {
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
