//! The figures and tables of the paper's Sections II-III recomputed from the model, and the
//! targets table (paper value, model value, deviation, tolerance, pass). Pure computation: the
//! `flystand reproduce` command writes the CSV, PNG and JSON.

use serde::{Deserialize, Serialize};

use crate::dynamics::{
    advance_pair, advance_wing, right_pivot_m, Consts, ModelError, Side, WingState,
};
use crate::kinematics::{self, StrokeStats};
use crate::params::FlyParams;
use crate::steady::{steady_state, CycleAverage, DriveSetpoint, SteadyOptions};
use crate::{ActuatorInput, FlyState};

/// The paper's drive amplitude (Sections II-IV) [m].
pub const DRIVE_AMPLITUDE_M: f64 = 300e-6;
/// The paper's control extremes [m].
pub const CONTROL_EXTREME_M: f64 = 100e-6;

/// One row of the targets table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Target {
    /// Short name, e.g. `table3_dyn_total_plus100_deg`.
    pub name: String,
    /// Where in the paper.
    pub source: String,
    /// Unit of the values.
    pub unit: String,
    /// The paper's value.
    pub paper: f64,
    /// The model's value (`None`: the model failed there, e.g. linkage singularity).
    pub model: Option<f64>,
    /// model - paper.
    pub deviation: Option<f64>,
    /// Allowed |deviation|.
    pub tolerance: f64,
    /// |deviation| <= tolerance.
    pub pass: bool,
}

impl Target {
    fn new(
        name: &str,
        source: &str,
        unit: &str,
        paper: f64,
        model: Option<f64>,
        tolerance: f64,
    ) -> Self {
        let deviation = model.map(|m| m - paper);
        Target {
            name: name.into(),
            source: source.into(),
            unit: unit.into(),
            paper,
            model,
            deviation,
            tolerance,
            pass: deviation.is_some_and(|d| d.abs() <= tolerance),
        }
    }
}

/// A frequency sweep at one delta2 (Fig. 9): total stroke per frequency (`None` where the wing
/// was driven past the linkage singularity or did not settle).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrequencySweep {
    /// Control actuator position [m].
    pub delta2_m: f64,
    /// Drive frequencies [Hz].
    pub frequency_hz: Vec<f64>,
    /// Settled total stroke [rad].
    pub total_rad: Vec<Option<f64>>,
}

impl FrequencySweep {
    /// Frequency of the largest total stroke, refined by a parabola through the peak and its
    /// neighbours [Hz]; `None` if the sweep failed at the peak or the peak is at an end.
    pub fn resonance_hz(&self) -> Option<f64> {
        let mut best: Option<(usize, f64)> = None;
        for (i, v) in self.total_rad.iter().enumerate() {
            match v {
                Some(v) if best.is_none_or(|(_, b)| *v > b) => best = Some((i, *v)),
                None => return None,
                _ => {}
            }
        }
        let (i, _) = best?;
        if i == 0 || i + 1 >= self.total_rad.len() {
            return Some(self.frequency_hz[i]);
        }
        let (y0, y1, y2) = (
            self.total_rad[i - 1]?,
            self.total_rad[i]?,
            self.total_rad[i + 1]?,
        );
        let (x0, x1, x2) = (
            self.frequency_hz[i - 1],
            self.frequency_hz[i],
            self.frequency_hz[i + 1],
        );
        // Vertex of the parabola through three points.
        let d = (x0 - x1) * (x0 - x2) * (x1 - x2);
        let a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / d;
        let b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / d;
        if a < 0.0 {
            Some((-b / (2.0 * a)).clamp(x0, x2))
        } else {
            Some(x1)
        }
    }
}

