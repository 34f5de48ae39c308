//! fly_torque_sensor: every recorded `wing_forces` through the shell's pure [`Stage`]; the
//! recorded tares requested before the input they preceded; `body_torque` bit for bit.
//!
//! The bag logs a tare request and the 2 kHz `wing_forces` stream as the recorder heard them,
//! not where in that stream the sensor heard the request. A tare averages the next
//! `tare_samples` raw readings, so one input earlier or later changes the tare and every
//! reading after it. The replay therefore locates each tare: among the inputs within
//! [`TARE_SEARCH_INPUTS`] of its logged position, the one before which a tare yields exactly the
//! tare values the sensor reported on `torque_sensor/status`. Without a matching status (or
//! position) the logged position is used, and a wrong tare shows up as a mismatch.

use fly_msgs::fly::{TorqueSensorStatus, WingForces};
use fly_msgs::geometry_msgs::WrenchStamped;
use fly_msgs::std_msgs::Empty;
use fly_msgs::topics;
use fly_msgs::RosMessage;
use fly_torque_sensor::core::WrenchSample;
use fly_torque_sensor::node::{self, Settings, Stage};

use super::{
    compare_topic, params_error, Overrides, Recording, ReplayError, Replayed, Report, Setup,
};

/// How many `wing_forces` inputs either side of its logged position a tare is searched at
/// (0.2 s of the 2 kHz stream: far more than the recorder's and the sensor's delivery differ).
pub const TARE_SEARCH_INPUTS: usize = 400;

/// The sensor's settings as the recording's parameter file gives them.
pub fn settings(setup: &Setup, overrides: &Overrides) -> Result<Settings, ReplayError> {
    let name = node::NODE_NAME;
    let p = setup.resolve(name, &node::param_specs(), &overrides.of(name))?;
    Settings::from_params(&p).map_err(|e| params_error(name, e))
}

/// Feeds `inputs[..end]` to `stage`, with a tare requested before each input in `tares`.
fn feed(
    stage: &mut Stage,
    inputs: &[WrenchSample],
    end: usize,
    tares: &[usize],
    out: &mut Vec<Replayed>,
    keep: bool,
) {
    for (i, s) in inputs[..end].iter().enumerate() {
        for _ in tares.iter().filter(|&&t| t == i) {
            stage.sensor().request_tare();
        }
        let (readings, _) = stage.push(s);
        if keep {
            for r in readings {
                let m = node::body_torque(r);
                out.push(Replayed::of(&m.header.stamp, &m));
            }
        }
    }
}

/// The input before which tare number `placed.len()` (after those at `placed`) yields `target`.
fn locate(
    s: &Settings,
    inputs: &[WrenchSample],
    placed: &[usize],
    guess: usize,
    target: [f64; 3],
) -> Result<Option<usize>, ReplayError> {
    let name = node::NODE_NAME;
    let lo = guess
        .saturating_sub(TARE_SEARCH_INPUTS)
        .max(placed.last().map_or(0, |p| p + 1));
    let hi = (guess + TARE_SEARCH_INPUTS).min(inputs.len());
    let mut stage = Stage::new(s.sensor.clone()).map_err(|e| params_error(name, e))?;
    feed(
        &mut stage,
        inputs,
        lo.min(inputs.len()),
        placed,
        &mut Vec::new(),
        false,
    );
    let done_before = placed.len() as u64;
    let mut buf = Vec::new();
    for j in lo..hi {
        let mut cand = stage.sensor().clone();
        cand.request_tare();
        for x in &inputs[j..] {
            let _ = cand.push(x, &mut buf);
            buf.clear();
            let st = cand.take_status();
            if st.tare_count > done_before {
                if [st.tare_yaw_nm, st.tare_pitch_nm, st.tare_lift_n] == target {
                    return Ok(Some(j));
                }
                break;
            }
        }
        let _ = stage.push(&inputs[j]);
    }
    Ok(None)
}

