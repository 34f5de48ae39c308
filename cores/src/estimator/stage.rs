//! fly_estimator's stage: the estimator with its restart rule, what the node does with one
//! input without DDS, and the `stroke` message it publishes.

use fly_msgs::{
    builtin_interfaces::Time,
    fly::{ActuatorSamples, StrokeEstimate as StrokeMsg, WingStroke as WingStrokeMsg},
    geometry_msgs::WrenchStamped,
    sensor_msgs::JointState,
    stand_time,
    std_msgs::Header,
};

use super::{
    Config, ConfigError, Counters, DriveCommands, Estimator, StrokeEstimate, TorqueSample,
    WingSample, WingStroke,
};

/// A wing stamp this much before the previous one means the stand restarted.
pub const RESTART_JUMP_S: f64 = 1.0;

/// Why a `wing_angle` message cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JointError {
    /// A stroke joint is missing from `name` (or has no position).
    #[error("wing_angle has no position for joint `{joint}` (names: {names:?})")]
    Missing {
        joint: &'static str,
        names: Vec<String>,
    },
}

/// The stroke angles of a `wing_angle` message, joints looked up by name.
pub fn wing_sample(m: &JointState) -> Result<WingSample, JointError> {
    let get = |joint: &'static str| {
        m.name
            .iter()
            .position(|n| n == joint)
            .and_then(|i| m.position.get(i).copied())
            .ok_or_else(|| JointError::Missing {
                joint,
                names: m.name.clone(),
            })
    };
    Ok(WingSample {
        stamp_s: stand_time::seconds(&m.header.stamp),
        left_rad: get(fly_msgs::frames::LEFT_STROKE)?,
        right_rad: get(fly_msgs::frames::RIGHT_STROKE)?,
    })
}

/// The sensor sample of a `body_torque` message.
pub fn torque_sample(m: &WrenchStamped) -> TorqueSample {
    TorqueSample {
        stamp_s: stand_time::seconds(&m.header.stamp),
        torque_yaw_nm: m.wrench.torque.z,
        torque_pitch_nm: m.wrench.torque.y,
        lift_n: m.wrench.force.x,
    }
}

/// `x` if finite, else 0 with `*valid = false`: every flystand subscriber drops messages holding
/// NaN, so a value the core could not estimate (e.g. torques before the first sensor sample) goes
/// out as 0 in a cycle flagged invalid.
fn finite(x: f64, valid: &mut bool) -> f64 {
    if x.is_finite() {
        x
    } else {
        *valid = false;
        0.0
    }
}

fn wing_msg(w: &WingStroke, valid: &mut bool) -> WingStrokeMsg {
    WingStrokeMsg {
        max_rad: finite(w.max_rad, valid),
        min_rad: finite(w.min_rad, valid),
        mean_rad: finite(w.mean_rad, valid),
        total_rad: finite(w.total_rad, valid),
        phase_rad: finite(w.phase_rad, valid),
    }
}

/// `stroke` message of one estimate (non-finite values: see [`finite`]).
pub fn stroke_msg(e: &StrokeEstimate) -> StrokeMsg {
    let mut valid = e.valid;
    let left = wing_msg(&e.left, &mut valid);
    let right = wing_msg(&e.right, &mut valid);
    let frequency_hz = finite(e.frequency_hz, &mut valid);
    let lift_n = finite(e.lift_n, &mut valid);
    let torque_yaw_nm = finite(e.torque_yaw_nm, &mut valid);
    let torque_pitch_nm = finite(e.torque_pitch_nm, &mut valid);
    StrokeMsg {
        header: Header {
            stamp: stand_time::stamp(e.stamp_s),
            frame_id: fly_msgs::frames::BODY.into(),
        },
        cycle: e.cycle,
        cycle_start: stand_time::stamp(e.cycle_start_s),
        frequency_hz,
        left,
        right,
        lift_n,
        torque_yaw_nm,
        torque_pitch_nm,
        samples_used: e.samples_used,
        samples_missing: e.samples_missing,
        valid,
        commands_before_start: e.commands_at_start.map_or(0, |c| c.count),
        last_command_stamp: e
            .commands_at_start
            .map_or_else(Time::default, |c| Time::from_nanos(c.last_stamp_ns)),
    }
}

/// The estimator with the shell's restart rule: what the node does with its inputs, without DDS.
#[derive(Debug, Clone)]
pub struct Stage {
    cfg: Config,
    est: Estimator,
    last_wing_s: Option<f64>,
    /// Restarts because the wing stream jumped back.
    pub restarts: u64,
    /// Counters of estimators before the last restart, added up.
    before: Counters,
    /// Estimates ready to publish.
    pub out: Vec<StrokeEstimate>,
}

impl Stage {
    /// An estimator waiting for its first sample.
    pub fn new(cfg: Config) -> Result<Stage, ConfigError> {
        Ok(Stage {
            est: Estimator::new(cfg.clone())?,
            cfg,
            last_wing_s: None,
            restarts: 0,
            before: Counters::default(),
            out: Vec::new(),
        })
    }

