//! Settled periodic response to a sinusoidal drive: the cycle statistics and averages that the
//! paper's Figs. 7-10 and Tables III-IV report, the controller's feedforward map and the
//! experiment's predictions use.

use serde::{Deserialize, Serialize};

use crate::dynamics::{
    advance_pair, advance_wing, cross, right_pivot_m, wing_output, Consts, ModelError, Side,
    WingState,
};
use crate::kinematics::{self, StrokeStats};
use crate::params::FlyParams;

/// A sinusoidal power drive delta1 = offset + amplitude sin(2 pi f t) and fixed control pivots.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DriveSetpoint {
    /// Drive frequency [Hz].
    pub frequency_hz: f64,
    /// Amplitude of the unloaded power command [m].
    pub amplitude_m: f64,
    /// DC offset of the unloaded power command [m].
    pub offset_m: f64,
    /// Left control actuator [m].
    pub delta2_m: f64,
    /// Right control actuator [m].
    pub delta3_m: f64,
}

impl DriveSetpoint {
    /// The paper's drive: +-300 um, no offset, both control actuators at delta2/delta3.
    pub fn paper(frequency_hz: f64, delta2_m: f64, delta3_m: f64) -> Self {
        DriveSetpoint {
            frequency_hz,
            amplitude_m: 300e-6,
            offset_m: 0.0,
            delta2_m,
            delta3_m,
        }
    }

    fn check(&self, p: &FlyParams) -> Result<(), ModelError> {
        let bad = |name: &'static str, value: f64, range: String| ModelError::InvalidSetpoint {
            name,
            value,
            range,
        };
        if !(self.frequency_hz.is_finite()
            && self.frequency_hz > 0.0
            && self.frequency_hz <= 1000.0)
        {
            return Err(bad(
                "frequency_hz",
                self.frequency_hz,
                "(0, 1000] Hz".into(),
            ));
        }
        // Table I ranges: commands beyond the validated operating range are allowed as long as
        // the linkage copes (a singularity on the way is a `Linkage` error).
        let pm = p.power.range_m;
        if !(self.amplitude_m.is_finite() && self.amplitude_m >= 0.0) {
            return Err(bad("amplitude_m", self.amplitude_m, format!("[0, {pm}] m")));
        }
        if !(self.offset_m.is_finite() && self.offset_m.abs() + self.amplitude_m <= pm) {
            return Err(bad(
                "offset_m",
                self.offset_m,
                format!("|offset| + amplitude <= {pm} m"),
            ));
        }
        let cm = p.control.range_m;
        for (name, v) in [("delta2_m", self.delta2_m), ("delta3_m", self.delta3_m)] {
            if !(v.is_finite() && v.abs() <= cm) {
                return Err(bad(name, v, format!("[-{cm}, {cm}] m")));
            }
        }
        Ok(())
    }
}

/// How `steady_state` integrates and decides that the response has settled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SteadyOptions {
    /// RK4 steps per drive cycle (at least; more if the step would exceed `max_step_s`).
    pub steps_per_cycle: u32,
    /// Largest step [s] (keeps RK4 well inside its stability limit at low drive frequencies).
    pub max_step_s: f64,
    /// Settled when max, min and mean stroke change less than this from one period to the next [rad].
    pub settle_tol_rad: f64,
    /// Cycles always run before testing.
    pub min_cycles: u32,
    /// Give up after this many cycles.
    pub max_cycles: u32,
}

impl Default for SteadyOptions {
    fn default() -> Self {
        SteadyOptions {
            steps_per_cycle: 96,
            max_step_s: 2.0e-4,
            settle_tol_rad: 2.0e-4,
            min_cycles: 3,
            max_cycles: 400,
        }
    }
}

