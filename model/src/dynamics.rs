//! Wing dynamics (eqs. 3-18, re-derived; docs/model.md "Equation of motion"), both wings, and
//! the body wrench, integrated with fixed-step RK4.
//!
//! Per wing, in the wing-space coordinate theta (eq. 4), with delta1 = g(theta, delta2) the exact
//! inverse of eq. (1) and g' = d delta1 / d theta:
//!
//! I(psi) theta'' = [k (delta1_cmd - delta1) - b g' theta'] g'      (eqs. 5-8, F = k delta1_cmd)
//!                - sign(theta') F_drag r_cp                          (eq. 17)
//!                - (J_zz - J_yy) sin(psi) cos(psi) dpsi/dtheta theta'^2   (from eq. 10)
//!
//! with I = J_yy cos^2 psi + J_zz sin^2 psi, psi = pi/2 - alpha from eq. (11).
//!
//! The two wings share the power actuator through the central link (docs/model.md, "One power
//! actuator, two wings"): each coupler end's force along delta1 is
//! f_L = sigma [k (phi delta1_cmd - delta1_L) - b delta1_L'] - (rho - 1) sigma k (delta1_L - delta1_R) / 2
//! (f_R mirrored), with the left pivot at delta2 - y and the right at delta3 + y, y the central
//! link's lateral shift in equilibrium, y = C (-f_L n_L + f_R n_R). With rho = 1 and C = 0 (the
//! defaults) each wing is the one-sided system above and is integrated on its own.

use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
use thiserror::Error;

use crate::kinematics::{self, KinematicsError};
use crate::params::{FlyParams, Linkage, ParamError};

/// Smallest half-stroke used to normalise eq. (11) [rad] (an undriven wing's amplitude -> 0).
pub const HALF_STROKE_FLOOR_RAD: f64 = 1.0e-3;

/// Which wing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Side {
    /// Left wing (+y), moved by delta2.
    Left,
    /// Right wing (-y), moved by delta3.
    Right,
}

impl std::fmt::Display for Side {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Side::Left => "left",
            Side::Right => "right",
        })
    }
}

/// Dynamic-model failures.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModelError {
    /// An actuator input is NaN or infinite.
    #[error("actuator input `{name}` = {value} is not finite")]
    NonFiniteInput { name: &'static str, value: f64 },
    /// The step is not a finite positive number of seconds.
    #[error("integration step dt_s = {dt_s} must be finite and in (0, 1e-3] s")]
    InvalidStep { dt_s: f64 },
    /// A wing was driven past the linkage singularity (or out of its reach).
    #[error("{side} wing: {source}")]
    Linkage { side: Side, source: KinematicsError },
    /// A drive setpoint value is outside its allowed range.
    #[error("drive setpoint `{name}` = {value} is out of range {range}")]
    InvalidSetpoint {
        name: &'static str,
        value: f64,
        range: String,
    },
    /// The central link found no stable lateral equilibrium (its lateral compliance is too large
    /// for the coupler forces, or a wing was driven to its singularity by the central link's
    /// lateral shift).
    #[error(
        "central link: no stable lateral equilibrium with \
         `central_link_lateral_compliance_m_per_n` = {compliance_m_per_n} m/N \
         (lower it, or the drive)"
    )]
    CentralLink { compliance_m_per_n: f64 },
    /// No periodic state was reached within the allowed number of cycles.
    #[error(
        "no periodic state after {cycles} cycles (last cycle-to-cycle change {change_rad} rad)"
    )]
    NotSettled { cycles: u32, change_rad: f64 },
    /// The parameters are invalid.
    #[error(transparent)]
    Params(#[from] ParamError),
}

/// Actuator displacements at one instant [m].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ActuatorInput {
    /// Power actuator's commanded *unloaded* displacement; its force is k_act * delta1_m (eq. 5).
    pub delta1_m: f64,
    /// Left control actuator (pivot) displacement, positive outward.
    pub delta2_m: f64,
    /// Right control actuator (pivot) displacement, positive outward.
    pub delta3_m: f64,
}

impl ActuatorInput {
    fn check(&self) -> Result<(), ModelError> {
        for (name, value) in [
            ("delta1_m", self.delta1_m),
            ("delta2_m", self.delta2_m),
            ("delta3_m", self.delta3_m),
        ] {
            if !value.is_finite() {
                return Err(ModelError::NonFiniteInput { name, value });
            }
        }
        Ok(())
    }
}

/// One wing's state: stroke angle, rate and the last stroke extremes (they set eq. 11's
/// theta_w,max and mid-stroke).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WingState {
    /// Stroke angle theta_w [rad].
    pub theta_rad: f64,
    /// Stroke rate [rad/s].
    pub omega_rad_s: f64,
    /// Last stroke maximum [rad].
    pub last_max_rad: f64,
    /// Last stroke minimum [rad].
    pub last_min_rad: f64,
}

impl WingState {
    /// Mid-stroke angle of eq. (11) [rad].
    pub fn mid_rad(&self) -> f64 {
        0.5 * (self.last_max_rad + self.last_min_rad)
    }

    /// theta_w,max of eq. (11): half the last stroke [rad].
    pub fn half_rad(&self) -> f64 {
        (0.5 * (self.last_max_rad - self.last_min_rad)).max(HALF_STROKE_FLOOR_RAD)
    }