/// Fig. 9: settled total stroke over `frequencies_hz` for each delta2 (delta3 = 0, +-300 um).
pub fn frequency_response(
    p: &FlyParams,
    delta2_m: &[f64],
    frequencies_hz: &[f64],
    opts: &SteadyOptions,
    progress: &mut dyn FnMut(),
) -> Vec<FrequencySweep> {
    delta2_m
        .iter()
        .map(|&d2| {
            let total_rad = frequencies_hz
                .iter()
                .map(|&f| {
                    let r = one_wing(p, f, d2, opts).ok().map(|c| c.left.total_rad);
                    progress();
                    r
                })
                .collect();
            FrequencySweep {
                delta2_m: d2,
                frequency_hz: frequencies_hz.to_vec(),
                total_rad,
            }
        })
        .collect()
}

/// Settled response of the left wing alone (delta3 = delta2, so the right wing is its mirror and
/// costs nothing).
pub fn one_wing(
    p: &FlyParams,
    frequency_hz: f64,
    delta2_m: f64,
    opts: &SteadyOptions,
) -> Result<CycleAverage, ModelError> {
    steady_state(
        p,
        &DriveSetpoint::paper(frequency_hz, delta2_m, delta2_m),
        opts,
    )
}

/// `n` values evenly from `lo` to `hi` inclusive.
pub fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if n < 2 {
        return vec![lo];
    }
    (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect()
}

/// The Fig. 9 sweep used by the targets: 25 frequencies 30-150 Hz x 5 delta2 in +-100 um.
pub fn fig9_grid() -> (Vec<f64>, Vec<f64>) {
    (
        linspace(-CONTROL_EXTREME_M, CONTROL_EXTREME_M, 5),
        linspace(30.0, 150.0, 25),
    )
}

/// Resonance of one wing at delta2 from a sweep over `lo..hi` Hz in `n` points [Hz].
pub fn resonance_hz(
    p: &FlyParams,
    delta2_m: f64,
    lo: f64,
    hi: f64,
    n: usize,
    opts: &SteadyOptions,
) -> Option<f64> {
    frequency_response(p, &[delta2_m], &linspace(lo, hi, n), opts, &mut || {})
        .first()
        .and_then(FrequencySweep::resonance_hz)
}

/// A time history of the settled response (Fig. 7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimeHistory {
    /// Time from the start of the recorded cycles [s].
    pub time_s: Vec<f64>,
    /// Stroke angle [rad].
    pub theta_rad: Vec<f64>,
    /// Kinematic stroke angle theta_w(delta1_cmd(t), delta2) for comparison [rad].
    pub kinematic_rad: Vec<f64>,
}

/// Fig. 7: `cycles` settled cycles of one wing at `frequency_hz`, delta2, +-300 um drive (the
/// right wing at delta3 = delta2, or grounded; through the central link if the wings couple).
pub fn time_history(
    p: &FlyParams,
    frequency_hz: f64,
    delta2_m: f64,
    cycles: u32,
    opts: &SteadyOptions,
) -> Result<TimeHistory, ModelError> {
    let settle = one_wing(p, frequency_hz, delta2_m, opts)?;
    let k = Consts::new(p);
    let n = opts.steps_per_cycle.max(8);
    let h = 1.0 / (frequency_hz * n as f64);
    let w_dt = std::f64::consts::TAU / n as f64;
    let lerr = |source| ModelError::Linkage {
        side: Side::Left,
        source,
    };
    let kin = kinematics::stroke_stats(&p.linkage, DRIVE_AMPLITUDE_M, delta2_m).map_err(lerr)?;
    let mut w = WingState {
        theta_rad: kinematics::stroke_angle(&p.linkage, 0.0, delta2_m).map_err(lerr)?,
        omega_rad_s: 0.0,
        last_max_rad: kin.max_rad,
        last_min_rad: kin.min_rad,
    };
    let coupled = !p.coupling.wings_independent();
    let d3 = right_pivot_m(p, delta2_m);
    let mut right = if coupled {
        FlyState::at_equilibrium(
            p,
            &ActuatorInput {
                delta1_m: 0.0,
                delta2_m,
                delta3_m: d3,
            },
        )?
        .right
    } else {
        w
    };
    let d1 = |i: u32, frac: f64| DRIVE_AMPLITUDE_M * (w_dt * (i as f64 + frac)).sin();
    let skip = settle.cycles_to_settle + 1;
    let mut out = TimeHistory {
        time_s: vec![],
        theta_rad: vec![],
        kinematic_rad: vec![],
    };
    for c in 0..skip + cycles {
        for i in 0..n {
            if c >= skip {
                out.time_s.push(((c - skip) * n + i) as f64 * h);
                out.theta_rad.push(w.theta_rad);
                out.kinematic_rad.push(
                    kinematics::stroke_angle(&p.linkage, d1(i, 0.0), delta2_m).map_err(lerr)?,
                );
            }
            if coupled {
                advance_pair(&k, &mut w, &mut right, |f| d1(i, f), delta2_m, d3, h)?;
            } else {
                advance_wing(
                    &k,
                    &mut w,
                    [d1(i, 0.0), d1(i, 0.5), d1(i, 1.0)],
                    delta2_m,
                    h,
                    Side::Left,
                )?;
            }
        }
    }
    Ok(out)
}

