//! Transmission kinematics, eq. (1), its exact inverse, the transmission ratio T, the control
//! power C (eq. 2), the Fig. 4 control-power map and the quadratic fit of eq. (9).
//!
//! Geometry (docs/model.md, "Kinematics"): relative to the wing pivot, the power actuator's tip
//! sits at A = (L3 + delta2, L1 + L2 - L4 - delta1); the wing lever point P at radius
//! r = |(L3, L2 - L4)| is joined to A by the coupler L1. Both arctangents of eq. (1) are taken
//! with `atan2` (the printed `arctan` of the first one puts theta_w in the wrong quadrant once
//! delta1 > L1 + L2 - L4 = 250 um).

use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;
use thiserror::Error;

use crate::params::Linkage;

/// Kinematic failures, each naming the inputs.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum KinematicsError {
    /// An input is NaN or infinite.
    #[error("kinematic input `{name}` = {value} is not finite")]
    NonFinite { name: &'static str, value: f64 },
    /// A length or amplitude that must be positive is not.
    #[error("kinematic input `{name}` = {value} must be > 0")]
    NonPositive { name: &'static str, value: f64 },
    /// Eq. (1) has no solution: the coupler cannot reach the wing lever.
    #[error(
        "linkage cannot be assembled at delta1 = {delta1_m} m, delta2 = {delta2_m} m \
         (law-of-cosines argument {cosine} outside (-1, 1))"
    )]
    NoAssembly {
        delta1_m: f64,
        delta2_m: f64,
        cosine: f64,
    },
    /// The transmission passes its singularity (T = dtheta/ddelta1 not finite and positive).
    #[error(
        "linkage passes its singularity at delta1 = {delta1_m} m, delta2 = {delta2_m} m \
         (transmission ratio {ratio_rad_per_m} rad/m; allowed (0, inf))"
    )]
    Singular {
        delta1_m: f64,
        delta2_m: f64,
        ratio_rad_per_m: f64,
    },
    /// The inverse has no actuator position for this wing angle.
    #[error(
        "wing angle {theta_rad} rad is unreachable at delta2 = {delta2_m} m (coupler too short)"
    )]
    Unreachable { theta_rad: f64, delta2_m: f64 },
    /// The wing angle lies past the toggle point (d delta1 / d theta <= 0).
    #[error(
        "wing angle {theta_rad} rad at delta2 = {delta2_m} m lies past the linkage singularity \
         (d delta1/d theta = {d_delta1_d_theta_m_per_rad} m/rad; allowed > 0)"
    )]
    PastToggle {
        theta_rad: f64,
        delta2_m: f64,
        d_delta1_d_theta_m_per_rad: f64,
    },
}

fn finite(name: &'static str, value: f64) -> Result<f64, KinematicsError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(KinematicsError::NonFinite { name, value })
    }
}

fn positive(name: &'static str, value: f64) -> Result<f64, KinematicsError> {
    finite(name, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(KinematicsError::NonPositive { name, value })
    }
}

fn check_linkage(l: &Linkage) -> Result<(), KinematicsError> {
    positive("l1_m", l.l1_m)?;
    positive("l2_m", l.l2_m)?;
    positive("l3_m", l.l3_m)?;
    positive("l4_m", l.l4_m)?;
    Ok(())
}

/// Forward kinematics, eq. (1): stroke angle theta_w [rad] for power displacement delta1 and
/// control displacement delta2 [m] (theta_w(0, 0) = 0 for the paper's linkage).
pub fn stroke_angle(l: &Linkage, delta1_m: f64, delta2_m: f64) -> Result<f64, KinematicsError> {
    check_linkage(l)?;
    finite("delta1_m", delta1_m)?;
    finite("delta2_m", delta2_m)?;
    let ax = l.l3_m + delta2_m;
    let ay = l.l1_m + l.l2_m - l.l4_m - delta1_m;
    let d = ax.hypot(ay);
    let r = l.l3_m.hypot(l.l2_m - l.l4_m);
    let cosine = (d * d + r * r - l.l1_m * l.l1_m) / (2.0 * r * d);
    if !(cosine > -1.0 && cosine < 1.0) {
        return Err(KinematicsError::NoAssembly {
            delta1_m,
            delta2_m,
            cosine,
        });
    }
    Ok(-FRAC_PI_2 + cosine.acos() + ax.atan2(ay) + (l.l2_m - l.l4_m).atan2(l.l3_m))
}

