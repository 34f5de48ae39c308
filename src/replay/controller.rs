//! fly_controller: the experiment runner starts one controller process per mode (open loop for
//! sweeps, then closed loop), so the recorded `controller/status` stream is cut where its mode
//! changes, and each part is replayed by a fresh core built with that mode and the map it
//! names (the model map from the parameter file, or the map file). Each process's inputs are
//! the recorded `torque_setpoint`, `stroke` and `actuator_setpoint` messages logged after the
//! previous process's last status; strokes stamped before the process's first status (it had
//! not subscribed yet) are skipped. Handling mirrors the shell's `run` loop through its pure
//! helpers.
//!
//! `controller/status` (one per stroke, stamped with it) is compared bit for bit. The
//! `drive/command` keep-alive runs on the wall clock (`command_rate_hz`), so a command value
//! held for less than a tick may never be sent: the recorded distinct values (consecutive
//! repeats merged, header stamps ignored) must appear in order among the replayed distinct
//! values.

use std::path::Path;

use fly_controller::core::{Command, Controller, Mode};
use fly_controller::node::{self, Settings};
use fly_controller::torque_map::TorqueMap;
use fly_msgs::fly::{ControllerStatus, DriveCommand, StrokeEstimate};
use fly_msgs::geometry_msgs::Vector3Stamped;
use fly_msgs::topics;
use fly_msgs::RosMessage;
use fly_recorder::bless::{compare_fields, FieldDiff};

use super::{
    compare_topic, decode, params_error, Overrides, Recording, ReplayError, Replayed, Report,
    Setup, TopicCheck,
};

/// A controller process seen in the recording: its mode and its statuses (indexes).
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    /// Mode parameter name (`open_loop`, ...).
    pub mode: &'static str,
    /// The map it names (`torque_map_source`).
    pub map_source: String,
    /// Indexes of its statuses in the recorded status stream.
    pub statuses: std::ops::Range<usize>,
}

fn mode_name(mode: u8) -> Option<&'static str> {
    match mode {
        ControllerStatus::MODE_CLOSED_LOOP => Some("closed_loop"),
        ControllerStatus::MODE_OPEN_LOOP => Some("open_loop"),
        ControllerStatus::MODE_FEEDFORWARD_ONLY => Some("feedforward_only"),
        _ => None,
    }
}

/// Cuts the recorded statuses into controller processes (a new one where mode or map changes).
pub fn instances(statuses: &[ControllerStatus]) -> Result<Vec<Instance>, ReplayError> {
    let mut out: Vec<Instance> = Vec::new();
    for (i, s) in statuses.iter().enumerate() {
        let mode = mode_name(s.mode).ok_or_else(|| ReplayError::Unsupported {
            node: node::NODE_NAME.into(),
            reason: format!("controller/status #{i} has mode {} (allowed 0..=2)", s.mode),
        })?;
        match out.last_mut() {
            Some(last) if last.mode == mode && last.map_source == s.torque_map_source => {
                last.statuses.end = i + 1;
            }
            _ => out.push(Instance {
                mode,
                map_source: s.torque_map_source.clone(),
                statuses: i..i + 1,
            }),
        }
    }
    Ok(out)
}

/// The controller's settings for one process (`mode`, map file) from the parameter file.
pub fn settings(
    setup: &Setup,
    overrides: &Overrides,
    mode: &str,
    map_file: Option<&Path>,
) -> Result<Settings, ReplayError> {
    let name = node::NODE_NAME;
    let mut extra = vec![format!("mode:={mode}")];
    if let Some(f) = map_file {
        extra.push(format!("torque_map_file:={}", f.display()));
    }
    extra.extend(overrides.of(name));
    let p = setup.resolve(name, &node::param_specs(), &extra)?;
    Settings::from_params(&p).map_err(|e| params_error(name, e))
}

/// The map a process named: a file that exists (as recorded, or under the repository root),
/// else the model map the parameter file describes.
fn map_file_of(setup: &Setup, source: &str) -> Option<std::path::PathBuf> {
    if source.starts_with("model ") {
        return None;
    }
    [Path::new(source).to_path_buf(), setup.root.join(source)]
        .into_iter()
        .find(|p| p.is_file())
}

