//! The analysis of an experiment from its bag alone: the schedule from the
//! `experiment/event` marks, per point the stroke statistics per wing, lift and body torques
//! with their spread over the measured strokes (from `stroke`), the closed-loop step traces, the
//! torque map, and the model core's direct predictions (`fly_model::steady_state`).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{bail, Context, Result};
use fly_msgs::fly::{ExperimentEvent, StrokeEstimate};
use fly_recorder::{BagReader, MessageFilter, OpenOptions};
use serde::Serialize;

/// Mean, sample standard deviation and count of a quantity over strokes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Stat {
    pub mean: f64,
    pub std: f64,
    pub n: usize,
}

impl Stat {
    /// Statistics of `xs` (NaN mean for an empty set; std 0 for one value).
    pub fn of(xs: impl IntoIterator<Item = f64>) -> Stat {
        let v: Vec<f64> = xs.into_iter().collect();
        let n = v.len();
        if n == 0 {
            return Stat {
                mean: f64::NAN,
                std: f64::NAN,
                n,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = if n > 1 {
            v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        Stat {
            mean,
            std: var.sqrt(),
            n,
        }
    }

    /// Standard error of the mean.
    pub fn sem(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            self.std / (self.n as f64).sqrt()
        }
    }
}

/// Stroke statistics of one wing over the measured strokes [rad].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct WingStat {
    pub max_rad: Stat,
    pub min_rad: Stat,
    pub mean_rad: Stat,
    pub total_rad: Stat,
}

impl WingStat {
    fn of(strokes: &[&fly_msgs::fly::WingStroke]) -> WingStat {
        WingStat {
            max_rad: Stat::of(strokes.iter().map(|s| s.max_rad)),
            min_rad: Stat::of(strokes.iter().map(|s| s.min_rad)),
            mean_rad: Stat::of(strokes.iter().map(|s| s.mean_rad)),
            total_rad: Stat::of(strokes.iter().map(|s| s.total_rad)),
        }
    }
}

/// The inputs of a point as its event marks carry them (NaN where not set).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Inputs {
    pub frequency_hz: f64,
    pub amplitude_m: f64,
    pub offset_m: f64,
    pub delta2_m: f64,
    pub delta3_m: f64,
    pub setpoint_yaw_nm: f64,
    pub setpoint_pitch_nm: f64,
}

impl Inputs {
    /// The inputs an event mark carries.
    pub fn of(e: &ExperimentEvent) -> Inputs {
        Inputs {
            frequency_hz: e.power_frequency_hz,
            amplitude_m: e.power_amplitude_m,
            offset_m: e.power_offset_m,
            delta2_m: e.delta2_m,
            delta3_m: e.delta3_m,
            setpoint_yaw_nm: e.setpoint_yaw_nm,
            setpoint_pitch_nm: e.setpoint_pitch_nm,
        }
    }

    /// Open loop (actuator values set) rather than a torque setpoint.
    pub fn is_open_loop(&self) -> bool {
        self.delta2_m.is_finite()
    }
}

/// The model core's direct prediction for an open-loop point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Prediction {
    pub left_total_rad: f64,
    pub left_mean_rad: f64,
    pub left_max_rad: f64,
    pub left_min_rad: f64,
    pub right_total_rad: f64,
    pub right_mean_rad: f64,
    pub lift_n: f64,
    pub left_lift_n: f64,
    pub right_lift_n: f64,
    pub torque_yaw_nm: f64,
    pub torque_pitch_nm: f64,
}

