//! Calibration of the four values the paper does not give (J_yy, J_zz, b_act, c) against its
//! dynamic results (docs/model.md, "Calibration"). Deterministic Nelder-Mead in log space,
//! started from the physical estimates.
//!
//! - `Preset::Paper` (defended): J_zz / J_yy fixed at 1.05 by the thin-plate wing geometry
//!   (J_zz = J_yy + J_xx, J_xx / J_yy = (chord / span)^2 ~ 0.05); fits the 80 Hz resonance and
//!   +-70 deg of Fig. 7, Table III's dynamic totals and the 1.2 mN lift.
//! - `Preset::Fig9`: J_zz / J_yy free as well, and the Fig. 9 resonances at delta2 = +-100 um
//!   added to the objective.

use serde::{Deserialize, Serialize};

use crate::params::{CalibratedSet, FlyParams, ParamError};
use crate::reproduce::{one_wing, resonance_hz, CONTROL_EXTREME_M};
use crate::steady::SteadyOptions;

/// The model's parameter presets (which set to calibrate, which fly a node or plan runs).
/// Parameters and plans name them `paper`, `fig9` and `test_device` ([`Preset::name`]); any other
/// name is an error naming it and the allowed ones, never a silent fallback.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Preset {
    /// The defended set (`FlyParams::paper()`).
    Paper,
    /// The alternative `fig9` preset.
    Fig9,
    /// The Section IV test device: the `paper` wings driven through the coupled transmission
    /// (one power actuator on a rigid central link of finite lateral stiffness), one control
    /// actuator on the left, the right pivot grounded (docs/model.md, "Presets").
    TestDevice,
}

impl Preset {
    /// Every preset, in the order the names are listed.
    pub const ALL: [Preset; 3] = [Preset::Paper, Preset::Fig9, Preset::TestDevice];

    /// Its name in parameters and plans.
    pub const fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Fig9 => "fig9",
            Preset::TestDevice => "test_device",
        }
    }

    /// The preset of a name; an unknown one names itself and the allowed names.
    pub fn from_name(name: &str) -> Result<Preset, ParamError> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == name)
            .ok_or_else(|| ParamError::UnknownPreset {
                name: name.to_string(),
                available: crate::params::PRESETS.join(", "),
            })
    }

    /// Its parameter set.
    pub fn params(self) -> FlyParams {
        match self {
            Preset::Paper => FlyParams::paper(),
            Preset::Fig9 => crate::params::CALIBRATED_FIG9.apply(FlyParams::paper()),
            Preset::TestDevice => FlyParams {
                coupling: crate::params::TEST_DEVICE_COUPLING,
                ..FlyParams::paper()
            },
        }
    }
}

impl std::fmt::Display for Preset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Preset {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Preset, ParamError> {
        Preset::from_name(s)
    }
}

/// One residual of the calibration objective.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Residual {
    /// Target name.
    pub name: String,
    /// Paper value.
    pub paper: f64,
    /// Model value (`None`: linkage singularity or not settled).
    pub model: Option<f64>,
    /// Scale the miss is divided by.
    pub scale: f64,
}

/// Result of a calibration run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Calibrated values.
    pub set: CalibratedSet,
    /// Sum of squared scaled misses at the optimum.
    pub objective: f64,
    /// Objective evaluations used.
    pub evaluations: u32,
    /// The residuals at the optimum.
    pub residuals: Vec<Residual>,
}

/// The `fig9` preset weighs the Fig. 9 resonances this strongly (a miss of this many Hz counts
/// like a 5 deg miss of Table III).
const FIG9_SCALE_HZ: f64 = 2.0;

/// Scaled miss assigned where the model fails (singularity, not settled).
const FAIL_RESIDUAL: f64 = 20.0;

/// The calibration residuals of a parameter set.
pub fn residuals(p: &FlyParams, preset: Preset, opts: &SteadyOptions) -> Vec<Residual> {
    let tot = |f: f64, d2: f64| {
        one_wing(p, f, d2, opts)
            .ok()
            .map(|c| c.left.total_rad.to_degrees())
    };
    let zero = one_wing(p, 80.0, 0.0, opts).ok();
    let mut r = vec![
        Residual {
            name: "resonance_0_hz".into(),
            paper: 80.0,
            model: resonance_hz(p, 0.0, 60.0, 100.0, 9, opts),
            scale: 5.0,
        },
        Residual {
            name: "amplitude_80hz_deg".into(),
            paper: 70.0,
            model: zero.map(|c| 0.5 * c.left.total_rad.to_degrees()),
            scale: 5.0,
        },
        Residual {
            name: "total_80hz_plus100_deg".into(),
            paper: 119.0,
            model: tot(80.0, CONTROL_EXTREME_M),
            scale: 5.0,
        },
        Residual {
            name: "total_80hz_minus100_deg".into(),
            paper: 144.0,
            model: tot(80.0, -CONTROL_EXTREME_M),
            scale: 5.0,
        },
        Residual {
            name: "lift_total_mn".into(),
            paper: 1.2,
            model: zero.map(|c| c.lift_n * 1e3),
            scale: 0.15,
        },
    ];
    if preset == Preset::Fig9 {
        r.push(Residual {
            name: "resonance_minus100_hz".into(),
            paper: 55.0,
            model: resonance_hz(p, -CONTROL_EXTREME_M, 35.0, 95.0, 13, opts),
            scale: FIG9_SCALE_HZ,
        });
        r.push(Residual {
            name: "resonance_plus100_hz".into(),
            paper: 100.0,
            model: resonance_hz(p, CONTROL_EXTREME_M, 60.0, 140.0, 17, opts),
            scale: FIG9_SCALE_HZ,
        });
    }
    r
}