    /// At rest at the kinematic angle of (delta1, delta2), eq. (11) normalised by the kinematic
    /// stroke of the operating range.
    fn at_rest(p: &FlyParams, delta1_m: f64, delta2_m: f64) -> Result<Self, KinematicsError> {
        let theta = kinematics::stroke_angle(&p.linkage, delta1_m, delta2_m)?;
        let half = kinematics::stroke_stats(&p.linkage, p.operating.power_max_m, delta2_m)
            .map(|s| 0.5 * s.total_rad)
            .unwrap_or(FRAC_PI_4);
        Ok(WingState {
            theta_rad: theta,
            omega_rad_s: 0.0,
            last_max_rad: theta + half,
            last_min_rad: theta - half,
        })
    }
}

/// State of both wings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlyState {
    /// Left wing (delta2).
    pub left: WingState,
    /// Right wing (delta3).
    pub right: WingState,
}

impl FlyState {
    /// Both wings at rest at theta_w(0, 0) (= 0 for the paper's linkage).
    pub fn rest(p: &FlyParams) -> Self {
        let fallback = WingState {
            theta_rad: 0.0,
            omega_rad_s: 0.0,
            last_max_rad: FRAC_PI_4,
            last_min_rad: -FRAC_PI_4,
        };
        let w = WingState::at_rest(p, 0.0, 0.0).unwrap_or(fallback);
        FlyState { left: w, right: w }
    }

    /// Both wings at rest in static equilibrium with `input`: theta = theta_w(phi delta1, delta2|3)
    /// (eq. 1 at the actuator's unloaded position; the right pivot at 0 if grounded), or, with
    /// flexure stiffness, where the actuator's and the flexures' torques balance.
    pub fn at_equilibrium(p: &FlyParams, input: &ActuatorInput) -> Result<Self, ModelError> {
        input.check()?;
        let d1 = p.losses.power_force_factor * input.delta1_m;
        let d3 = right_pivot_m(p, input.delta3_m);
        let left =
            WingState::at_rest(p, d1, input.delta2_m).map_err(|source| ModelError::Linkage {
                side: Side::Left,
                source,
            })?;
        let right = WingState::at_rest(p, d1, d3).map_err(|source| ModelError::Linkage {
            side: Side::Right,
            source,
        })?;
        let mut s = FlyState { left, right };
        if p.losses.flexure_stiffness_n_m_per_rad > 0.0 {
            static_balance(p, &mut s, input.delta1_m, input.delta2_m, d3)?;
        }
        Ok(s)
    }
}

/// Newton on both wing angles (rates zero) until the accelerations vanish: the static balance of
/// actuator, central link and flexures. Starts from the kinematic angles in `s`.
fn static_balance(
    p: &FlyParams,
    s: &mut FlyState,
    d1: f64,
    d2: f64,
    d3: f64,
) -> Result<(), ModelError> {
    let k = Consts::new(p);
    let (ml, hl, mr, hr) = (
        s.left.mid_rad(),
        1.0 / s.left.half_rad(),
        s.right.mid_rad(),
        1.0 / s.right.half_rad(),
    );
    let fail = |s: &FlyState| coupled_error(&k, &s.left, &s.right, d2, d3);
    let acc = |tl: f64, tr: f64| {
        accel_pair(&k, (tl, 0.0, ml, hl), (tr, 0.0, mr, hr), d1, d2, d3).map(|[a, b, _]| [a, b])
    };
    const EPS_RAD: f64 = 1.0e-7;
    for _ in 0..50 {
        let (tl, tr) = (s.left.theta_rad, s.right.theta_rad);
        let f0 = acc(tl, tr).ok_or_else(|| fail(s))?;
        let fl = acc(tl + EPS_RAD, tr).ok_or_else(|| fail(s))?;
        let fr = acc(tl, tr + EPS_RAD).ok_or_else(|| fail(s))?;
        let j = [
            [(fl[0] - f0[0]) / EPS_RAD, (fr[0] - f0[0]) / EPS_RAD],
            [(fl[1] - f0[1]) / EPS_RAD, (fr[1] - f0[1]) / EPS_RAD],
        ];
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        if !(det.is_finite() && det != 0.0) {
            return Err(fail(s));
        }
        let dl = (f0[0] * j[1][1] - f0[1] * j[0][1]) / det;
        let dr = (f0[1] * j[0][0] - f0[0] * j[1][0]) / det;
        let shift = |w: &mut WingState, d: f64| {
            w.theta_rad -= d;
            w.last_max_rad -= d;
            w.last_min_rad -= d;
        };
        shift(&mut s.left, dl);
        shift(&mut s.right, dr);
        if dl.abs().max(dr.abs()) < 1.0e-12 {
            return Ok(());
        }
    }
    Err(fail(s))
}

/// Constants of the equation of motion, gathered once per step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Consts {
    pub linkage: Linkage,
    /// Each wing's common-mode share of the actuator's stiffness, sigma k_act [N/m].
    pub k: f64,
    /// Each wing's common-mode share of the actuator's damping, sigma b_act [N s/m].
    pub b: f64,
    /// Fraction of the nominal force delivered (`power_force_factor`).
    pub phi: f64,
    /// Differential minus common stiffness, (rho - 1) sigma k_act [N/m].
    pub dk: f64,
    /// rho (`central_link_rocking_ratio`).
    pub rho: f64,
    /// Central link's lateral compliance [m/N].
    pub compliance: f64,
    /// Flexure stiffness and damping in wing space, and whether either is non-zero.
    pub kf: f64,
    pub bf: f64,
    pub flexure: bool,
    /// eq. (9)'s quadratic fit (A, B, C) in place of the exact inverse (one wing; `None`: exact).
    pub fit: Option<(f64, f64, f64)>,
    pub j_yy: f64,
    pub j_zz: f64,
    pub r_cp: f64,
    pub a: f64,
    pub bt: f64,
    pub c: f64,
}