/// Replays the controller processes and adds their checks to `report`.
pub fn replay(
    rec: &Recording,
    setup: &Setup,
    overrides: &Overrides,
    report: &mut Report,
) -> Result<(), ReplayError> {
    let name = node::NODE_NAME;
    let status_topic = setup.topic(&topics::CONTROLLER_STATUS);
    let command_topic = setup.topic(&topics::DRIVE_COMMAND);
    let (sp_topic, stroke_topic, act_topic) = (
        setup.topic(&topics::TORQUE_SETPOINT),
        setup.topic(&topics::STROKE),
        setup.topic(&topics::ACTUATOR_SETPOINT),
    );
    let recorded = rec.inputs_of::<ControllerStatus>(&status_topic)?;
    let statuses: Vec<ControllerStatus> = recorded.iter().map(|(_, s)| s.clone()).collect();
    let procs = instances(&statuses)?;
    let mut model_map: Option<TorqueMap> = None;
    let mut out_status = Vec::new();
    let mut out_commands: Vec<(DriveCommand, usize)> = Vec::new();
    let inputs = [sp_topic.clone(), stroke_topic.clone(), act_topic.clone()];
    let all = rec.inputs(&inputs);
    let mut from_log_ns = 0u64;
    for (k, p) in procs.iter().enumerate() {
        let file = map_file_of(setup, &p.map_source);
        if file.is_none() && !p.map_source.starts_with("model ") {
            return Err(ReplayError::Unsupported {
                node: name.into(),
                reason: format!(
                    "controller process {k} ({}) used the torque map file {:?}, which is not here",
                    p.mode, p.map_source
                ),
            });
        }
        let s = settings(setup, overrides, p.mode, file.as_deref())?;
        let map = match &file {
            Some(_) => node::load_map(&s).map_err(|e| params_error(name, e))?,
            None => match &model_map {
                Some(m) => m.clone(),
                None => {
                    let m = node::load_map(&s).map_err(|e| params_error(name, e))?;
                    model_map = Some(m.clone());
                    m
                }
            },
        };
        let mut ctl =
            Controller::new(s.controller.clone(), map).map_err(|e| params_error(name, e))?;
        // Strokes by stamp: from the one this process first answered to the one it last
        // answered (the last process: to the end). Other inputs by log time: after the previous
        // process's last status, up to this one's last status.
        let first_stroke_ns = statuses[p.statuses.start].header.stamp.to_nanos();
        let (last_stroke_ns, until_ns) = if k + 1 < procs.len() {
            (
                statuses[p.statuses.end - 1].header.stamp.to_nanos(),
                recorded[p.statuses.end - 1].0.log_time_ns,
            )
        } else {
            (i64::MAX, u64::MAX)
        };
        let mut open_loop: Option<DriveCommand> = None;
        let mut emit = |ctl: &Controller, open_loop: &Option<DriveCommand>, log_index: usize| {
            let stamp = fly_msgs::builtin_interfaces::Time::default();
            let m = match ctl.config().mode {
                Mode::OpenLoop => open_loop
                    .as_ref()
                    .map(|sp| node::open_loop_command(sp, &ctl.command(), stamp)),
                _ => Some(node::closed_loop_command(ctl.map(), &ctl.command(), stamp)),
            };
            if let Some(m) = m {
                if out_commands
                    .last()
                    .is_none_or(|(l, _)| !same_command(l, &m))
                {
                    out_commands.push((m, log_index));
                }
            }
        };
        emit(&ctl, &open_loop, 0);
        for (i, m) in all.iter().enumerate() {
            let is_stroke = *m.topic == *stroke_topic;
            if !is_stroke && (m.log_time_ns <= from_log_ns || m.log_time_ns > until_ns) {
                continue;
            }
            if *m.topic == *sp_topic {
                let _ = ctl.set_setpoint(node::setpoint_of(&decode::<Vector3Stamped>(m, i)?));
            } else if *m.topic == *stroke_topic {
                let st = decode::<StrokeEstimate>(m, i)?;
                let t = st.header.stamp.to_nanos();
                if t < first_stroke_ns || t > last_stroke_ns {
                    continue;
                }
                let _ = ctl.update(&node::measurement_of(&st));
                let msg = node::status_msg(&ctl, st.header.stamp.clone(), 0);
                out_status.push(Replayed::of(&msg.header.stamp, &msg));
            } else {
                if ctl.config().mode != Mode::OpenLoop {
                    continue;
                }
                let a = decode::<DriveCommand>(m, i)?;
                let acc = open_loop.get_or_insert_with(DriveCommand::default);
                node::merge_setpoint(acc, &a);
                let cmd = Command {
                    delta2_m: acc.delta2_m,
                    delta3_m: acc.delta3_m,
                    offset_m: acc.power_offset_m,
                };
                let _ = ctl.forward(&cmd);
            }
            emit(&ctl, &open_loop, i);
        }
        from_log_ns = until_ns;
    }
    report.checks.push(compare_topic(
        rec,
        name,
        &status_topic,
        ControllerStatus::TYPE_NAME,
        &out_status,
        0.0,
        &[],
    ));
    let replayed: Vec<DriveCommand> = out_commands.into_iter().map(|(c, _)| c).collect();
    report
        .checks
        .push(compare_commands(rec, &command_topic, &replayed)?);
    if procs.len() > 1 {
        report.notes.push(format!(
            "{name}: {} controller processes replayed ({})",
            procs.len(),
            procs.iter().map(|p| p.mode).collect::<Vec<_>>().join(", ")
        ));
    }
    Ok(())
}

