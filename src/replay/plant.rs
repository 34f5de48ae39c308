//! fly_plant: every recorded `drive/samples` block through the shell's pure [`Stepper`]
//! (gap, stale and restart rules included); `wing_angle` and `wing_forces` bit for bit.

use fly_model::FlyParams;
use fly_msgs::fly::{ActuatorSamples, WingForces};
use fly_msgs::sensor_msgs::JointState;
use fly_msgs::topics;
use fly_msgs::RosMessage;
use fly_plant::node::{self, Settings, Stepper};

use super::{
    compare_topic, params_error, Overrides, Recording, ReplayError, Replayed, Report, Setup,
};

/// The plant's settings as the recording's parameter file gives them (model defaults from
/// `model_preset`, resolved twice like the node does).
pub fn settings(setup: &Setup, overrides: &Overrides) -> Result<Settings, ReplayError> {
    let name = node::NODE_NAME;
    let extra = overrides.of(name);
    let mut p = setup.resolve(name, &node::param_specs(&FlyParams::paper()), &extra)?;
    let preset = p
        .string("model_preset")
        .map_err(|e| params_error(name, e))?;
    if preset != "paper" {
        let params = FlyParams::preset(&preset).map_err(|e| params_error(name, e))?;
        p = setup.resolve(name, &node::param_specs(&params), &extra)?;
    }
    Settings::from_params(&p).map_err(|e| params_error(name, e))
}

/// `wing_angle` and `wing_forces` as compared, and `wing_forces` for the sensor's replay.
type PlantOutputs = (Vec<Replayed>, Vec<Replayed>, Vec<WingForces>);

/// One run of the plant from `stream[start]` on, up to outputs stamped `until_ns`.
fn run(
    s: &Settings,
    stream: &[ActuatorSamples],
    start: usize,
    until_ns: i64,
) -> Result<PlantOutputs, ReplayError> {
    let mut stepper = Stepper::new(s.clone()).map_err(|e| params_error(node::NODE_NAME, e))?;
    let (mut angles, mut forces, mut typed) = (Vec::new(), Vec::new(), Vec::new());
    for b in &stream[start.min(stream.len())..] {
        if b.header.stamp.to_nanos() > until_ns {
            break;
        }
        let (msgs, _) = stepper.push(b);
        for (js, wf) in msgs {
            angles.push(Replayed::of(&js.header.stamp, &js));
            forces.push(Replayed::of(&wf.header.stamp, &wf));
            typed.push(wf);
        }
    }
    Ok((angles, forces, typed))
}

/// Replays the plant and adds its checks to `report`; returns the replayed `wing_forces`.
///
/// Input: the recorded blocks, preceded by the drive replay's `upstream` blocks the bag lacks.
/// The plant starts at rest on the first block it receives, which is not in the bag: the start
/// is the latest block from which the first recorded outputs come out bit for bit
/// ([`super::find_start`]).
pub fn replay(
    rec: &Recording,
    setup: &Setup,
    overrides: &Overrides,
    report: &mut Report,
    upstream: &[ActuatorSamples],
) -> Result<Vec<WingForces>, ReplayError> {
    let name = node::NODE_NAME;
    let s = settings(setup, overrides)?;
    let recorded: Vec<ActuatorSamples> = rec
        .inputs_of::<ActuatorSamples>(&setup.topic(&topics::DRIVE_SAMPLES))?
        .into_iter()
        .map(|(_, b)| b)
        .collect();
    let first = recorded.first().map_or(u64::MAX, |b| b.first_index);
    let mut stream: Vec<ActuatorSamples> = upstream
        .iter()
        .filter(|b| b.first_index < first)
        .cloned()
        .collect();
    let first_recorded = stream.len();
    stream.extend(recorded);
    let angle_topic = setup.topic(&topics::WING_ANGLE);
    let first_out = rec
        .inputs(std::slice::from_ref(&angle_topic))
        .first()
        .and_then(|m| super::stamp_ns(&m.type_name, &m.data));
    let latest = first_out.map_or(0, |t| {
        stream
            .iter()
            .rposition(|b| b.header.stamp.to_nanos() <= t)
            .unwrap_or(0)
    });
    let start = super::find_start(rec, &angle_topic, (0..=latest).rev(), |j, until| {
        run(&s, &stream, j, until).map(|(a, _, _)| a)
    })?;
    let (angles, forces, typed) = run(&s, &stream, start.unwrap_or(latest), i64::MAX)?;
    if start != Some(first_recorded) {
        report.joined_apart.push(name.to_string());
    }
    match start {
        Some(j) => report.notes.push(format!(
            "{name}: started on the block at sample {}",
            stream.get(j).map_or(0, |b| b.first_index)
        )),
        None => report.notes.push(format!(
            "{name}: no start block reproduces the first recorded wing_angle; replayed from the block at sample {}",
            stream.get(latest).map_or(0, |b| b.first_index)
        )),
    }
    for (topic, type_name, out) in [
        (&topics::WING_ANGLE, JointState::TYPE_NAME, &angles),
        (&topics::WING_FORCES, WingForces::TYPE_NAME, &forces),
    ] {
        report.checks.push(compare_topic(
            rec,
            name,
            &setup.topic(topic),
            type_name,
            out,
            0.0,
            &[],
        ));
    }
    Ok(typed)
}