impl Consts {
    pub fn new(p: &FlyParams) -> Self {
        let sigma = p.coupling.power_wing_share;
        let k = p.power.stiffness_n_per_m * sigma;
        let b = p.power_damping_n_s_per_m * sigma;
        let rho_1 = p.coupling.central_link_rocking_ratio - 1.0;
        let (kf, bf) = (
            p.losses.flexure_stiffness_n_m_per_rad,
            p.losses.flexure_damping_n_m_s_per_rad,
        );
        Consts {
            linkage: p.linkage,
            k,
            b,
            phi: p.losses.power_force_factor,
            dk: rho_1 * k,
            rho: p.coupling.central_link_rocking_ratio,
            compliance: p.coupling.central_link_lateral_compliance_m_per_n,
            kf,
            bf,
            flexure: kf != 0.0 || bf != 0.0,
            fit: None,
            j_yy: p.wing.j_yy_kg_m2,
            j_zz: p.wing.j_zz_kg_m2,
            r_cp: p.wing.r_cp_m,
            a: p.aero.a,
            bt: p.aero.b,
            c: p.aero.c_kg_m,
        }
    }
}

/// sin and cos on [0, pi/4] by Taylor series to x^13 / x^14 (error < 1e-11; psi never leaves
/// this range, and this is the hot path).
#[inline(always)]
fn sin_cos_quarter(x: f64) -> (f64, f64) {
    let (sinc, c) = sinc_cos_quarter(x);
    (x * sinc, c)
}

/// (sin(x)/x, cos x) on [0, pi/4], same series (no division, exact at 0).
#[inline(always)]
fn sinc_cos_quarter(x: f64) -> (f64, f64) {
    let x2 = x * x;
    let sinc = 1.0
        + x2 * (-1.0 / 6.0
            + x2 * (1.0 / 120.0
                + x2 * (-1.0 / 5040.0
                    + x2 * (1.0 / 362_880.0 + x2 * (-1.0 / 39_916_800.0 + x2 / 6_227_020_800.0)))));
    let c = 1.0
        + x2 * (-0.5
            + x2 * (1.0 / 24.0
                + x2 * (-1.0 / 720.0
                    + x2 * (1.0 / 40_320.0
                        + x2 * (-1.0 / 3_628_800.0
                            + x2 * (1.0 / 479_001_600.0 - x2 / 87_178_291_200.0))))));
    (sinc, c)
}

/// sin and cos of a stroke angle: half-angle series and double-angle formulas for |x| < 2 rad
/// (error < 1e-12), libm beyond.
#[inline(always)]
fn sin_cos_stroke(x: f64) -> (f64, f64) {
    if x.abs() < 2.0 {
        let (s, c) = sin_cos_quarter(0.5 * x);
        (2.0 * s * c, (c - s) * (c + s))
    } else {
        x.sin_cos()
    }
}

/// Eq. (11) rotation: (psi, sin psi, cos psi, sin(psi) * dpsi/dtheta), given 1 / theta_w,max.
#[inline(always)]
pub(crate) fn rotation(theta: f64, mid: f64, inv_half: f64) -> (f64, f64, f64, f64) {
    let u_raw = (theta - mid) * inv_half;
    if u_raw.abs() >= 1.0 {
        return (0.0, 0.0, 1.0, 0.0);
    }
    let w = (1.0 - u_raw * u_raw).sqrt();
    let psi = FRAC_PI_4 * w;
    let (sinc, cp) = sinc_cos_quarter(psi);
    // psi = pi/4 sqrt(1 - u^2): dpsi/dtheta = -(pi/4) u / (w half); times sin(psi) stays finite.
    let sp_dpsi = -FRAC_PI_4 * FRAC_PI_4 * u_raw * sinc * inv_half;
    (psi, psi * sinc, cp, sp_dpsi)
}

/// Angular acceleration of one wing [rad/s^2], or `None` past the linkage singularity.
#[inline(always)]
pub(crate) fn accel(
    k: &Consts,
    theta: f64,
    omega: f64,
    d1cmd: f64,
    d2: f64,
    mid: f64,
    inv_half: f64,
) -> Option<f64> {
    let (d1, g) = match k.fit {
        None => {
            let (st, ct) = sin_cos_stroke(theta);
            kinematics::inverse_raw(&k.linkage, st, ct, d2)?
        }
        Some((a, b, c)) => ((a * theta + b) * theta + c, 2.0 * a * theta + b), // eq. (9)
    };
    if g.is_nan() || g <= 0.0 {
        return None;
    }
    let generalized_act = (k.k * (k.phi * d1cmd - d1) - k.b * g * omega) * g; // eqs. (5)-(8)
    Some(wing_accel(k, theta, omega, mid, inv_half, generalized_act))
}

/// The wing's acceleration given the generalized force of its transmission (eqs. 5-8 times
/// d delta1/d theta): adds drag (eq. 17), the inertia gradient (eq. 10) and the flexures.
#[inline(always)]
fn wing_accel(
    k: &Consts,
    theta: f64,
    omega: f64,
    mid: f64,
    inv_half: f64,
    generalized_act: f64,
) -> f64 {
    let (_, sp, cp, sp_dpsi) = rotation(theta, mid, inv_half);
    // alpha = pi/2 - psi: sin(alpha) = cos(psi), cos(alpha) = sin(psi), cos(2 alpha) = -cos(2 psi).
    let c2a = cp * cp - sp * sp;
    let drag_coef = k.a * cp * cp + k.bt * c2a * c2a * sp; // C_N sin(alpha) + C_T cos(alpha), eq. (16)
    let drag_torque = -k.c * omega * omega.abs() * drag_coef * k.r_cp; // eq. (17)
    let inertia = k.j_yy * cp * cp + k.j_zz * sp * sp; // eq. (10)
    let gyro = (k.j_zz - k.j_yy) * cp * sp_dpsi * omega * omega; // (1/2) dI/dtheta theta'^2
    if k.flexure {
        (generalized_act + drag_torque - gyro - (k.kf * theta + k.bf * omega)) / inertia
    } else {
        (generalized_act + drag_torque - gyro) / inertia
    }
}

