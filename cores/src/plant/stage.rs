//! fly_plant's stage: the plant with its counters and restart rule, what the node does with
//! one `drive/samples` block without DDS, and the messages it publishes.

use fly_model::{dynamics::WingOutput, FlyOutput, FlyParams};
use fly_msgs::{
    fly::{ActuatorSamples, WingForce, WingForces},
    geometry_msgs::{Point, Vector3, Wrench},
    sensor_msgs::JointState,
    stand_time,
    std_msgs::Header,
};

use super::{Plant, PlantConfig, PlantError, PlantSample};

/// Joint names on `wing_angle`, in order.
pub use fly_msgs::frames::JOINT_NAMES;

/// Frame of every output.
pub const FRAME_ID: &str = fly_msgs::frames::BODY;

/// Backward-difference rates of the rotation angles (the model reports no rotation rate).
#[derive(Debug, Default, Clone)]
pub struct RotationRates {
    last: Option<(f64, [f64; 2])>,
}

impl RotationRates {
    /// Rates [rad/s] of `[left, right]` rotation at `time_s` (0 for the first sample).
    pub fn next(&mut self, time_s: f64, rot: [f64; 2]) -> [f64; 2] {
        let r = match self.last {
            Some((t, prev)) if time_s > t => [
                (rot[0] - prev[0]) / (time_s - t),
                (rot[1] - prev[1]) / (time_s - t),
            ],
            _ => [0.0, 0.0],
        };
        self.last = Some((time_s, rot));
        r
    }
}

/// `wing_angle` of one plant sample.
pub fn joint_state(s: &PlantSample, rotation_rates: [f64; 2]) -> JointState {
    let o = &s.output;
    JointState {
        header: header(s.time_s),
        name: JOINT_NAMES.map(String::from).to_vec(),
        position: vec![
            o.left.stroke_rad,
            o.right.stroke_rad,
            o.left.rotation_rad,
            o.right.rotation_rad,
        ],
        velocity: vec![
            o.left.stroke_rate_rad_s,
            o.right.stroke_rate_rad_s,
            rotation_rates[0],
            rotation_rates[1],
        ],
        effort: vec![],
    }
}

fn header(time_s: f64) -> Header {
    Header {
        stamp: stand_time::stamp(time_s),
        frame_id: FRAME_ID.to_string(),
    }
}

fn v3(a: [f64; 3]) -> Vector3 {
    Vector3 {
        x: a[0],
        y: a[1],
        z: a[2],
    }
}

fn wing(w: &WingOutput) -> WingForce {
    WingForce {
        stroke_rad: w.stroke_rad,
        stroke_rate_rad_s: w.stroke_rate_rad_s,
        angle_of_attack_rad: w.angle_of_attack_rad,
        lift_n: w.lift_n,
        drag_n: w.drag_n,
        force_n: v3(w.force_n),
        center_of_pressure_m: Point {
            x: w.center_of_pressure_m[0],
            y: w.center_of_pressure_m[1],
            z: w.center_of_pressure_m[2],
        },
    }
}

/// `wing_forces` of one plant sample.
pub fn wing_forces(time_s: f64, o: &FlyOutput) -> WingForces {
    WingForces {
        header: header(time_s),
        left: wing(&o.left),
        right: wing(&o.right),
        body_wrench: Wrench {
            force: v3(o.body_wrench.force_n),
            torque: v3(o.body_wrench.torque_nm),
        },
    }
}

/// Counters of the shell.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct Counts {
    /// Blocks integrated.
    pub blocks: u64,
    /// Gaps in the sample index.
    pub gaps: u64,
    /// Samples held through gaps.
    pub samples_missing: u64,
    /// Blocks ignored as duplicates or reordered.
    pub stale_blocks: u64,
    /// Blocks refused (lengths, rate, non-finite values).
    pub rejected_blocks: u64,
    /// Model failures (wings reset to equilibrium).
    pub model_failures: u64,
    /// Restarts because the stream jumped back.
    pub restarts: u64,
}