    /// Feeds a wing sample; `Err` names why it was not used.
    pub fn wing(&mut self, s: WingSample) -> Result<(), String> {
        if let Some(prev) = self.last_wing_s {
            if s.stamp_s < prev - RESTART_JUMP_S {
                let c = self.est.counters();
                if let Ok(fresh) = Estimator::new(self.cfg.clone()) {
                    self.before = add(&self.before, &c);
                    self.est = fresh;
                    self.restarts += 1;
                    self.last_wing_s = None;
                    log::warn!(
                        "wing_angle time jumped back from {prev} s to {} s: estimator restarted",
                        s.stamp_s
                    );
                }
            }
        }
        self.est
            .push_wing(s, &mut self.out)
            .map_err(|e| e.to_string())?;
        self.last_wing_s = Some(self.last_wing_s.map_or(s.stamp_s, |p| p.max(s.stamp_s)));
        Ok(())
    }

    /// Feeds a torque sample.
    pub fn torque(&mut self, s: TorqueSample) -> Result<(), String> {
        self.est
            .push_torque(s, &mut self.out)
            .map_err(|e| e.to_string())
    }

    /// Feeds a drive block (power channel only).
    pub fn drive(&mut self, b: &ActuatorSamples) {
        let t0 = stand_time::seconds(&b.header.stamp);
        self.est.push_drive_commands(
            t0,
            DriveCommands {
                count: b.commands_received,
                last_stamp_ns: b.last_command_stamp.to_nanos(),
            },
        );
        for (i, d) in b.delta1_m.iter().enumerate() {
            self.est.push_drive(t0 + i as f64 / b.sample_rate_hz, *d);
        }
    }

    /// The node's progress given that its inputs were taken up to `taken_ns` [wire ns]: that, or
    /// just before the earliest time a stroke not yet published could end.
    pub fn progress_ns(&self, taken_ns: i64) -> i64 {
        match self.est.next_end_bound_s() {
            Some(b) => taken_ns.min(stand_time::stamp(b).to_nanos() - 1),
            None => taken_ns,
        }
    }

    /// Counters since start (across restarts).
    pub fn counters(&self) -> Counters {
        add(&self.before, &self.est.counters())
    }
}

fn add(a: &Counters, b: &Counters) -> Counters {
    Counters {
        wing_samples_accepted: a.wing_samples_accepted + b.wing_samples_accepted,
        wing_samples_duplicate: a.wing_samples_duplicate + b.wing_samples_duplicate,
        wing_samples_late: a.wing_samples_late + b.wing_samples_late,
        wing_samples_nonfinite: a.wing_samples_nonfinite + b.wing_samples_nonfinite,
        torque_samples_rejected: a.torque_samples_rejected + b.torque_samples_rejected,
        cycles: a.cycles + b.cycles,
    }
}

/// One input of the node.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    /// `drive/samples`.
    Drive(ActuatorSamples),
    /// `body_torque`.
    Torque(WrenchStamped),
    /// `wing_angle`.
    Wing(JointState),
}

/// Takes one input (pure); a note when it was not used, and whether the message was unusable.
pub fn take(stage: &mut Stage, input: &Input) -> (Option<String>, bool) {
    match input {
        Input::Drive(b) => {
            stage.drive(b);
            (None, false)
        }
        Input::Torque(m) => (stage.torque(torque_sample(m)).err(), false),
        Input::Wing(m) => match wing_sample(m) {
            Ok(s) => (stage.wing(s).err(), false),
            Err(e) => (Some(e.to_string()), true),
        },
    }
}

/// What the estimator's stage gives for one input.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// Why the input was not used.
    pub note: Option<String>,
    /// The message itself was unusable (e.g. a stroke joint missing).
    pub unusable: bool,
    /// The `stroke` messages the input completed.
    pub strokes: Vec<StrokeMsg>,
}

/// Every input carries its stand time (its header stamp), so `stamp_ns` is not read.
impl crate::NodeStage for Stage {
    type Input = Input;
    type Output = Outputs;

    fn take(&mut self, _stamp_ns: i64, input: &Input) -> Outputs {
        let (note, unusable) = take(self, input);
        Outputs {
            note,
            unusable,
            strokes: self.out.drain(..).map(|e| stroke_msg(&e)).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_snapshot_restored_mid_run_continues_bit_identically() {
        let run = crate::stand_run::run();
        let inputs = crate::stand_run::estimator_inputs(&run);
        // Cuts inside strokes, and one where the reorder buffer and the torque wait hold data.
        for cut in [
            100,
            inputs.len() / 3,
            inputs.len() / 2 + 7,
            inputs.len() - 20,
        ] {
            crate::assert_snapshot_resumes(crate::stand_run::estimator_stage, &inputs, cut);
        }
    }
}