/// One wing's state as the coupled accelerations read it: (theta, omega, mid-stroke, 1/half-stroke).
pub(crate) type WingAt = (f64, f64, f64, f64);

/// One side of the coupled transmission at the central link's lateral position.
#[derive(Clone, Copy)]
struct SideAt {
    /// Coupler end's position along delta1 [m].
    d1: f64,
    /// d delta1 / d theta [m/rad].
    g: f64,
    /// d delta1 / d delta2 at fixed theta (the coupler's slope h/s) [-].
    n: f64,
    /// d n / d delta2 [1/m].
    dn: f64,
}

/// Largest Newton iterations for the central link's lateral equilibrium.
const LATERAL_ITERATIONS: usize = 40;
/// Newton stops when its step is below this [m] (1e-9 um).
const LATERAL_TOL_M: f64 = 1.0e-15;

/// Both wings' accelerations in the coupled transmission (docs/model.md, "One power actuator,
/// two wings") and the central link's lateral displacement y [m] (toward the left wing):
/// `[left, right, y]`. `None` past a linkage singularity or without a stable lateral
/// equilibrium.
///
/// Each coupler end's force along delta1 (eqs. 5-8, shared by the central link):
/// f_L = sigma k (phi delta1_cmd - delta1_L) - sigma b delta1_L' - (rho - 1) sigma k Delta / 2,
/// f_R likewise with + (rho - 1) ..., Delta = delta1_L - delta1_R; the central link's lateral
/// equilibrium y = C (-f_L n_L + f_R n_R) with the couplers' slopes n = d delta1 / d delta2, the
/// left pivot seen at delta2 - y and the right at delta3 + y.
#[inline(always)]
pub(crate) fn accel_pair(
    k: &Consts,
    l: WingAt,
    r: WingAt,
    d1cmd: f64,
    d2: f64,
    d3: f64,
) -> Option<[f64; 3]> {
    let (sl, cl) = sin_cos_stroke(l.0);
    let (sr, cr) = sin_cos_stroke(r.0);
    let c = k.phi * d1cmd;
    let side = |s: f64, co: f64, d: f64| -> Option<SideAt> {
        let (d1, g, n, dn) = kinematics::inverse_full(&k.linkage, s, co, d)?;
        (g > 0.0).then_some(SideAt { d1, g, n, dn })
    };
    // Forces on both coupler ends with the central link at y (its lateral rate neglected).
    let forces = |y: f64| -> Option<(SideAt, SideAt, f64, f64)> {
        let a = side(sl, cl, d2 - y)?;
        let b = side(sr, cr, d3 + y)?;
        let coupling = k.dk * (a.d1 - b.d1) * 0.5;
        let fl = k.k * (c - a.d1) - k.b * a.g * l.1 - coupling;
        let fr = k.k * (c - b.d1) - k.b * b.g * r.1 + coupling;
        Some((a, b, fl, fr))
    };
    let mut y = 0.0;
    let mut at = forces(y)?;
    if k.compliance > 0.0 {
        let mut converged = false;
        for _ in 0..LATERAL_ITERATIONS {
            let (a, b, fl, fr) = at;
            let residual = y - k.compliance * (-fl * a.n + fr * b.n);
            // d/dy of the lateral force (the force's rate terms left out: Newton still converges).
            let both = 0.5 * k.dk * (a.n + b.n);
            let dfl = k.k * a.n + both;
            let dfr = -k.k * b.n - both;
            let slope = 1.0 - k.compliance * (-dfl * a.n + fl * a.dn + dfr * b.n + fr * b.dn);
            if slope.is_nan() || slope <= 0.0 {
                return None;
            }
            let step = residual / slope;
            y -= step;
            at = forces(y)?;
            if step.abs() <= LATERAL_TOL_M {
                converged = true;
                break;
            }
        }
        if !converged {
            return None;
        }
    }
    let (a, b, fl, fr) = at;
    Some([
        wing_accel(k, l.0, l.1, l.2, l.3, fl * a.g),
        wing_accel(k, r.0, r.1, r.2, r.3, fr * b.g),
        y,
    ])
}

/// One RK4 step of one wing with the drive command at the step's start, middle and end.
#[inline(always)]
pub(crate) fn rk4_wing(
    k: &Consts,
    w: &WingState,
    d1: [f64; 3],
    d2: f64,
    h: f64,
) -> Option<(f64, f64)> {
    let (mid, half) = (w.mid_rad(), 1.0 / w.half_rad());
    let (t0, o0) = (w.theta_rad, w.omega_rad_s);
    let a1 = accel(k, t0, o0, d1[0], d2, mid, half)?;
    let (t1, o1) = (t0 + 0.5 * h * o0, o0 + 0.5 * h * a1);
    let a2 = accel(k, t1, o1, d1[1], d2, mid, half)?;
    let (t2, o2) = (t0 + 0.5 * h * o1, o0 + 0.5 * h * a2);
    let a3 = accel(k, t2, o2, d1[1], d2, mid, half)?;
    let (t3, o3) = (t0 + h * o2, o0 + h * a3);
    let a4 = accel(k, t3, o3, d1[2], d2, mid, half)?;
    let theta = t0 + h / 6.0 * (o0 + 2.0 * o1 + 2.0 * o2 + o3);
    let omega = o0 + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
    if theta.is_finite() && omega.is_finite() {
        Some((theta, omega))
    } else {
        None
    }
}