/// One completed point of the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PointResult {
    pub section: String,
    pub index: u32,
    pub inputs: Inputs,
    /// Settling was detected (false: the max-strokes timeout ran out).
    pub settled: bool,
    /// Strokes from the point's start to settled (or to the timeout).
    pub settle_strokes: u64,
    /// Cycle counters of the measured strokes (inclusive).
    pub first_cycle: u64,
    pub last_cycle: u64,
    /// First cycle of the whole hold (closed loop: the step response starts here).
    pub hold_first_cycle: u64,
    /// Measured strokes flagged invalid by the estimator (left out of the statistics).
    pub invalid_strokes: usize,
    pub frequency_hz: Stat,
    pub left: WingStat,
    pub right: WingStat,
    pub lift_n: Stat,
    pub torque_yaw_nm: Stat,
    pub torque_pitch_nm: Stat,
    /// Model prediction (open-loop points; None if the model fails there).
    pub model: Option<Prediction>,
}

/// The settling and cycle marks of a point (as its end mark's detail carries them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marks {
    pub settled: bool,
    pub settle_strokes: u64,
    pub hold_first_cycle: u64,
    pub first_cycle: u64,
    pub last_cycle: u64,
}

impl Marks {
    /// The end mark's detail text (`key=value` pairs).
    pub fn detail(&self) -> String {
        format!(
            "settled={} settle_strokes={} hold_first_cycle={} first_cycle={} last_cycle={}",
            self.settled,
            self.settle_strokes,
            self.hold_first_cycle,
            self.first_cycle,
            self.last_cycle
        )
    }
}

/// The statistics of one point over its measured strokes (invalid ones left out).
pub fn point_result(
    section: &str,
    index: u32,
    inputs: Inputs,
    marks: Marks,
    measured: &[&StrokeEstimate],
    model: Option<&fly_model::FlyParams>,
) -> PointResult {
    let valid: Vec<&StrokeEstimate> = measured.iter().copied().filter(|s| s.valid).collect();
    PointResult {
        section: section.to_string(),
        index,
        inputs,
        settled: marks.settled,
        settle_strokes: marks.settle_strokes,
        first_cycle: marks.first_cycle,
        last_cycle: marks.last_cycle,
        hold_first_cycle: marks.hold_first_cycle,
        invalid_strokes: measured.len() - valid.len(),
        frequency_hz: Stat::of(valid.iter().map(|s| s.frequency_hz)),
        left: WingStat::of(&valid.iter().map(|s| &s.left).collect::<Vec<_>>()),
        right: WingStat::of(&valid.iter().map(|s| &s.right).collect::<Vec<_>>()),
        lift_n: Stat::of(valid.iter().map(|s| s.lift_n)),
        torque_yaw_nm: Stat::of(valid.iter().map(|s| s.torque_yaw_nm)),
        torque_pitch_nm: Stat::of(valid.iter().map(|s| s.torque_pitch_nm)),
        model: model.and_then(|m| predict(m, &inputs)),
    }
}

/// The measurement floor at `frequency_hz` [N m]: the median over the open-loop points there
/// (5 strokes or more) of the spread over strokes of yaw and pitch torque combined, and how many
/// points it takes. A settled tracking error near it is the sensor's and the estimator's, not
/// the map's.
pub fn measurement_floor_nm(points: &[PointResult], frequency_hz: f64) -> Option<(f64, usize)> {
    let mut v: Vec<f64> = points
        .iter()
        .filter(|p| {
            p.inputs.is_open_loop()
                && (p.inputs.frequency_hz - frequency_hz).abs() < 0.5
                && p.torque_yaw_nm.n >= 5
        })
        .map(|p| p.torque_yaw_nm.std.hypot(p.torque_pitch_nm.std))
        .filter(|x| x.is_finite())
        .collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    Some((median, n))
}

/// Strokes at the start of each closed-loop hold left out of the "after the loop delay" error.
pub const LOOP_DELAY_STROKES: usize = 3;

