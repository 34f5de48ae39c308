//! What the stand should do, derived from the physics (fly_model) and the controller's design
//! (fly_controller's `LoopModel`) for the drive and gains of `config/stand.yaml`.

use fly_cores::controller::LoopModel;
use fly_model::{steady_state, CycleAverage, DriveSetpoint, FlyParams, SteadyOptions};

use super::stand_set::file_param_f64;

/// The power drive the stand runs at: in closed loop the controller sends its map's frequency and
/// amplitude (`map_frequency_hz`, `map_amplitude_m` of `config/stand.yaml`) to the drive and
/// commands the controls and the offset, which start at zero.
pub fn stand_drive() -> DriveSetpoint {
    DriveSetpoint {
        frequency_hz: file_param_f64("fly_controller", "map_frequency_hz", 80.0),
        amplitude_m: file_param_f64("fly_controller", "map_amplitude_m", 300e-6),
        offset_m: 0.0,
        delta2_m: 0.0,
        delta3_m: 0.0,
    }
}

/// The model's settled cycle at the stand's drive (the plant's parameter preset).
pub fn model_cycle() -> CycleAverage {
    let preset = super::stand_set::file_param("fly_plant", "model_preset")
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| "paper".into());
    let p = FlyParams::preset(&preset).expect("model preset");
    steady_state(&p, &stand_drive(), &SteadyOptions::default()).expect("steady state")
}

/// Per-axis closed-loop settling bound in strokes, and how it was obtained (for messages).
#[derive(Debug, Clone)]
pub struct Settling {
    /// Strokes after the step until the cycle-averaged torque stays within the tolerance.
    pub strokes: usize,
    /// Wing transient time constant [strokes].
    pub wing_tau_strokes: f64,
    /// The worst case's loop model.
    pub worst: LoopModel,
}

/// The settling bound (strokes to stay within `tolerance` of a step), derived in four steps:
///
/// 1. Stroke period `T = 1 / f` of the drive.
/// 2. Wing lag per stroke `p = exp(-1 / tau_w)`: fly_model's settled cycle from rest takes
///    `n_w = cycles_to_settle` strokes to repeat within `settle_tol_rad`; an exponential
///    transient from the half stroke amplitude `A` down to that tolerance spans `ln(A / tol)`
///    time constants, so `tau_w = n_w / ln(A / tol)` strokes. The drive's slew (100 um at
///    `control_slew_m_per_s`, 115 um at `offset_rate_m_per_s`) is far shorter than a stroke
///    and is covered by the delay below.
/// 3. Delay `d`: the command computed at the end of stroke k reaches the drive within one
///    command period (`command_rate_hz`, 100 Hz) plus a block (10 ms), i.e. during stroke
///    k + 1: `d = 0` if it arrives early in that stroke, `d = 1` if only stroke k + 2 sees it
///    fully. (`d = 2` is not a case: the estimator sends a stroke within a few ms of its end.)
/// 4. Map gain `g`: the feedforward map is the model's own steady state, inverted piecewise
///    linearly with the axes taken as decoupled; allow `g` in `[0.8, 1.25]`.
///
/// The bound is the worst of fly_controller's `LoopModel::settling_strokes(tolerance)` over
/// `d` in {0, 1} and `g` in {0.8, 1, 1.25}, with the configured `kp`, `ki`, plus one stroke for
/// the partial stroke in which the step arrives.
pub fn settling(tolerance: f64) -> Settling {
    let drive = stand_drive();
    let t_s = 1.0 / drive.frequency_hz;
    let cycle = model_cycle();
    let tol = SteadyOptions::default().settle_tol_rad;
    let half = 0.5 * cycle.left.total_rad.max(cycle.right.total_rad);
    let n_w = cycle.cycles_to_settle.max(1) as f64;
    let wing_tau_strokes = n_w / (half / tol).ln().max(1.0);
    let pole = (-1.0 / wing_tau_strokes).exp();
    let d = fly_cores::controller::Config::default();
    let mut worst: Option<(usize, LoopModel)> = None;
    for (kp, ki) in [
        (
            file_param_f64("fly_controller", "kp_yaw", d.kp_yaw),
            file_param_f64("fly_controller", "ki_yaw_per_s", d.ki_yaw_per_s),
        ),
        (
            file_param_f64("fly_controller", "kp_pitch", d.kp_pitch),
            file_param_f64("fly_controller", "ki_pitch_per_s", d.ki_pitch_per_s),
        ),
    ] {
        for delay in [0, 1] {
            for gain in [0.8, 1.0, 1.25] {
                let m = LoopModel {
                    pole_per_stroke: pole,
                    gain,
                    delay_strokes: delay,
                    stroke_period_s: t_s,
                    kp,
                    ki_per_s: ki,
                };
                let n = m
                    .settling_strokes(tolerance)
                    .unwrap_or_else(|| panic!("loop model {m:?} does not settle"));
                if worst.as_ref().is_none_or(|(w, _)| n > *w) {
                    worst = Some((n, m));
                }
            }
        }
    }
    let (n, worst) = worst.expect("at least one case");
    Settling {
        strokes: n + 1,
        wing_tau_strokes,
        worst,
    }
}