/// A stroke reversal found inside one step: (is_maximum, extreme angle).
#[inline(always)]
pub(crate) fn reversal(t0: f64, o0: f64, o1: f64, h: f64) -> Option<(bool, f64)> {
    if (o0 > 0.0 && o1 <= 0.0) || (o0 < 0.0 && o1 >= 0.0) {
        // Linear rate across the step: the extreme is the area under it up to the zero.
        let s = o0 / (o0 - o1);
        Some((o0 > 0.0, t0 + 0.5 * o0 * s * h))
    } else {
        None
    }
}

/// RK4 of both wings with their stages interleaved (two independent dependency chains keep the
/// core busy), input held over the step. Same arithmetic as `rk4_wing` per wing.
#[inline(always)]
fn rk4_pair(
    k: &Consts,
    l: &WingState,
    r: &WingState,
    d1: f64,
    d2: f64,
    d3: f64,
    h: f64,
) -> Option<[(f64, f64); 2]> {
    let (ml, hl, mr, hr) = (
        l.mid_rad(),
        1.0 / l.half_rad(),
        r.mid_rad(),
        1.0 / r.half_rad(),
    );
    let (tl0, ol0, tr0, or0) = (l.theta_rad, l.omega_rad_s, r.theta_rad, r.omega_rad_s);
    let al1 = accel(k, tl0, ol0, d1, d2, ml, hl);
    let ar1 = accel(k, tr0, or0, d1, d3, mr, hr);
    let (al1, ar1) = (al1?, ar1?);
    let (tl1, ol1, tr1, or1) = (
        tl0 + 0.5 * h * ol0,
        ol0 + 0.5 * h * al1,
        tr0 + 0.5 * h * or0,
        or0 + 0.5 * h * ar1,
    );
    let al2 = accel(k, tl1, ol1, d1, d2, ml, hl);
    let ar2 = accel(k, tr1, or1, d1, d3, mr, hr);
    let (al2, ar2) = (al2?, ar2?);
    let (tl2, ol2, tr2, or2) = (
        tl0 + 0.5 * h * ol1,
        ol0 + 0.5 * h * al2,
        tr0 + 0.5 * h * or1,
        or0 + 0.5 * h * ar2,
    );
    let al3 = accel(k, tl2, ol2, d1, d2, ml, hl);
    let ar3 = accel(k, tr2, or2, d1, d3, mr, hr);
    let (al3, ar3) = (al3?, ar3?);
    let (tl3, ol3, tr3, or3) = (tl0 + h * ol2, ol0 + h * al3, tr0 + h * or2, or0 + h * ar3);
    let al4 = accel(k, tl3, ol3, d1, d2, ml, hl);
    let ar4 = accel(k, tr3, or3, d1, d3, mr, hr);
    let (al4, ar4) = (al4?, ar4?);
    let left = (
        tl0 + h / 6.0 * (ol0 + 2.0 * ol1 + 2.0 * ol2 + ol3),
        ol0 + h / 6.0 * (al1 + 2.0 * al2 + 2.0 * al3 + al4),
    );
    let right = (
        tr0 + h / 6.0 * (or0 + 2.0 * or1 + 2.0 * or2 + or3),
        or0 + h / 6.0 * (ar1 + 2.0 * ar2 + 2.0 * ar3 + ar4),
    );
    let ok = |(t, o): (f64, f64)| t.is_finite() && o.is_finite();
    (ok(left) && ok(right)).then_some([left, right])
}

/// RK4 of both wings of the coupled transmission, the drive command at the step's start, middle
/// and end: the same stages as `rk4_pair`, with `accel_pair`.
#[inline(always)]
pub(crate) fn rk4_coupled(
    k: &Consts,
    l: &WingState,
    r: &WingState,
    d1: [f64; 3],
    d2: f64,
    d3: f64,
    h: f64,
) -> Option<[(f64, f64); 2]> {
    let (ml, hl, mr, hr) = (
        l.mid_rad(),
        1.0 / l.half_rad(),
        r.mid_rad(),
        1.0 / r.half_rad(),
    );
    let (tl0, ol0, tr0, or0) = (l.theta_rad, l.omega_rad_s, r.theta_rad, r.omega_rad_s);
    let [al1, ar1, _] = accel_pair(k, (tl0, ol0, ml, hl), (tr0, or0, mr, hr), d1[0], d2, d3)?;
    let (tl1, ol1, tr1, or1) = (
        tl0 + 0.5 * h * ol0,
        ol0 + 0.5 * h * al1,
        tr0 + 0.5 * h * or0,
        or0 + 0.5 * h * ar1,
    );
    let [al2, ar2, _] = accel_pair(k, (tl1, ol1, ml, hl), (tr1, or1, mr, hr), d1[1], d2, d3)?;
    let (tl2, ol2, tr2, or2) = (
        tl0 + 0.5 * h * ol1,
        ol0 + 0.5 * h * al2,
        tr0 + 0.5 * h * or1,
        or0 + 0.5 * h * ar2,
    );
    let [al3, ar3, _] = accel_pair(k, (tl2, ol2, ml, hl), (tr2, or2, mr, hr), d1[1], d2, d3)?;
    let (tl3, ol3, tr3, or3) = (tl0 + h * ol2, ol0 + h * al3, tr0 + h * or2, or0 + h * ar3);
    let [al4, ar4, _] = accel_pair(k, (tl3, ol3, ml, hl), (tr3, or3, mr, hr), d1[2], d2, d3)?;
    let left = (
        tl0 + h / 6.0 * (ol0 + 2.0 * ol1 + 2.0 * ol2 + ol3),
        ol0 + h / 6.0 * (al1 + 2.0 * al2 + 2.0 * al3 + al4),
    );
    let right = (
        tr0 + h / 6.0 * (or0 + 2.0 * or1 + 2.0 * or2 + or3),
        or0 + h / 6.0 * (ar1 + 2.0 * ar2 + 2.0 * ar3 + ar4),
    );
    let ok = |(t, o): (f64, f64)| t.is_finite() && o.is_finite();
    (ok(left) && ok(right)).then_some([left, right])
}