/// One delta2 point of the Figs. 5b/8/10 sweeps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControlPoint {
    /// Left control actuator [m] (delta3 = 0).
    pub delta2_m: f64,
    /// Kinematic stroke statistics (Fig. 5b).
    pub kinematic: Option<StrokeStats>,
    /// Dynamic settled response at the sweep frequency, delta3 = 0 (Figs. 8, 10).
    pub dynamic: Option<CycleAverage>,
}

/// Figs. 5b, 8 and 10: kinematic and dynamic stroke, lift and yaw torque over delta2 (delta3 = 0).
pub fn control_sweep(
    p: &FlyParams,
    frequency_hz: f64,
    delta2_m: &[f64],
    opts: &SteadyOptions,
    progress: &mut dyn FnMut(),
) -> Vec<ControlPoint> {
    delta2_m
        .iter()
        .map(|&d2| {
            let kinematic = kinematics::stroke_stats(&p.linkage, DRIVE_AMPLITUDE_M, d2).ok();
            let dynamic = steady_state(p, &DriveSetpoint::paper(frequency_hz, d2, 0.0), opts).ok();
            progress();
            ControlPoint {
                delta2_m: d2,
                kinematic,
                dynamic,
            }
        })
        .collect()
}

/// First frequency where the delta2 = -100 um sweep's total stroke falls below the +100 um
/// one's (linear interpolation) [Hz].
pub fn crossover_hz(fig9: &[FrequencySweep]) -> Option<f64> {
    let lo = fig9
        .iter()
        .find(|s| (s.delta2_m + CONTROL_EXTREME_M).abs() < 1e-9)?;
    let hi = fig9
        .iter()
        .find(|s| (s.delta2_m - CONTROL_EXTREME_M).abs() < 1e-9)?;
    let diff: Vec<Option<f64>> = lo
        .total_rad
        .iter()
        .zip(&hi.total_rad)
        .map(|(a, b)| Some((*a)? - (*b)?))
        .collect();
    for i in 1..diff.len() {
        let (a, b) = (diff[i - 1]?, diff[i]?);
        if a > 0.0 && b <= 0.0 {
            let (f0, f1) = (lo.frequency_hz[i - 1], lo.frequency_hz[i]);
            return Some(f0 + (f1 - f0) * a / (a - b));
        }
    }
    None
}

/// Everything the targets table needs, computed once.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Predictions {
    /// Fig. 9 sweeps (delta2 = -100, -50, 0, 50, 100 um).
    pub fig9: Vec<FrequencySweep>,
    /// Figs. 8/10 control sweep at 80 Hz.
    pub control_80hz: Vec<ControlPoint>,
    /// Settled 1 Hz responses at delta2 = +100 and -100 um (Table IV).
    pub dyn_1hz: [Option<CycleAverage>; 2],
}

