//! fly_drive: the recorded `drive/command` messages handed to the shell's pure [`Stage`] before
//! the block whose `commands_received` and `last_command_stamp` first count them; its
//! `drive/samples` and `drive/state` compared bit for bit.
//!
//! The drive and the recorder each join a new controller process's command stream when
//! discovery matches them, so either may lack its first few commands. Between two blocks the
//! drive handled `commands_received` more commands, the last stamped `last_command_stamp`; the
//! bag's commands stamped up to that one are used, the earliest dropped if the bag has more
//! (the drive joined later), or, if it has fewer (the recorder joined later), the missing ones
//! taken as the controller replay's command before the next recorded one in the same process
//! (a new process sends its first command until its first stroke changes it). The bit-for-bit
//! comparison then checks the guess.

use fly_drive::node::{self, Settings, Stage};
use fly_msgs::fly::{ActuatorSamples, DriveCommand, DriveState};
use fly_msgs::topics;
use fly_msgs::RosMessage;

use super::{
    compare_topic, params_error, Overrides, Recording, ReplayError, Replayed, Report, Setup,
};

/// The drive's settings as the recording's parameter file gives them.
pub fn settings(setup: &Setup, overrides: &Overrides) -> Result<Settings, ReplayError> {
    let p = setup.resolve(
        node::NODE_NAME,
        &node::param_specs(),
        &overrides.of(node::NODE_NAME),
    )?;
    Settings::from_params(&p).map_err(|e| params_error(node::NODE_NAME, e))
}

/// Replays the drive and adds its checks to `report`; returns the replayed blocks (from sample
/// 0, so also those the bag lacks). `processes`: each controller process's distinct commands
/// from its replay ([`super::controller::replay`]).
pub fn replay(
    rec: &Recording,
    setup: &Setup,
    overrides: &Overrides,
    report: &mut Report,
    processes: &[Vec<DriveCommand>],
) -> Result<Vec<ActuatorSamples>, ReplayError> {
    let name = node::NODE_NAME;
    let s = settings(setup, overrides)?;
    let mut stage = Stage::new(&s).map_err(|e| params_error(name, e))?;
    if let Some(startup) = node::startup_command(&s) {
        stage
            .drive
            .apply_command(0.0, &startup)
            .map_err(|e| params_error(name, e))?;
    }
    let samples_topic = setup.topic(&topics::DRIVE_SAMPLES);
    let state_topic = setup.topic(&topics::DRIVE_STATE);
    let commands: Vec<DriveCommand> = rec
        .inputs_of::<DriveCommand>(&setup.topic(&topics::DRIVE_COMMAND))?
        .into_iter()
        .map(|(_, c)| c)
        .collect();
    let blocks = rec.inputs_of::<ActuatorSamples>(&samples_topic)?;

    let (mut out_samples, mut out_states) = (Vec::new(), Vec::new());
    let mut replayed = Vec::new();
    let mut short_of_commands = None;
    let mut pos = 0usize;
    let (mut padded, mut dropped) = (0u64, 0usize);
    for (_, b) in &blocks {
        // Blocks the bag lacks (none in a complete recording) are generated without commands.
        while stage.drive.next_index() <= b.first_index {
            let applied = stage.commands_received;
            if stage.drive.next_index() == b.first_index && b.commands_received > applied {
                let delta = (b.commands_received - applied) as usize;
                let last_ns = b.last_command_stamp.to_nanos();
                let chosen: Vec<&DriveCommand> = if last_ns == 0 {
                    // No stamp: the next `delta` recorded commands.
                    let end = (pos + delta).min(commands.len());
                    let v = commands[pos..end].iter().collect();
                    pos = end;
                    v
                } else {
                    let end = pos
                        + commands[pos..].partition_point(|c| c.header.stamp.to_nanos() <= last_ns);
                    let interval = &commands[pos..end];
                    let v: Vec<&DriveCommand> = if interval.len() >= delta {
                        dropped += interval.len() - delta;
                        interval[interval.len() - delta..].iter().collect()
                    } else {
                        let fill = interval
                            .first()
                            .or(commands.get(end))
                            .map(|next| before_in_process(processes, next));
                        padded += (delta - interval.len()) as u64;
                        fill.into_iter()
                            .cycle()
                            .take(delta - interval.len())
                            .chain(interval)
                            .collect()
                    };
                    pos = end;
                    v
                };
                if chosen.len() < delta {
                    short_of_commands.get_or_insert((b.first_index, b.commands_received));
                }
                for c in chosen {
                    // Rejected commands count too, as in the shell.
                    let _ = stage.command(c);
                }
                // The two counters are the replay's inputs: carried over as recorded.
                stage.commands_received = b.commands_received;
                stage.last_command_stamp = b.last_command_stamp.clone();
            }
            let out = stage.block().map_err(|e| params_error(name, e))?;
            out_samples.push(Replayed::of(&out.samples.header.stamp, &out.samples));
            replayed.push(out.samples);
            if let Some((m, _)) = out.state {
                out_states.push(Replayed::of(&m.header.stamp, &m));
            }
        }
    }
    if padded > 0 || dropped > 0 {
        report.notes.push(format!(
            "{name}: {padded} command(s) the drive handled but the bag lacks taken from the controller replay; {dropped} recorded command(s) the drive never got left out"
        ));
    }
    let mut c = compare_topic(
        rec,
        name,
        &samples_topic,
        ActuatorSamples::TYPE_NAME,
        &out_samples,
        0.0,
        &[],
    );
    if let Some((index, count)) = short_of_commands {
        c.note = Some(format!(
            "the block at sample {index} counts {count} commands handled, the bag holds {}",
            commands.len()
        ));
        c.unmatched = c.unmatched.max(1);
    }
    report.checks.push(c);
    report.checks.push(compare_topic(
        rec,
        name,
        &state_topic,
        DriveState::TYPE_NAME,
        &out_states,
        0.0,
        &[],
    ));
    Ok(replayed)
}

/// The command a controller process sent before `next`: its first one if `next` is it (or not
/// found), else the distinct value before `next`.
fn before_in_process<'a>(
    processes: &'a [Vec<DriveCommand>],
    next: &'a DriveCommand,
) -> &'a DriveCommand {
    for p in processes {
        if let Some(i) = p
            .iter()
            .position(|c| super::controller::same_command(c, next))
        {
            return if i == 0 { next } else { &p[i - 1] };
        }
    }
    next
}
