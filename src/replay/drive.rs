//! fly_drive: the recorded `drive/command` messages applied to the drive core before the block
//! whose `commands_received` first counts them, exactly as the shell applies them (at stand
//! time `next_index / sample_rate_hz`); `drive/samples` and `drive/state` (the shell's
//! publishing rule: every `state_rate_hz` of stand time and on a state change) compared bit for
//! bit.

use fly_drive::core::{Drive, SampleBlock};
use fly_drive::node::{self, Settings};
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
/// 0, so also those the bag lacks).
pub fn replay(
    rec: &Recording,
    setup: &Setup,
    overrides: &Overrides,
    report: &mut Report,
) -> Result<Vec<ActuatorSamples>, ReplayError> {
    let name = node::NODE_NAME;
    let s = settings(setup, overrides)?;
    let mut drive = Drive::new(s.drive.clone()).map_err(|e| params_error(name, e))?;
    let fs = s.drive.sample_rate_hz;
    let n = s.drive.block_size;
    if let Some(startup) = node::startup_command(&s) {
        drive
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

    let state_every = ((fs / s.state_rate_hz).round() as u64).max(1);
    let mut next_state_index: u64 = 0;
    let mut last_state = (drive.run_state(), false);
    let mut applied: u64 = 0;
    let mut block = SampleBlock::default();
    let (mut out_samples, mut out_states) = (Vec::new(), Vec::new());
    let mut replayed = Vec::new();
    let mut short_of_commands = None;
    for (_, b) in &blocks {
        // Blocks the bag lacks (none in a complete recording) are generated without commands.
        while drive.next_index() <= b.first_index {
            if drive.next_index() == b.first_index {
                while applied < b.commands_received {
                    let Some(c) = commands.get(applied as usize) else {
                        short_of_commands.get_or_insert((b.first_index, b.commands_received));
                        break;
                    };
                    let now_s = drive.next_index() as f64 / fs;
                    // Rejected commands count too, as in the shell.
                    let _ = drive.apply_command(now_s, &node::command_from_msg(c));
                    applied += 1;
                }
            }
            let t0 = drive.next_index();
            drive
                .step_block_into(t0 as f64 / fs, n, fs, &mut block)
                .map_err(|e| params_error(name, e))?;
            let msg = node::samples_msg(&block, applied);
            out_samples.push(Replayed::of(&msg.header.stamp, &msg));
            replayed.push(msg);
            let t1 = drive.next_index();
            let snap = drive.snapshot(t1 as f64 / fs);
            let now_state = (snap.state, snap.limited);
            if now_state != last_state || t1 >= next_state_index {
                last_state = now_state;
                next_state_index = t1 + state_every;
                let m = node::state_msg(&snap, node::stand_time(t1, fs));
                out_states.push(Replayed::of(&m.header.stamp, &m));
            }
        }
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