/// Same fields and values (header ignored).
fn same_command(a: &DriveCommand, b: &DriveCommand) -> bool {
    (
        a.fields,
        a.power_frequency_hz.to_bits(),
        a.power_amplitude_m.to_bits(),
        a.power_offset_m.to_bits(),
        a.delta2_m.to_bits(),
        a.delta3_m.to_bits(),
    ) == (
        b.fields,
        b.power_frequency_hz.to_bits(),
        b.power_amplitude_m.to_bits(),
        b.power_offset_m.to_bits(),
        b.delta2_m.to_bits(),
        b.delta3_m.to_bits(),
    )
}

/// The recorded distinct commands must be a subsequence of the replayed distinct ones.
fn compare_commands(
    rec: &Recording,
    topic: &str,
    replayed: &[DriveCommand],
) -> Result<TopicCheck, ReplayError> {
    let mut c = TopicCheck::new(node::NODE_NAME, topic, 0.0);
    c.note =
        Some("distinct values in order (keep-alive repeats merged, header stamps ignored)".into());
    let mut distinct: Vec<(&fly_recorder::BagMessage, DriveCommand)> = Vec::new();
    for (m, cmd) in rec.inputs_of::<DriveCommand>(topic)? {
        if distinct.last().is_none_or(|(_, l)| !same_command(l, &cmd)) {
            distinct.push((m, cmd));
        }
    }
    c.recorded = distinct.len();
    c.replayed = replayed.len();
    let mut j = 0usize;
    for (i, (m, cmd)) in distinct.iter().enumerate() {
        match replayed[j..].iter().position(|r| same_command(r, cmd)) {
            Some(p) => {
                j += p + 1;
                c.compared += 1;
                c.identical += 1;
            }
            None => {
                c.unmatched = distinct.len() - i;
                // Name the field against the next replayed value not yet matched.
                let (g, r) = (
                    fly_msgs::cdr::encode(cmd).unwrap_or_default(),
                    replayed
                        .get(j)
                        .map(|x| fly_msgs::cdr::encode(x).unwrap_or_default()),
                );
                let (field, golden, replayed_v) = match &r {
                    Some(r) => compare_fields(DriveCommand::TYPE_NAME, &g, r, 0.0, &["header"])
                        .first
                        .unwrap_or_else(|| ("(value)".into(), "?".into(), "?".into())),
                    None => ("(value)".into(), format!("{cmd:?}"), "(none left)".into()),
                };
                if let Some(r) = &r {
                    c.max_abs_diff =
                        compare_fields(DriveCommand::TYPE_NAME, &g, r, 0.0, &["header"])
                            .max_abs_diff;
                }
                c.first = Some(FieldDiff {
                    index: i,
                    time_s: rec.time_s(m.log_time_ns),
                    field,
                    golden,
                    recorded: replayed_v,
                });
                break;
            }
        }
    }
    c.mismatches = usize::from(c.unmatched > 0);
    Ok(c)
}
