//! fly_controller: the experiment runner starts one controller process per mode (open loop for
//! sweeps, then closed loop), so the recorded `controller/status` stream is cut where its mode
//! changes, and each part is replayed by a fresh core built with that mode and the map it
//! names (the model map from the parameter file, or the map file). Each process's inputs are
//! the recorded `torque_setpoint`, `stroke` and `actuator_setpoint` messages logged after the
//! previous process's last status; strokes stamped before the process's first status (it had
//! not subscribed yet) are skipped. Each input goes to the shell's own pure stage
//! (`fly_controller::node::Stage`), as its `run` loop hands it over.
//!
//! `controller/status` (one per stroke, stamped with it) is compared bit for bit. The
//! `drive/command` keep-alive runs on the wall clock (`command_rate_hz`), so a command value
//! held for less than a tick may never be sent: the recorded distinct values (consecutive
//! repeats merged, header stamps ignored) must appear in order among the replayed distinct
//! values.

use std::path::Path;

use fly_controller::core::{Controller, Setpoint};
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

/// Replays the controller processes and adds their checks to `report`; returns each process's
/// distinct commands in order (what the drive's replay takes for commands the bag lacks).
pub fn replay(
    rec: &Recording,
    setup: &Setup,
    overrides: &Overrides,
    report: &mut Report,
) -> Result<Vec<Vec<DriveCommand>>, ReplayError> {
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
    if procs.is_empty() {
        report.notes.push(format!(
            "{name}: no {status_topic} in the bag: the controller is not replayed"
        ));
        return Ok(Vec::new());
    }
    let mut model_map: Option<TorqueMap> = None;
    let mut out_status = Vec::new();
    let mut out_commands: Vec<(DriveCommand, usize)> = Vec::new();
    let inputs = [sp_topic.clone(), stroke_topic.clone(), act_topic.clone()];
    let all = rec.inputs(&inputs);
    let mut from_log_ns = 0u64;
    let by_stamp: std::collections::HashMap<i64, &[u8]> = recorded
        .iter()
        .map(|(m, st)| (st.header.stamp.to_nanos(), m.data.as_slice()))
        .collect();
    let mut reordered = 0usize;
    let mut starts = Vec::new();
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
        let ctl = Controller::new(s.controller.clone(), map).map_err(|e| params_error(name, e))?;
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
        // This process's events: strokes by stamp, other inputs by log time.
        let mut events = Vec::new();
        for (i, m) in all.iter().enumerate() {
            if *m.topic == *stroke_topic {
                let st = decode::<StrokeEstimate>(m, i)?;
                let t = st.header.stamp.to_nanos();
                if t >= first_stroke_ns && t <= last_stroke_ns {
                    events.push(Event::Stroke(st));
                }
            } else if m.log_time_ns > from_log_ns && m.log_time_ns <= until_ns {
                events.push(if *m.topic == *sp_topic {
                    Event::Setpoint(decode::<Vector3Stamped>(m, i)?)
                } else {
                    Event::Actuator(decode::<DriveCommand>(m, i)?)
                });
            }
        }
        let mut state = Shell {
            stage: node::Stage::new(ctl),
            receipts: std::rc::Rc::new(receipts(&statuses[p.statuses.clone()])),
            next_receipt: 0,
        };
        starts.push(out_commands.len());
        let mut commands = Commands(&mut out_commands);
        commands.emit(&state);
        let mut groups = events.split_inclusive(|e| matches!(e, Event::Stroke(_)));
        // Inputs logged since the previous stroke: before this stroke, unless the recorded
        // status says the controller handled them after it, or handled the next ones before it.
        let mut pending: Vec<Event> = Vec::new();
        let mut next = groups.next();
        while let Some(group) = next {
            next = groups.next();
            let (stroke, inputs) = match group.split_last() {
                Some((Event::Stroke(st), inputs)) => (Some(st), inputs),
                _ => (None, group),
            };
            pending.extend(inputs.iter().cloned());
            let Some(st) = stroke else { break };
            let after: Vec<Event> = match next {
                Some(g) => g
                    .iter()
                    .take_while(|e| !matches!(e, Event::Stroke(_)))
                    .cloned()
                    .collect(),
                None => Vec::new(),
            };
            let want = by_stamp.get(&st.header.stamp.to_nanos());
            let matches = |order: Order| {
                let mut probe = state.clone();
                probe.run(order, &pending, &after, st, &mut Commands(&mut Vec::new()));
                want.is_some_and(|w| {
                    let msg = node::status_msg(&probe.stage.ctl, st.header.stamp.clone(), 0);
                    let d = fly_msgs::cdr::encode(&msg).unwrap_or_default();
                    compare_fields(ControllerStatus::TYPE_NAME, w, &d, 0.0, &[]).matches()
                })
            };
            let order = [Order::Logged, Order::InputsLater, Order::NextEarlier]
                .into_iter()
                .find(|&o| match o {
                    Order::Logged => matches(o),
                    Order::InputsLater => !pending.is_empty() && matches(o),
                    Order::NextEarlier => !after.is_empty() && matches(o),
                })
                .unwrap_or(Order::Logged);
            if order != Order::Logged {
                reordered += 1;
            }
            state.run(order, &pending, &after, st, &mut commands);
            let msg = node::status_msg(&state.stage.ctl, st.header.stamp.clone(), 0);
            out_status.push(Replayed::of(&msg.header.stamp, &msg));
            pending = match order {
                Order::Logged => Vec::new(),
                Order::InputsLater => std::mem::take(&mut pending),
                Order::NextEarlier => {
                    // The next group's inputs are spent: drop them from it.
                    next = next.map(|g| &g[after.len().min(g.len())..]);
                    Vec::new()
                }
            };
        }
        for e in &pending {
            state.input(e, &mut commands);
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
    starts.push(replayed.len());
    let per_process: Vec<Vec<DriveCommand>> = starts
        .windows(2)
        .map(|w| replayed[w[0]..w[1]].to_vec())
        .collect();
    report
        .checks
        .push(compare_commands(rec, &command_topic, &replayed)?);
    if reordered > 0 {
        report.notes.push(format!(
            "{name}: {reordered} stroke(s) handled with a setpoint on the other side of it than logged (as their recorded status shows)"
        ));
    }
    if procs.len() > 1 {
        report.notes.push(format!(
            "{name}: {} controller processes replayed ({})",
            procs.len(),
            procs.iter().map(|p| p.mode).collect::<Vec<_>>().join(", ")
        ));
    }
    Ok(per_process)
}

/// One input of a controller process.
#[derive(Debug, Clone)]
enum Event {
    Stroke(StrokeEstimate),
    Setpoint(Vector3Stamped),
    Actuator(DriveCommand),
}

/// Where the inputs logged around a stroke were handled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Order {
    /// As logged: the inputs since the previous stroke before it.
    Logged,
    /// Those inputs after the stroke.
    InputsLater,
    /// Also the inputs logged before the next stroke, before this one.
    NextEarlier,
}