/// Largest omega * h of the coupled transmission's differential mode in one RK4 sub-step.
const DIFFERENTIAL_OMEGA_H: f64 = 0.5;

/// RK4 sub-steps a coupled step of `h` takes: the differential mode, sqrt(rho) times faster than
/// the common mode (omega_d^2 = rho sigma k g'^2 / J_yy, g' of the stiffer wing now), stays
/// within `DIFFERENTIAL_OMEGA_H` per sub-step. 1 for rho <= 1 (the common mode is the caller's).
#[inline(always)]
fn sub_steps(k: &Consts, l: &WingState, r: &WingState, d2: f64, d3: f64, h: f64) -> u32 {
    if k.rho <= 1.0 {
        return 1;
    }
    let g = |w: &WingState, d: f64| {
        let (s, c) = sin_cos_stroke(w.theta_rad);
        kinematics::inverse_raw(&k.linkage, s, c, d).map_or(0.0, |(_, g)| g.abs())
    };
    let g = g(l, d2).max(g(r, d3));
    let omega = (k.rho * k.k / k.j_yy).sqrt() * g;
    ((omega * h / DIFFERENTIAL_OMEGA_H).ceil()).clamp(1.0, 64.0) as u32
}

/// Advances both wings of the coupled transmission by `h` (in sub-steps, `sub_steps`), the power
/// command `d1(f)` at the fraction f in [0, 1] of the step; on failure both are left unchanged.
/// Returns the last stroke extreme each wing passed, if any.
#[inline(always)]
pub(crate) fn advance_pair(
    k: &Consts,
    l: &mut WingState,
    r: &mut WingState,
    d1: impl Fn(f64) -> f64,
    d2: f64,
    d3: f64,
    h: f64,
) -> Result<[Option<(bool, f64)>; 2], ModelError> {
    let m = sub_steps(k, l, r, d2, d3, h);
    let (mut nl, mut nr) = (*l, *r);
    let mut revs = [None, None];
    let hs = h / m as f64;
    for j in 0..m {
        let f = |x: f64| d1((j as f64 + x) / m as f64);
        let Some([a, b]) = rk4_coupled(k, &nl, &nr, [f(0.0), f(0.5), f(1.0)], d2, d3, hs) else {
            return Err(coupled_error(k, &nl, &nr, d2, d3));
        };
        for (rev, (w, n)) in revs.iter_mut().zip([(&mut nl, a), (&mut nr, b)]) {
            if let Some(x) = reversal(w.theta_rad, w.omega_rad_s, n.1, hs) {
                *rev = Some(x);
            }
            commit(w, n, hs);
        }
    }
    *l = nl;
    *r = nr;
    Ok(revs)
}

/// Which part of the coupled transmission failed: a wing past its singularity (with the central
/// link where it stands, or laterally centred), or the central link's lateral equilibrium.
fn coupled_error(k: &Consts, l: &WingState, r: &WingState, d2: f64, d3: f64) -> ModelError {
    let mut slopes = [0.0; 2];
    for (i, (w, d, side)) in [(l, d2, Side::Left), (r, d3, Side::Right)]
        .into_iter()
        .enumerate()
    {
        match kinematics::inverse_with_slope(&k.linkage, w.theta_rad, d) {
            Err(source) => return ModelError::Linkage { side, source },
            Ok((_, g)) => slopes[i] = g,
        }
    }
    if k.compliance > 0.0 {
        return ModelError::CentralLink {
            compliance_m_per_n: k.compliance,
        };
    }
    // A stage of the step left the singularity-free region: name the wing nearer its toggle.
    let (w, d, side) = if slopes[0] <= slopes[1] {
        (l, d2, Side::Left)
    } else {
        (r, d3, Side::Right)
    };
    linkage_error(k, w.theta_rad, d, side)
}

/// Stores a step's result and the stroke extreme it passed, if any.
#[inline(always)]
fn commit(w: &mut WingState, (theta, omega): (f64, f64), h: f64) {
    if let Some((is_max, ext)) = reversal(w.theta_rad, w.omega_rad_s, omega, h) {
        if is_max {
            w.last_max_rad = ext;
        } else {
            w.last_min_rad = ext;
        }
    }
    w.theta_rad = theta;
    w.omega_rad_s = omega;
}

