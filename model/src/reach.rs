//! The reach of the transmission: which power commands eq. (1) follows without passing a
//! singularity, for given control displacements, with a stated margin.
//!
//! At fixed delta2 eq. (1) is assembled and increasing in delta1 on one interval around the rest
//! position. Its ends (docs/model.md, "Reach"):
//! - the **toggle point**: the coupler L1 and the wing lever r in line, eq. (1)'s arccos argument
//!   at +-1 (|A| = L1 + r or |L1 - r|); T = d theta/d delta1 is infinite there and the wing
//!   passes it only by turning the linkage inside out (`PastToggle` in the dynamics);
//! - the **dead point**: the coupler perpendicular to the power actuator's motion (the inverse's
//!   sqrt(L1^2 - h^2) = 0); T = 0 there (`Unreachable` in the dynamics).
//!
//! Both are closed forms in delta1 (no search). The drive, the controller and the experiment
//! plan check all use [`stand_reach`], the one source of this fact.

use serde::{Deserialize, Serialize};

use crate::kinematics::{self, KinematicsError};
use crate::params::Linkage;

/// Fixed part of the margin kept from either end of the reach, in power displacement delta1 [m].
///
/// The margin is in delta1 because the stand commands delta1 and near the toggle point
/// T = d theta/d delta1 grows without bound (a margin in stroke angle would be almost none in
/// delta1). It must cover the wing's dynamic overshoot of its command's kinematic angle
/// (resonance, ramps of offset and amplitude), which grows with the amplitude: the margin is
/// `REACH_MARGIN_M + REACH_MARGIN_PER_AMPLITUDE * amplitude`. Measured with
/// `cargo run --release -p fly_model --example reach_sweep` (both presets, 1-200 Hz, delta2 over
/// +-110 um, offset then amplitude ramped from rest and amplitude then offset): the dynamics
/// failed with margins up to 23, 31, 39, 45, 50, 53, 51 um at amplitudes 25, 50, 100, 150, 200,
/// 250, 300 um (`paper`; `fig9` at most 14 um); this margin is 42, 44, 47, 51, 54, 58, 61 um there.
/// The paper's own drive (+-300 um at delta2 = +-100 um) keeps 6 um inside it.
pub const REACH_MARGIN_M: f64 = 40e-6;

/// Part of the margin proportional to the power amplitude (see [`REACH_MARGIN_M`]) [-].
pub const REACH_MARGIN_PER_AMPLITUDE: f64 = 0.07;

/// The power commands reachable at given control displacements (both wings, margin applied):
/// `power_min_m <= offset - amplitude_factor * amplitude` and
/// `offset + amplitude_factor * amplitude <= power_max_m`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reach {
    /// Lowest delta1 both wings follow, less the fixed margin [m].
    pub power_min_m: f64,
    /// Highest delta1 both wings follow, less the fixed margin [m].
    pub power_max_m: f64,
    /// 1 + the margin per amplitude [-].
    pub amplitude_factor: f64,
}

impl Reach {
    /// Whether delta1 = offset +- amplitude stays inside the reach with its margin.
    pub fn contains(&self, amplitude_m: f64, offset_m: f64) -> bool {
        let a = self.amplitude_factor * amplitude_m;
        amplitude_m >= 0.0 && offset_m - a >= self.power_min_m && offset_m + a <= self.power_max_m
    }

    /// Largest amplitude reachable at `offset_m` (0 if the offset itself is outside) [m].
    pub fn max_amplitude_m(&self, offset_m: f64) -> f64 {
        ((self.power_max_m - offset_m).min(offset_m - self.power_min_m) / self.amplitude_factor)
            .max(0.0)
    }

    /// Offsets reachable at `amplitude_m`, `[lo, hi]`; `None` if the amplitude alone is too
    /// large.
    pub fn offset_range_m(&self, amplitude_m: f64) -> Option<(f64, f64)> {
        let a = self.amplitude_factor * amplitude_m;
        let (lo, hi) = (self.power_min_m + a, self.power_max_m - a);
        (lo <= hi).then_some((lo, hi))
    }

    /// Clamps (amplitude, offset) into the reach: the offset is kept if it can be, the amplitude
    /// yields; an offset outside the reach goes to its nearest end with amplitude 0.
    pub fn clamp(&self, amplitude_m: f64, offset_m: f64) -> (f64, f64) {
        let offset = offset_m.clamp(self.power_min_m, self.power_max_m);
        (amplitude_m.clamp(0.0, self.max_amplitude_m(offset)), offset)
    }

    /// The reach of the two wings together (the power channel is shared).
    fn intersect(self, o: Reach) -> Reach {
        Reach {
            power_min_m: self.power_min_m.max(o.power_min_m),
            power_max_m: self.power_max_m.min(o.power_max_m),
            amplitude_factor: self.amplitude_factor.max(o.amplitude_factor),
        }
    }
}

