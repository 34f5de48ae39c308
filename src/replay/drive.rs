//! fly_drive: its `drive/samples` and `drive/state` from the recorded `drive/command` messages,
//! bit for bit. Each recorded block lists the commands the drive applied within it and the
//! sample each took effect at (`applied_command_stamps`, `applied_at`): the replay applies the
//! recorded command of that stamp there, and nothing else. A listed stamp the bag holds no
//! command for fails the replay, naming the block.

use std::collections::{HashMap, VecDeque};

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

/// Replays the drive and adds its checks to `report`.
pub fn replay(
    rec: &Recording,
    setup: &Setup,
    overrides: &Overrides,
    report: &mut Report,
) -> Result<(), ReplayError> {
    let name = node::NODE_NAME;
    let s = settings(setup, overrides)?;
    let mut stage = Stage::new(&s).map_err(|e| params_error(name, e))?;
    // As the shell: the start-up power values are a first operator command at t = 0.
    if let Some(startup) = node::startup_command(&s) {
        stage
            .drive
            .apply_command(0.0, &startup)
            .map_err(|e| params_error(name, e))?;
    }
    let samples_topic = setup.topic(&topics::DRIVE_SAMPLES);
    let state_topic = setup.topic(&topics::DRIVE_STATE);
    // The recorded commands by stamp, each stamp's in the order the drive takes them.
    let mut commands: HashMap<i64, VecDeque<DriveCommand>> = HashMap::new();
    for (_, c) in rec.inputs_of::<DriveCommand>(&setup.topic(&topics::DRIVE_COMMAND))? {
        commands
            .entry(c.header.stamp.to_nanos())
            .or_default()
            .push_back(c);
    }
    let blocks = rec.inputs_of::<ActuatorSamples>(&samples_topic)?;
    let (mut out_samples, mut out_states) = (Vec::new(), Vec::new());
    let mut lacking = None;
    for (_, b) in &blocks {
        if stage.drive.next_index() != b.first_index {
            // A gap in the recorded stream (the recorder lost blocks): its check says so.
            break;
        }
        for (k, (stamp, at)) in b
            .applied_command_stamps
            .iter()
            .zip(&b.applied_at)
            .enumerate()
        {
            let Some(c) = commands
                .get_mut(&stamp.to_nanos())
                .and_then(VecDeque::pop_front)
            else {
                lacking.get_or_insert(format!(
                    "{samples_topic}: the block at sample {} applied command #{k} stamped {:.9} s, which the bag's {} lacks",
                    b.first_index,
                    fly_msgs::stand_time::seconds(stamp),
                    setup.topic(&topics::DRIVE_COMMAND)
                ));
                continue;
            };
            stage.schedule(&c, b.first_index + u64::from(*at));
        }
        let out = stage.block().map_err(|e| params_error(name, e))?;
        out_samples.push(Replayed::of(&out.samples.header.stamp, &out.samples));
        if let Some((m, _)) = out.state {
            out_states.push(Replayed::of(&m.header.stamp, &m));
        }
    }
    report.joined_apart.extend(lacking);
    report.checks.push(compare_topic(
        rec,
        name,
        &samples_topic,
        ActuatorSamples::TYPE_NAME,
        &out_samples,
    ));
    report.checks.push(compare_topic(
        rec,
        name,
        &state_topic,
        DriveState::TYPE_NAME,
        &out_states,
    ));
    Ok(())
}