/// Cycle averages of the settled response.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CycleAverage {
    /// Left wing stroke statistics.
    pub left: StrokeStats,
    /// Right wing stroke statistics.
    pub right: StrokeStats,
    /// Mean total lift (body +x) [N].
    pub lift_n: f64,
    /// Mean left-wing lift [N].
    pub left_lift_n: f64,
    /// Mean right-wing lift [N].
    pub right_lift_n: f64,
    /// Mean yaw torque (about body z) [N m].
    pub torque_yaw_nm: f64,
    /// Mean pitch torque (about body y) [N m].
    pub torque_pitch_nm: f64,
    /// Drive frequency [Hz].
    pub frequency_hz: f64,
    /// Drive cycles run before the response was periodic.
    pub cycles_to_settle: u32,
    /// Period of the settled response in drive cycles (1, or 2 for a sub-harmonic).
    pub period_cycles: u32,
}

#[derive(Debug, Clone, Copy, Default)]
struct CycleStats {
    max: f64,
    min: f64,
    mean: f64,
}

impl CycleStats {
    fn change(&self, o: &CycleStats) -> f64 {
        (self.max - o.max)
            .abs()
            .max((self.min - o.min).abs())
            .max((self.mean - o.mean).abs())
    }
}

#[derive(Debug, Clone, Copy)]
struct WingResult {
    stats: StrokeStats,
    lift_n: f64,
    torque_nm: [f64; 3],
    cycles: u32,
    period: u32,
}

struct Drive {
    n: u32,
    h: f64,
    omega_dt: f64,
    amp: f64,
    offset: f64,
}

impl Drive {
    #[inline(always)]
    fn at(&self, i: u32) -> [f64; 3] {
        let ph = self.omega_dt * i as f64;
        let hf = 0.5 * self.omega_dt;
        [
            self.offset + self.amp * ph.sin(),
            self.offset + self.amp * (ph + hf).sin(),
            self.offset + self.amp * (ph + self.omega_dt).sin(),
        ]
    }
}

fn run_cycle(
    k: &Consts,
    w: &mut WingState,
    drive: &Drive,
    d2: f64,
    side: Side,
) -> Result<CycleStats, ModelError> {
    let mut st = CycleStats {
        max: w.theta_rad,
        min: w.theta_rad,
        mean: 0.0,
    };
    let mut sum = 0.0;
    for i in 0..drive.n {
        sum += w.theta_rad;
        if let Some((is_max, ext)) = advance_wing(k, w, drive.at(i), d2, drive.h, side)? {
            if is_max {
                st.max = st.max.max(ext);
            } else {
                st.min = st.min.min(ext);
            }
        }
        st.max = st.max.max(w.theta_rad);
        st.min = st.min.min(w.theta_rad);
    }
    st.mean = sum / drive.n as f64;
    Ok(st)
}

/// The drive of one settled cycle: `n` steps of `period / n` (at least `steps_per_cycle`, more if
/// a step would exceed `max_step_s`).
fn drive_of(sp: &DriveSetpoint, opts: &SteadyOptions) -> Drive {
    let min_n = (1.0 / (sp.frequency_hz * opts.max_step_s)).ceil();
    let n = (opts.steps_per_cycle.max(8) as f64).max(min_n).min(1.0e7) as u32;
    let period = 1.0 / sp.frequency_hz;
    Drive {
        n,
        h: period / n as f64,
        omega_dt: std::f64::consts::TAU / n as f64,
        amp: sp.amplitude_m,
        offset: sp.offset_m,
    }
}

/// A wing at rest at the kinematic angle of the drive's offset, eq. (11) normalised by the
/// kinematic stroke of the drive (the actuator's unloaded displacement: phi times the command).
fn start_wing(
    p: &FlyParams,
    sp: &DriveSetpoint,
    d2: f64,
    side: Side,
) -> Result<WingState, ModelError> {
    let lerr = |source| ModelError::Linkage { side, source };
    let phi = p.losses.power_force_factor;
    let theta0 = kinematics::stroke_angle(&p.linkage, phi * sp.offset_m, d2).map_err(lerr)?;
    let kin =
        kinematics::stroke_stats_offset(&p.linkage, phi * sp.amplitude_m, phi * sp.offset_m, d2)
            .map_err(lerr)?;
    Ok(WingState {
        theta_rad: theta0,
        omega_rad_s: 0.0,
        last_max_rad: kin.max_rad,
        last_min_rad: kin.min_rad,
    })
}