/// The plant with its counters: what the shell does with one block, without DDS.
#[derive(Debug, Clone)]
pub struct Stepper {
    model: FlyParams,
    config: PlantConfig,
    plant: Plant,
    rates: RotationRates,
    /// Counters so far.
    pub counts: Counts,
    out: Vec<PlantSample>,
}

/// A jump back of more than this many samples means the drive restarted.
const RESTART_JUMP_SAMPLES: u64 = 10_000;

impl Stepper {
    /// A plant at rest waiting for its first block.
    pub fn new(model: FlyParams, config: PlantConfig) -> Result<Stepper, PlantError> {
        let plant = Plant::new(model, config)?;
        Ok(Stepper {
            model,
            config,
            plant,
            rates: RotationRates::default(),
            counts: Counts::default(),
            out: Vec::new(),
        })
    }

    /// Integrates one block; returns the outputs to publish and what to report (if anything).
    pub fn push(&mut self, b: &ActuatorSamples) -> (Vec<(JointState, WingForces)>, Option<String>) {
        self.out.clear();
        let mut r = self.plant.push_block(
            b.first_index,
            b.sample_rate_hz,
            &b.delta1_m,
            &b.delta2_m,
            &b.delta3_m,
            &mut self.out,
        );
        let mut note = None;
        if let Err(PlantError::Stale { expected, got }) = r {
            if expected - got > RESTART_JUMP_SAMPLES || got == 0 {
                // The drive restarted: start over on its new stream.
                match Plant::new(self.model, self.config) {
                    Ok(p) => self.plant = p,
                    Err(e) => return (vec![], Some(format!("cannot restart the plant: {e}"))),
                }
                self.rates = RotationRates::default();
                self.counts.restarts += 1;
                note = Some(format!(
                    "drive stream jumped back from index {expected} to {got}: plant restarted"
                ));
                r = self.plant.push_block(
                    b.first_index,
                    b.sample_rate_hz,
                    &b.delta1_m,
                    &b.delta2_m,
                    &b.delta3_m,
                    &mut self.out,
                );
            }
        }
        match &r {
            Ok(()) => self.counts.blocks += 1,
            Err(PlantError::Gap { missing, .. }) => {
                self.counts.blocks += 1;
                self.counts.gaps += 1;
                self.counts.samples_missing += missing;
            }
            Err(PlantError::Model { .. }) => {
                self.counts.blocks += 1;
                self.counts.model_failures += 1;
            }
            Err(PlantError::Stale { .. }) => self.counts.stale_blocks += 1,
            Err(_) => self.counts.rejected_blocks += 1,
        }
        if let Err(e) = r {
            note = Some(note.map_or_else(|| e.to_string(), |n| format!("{n}; {e}")));
        }
        let msgs = self
            .out
            .iter()
            .map(|s| {
                let rr = self.rates.next(
                    s.time_s,
                    [s.output.left.rotation_rad, s.output.right.rotation_rad],
                );
                (joint_state(s, rr), wing_forces(s.time_s, &s.output))
            })
            .collect();
        (msgs, note)
    }
}

/// The stamp of the last sample of a block [wire ns]; `None` for an empty block.
pub fn block_end_ns(b: &ActuatorSamples) -> Option<i64> {
    let n = b.delta1_m.len() as u64;
    (n > 0 && b.sample_rate_hz > 0.0)
        .then(|| stand_time::of_sample(b.first_index + n - 1, b.sample_rate_hz).to_nanos())
}

/// The plant's stand time is the block's own sample index, so `stamp_ns` is not read.
impl crate::NodeStage for Stepper {
    type Input = ActuatorSamples;
    type Output = (Vec<(JointState, WingForces)>, Option<String>);

    fn take(&mut self, _stamp_ns: i64, input: &ActuatorSamples) -> Self::Output {
        self.push(input)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_snapshot_restored_mid_run_continues_bit_identically() {
        let run = crate::stand_run::run();
        let inputs: Vec<(i64, ActuatorSamples)> = run
            .blocks
            .iter()
            .map(|b| (b.header.stamp.to_nanos(), b.clone()))
            .collect();
        for cut in [1, 17, inputs.len() - 3] {
            crate::assert_snapshot_resumes(crate::stand_run::plant_stage, &inputs, cut);
        }
    }
}