/// Replays the sensor and adds its checks to `report`.
///
/// Input: the recorded `wing_forces`, preceded by the plant replay's `upstream` messages the
/// bag lacks. The sensor starts on the first input it receives (its noise generator draws one
/// value per reading from there), which is not in the bag: the start is the latest input from
/// which the first recorded readings come out bit for bit ([`super::find_start`]).
pub fn replay(
    rec: &Recording,
    setup: &Setup,
    overrides: &Overrides,
    report: &mut Report,
    upstream: &[WingForces],
) -> Result<(), ReplayError> {
    let name = node::NODE_NAME;
    let s = settings(setup, overrides)?;
    let forces_topic = setup.topic(&topics::WING_FORCES);
    let forces = rec.inputs_of::<WingForces>(&forces_topic)?;
    let first = forces
        .first()
        .map_or(i64::MAX, |(_, m)| m.header.stamp.to_nanos());
    let prefix: Vec<WrenchSample> = upstream
        .iter()
        .filter(|m| m.header.stamp.to_nanos() < first)
        .map(node::wrench_sample)
        .collect();
    let offset = prefix.len();
    let mut inputs = prefix;
    inputs.extend(forces.iter().map(|(_, m)| node::wrench_sample(m)));
    let torque_topic = setup.topic(&topics::BODY_TORQUE);
    let first_out = rec
        .inputs(std::slice::from_ref(&torque_topic))
        .first()
        .and_then(|m| super::stamp_ns(&m.type_name, &m.data))
        .map_or(f64::INFINITY, |t| t as f64 * 1e-9);
    let latest = inputs
        .iter()
        .rposition(|w| w.stamp_s <= first_out)
        .unwrap_or(0);
    let start = super::find_start(rec, &torque_topic, (0..=latest).rev(), |j, until| {
        let mut stage = Stage::new(s.sensor.clone()).map_err(|e| params_error(name, e))?;
        let mut out = Vec::new();
        let end = inputs
            .iter()
            .rposition(|w| w.stamp_s <= until as f64 * 1e-9 + 1e-3)
            .map_or(inputs.len(), |e| (e + 2).min(inputs.len()));
        feed(
            &mut stage,
            &inputs[j.min(end)..end],
            end - j.min(end),
            &[],
            &mut out,
            true,
        );
        Ok(out)
    })?;
    let j0 = start.unwrap_or(latest);
    if start != Some(offset) {
        report.joined_apart.push(name.to_string());
    }
    report.notes.push(match start {
        Some(_) => format!("{name}: started on wing_forces stamped {:.4} s", inputs[j0].stamp_s),
        None => format!(
            "{name}: no start reproduces the first recorded body_torque; replayed from wing_forces stamped {:.4} s",
            inputs.get(j0).map_or(0.0, |w| w.stamp_s)
        ),
    });
    let inputs = &inputs[j0..];
    let statuses =
        rec.inputs_of::<TorqueSensorStatus>(&setup.topic(&topics::TORQUE_SENSOR_STATUS))?;
    let tares = rec.inputs_of::<Empty>(&setup.topic(&topics::TORQUE_SENSOR_TARE))?;
    let mut placed = Vec::new();
    for (k, (m, _)) in tares.iter().enumerate() {
        let logged = (forces.partition_point(|(f, _)| f.log_time_ns < m.log_time_ns) + offset)
            .saturating_sub(j0);
        let target = statuses
            .iter()
            .find(|(_, st)| st.tare_count > k as u64)
            .map(|(_, st)| [st.tare_yaw_nm, st.tare_pitch_nm, st.tare_lift_n]);
        let at = match target {
            Some(t) => locate(&s, inputs, &placed, logged, t)?,
            None => None,
        };
        match at {
            Some(j) => report.notes.push(format!(
                "{name}: tare #{k} located before wing_forces input {j} (logged before input {logged})"
            )),
            None => report.notes.push(format!(
                "{name}: tare #{k} not located from torque_sensor/status; replayed at its logged position (input {logged})"
            )),
        }
        placed.push(at.unwrap_or(logged));
    }
    let mut stage = Stage::new(s.sensor.clone()).map_err(|e| params_error(name, e))?;
    let mut out = Vec::new();
    feed(&mut stage, inputs, inputs.len(), &placed, &mut out, true);
    report.checks.push(compare_topic(
        rec,
        name,
        &torque_topic,
        WrenchStamped::TYPE_NAME,
        &out,
        0.0,
        &[],
    ));
    Ok(())
}