/// Computes the predictions behind the targets (and Figs. 8-10).
pub fn predictions(p: &FlyParams, opts: &SteadyOptions, progress: &mut dyn FnMut()) -> Predictions {
    let (d2s, freqs) = fig9_grid();
    let fig9 = frequency_response(p, &d2s, &freqs, opts, progress);
    let control_80hz = control_sweep(
        p,
        80.0,
        &linspace(-CONTROL_EXTREME_M, CONTROL_EXTREME_M, 21),
        opts,
        progress,
    );
    let dyn_1hz = [
        steady_state(p, &DriveSetpoint::paper(1.0, CONTROL_EXTREME_M, 0.0), opts).ok(),
        steady_state(p, &DriveSetpoint::paper(1.0, -CONTROL_EXTREME_M, 0.0), opts).ok(),
    ];
    progress();
    Predictions {
        fig9,
        control_80hz,
        dyn_1hz,
    }
}

/// Number of `progress()` calls `predictions` makes.
pub fn predictions_steps() -> usize {
    let (d2s, freqs) = fig9_grid();
    d2s.len() * freqs.len() + 21 + 1
}

/// The targets table: every number of Sections II-III the model must reproduce, with the
/// tolerances justified in docs/model.md ("Targets").
pub fn targets(p: &FlyParams, pred: &Predictions) -> Vec<Target> {
    let deg = f64::to_degrees;
    let l = &p.linkage;
    let kin = |d2: f64| kinematics::stroke_stats(l, DRIVE_AMPLITUDE_M, d2).ok();
    let mut t = vec![
        Target::new(
            "kin_theta_at_rest_deg",
            "eq. (1): theta_w(0, 0)",
            "deg",
            0.0,
            kinematics::stroke_angle(l, 0.0, 0.0).ok().map(deg),
            0.01,
        ),
        Target::new(
            "kin_total_plus100_deg",
            "Tables III/IV kinematics, delta2 = +100 um",
            "deg",
            101.0,
            kin(CONTROL_EXTREME_M).map(|s| deg(s.total_rad)),
            1.0,
        ),
        Target::new(
            "kin_total_minus100_deg",
            "Tables III/IV kinematics, delta2 = -100 um",
            "deg",
            134.0,
            kin(-CONTROL_EXTREME_M).map(|s| deg(s.total_rad)),
            1.0,
        ),
        Target::new(
            "kin_control_power_rad_per_m",
            "Section II: |C| ~ 2000 rad/m (eq. 2 at delta2 = +100 um)",
            "rad/m",
            2000.0,
            kinematics::control_power(l, DRIVE_AMPLITUDE_M, CONTROL_EXTREME_M)
                .ok()
                .map(f64::abs),
            300.0,
        ),
    ];
    let dyn1 = |i: usize| pred.dyn_1hz[i].map(|c| deg(c.left.total_rad));
    t.push(Target::new(
        "dyn_1hz_total_plus100_deg",
        "Table IV dynamics, delta2 = +100 um",
        "deg",
        101.0,
        dyn1(0),
        1.0,
    ));
    t.push(Target::new(
        "dyn_1hz_total_minus100_deg",
        "Table IV dynamics, delta2 = -100 um",
        "deg",
        134.0,
        dyn1(1),
        1.0,
    ));
    let at = |d2: f64| {
        pred.control_80hz
            .iter()
            .find(|c| (c.delta2_m - d2).abs() < 1e-9)
            .and_then(|c| c.dynamic)
    };
    let plus = at(CONTROL_EXTREME_M).map(|c| deg(c.left.total_rad));
    let minus = at(-CONTROL_EXTREME_M).map(|c| deg(c.left.total_rad));
    let zero = at(0.0);
    t.push(Target::new(
        "fig7_amplitude_80hz_deg",
        "Fig. 7: ~ +-70 deg at 80 Hz, delta2 = 0",
        "deg",
        70.0,
        zero.map(|c| 0.5 * deg(c.left.total_rad)),
        5.0,
    ));
    t.push(Target::new(
        "table3_dyn_total_plus100_deg",
        "Table III dynamics, 80 Hz, delta2 = +100 um",
        "deg",
        119.0,
        plus,
        5.0,
    ));
    t.push(Target::new(
        "table3_dyn_total_minus100_deg",
        "Table III dynamics, 80 Hz, delta2 = -100 um",
        "deg",
        144.0,
        minus,
        5.0,
    ));
    t.push(Target::new(
        "table3_dyn_change_deg",
        "Table III / Fig. 8: change in total stroke over +-100 um, 80 Hz",
        "deg",
        25.0,
        plus.zip(minus).map(|(a, b)| b - a),
        5.0,
    ));
    let means: Vec<f64> = pred
        .control_80hz
        .iter()
        .filter_map(|c| c.dynamic.map(|d| d.left.mean_rad.to_degrees()))
        .collect();
    let mean_change = (means.len() == pred.control_80hz.len() && !means.is_empty()).then(|| {
        means.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - means.iter().cloned().fold(f64::INFINITY, f64::min)
    });
    let kin_mean_change = kin(-CONTROL_EXTREME_M)
        .zip(kin(CONTROL_EXTREME_M))
        .map_or(0.0, |(a, b)| deg(a.mean_rad - b.mean_rad).abs());
    t.push(Target::new(
        "fig8_mean_change_deg",
        "Fig. 8: 'very small' change of the mean stroke over +-100 um (tolerance: the kinematic change)",
        "deg",
        0.0,
        mean_change,
        kin_mean_change,
    ));
    let res = |d2: f64| {
        pred.fig9
            .iter()
            .find(|s| (s.delta2_m - d2).abs() < 1e-9)
            .and_then(FrequencySweep::resonance_hz)
    };
    t.push(Target::new(
        "fig9_resonance_0_hz",
        "Section III/IV: resonance at 80 Hz, delta2 = 0",
        "Hz",
        80.0,
        res(0.0),
        5.0,
    ));
    t.push(Target::new(
        "fig9_resonance_minus100_hz",
        "Fig. 9: resonance ~55 Hz at delta2 = -100 um",
        "Hz",
        55.0,
        res(-CONTROL_EXTREME_M),
        10.0,
    ));
    t.push(Target::new(
        "fig9_resonance_plus100_hz",
        "Fig. 9: resonance ~100 Hz at delta2 = +100 um",
        "Hz",
        100.0,
        res(CONTROL_EXTREME_M),
        10.0,
    ));
    t.push(Target::new(
        "fig9_crossover_hz",
        "Fig. 9: above ~105 Hz delta2 < 0 decreases the total stroke",
        "Hz",
        105.0,
        crossover_hz(&pred.fig9),
        10.0,
    ));
    t.push(Target::new(
        "fig10_total_lift_mn",
        "Section III: total lift 1.2 mN at delta2 = delta3 = 0",
        "mN",
        1.2,
        zero.map(|c| c.lift_n * 1e3),
        0.15,
    ));
    let lifts: Vec<f64> = pred
        .control_80hz
        .iter()
        .filter_map(|c| c.dynamic.map(|d| d.left_lift_n * 1e3))
        .collect();
    let all = lifts.len() == pred.control_80hz.len();
    let lo = all.then(|| lifts.iter().cloned().fold(f64::INFINITY, f64::min));
    let hi = all.then(|| lifts.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
    t.push(Target::new(
        "fig10a_one_wing_lift_min_mn",
        "Fig. 10a: one wing's lift 0.5-0.8 mN (low end)",
        "mN",
        0.5,
        lo,
        0.1,
    ));
    t.push(Target::new(
        "fig10a_one_wing_lift_max_mn",
        "Fig. 10a: one wing's lift 0.5-0.8 mN (high end)",
        "mN",
        0.8,
        hi,
        0.1,
    ));
    let yaws: Vec<f64> = pred
        .control_80hz
        .iter()
        .filter_map(|c| c.dynamic.map(|d| d.torque_yaw_nm.abs() * 1e6))
        .collect();
    let yaw =
        (yaws.len() == pred.control_80hz.len()).then(|| yaws.iter().cloned().fold(0.0, f64::max));
    t.push(Target::new(
        "fig10b_max_yaw_torque_mn_mm",
        "Fig. 10b: yaw torque up to ~1.7 mN mm",
        "mN mm",
        1.7,
        yaw,
        0.4,
    ));
    t
}