fn objective(res: &[Residual]) -> f64 {
    res.iter()
        .map(|r| match r.model {
            Some(m) => ((m - r.paper) / r.scale).powi(2),
            None => FAIL_RESIDUAL * FAIL_RESIDUAL,
        })
        .sum()
}

/// The physical starting point (docs/model.md): J = k_act g'^2 / (2 pi 80 Hz)^2, as if 80 Hz
/// were the linear resonance (the calibration ends 3x lighter: the 80 Hz peak is drag-limited,
/// docs/model.md "Resonance"), b_act for the measured Q ~ 1.2, c = rho/2 int r^2 chord dr of a
/// 14 mm x 3 mm wing.
pub fn physical_estimate() -> CalibratedSet {
    CalibratedSet {
        j_yy: 1.8e-10,
        j_ratio: 1.05,
        b_act: 0.5,
        c: 2.0e-9,
    }
}

/// Where each preset's calibration starts: `Paper` (and `TestDevice`, whose wings are `paper`'s)
/// from the physical estimate; `Fig9` from a lighter wing damped mostly by the air (half J_yy,
/// b_act / 5), since from the physical estimate Nelder-Mead stays in the `paper` basin.
pub fn start_point(preset: Preset) -> CalibratedSet {
    match preset {
        Preset::Paper | Preset::TestDevice => physical_estimate(),
        Preset::Fig9 => CalibratedSet {
            j_yy: 3.0e-11,
            j_ratio: 3.0,
            b_act: 0.1,
            c: 2.5e-9,
        },
    }
}

/// Objective evaluations each preset's calibration gets.
pub const MAX_EVALUATIONS: u32 = 400;

fn to_vec(s: &CalibratedSet, preset: Preset) -> Vec<f64> {
    let mut v = vec![s.j_yy.ln(), s.b_act.ln(), s.c.ln()];
    if preset == Preset::Fig9 {
        v.push((s.j_ratio - 1.0).max(1e-3).ln());
    }
    v
}

fn from_vec(v: &[f64], base: &CalibratedSet) -> CalibratedSet {
    CalibratedSet {
        j_yy: v[0].exp(),
        b_act: v[1].exp(),
        c: v[2].exp(),
        j_ratio: v.get(3).map_or(base.j_ratio, |x| 1.0 + x.exp()),
    }
}

/// Calibrates `preset` starting from `start`, at most `max_evaluations` objective evaluations.
pub fn calibrate(
    preset: Preset,
    start: CalibratedSet,
    max_evaluations: u32,
    opts: &SteadyOptions,
    progress: &mut dyn FnMut(u32, f64),
) -> Calibration {
    // The preset's other parameters (`apply` sets all four calibrated values).
    let base = preset.params();
    let eval = |v: &[f64]| {
        let set = from_vec(v, &start);
        let p = set.apply(base);
        if p.validate().is_err() {
            return f64::INFINITY;
        }
        objective(&residuals(&p, preset, opts))
    };
    let x0 = to_vec(&start, preset);
    let n = x0.len();
    // Initial simplex: +-0.15 in log (15 %) per coordinate.
    let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(n + 1);
    simplex.push((x0.clone(), eval(&x0)));
    for i in 0..n {
        let mut x = x0.clone();
        x[i] += 0.15;
        let f = eval(&x);
        simplex.push((x, f));
    }
    let mut evals = (n + 1) as u32;
    while evals < max_evaluations {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        progress(evals, simplex[0].1);
        let spread = simplex[n].1 - simplex[0].1;
        if spread.abs() < 1e-6 * (1.0 + simplex[0].1) {
            break;
        }
        let centroid: Vec<f64> = (0..n)
            .map(|j| simplex[..n].iter().map(|s| s.0[j]).sum::<f64>() / n as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            (0..n)
                .map(|j| centroid[j] + t * (simplex[n].0[j] - centroid[j]))
                .collect()
        };
        let xr = along(-1.0);
        let fr = eval(&xr);
        evals += 1;
        if fr < simplex[0].1 {
            let xe = along(-2.0);
            let fe = eval(&xe);
            evals += 1;
            simplex[n] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[n - 1].1 {
            simplex[n] = (xr, fr);
        } else {
            let xc = if fr < simplex[n].1 {
                along(-0.5)
            } else {
                along(0.5)
            };
            let fc = eval(&xc);
            evals += 1;
            if fc < simplex[n].1.min(fr) {
                simplex[n] = (xc, fc);
            } else {
                // Shrink toward the best vertex.
                let best = simplex[0].0.clone();
                for s in simplex.iter_mut().skip(1) {
                    let x: Vec<f64> = (0..n).map(|j| best[j] + 0.5 * (s.0[j] - best[j])).collect();
                    *s = (x.clone(), eval(&x));
                    evals += 1;
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    let set = from_vec(&simplex[0].0, &start);
    let residuals = residuals(&set.apply(base), preset, opts);
    Calibration {
        set,
        objective: simplex[0].1,
        evaluations: evals,
        residuals,
    }
}

#[cfg(test)]
mod preset_names {
    use super::*;

    #[test]
    fn preset_names_round_trip_and_an_unknown_one_names_itself_and_the_allowed() {
        for p in Preset::ALL {
            assert_eq!(Preset::from_name(p.name()).unwrap(), p);
            assert_eq!(p.to_string(), p.name());
        }
        assert_eq!(Preset::Fig9.params(), FlyParams::preset("fig9").unwrap());
        let e = Preset::from_name("Paper").unwrap_err().to_string();
        assert!(
            e.contains("`Paper`") && e.contains("paper, fig9, test_device"),
            "{e}"
        );
    }
}