/// The stand's reach: [`reach`] with the stated margin ([`REACH_MARGIN_M`],
/// [`REACH_MARGIN_PER_AMPLITUDE`]).
pub fn stand_reach(l: &Linkage, delta2_m: f64, delta3_m: f64) -> Result<Reach, KinematicsError> {
    reach(
        l,
        delta2_m,
        delta3_m,
        REACH_MARGIN_M,
        REACH_MARGIN_PER_AMPLITUDE,
    )
}

/// The reach of eq. (1) for the left (delta2) and right (delta3) wing together: a command
/// delta1 = offset +- amplitude is reachable when each extreme stays
/// `margin_m + margin_per_amplitude * amplitude` short of the toggle or dead point. Errors if the
/// linkage is not assembled at rest (delta1 = 0) or the margin leaves nothing.
pub fn reach(
    l: &Linkage,
    delta2_m: f64,
    delta3_m: f64,
    margin_m: f64,
    margin_per_amplitude: f64,
) -> Result<Reach, KinematicsError> {
    for (name, value) in [
        ("margin_m", margin_m),
        ("margin_per_amplitude", margin_per_amplitude),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(KinematicsError::NonFinite { name, value });
        }
    }
    let r = wing_reach(l, delta2_m)?.intersect(wing_reach(l, delta3_m)?);
    let with_margin = Reach {
        power_min_m: r.power_min_m + margin_m,
        power_max_m: r.power_max_m - margin_m,
        amplitude_factor: 1.0 + margin_per_amplitude,
    };
    if with_margin.power_min_m > 0.0 || with_margin.power_max_m < 0.0 {
        // Rest itself is within the margin of a singularity.
        return Err(KinematicsError::Singular {
            delta1_m: 0.0,
            delta2_m: if wing_reach(l, delta2_m)?.contains(margin_m, 0.0) {
                delta3_m
            } else {
                delta2_m
            },
            ratio_rad_per_m: f64::NAN,
        });
    }
    Ok(with_margin)
}

/// One wing's reach without margin: the singular delta1 nearest below and above rest.
fn wing_reach(l: &Linkage, delta2_m: f64) -> Result<Reach, KinematicsError> {
    // Rest must be assembled and regular (this also checks the linkage and delta2).
    kinematics::transmission_ratio(l, 0.0, delta2_m)?;
    let l24 = l.l2_m - l.l4_m;
    let c0 = l.l1_m + l24; // delta1 = c0 - A_y
    let ax = l.l3_m + delta2_m;
    let r = l.l3_m.hypot(l24);
    let mut lo = f64::NEG_INFINITY;
    let mut hi = f64::INFINITY;
    let mut take = |d1: f64| {
        if d1 < 0.0 {
            lo = lo.max(d1);
        } else if d1 > 0.0 {
            hi = hi.min(d1);
        }
    };
    // Toggle points: |A| = L1 + r or |L1 - r|, A_y = +-sqrt(|A|^2 - ax^2).
    for reach in [l.l1_m + r, (l.l1_m - r).abs()] {
        let ay2 = reach * reach - ax * ax;
        if ay2 >= 0.0 {
            take(c0 - ay2.sqrt());
            take(c0 + ay2.sqrt());
        }
    }
    // Dead points: the coupler level with A (h = +-L1), P on the lever circle; only those on the
    // assembly branch of eq. (1) count.
    for h in [l.l1_m, -l.l1_m] {
        let px = ax - h;
        if px.abs() > r {
            continue;
        }
        let py_abs = (r * r - px * px).sqrt();
        for py in [py_abs, -py_abs] {
            let d1 = c0 - py;
            if on_branch(l, d1, delta2_m, px, py) {
                take(d1);
            }
        }
    }
    Ok(Reach {
        power_min_m: lo,
        power_max_m: hi,
        amplitude_factor: 1.0,
    })
}