/// A closed-loop section: its per-stroke trace and tracking errors.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopTrace {
    pub section: String,
    /// `feedforward=` and `mode=` from the section's marks.
    pub feedforward: String,
    pub mode: String,
    /// Per stroke: time since the section's first stroke [s], setpoint yaw, pitch, measured
    /// yaw, pitch [N m].
    pub samples: Vec<[f64; 5]>,
    /// RMS tracking error over every stroke of every hold (step response included) [N m].
    pub rms_all_yaw_nm: f64,
    pub rms_all_pitch_nm: f64,
    /// RMS error of the measured (settled) strokes [N m].
    pub rms_settled_yaw_nm: f64,
    pub rms_settled_pitch_nm: f64,
    /// RMS error after the first [`LOOP_DELAY_STROKES`] strokes of each hold: the step response
    /// without the strokes no feedforward can reach (the loop's two strokes of delay plus one
    /// for the setpoint's arrival phase, which varies by a stroke from step to step) [N m].
    pub rms_after_delay_yaw_nm: f64,
    pub rms_after_delay_pitch_nm: f64,
    /// Mean strokes until the error first stays within 10 % of the step (or of 0.1 uN m).
    pub mean_settle_strokes: f64,
}

/// What the bag tells about the run.
#[derive(Debug, Clone, Serialize)]
pub struct Run {
    pub plan: String,
    /// The plan's YAML text, from the plan-start mark.
    pub plan_yaml: String,
    /// fly_model preset of the stand's fly (the plan's `plant.model_preset`; `paper` if unset).
    pub plant_preset: String,
    /// Namespace of the stand's topics.
    pub namespace: String,
    /// fly_drive's clock mode, from the bag's metadata (`lockstep` or `real_time`; bags of
    /// stands before lockstep say nothing and ran in real time).
    pub clock_mode: String,
    /// Sections in schedule order.
    pub sections: Vec<String>,
    pub points: Vec<PointResult>,
    pub loops: Vec<LoopTrace>,
    /// The plan-end mark was recorded.
    pub complete: bool,
    /// The reason of an abort mark.
    pub aborted: Option<String>,
    /// Points started but not completed.
    pub incomplete_points: usize,
    pub strokes_total: usize,
    pub strokes_invalid: usize,
    /// Bag damage (a killed recorder): what could not be read.
    pub damage: Vec<String>,
    /// Model failures fly_plant counted (its `/diagnostics` `model_failures`; each one reset
    /// the wings, e.g. driven past the linkage singularity).
    pub plant_model_failures: u64,
    /// Commands fly_drive clamped to the linkage's reach (`/diagnostics` `reach_clamps`).
    pub drive_reach_clamps: u64,
}