/// The inverse of eq. (1) and its derivative, without input checks (hot path of the dynamics).
/// Returns (delta1 [m], d delta1 / d theta [m/rad]).
#[inline(always)]
pub(crate) fn inverse_raw(
    l: &Linkage,
    sin_t: f64,
    cos_t: f64,
    delta2_m: f64,
) -> Option<(f64, f64)> {
    inverse_full(l, sin_t, cos_t, delta2_m).map(|(d, g, _, _)| (d, g))
}

/// `inverse_raw` with the coupler's slope n = d delta1 / d delta2 at fixed theta (= h / s, the
/// lateral over the delta1 component of the coupler, so a coupler force f along delta1 pushes
/// its pivot-side end laterally by f n) and dn / d delta2 = L1^2 / s^3 [1/m]:
/// (delta1, d delta1/d theta, n, dn/d delta2).
#[inline(always)]
pub(crate) fn inverse_full(
    l: &Linkage,
    sin_t: f64,
    cos_t: f64,
    delta2_m: f64,
) -> Option<(f64, f64, f64, f64)> {
    let l24 = l.l2_m - l.l4_m;
    let px = l.l3_m * cos_t + l24 * sin_t;
    let py = -l.l3_m * sin_t + l24 * cos_t;
    let h = l.l3_m + delta2_m - px;
    let s2 = l.l1_m * l.l1_m - h * h;
    if s2 <= 0.0 {
        return None;
    }
    let s = s2.sqrt();
    let delta1 = l.l1_m + l24 - py - s;
    let n = h / s;
    let g = px - n * py;
    Some((delta1, g, n, l.l1_m * l.l1_m / (s2 * s)))
}

/// Exact inverse of eq. (1): the power displacement delta1 [m] that puts the wing at theta_w.
pub fn inverse(l: &Linkage, theta_rad: f64, delta2_m: f64) -> Result<f64, KinematicsError> {
    inverse_with_slope(l, theta_rad, delta2_m).map(|(d, _)| d)
}

/// Exact inverse with its slope: (delta1 [m], d delta1 / d theta [m/rad]); errors past the
/// linkage singularity (slope <= 0) or where the coupler cannot reach.
pub fn inverse_with_slope(
    l: &Linkage,
    theta_rad: f64,
    delta2_m: f64,
) -> Result<(f64, f64), KinematicsError> {
    check_linkage(l)?;
    finite("theta_rad", theta_rad)?;
    finite("delta2_m", delta2_m)?;
    let (s, c) = theta_rad.sin_cos();
    match inverse_raw(l, s, c, delta2_m) {
        None => Err(KinematicsError::Unreachable {
            theta_rad,
            delta2_m,
        }),
        Some((_, g)) if g.is_nan() || g <= 0.0 => Err(KinematicsError::PastToggle {
            theta_rad,
            delta2_m,
            d_delta1_d_theta_m_per_rad: g,
        }),
        Some(v) => Ok(v),
    }
}

/// Transmission ratio T = d theta_w / d delta1 [rad/m] at (delta1, delta2).
pub fn transmission_ratio(
    l: &Linkage,
    delta1_m: f64,
    delta2_m: f64,
) -> Result<f64, KinematicsError> {
    let theta = stroke_angle(l, delta1_m, delta2_m)?;
    let (s, c) = theta.sin_cos();
    let g = inverse_raw(l, s, c, delta2_m)
        .map(|(_, g)| g)
        .unwrap_or(0.0);
    let ratio = 1.0 / g;
    if !(ratio.is_finite() && ratio > 0.0) {
        return Err(KinematicsError::Singular {
            delta1_m,
            delta2_m,
            ratio_rad_per_m: ratio,
        });
    }
    Ok(ratio)
}

/// Max, min, mean and total (max - min) stroke angle over one cycle [rad].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StrokeStats {
    /// Largest stroke angle [rad].
    pub max_rad: f64,
    /// Smallest stroke angle [rad].
    pub min_rad: f64,
    /// Time-average stroke angle over the cycle [rad].
    pub mean_rad: f64,
    /// Total stroke max - min [rad].
    pub total_rad: f64,
}

impl StrokeStats {
    /// Mid-range stroke (max + min) / 2 [rad]: the centre of the stroke, which differs from the
    /// time average `mean_rad` when the stroke dwells longer on one side (docs/model.md, "Mean
    /// stroke").
    pub fn mid_range_rad(&self) -> f64 {
        0.5 * (self.max_rad + self.min_rad)
    }
}