/// Advances one wing; on failure the wing is left unchanged.
#[inline(always)]
pub(crate) fn advance_wing(
    k: &Consts,
    w: &mut WingState,
    d1: [f64; 3],
    d2: f64,
    h: f64,
    side: Side,
) -> Result<Option<(bool, f64)>, ModelError> {
    let Some((theta, omega)) = rk4_wing(k, w, d1, d2, h) else {
        return Err(linkage_error(k, w.theta_rad, d2, side));
    };
    let rev = reversal(w.theta_rad, w.omega_rad_s, omega, h);
    commit(w, (theta, omega), h);
    Ok(rev)
}

fn linkage_error(k: &Consts, theta: f64, d2: f64, side: Side) -> ModelError {
    // The step's stages left the singularity-free region: name where.
    let source = match kinematics::inverse_with_slope(&k.linkage, theta, d2) {
        Err(e) => e,
        Ok((_, g)) => KinematicsError::PastToggle {
            theta_rad: theta,
            delta2_m: d2,
            d_delta1_d_theta_m_per_rad: g.min(0.0),
        },
    };
    ModelError::Linkage { side, source }
}

/// Advances both wings by dt_s with the input held over the step (RK4). On error the state is
/// unchanged. No allocation.
pub fn step(
    p: &FlyParams,
    s: &mut FlyState,
    input: &ActuatorInput,
    dt_s: f64,
) -> Result<(), ModelError> {
    input.check()?;
    if !(dt_s > 0.0 && dt_s <= 1.0e-3) {
        return Err(ModelError::InvalidStep { dt_s });
    }
    let k = Consts::new(p);
    let d1 = [input.delta1_m; 3];
    let d3 = right_pivot_m(p, input.delta3_m);
    let mut next = *s;
    if !p.coupling.wings_independent() {
        advance_pair(
            &k,
            &mut next.left,
            &mut next.right,
            |_| input.delta1_m,
            input.delta2_m,
            d3,
            dt_s,
        )?;
        *s = next;
        return Ok(());
    }
    match rk4_pair(
        &k,
        &s.left,
        &s.right,
        input.delta1_m,
        input.delta2_m,
        d3,
        dt_s,
    ) {
        Some([l, r]) => {
            commit(&mut next.left, l, dt_s);
            commit(&mut next.right, r, dt_s);
        }
        None => {
            // Find which wing failed, for the error.
            advance_wing(&k, &mut next.left, d1, input.delta2_m, dt_s, Side::Left)?;
            advance_wing(&k, &mut next.right, d1, d3, dt_s, Side::Right)?;
        }
    }
    *s = next;
    Ok(())
}

/// The right pivot's displacement: delta3, or 0 when it is grounded (`right_pivot_grounded`).
#[inline(always)]
pub(crate) fn right_pivot_m(p: &FlyParams, delta3_m: f64) -> f64 {
    if p.coupling.right_pivot_moves() {
        delta3_m
    } else {
        0.0
    }
}

/// The central link's lateral displacement toward the left wing [m] in this state (0 for a
/// laterally rigid central link): y = C (-f_L n_L + f_R n_R) (docs/model.md, "One power
/// actuator, two wings").
pub fn central_link_lateral_m(
    p: &FlyParams,
    s: &FlyState,
    input: &ActuatorInput,
) -> Result<f64, ModelError> {
    input.check()?;
    let k = Consts::new(p);
    let d3 = right_pivot_m(p, input.delta3_m);
    let at = |w: &WingState| (w.theta_rad, w.omega_rad_s, w.mid_rad(), 1.0 / w.half_rad());
    accel_pair(
        &k,
        at(&s.left),
        at(&s.right),
        input.delta1_m,
        input.delta2_m,
        d3,
    )
    .map(|[_, _, y]| y)
    .ok_or_else(|| coupled_error(&k, &s.left, &s.right, input.delta2_m, d3))
}

/// A force and torque about the body's centre of mass, body frame (REP-103: x head, y left,
/// z dorsal) [N, N m].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Wrench {
    /// Force [N].
    pub force_n: [f64; 3],
    /// Torque [N m]: z = yaw, y = pitch (the paper's names).
    pub torque_nm: [f64; 3],
}

/// One wing's instantaneous kinematics and quasi-steady aerodynamics (eqs. 11-16).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WingOutput {
    /// Stroke angle theta_w [rad], positive toward dorsal (+z).
    pub stroke_rad: f64,
    /// Stroke rate [rad/s].
    pub stroke_rate_rad_s: f64,
    /// Passive rotation joint angle sign(theta_dot) * psi, psi = pi/2 - alpha [rad].
    pub rotation_rad: f64,
    /// Angle of attack alpha of eq. (11) [rad].
    pub angle_of_attack_rad: f64,
    /// Lift (along +x) [N].
    pub lift_n: f64,
    /// Drag magnitude (against the stroke velocity) [N].
    pub drag_n: f64,
    /// Total aerodynamic force on the wing, body frame [N].
    pub force_n: [f64; 3],
    /// Centre of pressure, body frame, from the centre of mass [m].
    pub center_of_pressure_m: [f64; 3],
}

/// Both wings and the body wrench they produce.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FlyOutput {
    /// Left wing.
    pub left: WingOutput,
    /// Right wing.
    pub right: WingOutput,
    /// Sum of both wings' forces and their torques about the centre of mass.
    pub body_wrench: Wrench,
}