/// `key=value` pairs of an event's detail text.
pub fn detail_fields(detail: &str) -> BTreeMap<String, String> {
    detail
        .split_whitespace()
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

fn ns_of(topic: &str) -> Option<String> {
    topic
        .strip_suffix("/experiment/event")
        .map(|ns| if ns.is_empty() { "/".into() } else { ns.into() })
}

/// The model's prediction at an open-loop point (the stand's fly `fly`, Table I actuator ranges).
pub fn predict(fly: &fly_model::FlyParams, i: &Inputs) -> Option<Prediction> {
    if !i.is_open_loop() {
        return None;
    }
    let sp = fly_model::DriveSetpoint {
        frequency_hz: i.frequency_hz,
        amplitude_m: i.amplitude_m,
        offset_m: i.offset_m,
        delta2_m: i.delta2_m,
        delta3_m: i.delta3_m,
    };
    // The paper's operating range is +-300 um power, +-100 um control; the drive allows the
    // Table I ranges (a DC offset on top of the 300 um amplitude), so the model is asked there too.
    let mut params = *fly;
    params.operating.power_max_m = super::plan::TABLE_I_POWER_M;
    params.operating.control_max_m = super::plan::TABLE_I_CONTROL_M;
    let c = fly_model::steady_state(&params, &sp, &fly_model::SteadyOptions::default()).ok()?;
    Some(Prediction {
        left_total_rad: c.left.total_rad,
        left_mean_rad: c.left.mean_rad,
        left_max_rad: c.left.max_rad,
        left_min_rad: c.left.min_rad,
        right_total_rad: c.right.total_rad,
        right_mean_rad: c.right.mean_rad,
        lift_n: c.lift_n,
        left_lift_n: c.left_lift_n,
        right_lift_n: c.right_lift_n,
        torque_yaw_nm: c.torque_yaw_nm,
        torque_pitch_nm: c.torque_pitch_nm,
    })
}

fn rms(xs: impl IntoIterator<Item = f64>) -> f64 {
    let v: Vec<f64> = xs.into_iter().collect();
    if v.is_empty() {
        f64::NAN
    } else {
        (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
    }
}

/// Reads a bag and rebuilds the run (a bag without footer, e.g. from a killed recorder, is
/// read up to its last complete chunk and the damage reported).
pub fn analyse(bag_dir: &Path, with_model: bool) -> Result<Run> {
    let bag = BagReader::open_with(
        bag_dir,
        OpenOptions {
            allow_unindexed: true,
        },
    )
    .with_context(|| format!("opening bag {}", bag_dir.display()))?;
    let event_topic = bag
        .topics()
        .iter()
        .find(|t| t.name.ends_with("/experiment/event"))
        .map(|t| t.name.clone())
        .with_context(|| {
            format!(
                "bag {} has no experiment/event topic: not an experiment run",
                bag_dir.display()
            )
        })?;
    let namespace = ns_of(&event_topic).unwrap_or_else(|| "/fly".into());
    let prefix = if namespace == "/" {
        String::new()
    } else {
        namespace.clone()
    };
    let stroke_topic = format!("{prefix}/stroke");
    let mut events = Vec::new();
    let mut strokes: BTreeMap<u64, StrokeEstimate> = BTreeMap::new();
    let diag_topic = fly_msgs::topics::DIAGNOSTICS.name.to_string();
    let (mut plant_model_failures, mut drive_reach_clamps) = (0u64, 0u64);
    let filter = MessageFilter::topics([
        event_topic.clone(),
        stroke_topic.clone(),
        diag_topic.clone(),
    ]);
    for m in bag.messages(&filter)? {
        let m = m?;
        if *m.topic == *diag_topic {
            if let Ok(a) = fly_msgs::decode::<fly_msgs::diagnostic_msgs::DiagnosticArray>(&m.data) {
                for st in &a.status {
                    let counter = |key: &str| {
                        st.values
                            .iter()
                            .find(|kv| kv.key == key)
                            .and_then(|kv| kv.value.parse::<u64>().ok())
                            .unwrap_or(0)
                    };
                    if st.name.contains("fly_plant") {
                        plant_model_failures = plant_model_failures.max(counter("model_failures"));
                    } else if st.name.contains("fly_drive") {
                        drive_reach_clamps = drive_reach_clamps.max(counter("reach_clamps"));
                    }
                }
            }
        } else if *m.topic == *event_topic {
            let e: ExperimentEvent = fly_msgs::decode(&m.data)
                .with_context(|| format!("decoding {event_topic} at {} ns", m.log_time_ns))?;
            events.push(e);
        } else {
            match fly_msgs::decode::<StrokeEstimate>(&m.data) {
                Ok(s) => {
                    strokes.insert(s.cycle, s);
                }
                Err(e) => log::warn!("skipping undecodable stroke at {} ns: {e}", m.log_time_ns),
            }
        }
    }
    if events.is_empty() {
        bail!("bag {} has no experiment marks", bag_dir.display());
    }
    let mut run = Run {
        plan: String::new(),
        plan_yaml: String::new(),
        plant_preset: fly_model::Preset::Paper.name().into(),
        namespace,
        clock_mode: bag
            .run_parameters()
            .get("clock_mode")
            .cloned()
            .unwrap_or_else(|| "real_time".into()),
        sections: Vec::new(),
        points: Vec::new(),
        loops: Vec::new(),
        complete: false,
        aborted: None,
        incomplete_points: 0,
        strokes_total: strokes.len(),
        strokes_invalid: strokes.values().filter(|s| !s.valid).count(),
        damage: bag.damage().iter().map(|d| d.to_string()).collect(),
        plant_model_failures,
        drive_reach_clamps,
    };
    let mut fly = Some(fly_model::FlyParams::paper());
    let mut open: Option<(String, u32)> = None;
    let mut loop_meta: BTreeMap<String, (String, String)> = BTreeMap::new();
    for e in &events {
        match e.kind {
            ExperimentEvent::KIND_PLAN_START => {
                run.plan = e.plan.clone();
                run.plan_yaml = e.detail.clone();
                // A plan text that names no preset runs the default fly; an unreadable one or
                // an unknown preset is an error, never a silent fallback.
                let preset = crate::replay::plant_preset_of(&e.detail)
                    .map_err(|err| anyhow::anyhow!("the bag's plan (PLAN_START mark): {err}"))?;
                run.plant_preset = preset.name().to_string();
                fly = Some(preset.params());
            }
            ExperimentEvent::KIND_POINT_START => {
                if open.is_some() {
                    run.incomplete_points += 1;
                }
                if !run.sections.contains(&e.section) {
                    run.sections.push(e.section.clone());
                }
                let f = detail_fields(&e.detail);
                if let Some(ff) = f.get("feedforward") {
                    loop_meta.insert(
                        e.section.clone(),
                        (ff.clone(), f.get("mode").cloned().unwrap_or_default()),
                    );
                }
                open = Some((e.section.clone(), e.point_index));
            }
            ExperimentEvent::KIND_POINT_END => {
                open = None;
                let f = detail_fields(&e.detail);
                let num = |k: &str| f.get(k).and_then(|v| v.parse::<u64>().ok());
                let (Some(first), Some(last)) = (num("first_cycle"), num("last_cycle")) else {
                    bail!(
                        "point {}#{}: end mark without first_cycle/last_cycle: `{}`",
                        e.section,
                        e.point_index,
                        e.detail
                    );
                };
                let measured: Vec<&StrokeEstimate> =
                    strokes.range(first..=last).map(|(_, s)| s).collect();
                run.points.push(point_result(
                    &e.section,
                    e.point_index,
                    Inputs::of(e),
                    Marks {
                        settled: f.get("settled").is_some_and(|v| v == "true"),
                        settle_strokes: num("settle_strokes").unwrap_or(0),
                        hold_first_cycle: num("hold_first_cycle").unwrap_or(first),
                        first_cycle: first,
                        last_cycle: last,
                    },
                    &measured,
                    if with_model { fly.as_ref() } else { None },
                ));
            }
            ExperimentEvent::KIND_PLAN_END => run.complete = true,
            ExperimentEvent::KIND_ABORTED => run.aborted = Some(e.detail.clone()),
            _ => {}
        }
    }
    if open.is_some() {
        run.incomplete_points += 1;
    }
    for (section, (ff, mode)) in loop_meta {
        let pts: Vec<&PointResult> = run.points.iter().filter(|p| p.section == section).collect();
        if pts.is_empty() {
            continue;
        }
        run.loops
            .push(loop_trace(&section, ff, mode, &pts, &strokes));
    }
    run.loops
        .sort_by_key(|l| run.sections.iter().position(|s| *s == l.section));
    Ok(run)
}

fn loop_trace(
    section: &str,
    feedforward: String,
    mode: String,
    pts: &[&PointResult],
    strokes: &BTreeMap<u64, StrokeEstimate>,
) -> LoopTrace {
    let t0 = strokes
        .get(&pts[0].hold_first_cycle)
        .or_else(|| {
            strokes
                .range(pts[0].hold_first_cycle..)
                .next()
                .map(|(_, s)| s)
        })
        .map(|s| s.header.stamp.to_secs_f64())
        .unwrap_or(0.0);
    let mut samples = Vec::new();
    let (mut ey_all, mut ep_all, mut ey_set, mut ep_set) = (vec![], vec![], vec![], vec![]);
    let (mut ey_late, mut ep_late) = (vec![], vec![]);
    let mut settle = Vec::new();
    let mut prev = (0.0, 0.0);
    for p in pts {
        let (ry, rp) = (p.inputs.setpoint_yaw_nm, p.inputs.setpoint_pitch_nm);
        let band_y = (0.1 * (ry - prev.0).abs()).max(0.1e-6);
        let band_p = (0.1 * (rp - prev.1).abs()).max(0.1e-6);
        let mut last_out = None;
        let hold: Vec<&StrokeEstimate> = strokes
            .range(p.hold_first_cycle..=p.last_cycle)
            .map(|(_, s)| s)
            .filter(|s| s.valid)
            .collect();
        for (k, s) in hold.iter().enumerate() {
            let (ey, ep) = (s.torque_yaw_nm - ry, s.torque_pitch_nm - rp);
            samples.push([
                s.header.stamp.to_secs_f64() - t0,
                ry,
                rp,
                s.torque_yaw_nm,
                s.torque_pitch_nm,
            ]);
            ey_all.push(ey);
            ep_all.push(ep);
            if k >= LOOP_DELAY_STROKES {
                ey_late.push(ey);
                ep_late.push(ep);
            }
            if s.cycle >= p.first_cycle {
                ey_set.push(ey);
                ep_set.push(ep);
            }
            if ey.abs() > band_y || ep.abs() > band_p {
                last_out = Some(k + 1);
            }
        }
        settle.push(last_out.unwrap_or(0) as f64);
        prev = (ry, rp);
    }
    LoopTrace {
        section: section.to_string(),
        feedforward,
        mode,
        samples,
        rms_all_yaw_nm: rms(ey_all),
        rms_all_pitch_nm: rms(ep_all),
        rms_settled_yaw_nm: rms(ey_set),
        rms_settled_pitch_nm: rms(ep_set),
        rms_after_delay_yaw_nm: rms(ey_late),
        rms_after_delay_pitch_nm: rms(ep_late),
        mean_settle_strokes: settle.iter().sum::<f64>() / settle.len().max(1) as f64,
    }
}

/// What an open-loop section characterizes, judged from its points' inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SectionRole {
    /// delta2 swept, delta3 = 0 (Figs. 8, 10; one-sided yaw map).
    Delta2,
    /// delta3 swept, delta2 = 0.
    Delta3,
    /// delta2 = -delta3 swept (antisymmetric yaw map).
    Differential,
    /// Power DC offset swept (pitch map).
    Offset,
    /// Drive frequency swept (Fig. 9), possibly for several control values.
    Frequency,
    /// Quasi-static (<= 5 Hz) points (Table IV).
    QuasiStatic,
    /// Anything else (still in the CSV).
    Other,
    /// Torque setpoint steps.
    ClosedLoop,
}

fn distinct(xs: impl IntoIterator<Item = f64>) -> usize {
    let mut v: Vec<f64> = xs.into_iter().collect();
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-9));
    v.len()
}

