//! fly_torque_sensor's stage: the sensor with its restart rule and status schedule, what the
//! node does with one input without DDS, and the messages it publishes.

use fly_msgs::{
    builtin_interfaces::Time,
    fly::{TorqueSensorStatus, WingForces},
    geometry_msgs::{Vector3, Wrench, WrenchStamped},
    stand_time,
    std_msgs::Header,
};

use super::{Config, ConfigError, Reading, Sensor, SensorStatus, WrenchSample};

/// Frame of `body_torque`.
pub const FRAME_ID: &str = fly_msgs::frames::BODY;

/// An input stamped this much before the previous one means the stand restarted.
pub const RESTART_JUMP_S: f64 = 1.0;

/// The sensor input of a `wing_forces` message: its ideal body wrench at its stamp.
pub fn wrench_sample(m: &WingForces) -> WrenchSample {
    WrenchSample {
        stamp_s: stand_time::seconds(&m.header.stamp),
        torque_yaw_nm: m.body_wrench.torque.z,
        torque_pitch_nm: m.body_wrench.torque.y,
        lift_n: m.body_wrench.force.x,
    }
}

/// `body_torque` of one reading.
pub fn body_torque(r: &Reading) -> WrenchStamped {
    WrenchStamped {
        header: Header {
            stamp: stand_time::stamp(r.stamp_s),
            frame_id: FRAME_ID.to_string(),
        },
        wrench: Wrench {
            force: Vector3 {
                x: r.lift_n,
                y: 0.0,
                z: 0.0,
            },
            torque: Vector3 {
                x: 0.0,
                y: r.torque_pitch_nm,
                z: r.torque_yaw_nm,
            },
        },
    }
}

/// `torque_sensor/status` of a core status.
pub fn status_msg(s: &SensorStatus, stamp: Time) -> TorqueSensorStatus {
    TorqueSensorStatus {
        header: Header {
            stamp,
            frame_id: FRAME_ID.to_string(),
        },
        saturated_yaw: s.saturated_yaw,
        saturated_pitch: s.saturated_pitch,
        saturated_lift: s.saturated_lift,
        tare_yaw_nm: s.tare_yaw_nm,
        tare_pitch_nm: s.tare_pitch_nm,
        tare_lift_n: s.tare_lift_n,
        samples_published: s.samples_published,
        saturated_samples: s.saturated_samples,
        tare_count: s.tare_count,
    }
}

/// The sensor with the shell's restart rule: what the node does with one input, without DDS.
#[derive(Debug, Clone)]
pub struct Stage {
    cfg: Config,
    sensor: Sensor,
    last_stamp_s: Option<f64>,
    /// Restarts because the input jumped back in time.
    pub restarts: u64,
    out: Vec<Reading>,
}

impl Stage {
    /// A sensor that starts on its first input.
    pub fn new(cfg: Config) -> Result<Stage, ConfigError> {
        Ok(Stage {
            sensor: Sensor::new(cfg.clone())?,
            cfg,
            last_stamp_s: None,
            restarts: 0,
            out: Vec::new(),
        })
    }

    /// The core (status, tare).
    pub fn sensor(&mut self) -> &mut Sensor {
        &mut self.sensor
    }

    /// Feeds one input; returns the readings due and a note to log if the input was refused or
    /// restarted the sensor.
    pub fn push(&mut self, s: &WrenchSample) -> (&[Reading], Option<String>) {
        self.out.clear();
        let mut note = None;
        if let Some(prev) = self.last_stamp_s {
            if s.stamp_s < prev - RESTART_JUMP_S {
                // The stand clock restarted (drive restarted): start over, keeping the counters' meaning.
                if let Ok(fresh) = Sensor::new(self.cfg.clone()) {
                    self.sensor = fresh;
                    self.restarts += 1;
                    note = Some(format!(
                        "input time jumped back from {prev} s to {} s: sensor restarted",
                        s.stamp_s
                    ));
                }
            }
        }
        match self.sensor.push(s, &mut self.out) {
            Ok(()) => self.last_stamp_s = Some(s.stamp_s),
            Err(e) => note = Some(e.to_string()),
        }
        (&self.out, note)
    }
}