/// The distinct commands the process would send (its keep-alive repeats the latest).
struct Commands<'a>(&'a mut Vec<(DriveCommand, usize)>);

impl Commands<'_> {
    fn emit(&mut self, s: &Shell) {
        let m = s
            .stage
            .command(fly_msgs::builtin_interfaces::Time::default());
        if let Some(m) = m {
            if self.0.last().is_none_or(|(l, _)| !same_command(l, &m)) {
                self.0.push((m, 0));
            }
        }
    }
}

/// When each setpoint arrived, as the statuses show it: (setpoint, `setpoint_received` [ns]),
/// consecutive repeats merged.
fn receipts(statuses: &[ControllerStatus]) -> Vec<(Setpoint, i64)> {
    let mut out: Vec<(Setpoint, i64)> = Vec::new();
    for s in statuses {
        let r = (
            Setpoint {
                yaw_nm: s.setpoint_yaw_nm,
                pitch_nm: s.setpoint_pitch_nm,
            },
            s.setpoint_received.to_nanos(),
        );
        if out.last() != Some(&r) {
            out.push(r);
        }
    }
    out
}

/// The shell's pure stage, and the setpoints' arrival times on the shell's clock, which the
/// bag has only in the statuses.
#[derive(Debug, Clone)]
struct Shell {
    stage: node::Stage,
    receipts: std::rc::Rc<Vec<(Setpoint, i64)>>,
    next_receipt: usize,
}

impl Shell {
    /// The shell's handling of a setpoint or an actuator setpoint.
    fn input(&mut self, e: &Event, out: &mut Commands) {
        match e {
            Event::Setpoint(m) => {
                let sp = node::setpoint_of(m);
                let st = self.stage.ctl.status();
                let mut received = None;
                if (sp.yaw_nm, sp.pitch_nm) != (st.setpoint_yaw_nm, st.setpoint_pitch_nm) {
                    // A change: it arrived when the next status showing this setpoint says (one
                    // superseded before any stroke shows nowhere, and its time matters not).
                    if let Some(k) = self.receipts[self.next_receipt..]
                        .iter()
                        .position(|r| r.0 == sp)
                    {
                        let k = self.next_receipt + k;
                        received = Some(self.receipts[k].1);
                        self.next_receipt = k + 1;
                    }
                }
                let _ = self.stage.setpoint(m, received);
            }
            Event::Actuator(m) => {
                let _ = self.stage.actuator(m);
            }
            Event::Stroke(st) => self.stroke(st),
        }
        out.emit(self);
    }

    fn stroke(&mut self, st: &StrokeEstimate) {
        let _ = self.stage.stroke(st);
    }

    /// Handles the inputs around a stroke in `order`.
    fn run(
        &mut self,
        order: Order,
        pending: &[Event],
        after: &[Event],
        st: &StrokeEstimate,
        out: &mut Commands,
    ) {
        let inputs_first = order != Order::InputsLater;
        if inputs_first {
            for e in pending {
                self.input(e, out);
            }
        }
        if order == Order::NextEarlier {
            for e in after {
                self.input(e, out);
            }
        }
        self.stroke(st);
        out.emit(self);
    }
}

/// Same fields and values (header ignored).
pub fn same_command(a: &DriveCommand, b: &DriveCommand) -> bool {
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