/// a x b.
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// One wing's output from its state.
pub(crate) fn wing_output(p: &FlyParams, w: &WingState, side: Side) -> WingOutput {
    let (theta, omega) = (w.theta_rad, w.omega_rad_s);
    let (psi, sp, cp, _) = rotation(theta, w.mid_rad(), 1.0 / w.half_rad());
    let q = p.aero.c_kg_m * omega * omega;
    let c2a = cp * cp - sp * sp;
    let f_n = q * p.aero.a * cp; // eqs. (12), (14)
    let f_t = q * p.aero.b * c2a * c2a; // eqs. (13), (15)
                                        // Eq. (16): drag = F_N sin(alpha) + F_T cos(alpha), lift = F_N cos(alpha) - F_T sin(alpha).
    let drag = f_n * cp + f_t * sp;
    let lift = f_n * sp - f_t * cp;
    let y_sign = match side {
        Side::Left => 1.0,
        Side::Right => -1.0,
    };
    let (st, ct) = theta.sin_cos();
    let span = [0.0, y_sign * ct, st];
    let motion = [0.0, -y_sign * st, ct]; // direction of the centre of pressure for theta_dot > 0
    let dir = if omega >= 0.0 { 1.0 } else { -1.0 };
    let b = &p.body;
    let cop = [
        b.wing_base_x_m,
        y_sign * b.wing_base_y_m + p.wing.r_cp_m * span[1],
        b.wing_base_z_m + p.wing.r_cp_m * span[2],
    ];
    let force = [lift, -dir * drag * motion[1], -dir * drag * motion[2]];
    WingOutput {
        stroke_rad: theta,
        stroke_rate_rad_s: omega,
        rotation_rad: dir * psi,
        angle_of_attack_rad: FRAC_PI_2 - psi,
        lift_n: lift,
        drag_n: drag,
        force_n: force,
        center_of_pressure_m: cop,
    }
}

/// Instantaneous output of both wings and the body wrench. `input` is accepted for symmetry with
/// `step` (the forces depend on the state only).
pub fn output(p: &FlyParams, s: &FlyState, _input: &ActuatorInput) -> FlyOutput {
    let left = wing_output(p, &s.left, Side::Left);
    let right = wing_output(p, &s.right, Side::Right);
    let mut wrench = Wrench::default();
    for w in [&left, &right] {
        let t = cross(w.center_of_pressure_m, w.force_n);
        for (i, (f, tq)) in w.force_n.iter().zip(t).enumerate() {
            wrench.force_n[i] += f;
            wrench.torque_nm[i] += tq;
        }
    }
    FlyOutput {
        left,
        right,
        body_wrench: wrench,
    }
}

#[cfg(test)]
mod tests {
    /// The coupled transmission with no cross-stiffness (rho = 1) and a laterally rigid central
    /// link (C = 0) is the per-wing model `step` integrates: the same numbers, bit for bit, for
    /// any actuator share, force factor and flexure losses.
    #[test]
    fn coupled_transmission_in_its_independent_limit_is_the_per_wing_model_bit_for_bit() {
        use super::*;
        let mut shares = FlyParams::paper();
        shares.coupling.power_wing_share = 0.5;
        shares.losses.power_force_factor = 0.8;
        shares.losses.flexure_stiffness_n_m_per_rad = 2e-6;
        shares.losses.flexure_damping_n_m_s_per_rad = 1e-9;
        for p in [FlyParams::paper(), shares] {
            assert!(p.coupling.wings_independent());
            let k = Consts::new(&p);
            let mut independent = FlyState::rest(&p);
            let mut coupled = independent;
            for i in 0..3000 {
                let t = i as f64 * p.step_s;
                let input = ActuatorInput {
                    delta1_m: 3e-4 * (500.0 * t).sin(),
                    delta2_m: -8e-5,
                    delta3_m: 6e-5,
                };
                step(&p, &mut independent, &input, p.step_s).expect("independent");
                let FlyState { left, right } = &mut coupled;
                advance_pair(
                    &k,
                    left,
                    right,
                    |_| input.delta1_m,
                    input.delta2_m,
                    input.delta3_m,
                    p.step_s,
                )
                .expect("coupled");
                assert_eq!(independent, coupled, "step {i}");
            }
        }
    }

    #[test]
    fn interleaved_pair_step_equals_the_single_wing_step() {
        use super::*;
        let p = FlyParams::paper();
        let k = Consts::new(&p);
        let mut pair = FlyState::rest(&p);
        let mut single = pair;
        for i in 0..3000 {
            let t = i as f64 * p.step_s;
            let input = ActuatorInput {
                delta1_m: 3e-4 * (500.0 * t).sin(),
                delta2_m: -8e-5,
                delta3_m: 6e-5,
            };
            step(&p, &mut pair, &input, p.step_s).expect("pair");
            let d1 = [input.delta1_m; 3];
            advance_wing(
                &k,
                &mut single.left,
                d1,
                input.delta2_m,
                p.step_s,
                Side::Left,
            )
            .expect("left");
            advance_wing(
                &k,
                &mut single.right,
                d1,
                input.delta3_m,
                p.step_s,
                Side::Right,
            )
            .expect("right");
        }
        assert_eq!(pair, single);
    }

    #[test]
    fn stroke_sin_cos_matches_libm() {
        for i in -2000..=2000 {
            let x = 3.0 * i as f64 / 2000.0;
            let (s, c) = super::sin_cos_stroke(x);
            assert!(
                (s - x.sin()).abs() < 1e-11 && (c - x.cos()).abs() < 1e-11,
                "{x}"
            );
        }
    }

    #[test]
    fn quarter_sin_cos_matches_libm() {
        for i in 0..=1000 {
            let x = std::f64::consts::FRAC_PI_4 * i as f64 / 1000.0;
            let (s, c) = super::sin_cos_quarter(x);
            assert!(
                (s - x.sin()).abs() < 1e-11 && (c - x.cos()).abs() < 1e-11,
                "{x}"
            );
        }
    }
}