/// Both wings of the coupled transmission run together (docs/model.md, "One power actuator, two
/// wings") until both repeat (the same test as `settle_wing`, on both), then averaged over the
/// settled period.
fn settle_pair(
    p: &FlyParams,
    sp: &DriveSetpoint,
    d3: f64,
    opts: &SteadyOptions,
) -> Result<CycleAverage, ModelError> {
    let k = Consts::new(p);
    let drive = drive_of(sp, opts);
    let d2 = sp.delta2_m;
    let mut w = [
        start_wing(p, sp, d2, Side::Left)?,
        start_wing(p, sp, d3, Side::Right)?,
    ];
    let run = |w: &mut [WingState; 2], steps: u32, acc: &mut dyn FnMut(&[WingState; 2])| {
        let mut st = [CycleStats::default(); 2];
        let mut sum = [0.0; 2];
        for (s, wi) in st.iter_mut().zip(w.iter()) {
            s.max = wi.theta_rad;
            s.min = wi.theta_rad;
        }
        for i in 0..steps {
            acc(w);
            for j in 0..2 {
                sum[j] += w[j].theta_rad;
            }
            let [l, r] = w;
            let i0 = (i % drive.n) as f64;
            let d1 = |f: f64| drive.offset + drive.amp * (drive.omega_dt * (i0 + f)).sin();
            let revs = advance_pair(&k, l, r, d1, d2, d3, drive.h)?;
            for j in 0..2 {
                if let Some((is_max, ext)) = revs[j] {
                    if is_max {
                        st[j].max = st[j].max.max(ext);
                    } else {
                        st[j].min = st[j].min.min(ext);
                    }
                }
                st[j].max = st[j].max.max(w[j].theta_rad);
                st[j].min = st[j].min.min(w[j].theta_rad);
            }
        }
        for j in 0..2 {
            st[j].mean = sum[j] / steps as f64;
        }
        Ok::<_, ModelError>(st)
    };
    let mut hist = [[CycleStats::default(); 2]; 3];
    let mut cycles = 0u32;
    let mut change = f64::INFINITY;
    let change_of =
        |a: &[CycleStats; 2], b: &[CycleStats; 2]| a[0].change(&b[0]).max(a[1].change(&b[1]));
    let period = loop {
        if cycles >= opts.max_cycles.max(opts.min_cycles + 2) {
            return Err(ModelError::NotSettled {
                cycles,
                change_rad: change,
            });
        }
        let st = run(&mut w, drive.n, &mut |_| {})?;
        hist = [hist[1], hist[2], st];
        cycles += 1;
        if cycles > opts.min_cycles {
            change = change_of(&st, &hist[1]);
            if change < opts.settle_tol_rad {
                break 1;
            }
            if cycles > opts.min_cycles + 1 && change_of(&st, &hist[0]) < opts.settle_tol_rad {
                break 2;
            }
        }
    };
    let mut lift = [0.0; 2];
    let mut torque = [0.0; 3];
    let total_steps = drive.n * period;
    let st = run(&mut w, total_steps, &mut |w| {
        for (j, side) in [Side::Left, Side::Right].into_iter().enumerate() {
            let o = wing_output(p, &w[j], side);
            let t = cross(o.center_of_pressure_m, o.force_n);
            lift[j] += o.force_n[0];
            for (acc, ti) in torque.iter_mut().zip(t) {
                *acc += ti;
            }
        }
    })?;
    let m = total_steps as f64;
    let stats = |c: &CycleStats| StrokeStats {
        max_rad: c.max,
        min_rad: c.min,
        mean_rad: c.mean,
        total_rad: c.max - c.min,
    };
    Ok(CycleAverage {
        left: stats(&st[0]),
        right: stats(&st[1]),
        lift_n: (lift[0] + lift[1]) / m,
        left_lift_n: lift[0] / m,
        right_lift_n: lift[1] / m,
        torque_yaw_nm: torque[2] / m,
        torque_pitch_nm: torque[1] / m,
        frequency_hz: sp.frequency_hz,
        cycles_to_settle: cycles,
        period_cycles: period,
    })
}