/// Whether eq. (1) at (delta1, delta2) puts the wing lever point at (px, py).
fn on_branch(l: &Linkage, delta1_m: f64, delta2_m: f64, px: f64, py: f64) -> bool {
    let Ok(theta) = kinematics::stroke_angle(l, delta1_m, delta2_m) else {
        return false;
    };
    let (s, c) = theta.sin_cos();
    let l24 = l.l2_m - l.l4_m;
    let (qx, qy) = (l.l3_m * c + l24 * s, -l.l3_m * s + l24 * c);
    (qx - px).hypot(qy - py) < 1e-6 * l.l1_m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FlyParams;

    fn paper() -> Linkage {
        FlyParams::paper().linkage
    }

    /// The singular delta1 nearest below/above 0 by brute force: the first delta1 (0.1 um steps)
    /// where eq. (1) fails or its exact inverse (the dynamics' coordinates) does not lead back
    /// with d delta1/d theta > 0.
    fn scan(l: &Linkage, d2: f64) -> (f64, f64) {
        let ok = |d1: f64| {
            kinematics::stroke_angle(l, d1, d2)
                .and_then(|t| kinematics::inverse_with_slope(l, t, d2))
                .is_ok_and(|(back, _)| (back - d1).abs() < 1e-9)
        };
        let step = 0.1e-6;
        let mut lo = 0.0;
        while ok(lo - step) && lo > -2e-3 {
            lo -= step;
        }
        let mut hi = 0.0;
        while ok(hi + step) && hi < 2e-3 {
            hi += step;
        }
        (lo, hi)
    }

    #[test]
    fn reach_ends_are_eq1_singularities_found_by_brute_force() {
        for l in [
            paper(),
            Linkage {
                l1_m: 300e-6,
                ..paper()
            },
            Linkage {
                l1_m: 500e-6,
                l4_m: 350e-6,
                ..paper()
            },
        ] {
            for d2_um in [-110.0, -100.0, -50.0, 0.0, 37.0, 100.0, 110.0] {
                let d2 = d2_um * 1e-6;
                let w = wing_reach(&l, d2).unwrap();
                let (lo, hi) = scan(&l, d2);
                assert!(
                    (w.power_min_m - lo).abs() < 0.2e-6,
                    "{l:?} d2 {d2_um} um: closed form {} vs scan {lo}",
                    w.power_min_m
                );
                if hi < 2e-3 {
                    assert!(
                        (w.power_max_m - hi).abs() < 0.2e-6,
                        "{l:?} d2 {d2_um} um: closed form {} vs scan {hi}",
                        w.power_max_m
                    );
                }
            }
        }
    }

    #[test]
    fn paper_linkage_toggles_near_minus_367_um_at_delta2_plus_100_um() {
        let r = reach(&paper(), 100e-6, 100e-6, 0.0, 0.0).unwrap();
        assert!((r.power_min_m + 367.11e-6).abs() < 0.01e-6, "{r:?}");
        // The other end lies beyond Table I's 415 um.
        assert!(r.power_max_m > 415e-6, "{r:?}");
        // The margin comes off both ends; the two wings share the power channel.
        let m = stand_reach(&paper(), 100e-6, -100e-6).unwrap();
        assert!((m.power_min_m - (r.power_min_m + REACH_MARGIN_M)).abs() < 1e-12);
        let minus = reach(&paper(), -100e-6, -100e-6, 0.0, 0.0).unwrap();
        assert!((m.power_max_m - (minus.power_max_m - REACH_MARGIN_M)).abs() < 1e-12);
    }

    #[test]
    fn the_issue_commands_are_outside_and_the_clamp_lands_inside() {
        let r = stand_reach(&paper(), 100e-6, 100e-6).unwrap();
        // Pitch at -4 uN m: 300 um amplitude at a -65 um offset reaches -365 um.
        assert!(!r.contains(300e-6, -65e-6));
        assert!(!r.contains(0.0, -400e-6));
        assert!(r.contains(300e-6, 0.0));
        for (a, o) in [
            (300e-6, -65e-6),
            (0.0, -400e-6),
            (415e-6, 0.0),
            (10e-6, 1e-3),
        ] {
            let (ca, co) = r.clamp(a, o);
            assert!(r.contains(ca, co), "clamp({a}, {o}) = ({ca}, {co})");
        }
        assert_eq!(r.clamp(300e-6, -65e-6).1, -65e-6, "the offset is kept");
        let (lo, hi) = r.offset_range_m(300e-6).unwrap();
        assert!(r.contains(300e-6, lo) && r.contains(300e-6, hi));
        assert!(r.offset_range_m(1e-3).is_none());
    }

    #[test]
    fn the_papers_drive_and_the_default_plans_offsets_are_reachable() {
        for d in [-100e-6, 0.0, 100e-6] {
            let r = stand_reach(&paper(), d, -d).unwrap();
            assert!(r.contains(300e-6, 0.0), "+-300 um at delta2 {d}: {r:?}");
        }
        let r = stand_reach(&paper(), 0.0, 0.0).unwrap();
        assert!(
            r.contains(300e-6, -50e-6) && r.contains(300e-6, 50e-6),
            "{r:?}"
        );
        // The margin grows with the amplitude: the lowest delta1 at 300 um keeps 40 + 21 um.
        let raw = reach(&paper(), 0.0, 0.0, 0.0, 0.0).unwrap();
        let lowest = r.offset_range_m(300e-6).unwrap().0 - 300e-6;
        assert!((lowest - raw.power_min_m - 61e-6).abs() < 1e-12, "{lowest}");
    }

    #[test]
    fn bad_inputs_are_errors_not_nan() {
        assert!(stand_reach(&paper(), f64::NAN, 0.0).is_err());
        assert!(reach(&paper(), 0.0, 0.0, -1e-6, 0.0).is_err());
        assert!(reach(&paper(), 0.0, 0.0, 0.0, f64::NAN).is_err());
        assert!(reach(&paper(), 0.0, 0.0, 1.0, 0.0).is_err());
    }
}