/// The role of section `name` in `run`.
pub fn role(run: &Run, name: &str) -> SectionRole {
    let pts: Vec<&Inputs> = run
        .points
        .iter()
        .filter(|p| p.section == name)
        .map(|p| &p.inputs)
        .collect();
    if pts.is_empty() {
        return SectionRole::Other;
    }
    if !pts[0].is_open_loop() {
        return SectionRole::ClosedLoop;
    }
    if pts.iter().all(|p| p.frequency_hz <= 5.0) {
        return SectionRole::QuasiStatic;
    }
    let n = |f: fn(&Inputs) -> f64| distinct(pts.iter().map(|p| f(p)));
    let nf = n(|p| p.frequency_hz);
    let na = n(|p| p.amplitude_m);
    let no = n(|p| p.offset_m);
    let n2 = n(|p| p.delta2_m);
    let n3 = n(|p| p.delta3_m);
    let zero = |f: fn(&Inputs) -> f64| pts.iter().all(|p| f(p).abs() < 1e-12);
    if nf > 1 {
        return SectionRole::Frequency;
    }
    if na > 1 {
        return SectionRole::Other;
    }
    if no > 1 && n2 == 1 && n3 == 1 {
        return SectionRole::Offset;
    }
    if no == 1 && n2 > 1 && pts.iter().all(|p| (p.delta2_m + p.delta3_m).abs() < 1e-12) {
        return SectionRole::Differential;
    }
    if no == 1 && n2 > 1 && n3 == 1 && zero(|p| p.delta3_m) {
        return SectionRole::Delta2;
    }
    if no == 1 && n3 > 1 && n2 == 1 && zero(|p| p.delta2_m) {
        return SectionRole::Delta3;
    }
    SectionRole::Other
}