fn settle_wing(
    p: &FlyParams,
    sp: &DriveSetpoint,
    d2: f64,
    side: Side,
    opts: &SteadyOptions,
) -> Result<WingResult, ModelError> {
    settle_wing_with(p, &Consts::new(p), sp, d2, side, opts)
}

/// `settle_wing` with given constants of the equation of motion (e.g. the quadratic fit of
/// eq. (9) in place of the exact inverse).
fn settle_wing_with(
    p: &FlyParams,
    k: &Consts,
    sp: &DriveSetpoint,
    d2: f64,
    side: Side,
    opts: &SteadyOptions,
) -> Result<WingResult, ModelError> {
    let k = *k;
    let drive = drive_of(sp, opts);
    let mut w = start_wing(p, sp, d2, side)?;
    let mut hist: [CycleStats; 3] = [CycleStats::default(); 3];
    let mut cycles = 0u32;
    let mut change = f64::INFINITY;
    let settled_period = loop {
        if cycles >= opts.max_cycles.max(opts.min_cycles + 2) {
            return Err(ModelError::NotSettled {
                cycles,
                change_rad: change,
            });
        }
        let st = run_cycle(&k, &mut w, &drive, d2, side)?;
        hist = [hist[1], hist[2], st];
        cycles += 1;
        if cycles > opts.min_cycles {
            change = st.change(&hist[1]);
            if change < opts.settle_tol_rad {
                break 1;
            }
            if cycles > opts.min_cycles + 1 && st.change(&hist[0]) < opts.settle_tol_rad {
                break 2;
            }
        }
    };
    // Average the forces over the settled period(s); wings are independent, so per-wing sums add.
    let mut lift = 0.0;
    let mut torque = [0.0; 3];
    let mut sum = 0.0;
    let mut max = f64::NEG_INFINITY;
    let mut min = f64::INFINITY;
    let total_steps = drive.n * settled_period;
    for j in 0..total_steps {
        let o = wing_output(p, &w, side);
        let t = cross(o.center_of_pressure_m, o.force_n);
        lift += o.force_n[0];
        for (acc, ti) in torque.iter_mut().zip(t) {
            *acc += ti;
        }
        sum += w.theta_rad;
        max = max.max(w.theta_rad);
        min = min.min(w.theta_rad);
        if let Some((is_max, ext)) =
            advance_wing(&k, &mut w, drive.at(j % drive.n), d2, drive.h, side)?
        {
            if is_max {
                max = max.max(ext);
            } else {
                min = min.min(ext);
            }
        }
    }
    let m = total_steps as f64;
    Ok(WingResult {
        stats: StrokeStats {
            max_rad: max,
            min_rad: min,
            mean_rad: sum / m,
            total_rad: max - min,
        },
        lift_n: lift / m,
        torque_nm: [torque[0] / m, torque[1] / m, torque[2] / m],
        cycles,
        period: settled_period,
    })
}