/// When `torque_sensor/status` is due, on stand time (pure): at the first reading, then at the
/// first reading at or after each multiple of the period.
#[derive(Debug, Clone, PartialEq)]
pub struct StatusSchedule {
    period_s: f64,
    next_s: Option<f64>,
}

impl StatusSchedule {
    /// Every `1 / rate_hz` of stand time.
    pub fn new(rate_hz: f64) -> StatusSchedule {
        StatusSchedule {
            period_s: 1.0 / rate_hz,
            next_s: None,
        }
    }

    /// Whether a status is due with a reading stamped `stamp_s` [s of stand time].
    pub fn due(&mut self, stamp_s: f64) -> bool {
        if self.next_s.is_some_and(|n| stamp_s < n) {
            return false;
        }
        self.next_s = Some(((stamp_s / self.period_s).floor() + 1.0) * self.period_s);
        true
    }
}

/// One input of the node, in the order it is taken.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    /// A `wing_forces` message.
    Forces(Box<WingForces>),
    /// A tare request (message or parameter).
    Tare,
}

/// What the node publishes for one input taken.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Outputs {
    /// `body_torque` readings.
    pub torques: Vec<WrenchStamped>,
    /// `torque_sensor/status`, when due.
    pub status: Option<TorqueSensorStatus>,
    /// Whether a reading saturated.
    pub saturated: bool,
    /// A note to log.
    pub note: Option<String>,
}

/// Takes one input: a tare is requested, a sample filtered (pure).
pub fn take(stage: &mut Stage, schedule: &mut StatusSchedule, input: &Input) -> Outputs {
    let mut o = Outputs::default();
    match input {
        Input::Tare => stage.sensor().request_tare(),
        Input::Forces(m) => {
            let (readings, note) = stage.push(&wrench_sample(m));
            o.note = note;
            o.saturated = readings
                .iter()
                .any(|r| r.saturated_yaw || r.saturated_pitch || r.saturated_lift);
            o.torques = readings.iter().map(body_torque).collect();
            let last = readings.last().map(|r| r.stamp_s);
            if let Some(t) = last.filter(|t| schedule.due(*t)) {
                let st = stage.sensor().take_status();
                o.saturated |= st.saturated_yaw || st.saturated_pitch || st.saturated_lift;
                o.status = Some(status_msg(&st, stand_time::stamp(t)));
            }
        }
    }
    o
}

/// The sensor's whole stage: the sensor with its restart rule and the status schedule, as
/// [`take`] uses them.
#[derive(Debug, Clone)]
pub struct SensorStage {
    pub stage: Stage,
    pub schedule: StatusSchedule,
}

impl SensorStage {
    /// A sensor that starts on its first input, with `torque_sensor/status` at `status_rate_hz`.
    pub fn new(cfg: Config, status_rate_hz: f64) -> Result<SensorStage, ConfigError> {
        Ok(SensorStage {
            stage: Stage::new(cfg)?,
            schedule: StatusSchedule::new(status_rate_hz),
        })
    }
}

/// A `wing_forces` message carries its stand time; a tare applies from the next sample on,
/// so `stamp_ns` is not read.
impl crate::NodeStage for SensorStage {
    type Input = Input;
    type Output = Outputs;

    fn take(&mut self, _stamp_ns: i64, input: &Input) -> Outputs {
        take(&mut self.stage, &mut self.schedule, input)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_snapshot_restored_mid_run_continues_bit_identically() {
        let run = crate::stand_run::run();
        let mut inputs: Vec<(i64, Input)> = run
            .forces
            .iter()
            .map(|f| {
                (
                    f.header.stamp.to_nanos(),
                    Input::Forces(Box::new(f.clone())),
                )
            })
            .collect();
        // A tare half-way, taken before the forces stamped after it.
        let half = inputs.len() / 2;
        inputs.insert(half, (inputs[half].0, Input::Tare));
        for cut in [3, half - 1, half + 1, inputs.len() - 5] {
            crate::assert_snapshot_resumes(crate::stand_run::sensor_stage, &inputs, cut);
        }
    }
}