/// The points of the first section with `role` (sorted by the swept input), if any.
pub fn section_with(run: &Run, r: SectionRole) -> Option<(&str, Vec<&PointResult>)> {
    let name = run.sections.iter().find(|s| role(run, s) == r)?;
    let pts = run.points.iter().filter(|p| p.section == *name).collect();
    Some((name.as_str(), pts))
}

/// Keeps the longest strictly monotone run of `(x, y)` (x increasing) through the point
/// nearest x = 0, so the controller can invert the curve.
pub fn monotone_run(x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    if n == 0 {
        return (vec![], vec![]);
    }
    let mid = (0..n)
        .min_by(|&a, &b| x[a].abs().total_cmp(&x[b].abs()))
        .unwrap_or(0);
    let run = |rising: bool| {
        let ok = |i: usize, j: usize| if rising { y[j] > y[i] } else { y[j] < y[i] };
        let (mut lo, mut hi) = (mid, mid);
        while lo > 0 && ok(lo - 1, lo) {
            lo -= 1;
        }
        while hi + 1 < n && ok(hi, hi + 1) {
            hi += 1;
        }
        (lo, hi)
    };
    let (a, b) = (run(true), run(false));
    let (lo, hi) = if a.1 - a.0 >= b.1 - b.0 { a } else { b };
    (x[lo..=hi].to_vec(), y[lo..=hi].to_vec())
}