/// Samples per cycle for kinematic time averages (exact for trigonometric polynomials of lower
/// degree; theta(delta1(t)) is smooth, so the error is far below 1e-9 rad).
const CYCLE_SAMPLES: usize = 128;

/// Kinematic stroke statistics for delta1 = offset + amplitude sin(wt) at fixed delta2. Errors
/// if the linkage fails or passes its singularity anywhere on the way.
pub fn stroke_stats_offset(
    l: &Linkage,
    delta1_amp_m: f64,
    delta1_offset_m: f64,
    delta2_m: f64,
) -> Result<StrokeStats, KinematicsError> {
    finite("delta1_amp_m", delta1_amp_m)?;
    finite("delta1_offset_m", delta1_offset_m)?;
    let amp = delta1_amp_m.abs();
    let mut sum = 0.0;
    let mut max = f64::NEG_INFINITY;
    let mut min = f64::INFINITY;
    for i in 0..CYCLE_SAMPLES {
        let phase = std::f64::consts::TAU * i as f64 / CYCLE_SAMPLES as f64;
        let d1 = delta1_offset_m + amp * phase.sin();
        let theta = stroke_angle(l, d1, delta2_m)?;
        transmission_ratio(l, d1, delta2_m)?;
        sum += theta;
        max = max.max(theta);
        min = min.min(theta);
    }
    // theta is monotonic in delta1 on a singularity-free range: the extremes are at the ends.
    max = max.max(stroke_angle(l, delta1_offset_m + amp, delta2_m)?);
    min = min.min(stroke_angle(l, delta1_offset_m - amp, delta2_m)?);
    Ok(StrokeStats {
        max_rad: max,
        min_rad: min,
        mean_rad: sum / CYCLE_SAMPLES as f64,
        total_rad: max - min,
    })
}

/// Kinematic stroke statistics for delta1 = +-delta1_amp (sinusoidal, no offset) at delta2.
pub fn stroke_stats(
    l: &Linkage,
    delta1_amp_m: f64,
    delta2_m: f64,
) -> Result<StrokeStats, KinematicsError> {
    stroke_stats_offset(l, delta1_amp_m, 0.0, delta2_m)
}

/// Control power, eq. (2): C = (theta_total(delta2) - theta_total(0)) / delta2 [rad/m].
pub fn control_power(
    l: &Linkage,
    delta1_amp_m: f64,
    delta2_m: f64,
) -> Result<f64, KinematicsError> {
    positive("delta2_m (|delta2| for C)", delta2_m.abs())?;
    let at = stroke_stats(l, delta1_amp_m, delta2_m)?.total_rad;
    let zero = stroke_stats(l, delta1_amp_m, 0.0)?.total_rad;
    Ok((at - zero) / delta2_m)
}

/// Control power over the whole control range, (theta_total(+d2) - theta_total(-d2)) / (2 d2),
/// the quantity of the Fig. 4 map [rad/m].
pub fn control_power_span(
    l: &Linkage,
    delta1_amp_m: f64,
    delta2_amp_m: f64,
) -> Result<f64, KinematicsError> {
    positive("delta2_amp_m", delta2_amp_m)?;
    let plus = stroke_stats(l, delta1_amp_m, delta2_amp_m)?.total_rad;
    let minus = stroke_stats(l, delta1_amp_m, -delta2_amp_m)?.total_rad;
    Ok((plus - minus) / (2.0 * delta2_amp_m))
}

/// Fig. 4: the control power C over L1/L3 (rows) and (L2 - L4)/L3 (columns) at fixed L3 and
/// L2 = L3, with +-delta1 and +-delta2; `None` where the linkage fails or passes its singularity
/// inside the range.
pub fn control_power_map(
    l3_m: f64,
    l1_over_l3: &[f64],
    l24_over_l3: &[f64],
    delta1_amp_m: f64,
    delta2_amp_m: f64,
) -> Vec<Vec<Option<f64>>> {
    l1_over_l3
        .iter()
        .map(|&x| {
            l24_over_l3
                .iter()
                .map(|&y| {
                    let l2 = l3_m;
                    let l = Linkage {
                        l1_m: x * l3_m,
                        l2_m: l2,
                        l3_m,
                        l4_m: l2 - y * l3_m,
                    };
                    control_power_span(&l, delta1_amp_m, delta2_amp_m).ok()
                })
                .collect()
        })
        .collect()
}