/// The settled response of the left wing alone (independent wings) with the paper's quadratic fit
/// of eq. (9) in place of the exact inverse of eq. (1): delta1 = A theta^2 + B theta + C at
/// delta2, fitted over the kinematic stroke of the drive (`kinematics::quadratic_fit`). For
/// departure 4 of docs/model.md: what the paper's own transmission model does to Fig. 8.
pub fn left_wing_quadratic_fit(
    p: &FlyParams,
    sp: &DriveSetpoint,
    opts: &SteadyOptions,
) -> Result<StrokeStats, ModelError> {
    sp.check(p)?;
    let fit =
        kinematics::quadratic_fit(&p.linkage, sp.amplitude_m, sp.delta2_m).map_err(|source| {
            ModelError::Linkage {
                side: Side::Left,
                source,
            }
        })?;
    let mut k = Consts::new(p);
    k.fit = Some((fit.a_m_per_rad2, fit.b_m_per_rad, fit.c_m));
    settle_wing_with(p, &k, sp, sp.delta2_m, Side::Left, opts).map(|r| r.stats)
}

/// Runs the model from rest under the sinusoidal drive until the response is periodic
/// (detected: max, min and mean stroke repeat within `settle_tol_rad` after one or two drive
/// cycles) and returns the averages over the settled period.
pub fn steady_state(
    p: &FlyParams,
    sp: &DriveSetpoint,
    opts: &SteadyOptions,
) -> Result<CycleAverage, ModelError> {
    sp.check(p)?;
    if !(opts.max_step_s > 0.0 && opts.max_step_s.is_finite() && opts.settle_tol_rad > 0.0) {
        return Err(ModelError::InvalidStep {
            dt_s: opts.max_step_s,
        });
    }
    let d3 = right_pivot_m(p, sp.delta3_m);
    if !p.coupling.wings_independent() {
        return settle_pair(p, sp, d3, opts);
    }
    let left = settle_wing(p, sp, sp.delta2_m, Side::Left, opts)?;
    let right = if d3 == sp.delta2_m {
        // Mirror image: same stroke and lift, y-torques equal, z/x torques mirrored.
        WingResult {
            torque_nm: [-left.torque_nm[0], left.torque_nm[1], -left.torque_nm[2]],
            ..left
        }
    } else {
        settle_wing(p, sp, d3, Side::Right, opts)?
    };
    Ok(CycleAverage {
        left: left.stats,
        right: right.stats,
        lift_n: left.lift_n + right.lift_n,
        left_lift_n: left.lift_n,
        right_lift_n: right.lift_n,
        torque_yaw_nm: left.torque_nm[2] + right.torque_nm[2],
        torque_pitch_nm: left.torque_nm[1] + right.torque_nm[1],
        frequency_hz: sp.frequency_hz,
        cycles_to_settle: left.cycles.max(right.cycles),
        period_cycles: left.period.max(right.period),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The joint settling of the coupled transmission, given independent wings, finds the
    /// per-wing settled response (each wing's trajectory is the same; only when both are found
    /// periodic differs, within the settling tolerance).
    #[test]
    fn joint_settling_in_the_independent_limit_is_the_per_wing_settling() {
        let p = FlyParams::paper();
        let o = SteadyOptions::default();
        for (f, d2, d3) in [
            (80.0, 100e-6, 0.0),
            (40.0, -100e-6, 50e-6),
            (150.0, 0.0, -100e-6),
        ] {
            let sp = DriveSetpoint::paper(f, d2, d3);
            let a = steady_state(&p, &sp, &o).expect("per wing");
            let b = settle_pair(&p, &sp, d3, &o).expect("joint");
            for (x, y) in [(a.left, b.left), (a.right, b.right)] {
                for (u, v) in [
                    (x.max_rad, y.max_rad),
                    (x.min_rad, y.min_rad),
                    (x.mean_rad, y.mean_rad),
                ] {
                    assert!((u - v).abs() < o.settle_tol_rad, "{f} Hz: {u} {v}");
                }
            }
            assert!(
                (a.lift_n - b.lift_n).abs() < 1e-3 * a.lift_n.abs().max(1e-9),
                "{f} Hz"
            );
            assert!(
                (a.torque_yaw_nm - b.torque_yaw_nm).abs() < 2e-3 * 1e-6,
                "{f} Hz"
            );
        }
    }
}