/// The controller's torque map from the characterization: yaw over the differential sweep
/// (antisymmetric) or else the delta2 sweep (one-sided), pitch over the offset sweep.
pub fn torque_map(run: &Run) -> Result<fly_cores::controller::torque_map::TorqueMap> {
    use fly_cores::controller::torque_map::{Curve, Differential, TorqueMap};
    let (yaw_name, yaw_pts, differential) = match section_with(run, SectionRole::Differential) {
        Some((n, p)) => (n, p, Differential::Antisymmetric),
        None => match section_with(run, SectionRole::Delta2) {
            Some((n, p)) => (n, p, Differential::OneSided),
            None => bail!("no delta2 or differential sweep completed: cannot build the yaw map"),
        },
    };
    let (pitch_name, pitch_pts) = section_with(run, SectionRole::Offset)
        .context("no power offset sweep completed: cannot build the pitch map")?;
    // Sorted (input, primary torque, coupled torque), trimmed to the primary's monotone run.
    let curve = |pts: &[&PointResult],
                 input: fn(&Inputs) -> f64,
                 primary: fn(&PointResult) -> f64,
                 coupled: fn(&PointResult) -> f64| {
        let mut v: Vec<(f64, f64, f64)> = pts
            .iter()
            .filter(|p| primary(p).is_finite() && coupled(p).is_finite())
            .map(|p| (input(&p.inputs), primary(p), coupled(p)))
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v.dedup_by(|a, b| a.0 == b.0);
        let x: Vec<f64> = v.iter().map(|t| t.0).collect();
        let y: Vec<f64> = v.iter().map(|t| t.1).collect();
        let (kx, ky) = monotone_run(&x, &y);
        let first = x.iter().position(|&a| Some(&a) == kx.first()).unwrap_or(0);
        let kc: Vec<f64> = v[first..first + kx.len()].iter().map(|t| t.2).collect();
        (kx, ky, kc)
    };
    let (ux, uy, up) = curve(
        &yaw_pts,
        |i| i.delta2_m,
        |p| p.torque_yaw_nm.mean,
        |p| p.torque_pitch_nm.mean,
    );
    let (ox, oy, oyaw) = curve(
        &pitch_pts,
        |i| i.offset_m,
        |p| p.torque_pitch_nm.mean,
        |p| p.torque_yaw_nm.mean,
    );
    let drive = yaw_pts[0].inputs;
    Ok(TorqueMap {
        differential,
        frequency_hz: drive.frequency_hz,
        amplitude_m: drive.amplitude_m,
        yaw: Curve::new("yaw", ux.clone(), uy)
            .with_context(|| format!("yaw map from section `{yaw_name}`"))?,
        pitch: Curve::new("pitch", ox.clone(), oy)
            .with_context(|| format!("pitch map from section `{pitch_name}`"))?,
        pitch_from_control: Curve::coupling("yaw.torque_pitch_nm", ux, up).ok(),
        yaw_from_offset: Curve::coupling("pitch.torque_yaw_nm", ox, oyaw).ok(),
        source: format!(
            "flystand experiment `{}`: yaw from `{yaw_name}`, pitch from `{pitch_name}` (measured cycle means)",
            run.plan
        ),
    })
}