/// Checks that the linkage has a solution with a finite positive transmission ratio everywhere
/// in |delta1| <= power_max, |delta2| <= control_max (the load-time check of `FlyParams`).
pub fn check_operating_range(
    l: &Linkage,
    power_max_m: f64,
    control_max_m: f64,
) -> Result<(), KinematicsError> {
    check_linkage(l)?;
    positive("power_max_m", power_max_m)?;
    finite("control_max_m", control_max_m)?;
    const N1: usize = 81;
    const N2: usize = 21;
    for j in 0..N2 {
        let d2 = control_max_m * (2.0 * j as f64 / (N2 - 1) as f64 - 1.0);
        let mut last = f64::NEG_INFINITY;
        for i in 0..N1 {
            let d1 = power_max_m * (2.0 * i as f64 / (N1 - 1) as f64 - 1.0);
            let theta = stroke_angle(l, d1, d2)?;
            let ratio = transmission_ratio(l, d1, d2)?;
            if theta <= last {
                return Err(KinematicsError::Singular {
                    delta1_m: d1,
                    delta2_m: d2,
                    ratio_rad_per_m: ratio,
                });
            }
            last = theta;
        }
    }
    Ok(())
}

/// Eq. (9): delta1 ~ A theta^2 + B theta + C at fixed delta2, least squares over the kinematic
/// stroke of +-delta1_amp, with its fit error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QuadraticFit {
    /// Control displacement the fit is for [m].
    pub delta2_m: f64,
    /// A [m/rad^2].
    pub a_m_per_rad2: f64,
    /// B [m/rad].
    pub b_m_per_rad: f64,
    /// C [m].
    pub c_m: f64,
    /// RMS error in delta1 over the stroke [m].
    pub rms_error_m: f64,
    /// Largest |error| in delta1 over the stroke [m].
    pub max_error_m: f64,
    /// Largest error expressed as stroke angle, |error| * T [rad].
    pub max_angle_error_rad: f64,
}

impl QuadraticFit {
    /// delta1 of the fit at theta [m].
    pub fn delta1_m(&self, theta_rad: f64) -> f64 {
        (self.a_m_per_rad2 * theta_rad + self.b_m_per_rad) * theta_rad + self.c_m
    }
}

/// Fits eq. (9) at delta2 over the kinematic stroke of +-delta1_amp (65 points, normal equations).
pub fn quadratic_fit(
    l: &Linkage,
    delta1_amp_m: f64,
    delta2_m: f64,
) -> Result<QuadraticFit, KinematicsError> {
    let stats = stroke_stats(l, delta1_amp_m, delta2_m)?;
    const N: usize = 65;
    let mut pts = [(0.0, 0.0, 0.0); N];
    for (i, p) in pts.iter_mut().enumerate() {
        let theta = stats.min_rad + stats.total_rad * i as f64 / (N - 1) as f64;
        let (d1, g) = inverse_with_slope(l, theta, delta2_m)?;
        *p = (theta, d1, g);
    }
    // Normal equations for [A, B, C].
    let mut m = [[0.0f64; 3]; 3];
    let mut v = [0.0f64; 3];
    for &(t, d, _) in &pts {
        let basis = [t * t, t, 1.0];
        for r in 0..3 {
            for c in 0..3 {
                m[r][c] += basis[r] * basis[c];
            }
            v[r] += basis[r] * d;
        }
    }
    let [a, b, c] = solve3(m, v);
    let mut fit = QuadraticFit {
        delta2_m,
        a_m_per_rad2: a,
        b_m_per_rad: b,
        c_m: c,
        rms_error_m: 0.0,
        max_error_m: 0.0,
        max_angle_error_rad: 0.0,
    };
    let mut sq = 0.0;
    for &(t, d, g) in &pts {
        let e = (fit.delta1_m(t) - d).abs();
        sq += e * e;
        fit.max_error_m = fit.max_error_m.max(e);
        fit.max_angle_error_rad = fit.max_angle_error_rad.max(e / g);
    }
    fit.rms_error_m = (sq / N as f64).sqrt();
    Ok(fit)
}

/// Cramer's rule for a well-conditioned 3x3 system.
fn solve3(m: [[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    let det = |a: [[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(m);
    let mut out = [0.0; 3];
    for (k, o) in out.iter_mut().enumerate() {
        let mut mk = m;
        for r in 0..3 {
            mk[r][k] = v[r];
        }
        *o = det(mk) / d;
    }
    out
}