/// Header of the torque-map CSV.
pub const CSV_HEADER: &str = "section,point,role,frequency_hz,amplitude_m,offset_m,delta2_m,delta3_m,settled,settle_strokes,strokes,invalid_strokes,\
left_total_rad,left_total_rad_std,left_mean_rad,left_mean_rad_std,left_max_rad,left_min_rad,\
right_total_rad,right_total_rad_std,right_mean_rad,right_mean_rad_std,right_max_rad,right_min_rad,\
lift_n,lift_n_std,torque_yaw_nm,torque_yaw_nm_std,torque_pitch_nm,torque_pitch_nm_std,\
model_left_total_rad,model_lift_n,model_torque_yaw_nm,model_torque_pitch_nm";

/// The torque map CSV: every completed open-loop point, actuator inputs to the measured means
/// and spreads (and the model's prediction).
pub fn torque_map_csv(run: &Run) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    let g = |x: f64| format!("{x:e}");
    for p in run.points.iter().filter(|p| p.inputs.is_open_loop()) {
        let i = &p.inputs;
        let r = serde_json::to_value(role(run, &p.section))
            .ok()
            .and_then(|v| v.as_str().map(String::from))
            .unwrap_or_default();
        let m = p.model;
        let cols = [
            p.section.clone(),
            p.index.to_string(),
            r,
            g(i.frequency_hz),
            g(i.amplitude_m),
            g(i.offset_m),
            g(i.delta2_m),
            g(i.delta3_m),
            p.settled.to_string(),
            p.settle_strokes.to_string(),
            p.lift_n.n.to_string(),
            p.invalid_strokes.to_string(),
            g(p.left.total_rad.mean),
            g(p.left.total_rad.std),
            g(p.left.mean_rad.mean),
            g(p.left.mean_rad.std),
            g(p.left.max_rad.mean),
            g(p.left.min_rad.mean),
            g(p.right.total_rad.mean),
            g(p.right.total_rad.std),
            g(p.right.mean_rad.mean),
            g(p.right.mean_rad.std),
            g(p.right.max_rad.mean),
            g(p.right.min_rad.mean),
            g(p.lift_n.mean),
            g(p.lift_n.std),
            g(p.torque_yaw_nm.mean),
            g(p.torque_yaw_nm.std),
            g(p.torque_pitch_nm.mean),
            g(p.torque_pitch_nm.std),
            m.map_or(String::new(), |m| g(m.left_total_rad)),
            m.map_or(String::new(), |m| g(m.lift_n)),
            m.map_or(String::new(), |m| g(m.torque_yaw_nm)),
            m.map_or(String::new(), |m| g(m.torque_pitch_nm)),
        ];
        out.push_str(&cols.join(","));
        out.push('\n');
    }
    out
}
