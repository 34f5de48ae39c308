//! Physics tests of `fly_model`: each pins a number or behaviour of the paper (Sections II-III)
//! or of the integration, and fails if the physics broke.

use fly_model::kinematics::{self, KinematicsError};
use fly_model::reproduce::{
    linspace, one_wing, predictions, resonance_hz, targets, FrequencySweep,
};
use fly_model::steady::left_wing_quadratic_fit;
use fly_model::{
    output, steady_state, step, ActuatorInput, DriveSetpoint, FlyParams, FlyState, ModelError,
    SteadyOptions,
};

const UM: f64 = 1e-6;

fn deg(x: f64) -> f64 {
    x.to_degrees()
}

#[test]
fn kinematic_total_stroke_matches_tables_three_and_four() {
    let l = FlyParams::paper().linkage;
    let plus = kinematics::stroke_stats(&l, 300.0 * UM, 100.0 * UM).expect("plus");
    let minus = kinematics::stroke_stats(&l, 300.0 * UM, -100.0 * UM).expect("minus");
    assert!(
        (deg(plus.total_rad) - 101.0).abs() <= 1.0,
        "{}",
        deg(plus.total_rad)
    );
    assert!(
        (deg(minus.total_rad) - 134.0).abs() <= 1.0,
        "{}",
        deg(minus.total_rad)
    );
    assert!(kinematics::stroke_angle(&l, 0.0, 0.0).expect("rest").abs() < 1e-12);
}

#[test]
fn printed_arctan_would_put_the_stroke_in_the_wrong_quadrant() {
    // Past delta1 = L1 + L2 - L4 = 250 um the printed arctan jumps by pi; atan2 keeps theta
    // continuous and increasing.
    let l = FlyParams::paper().linkage;
    let a = kinematics::stroke_angle(&l, 249.0 * UM, 0.0).expect("a");
    let b = kinematics::stroke_angle(&l, 251.0 * UM, 0.0).expect("b");
    assert!(b > a && b - a < 0.01, "{a} {b}");
    assert!(deg(kinematics::stroke_angle(&l, 300.0 * UM, 0.0).expect("max")) > 55.0);
}

#[test]
fn fig5_trends_of_max_min_mean_and_total_stroke() {
    let l = FlyParams::paper().linkage;
    let mut last = None;
    for i in 0..=20 {
        let d2 = (-100.0 + 10.0 * i as f64) * UM;
        let s = kinematics::stroke_stats(&l, 300.0 * UM, d2).expect("stats");
        if let Some(p) = last {
            let p: kinematics::StrokeStats = p;
            // Opening the pivot outward (delta2 > 0) lowers the maximum, the mean and the total.
            assert!(
                s.max_rad < p.max_rad && s.total_rad < p.total_rad && s.mean_rad < p.mean_rad,
                "at {d2}"
            );
        }
        last = Some(s);
    }
    // ~30 deg change of total stroke over +-100 um (Section II), minimum nearly constant.
    let plus = kinematics::stroke_stats(&l, 300.0 * UM, 100.0 * UM).expect("plus");
    let minus = kinematics::stroke_stats(&l, 300.0 * UM, -100.0 * UM).expect("minus");
    assert!((deg(minus.total_rad - plus.total_rad) - 33.0).abs() < 1.5);
    assert!(deg(minus.min_rad - plus.min_rad).abs() < 2.0);
}

#[test]
fn inverse_kinematics_round_trips() {
    let l = FlyParams::paper().linkage;
    for j in 0..=10 {
        let d2 = (-100.0 + 20.0 * j as f64) * UM;
        for i in 0..=30 {
            let d1 = (-300.0 + 20.0 * i as f64) * UM;
            let theta = kinematics::stroke_angle(&l, d1, d2).expect("forward");
            let back = kinematics::inverse(&l, theta, d2).expect("inverse");
            assert!((back - d1).abs() < 1e-12, "d1 {d1} d2 {d2}: {back}");
            // T from the analytic slope matches a central difference of eq. (1).
            let t = kinematics::transmission_ratio(&l, d1, d2).expect("T");
            let h = 1e-9;
            let fd = (kinematics::stroke_angle(&l, d1 + h, d2).expect("+")
                - kinematics::stroke_angle(&l, d1 - h, d2).expect("-"))
                / (2.0 * h);
            assert!((t - fd).abs() / t < 1e-5, "T {t} fd {fd}");
        }
    }
}

#[test]
fn singularities_and_bad_inputs_are_typed_errors_never_nan() {
    let l = FlyParams::paper().linkage;
    // Driving delta1 far negative at delta2 = +100 um stretches coupler and lever into line.
    assert!(matches!(
        kinematics::stroke_angle(&l, -450.0 * UM, 100.0 * UM),
        Err(KinematicsError::NoAssembly { .. })
    ));
    assert!(matches!(
        kinematics::transmission_ratio(&l, -450.0 * UM, 100.0 * UM),
        Err(KinematicsError::NoAssembly { .. })
    ));
    // Past the toggle in wing space.
    assert!(matches!(
        kinematics::inverse(&l, (-85f64).to_radians(), 100.0 * UM),
        Err(KinematicsError::PastToggle { .. })
    ));
    // A wing angle the coupler cannot reach.
    assert!(matches!(
        kinematics::inverse(&l, 3.0, 0.0),
        Err(KinematicsError::Unreachable { .. }) | Err(KinematicsError::PastToggle { .. })
    ));
    assert!(matches!(
        kinematics::stroke_angle(&l, f64::NAN, 0.0),
        Err(KinematicsError::NonFinite {
            name: "delta1_m",
            ..
        })
    ));
    let mut bad = l;
    bad.l1_m = 0.0;
    let e = kinematics::stroke_angle(&bad, 0.0, 0.0).unwrap_err();
    assert!(e.to_string().contains("l1_m"), "{e}");
    // The stroke statistics through the singularity fail instead of returning garbage.
    assert!(kinematics::stroke_stats(&l, 415.0 * UM, 110.0 * UM).is_err());
}

#[test]
fn quadratic_fit_of_eq9_is_close_to_the_exact_inverse() {
    let l = FlyParams::paper().linkage;
    for d2 in [-100.0 * UM, 0.0, 100.0 * UM] {
        let fit = kinematics::quadratic_fit(&l, 300.0 * UM, d2).expect("fit");
        // Good to a few degrees over the stroke: fine for speed, not for Table III's 1 deg.
        assert!(
            deg(fit.max_angle_error_rad) < 6.0,
            "{d2}: {}",
            deg(fit.max_angle_error_rad)
        );
        assert!(fit.rms_error_m < 20.0 * UM, "{d2}: {}", fit.rms_error_m);
    }
}

#[test]
fn one_hertz_dynamics_equal_the_kinematics_within_one_degree() {
    let p = FlyParams::paper();
    for d2 in [-100.0 * UM, 0.0, 100.0 * UM] {
        let kin = kinematics::stroke_stats(&p.linkage, 300.0 * UM, d2).expect("kin");
        let dynm = steady_state(
            &p,
            &DriveSetpoint::paper(1.0, d2, 0.0),
            &SteadyOptions::default(),
        )
        .expect("1 Hz");
        assert!(
            (deg(dynm.left.total_rad - kin.total_rad)).abs() < 1.0,
            "{d2}"
        );
        assert!((deg(dynm.left.mean_rad - kin.mean_rad)).abs() < 1.0, "{d2}");
        assert!(dynm.lift_n.abs() < 1e-6, "1 Hz lift {}", dynm.lift_n);
    }
}

#[test]
fn an_undriven_wing_decays() {
    let p = FlyParams::paper();
    let mut s = FlyState::rest(&p);
    s.left.theta_rad = 0.5;
    s.right.theta_rad = -0.3;
    let input = ActuatorInput::default();
    let amp = |s: &FlyState| s.left.theta_rad.abs().max(s.right.theta_rad.abs());
    let mut peak_late: f64 = 0.0;
    for i in 0..20_000 {
        step(&p, &mut s, &input, p.step_s).expect("step");
        if i > 18_000 {
            peak_late = peak_late.max(amp(&s));
        }
    }
    // 1 s of free motion: far below 1 % of the initial 0.5 rad.
    assert!(peak_late < 5e-3, "{peak_late}");
}

#[test]
fn rk4_default_step_is_within_a_tenth_of_a_degree_of_a_four_times_finer_step() {
    let p = FlyParams::paper();
    let run = |dt: f64| {
        let mut s = FlyState::rest(&p);
        let n = (0.25 / dt).round() as usize;
        let (mut hi, mut lo) = (f64::NEG_INFINITY, f64::INFINITY);
        for i in 0..n {
            let t = i as f64 * dt;
            let input = ActuatorInput {
                delta1_m: 300.0 * UM * (std::f64::consts::TAU * 80.0 * t).sin(),
                delta2_m: -100.0 * UM,
                delta3_m: 100.0 * UM,
            };
            step(&p, &mut s, &input, dt).expect("step");
            if t > 0.2 {
                hi = hi.max(s.left.theta_rad);
                lo = lo.min(s.left.theta_rad);
            }
        }
        deg(hi - lo)
    };
    let coarse = run(p.step_s);
    let fine = run(p.step_s / 4.0);
    assert!((coarse - fine).abs() < 0.1, "{coarse} vs {fine}");
    // steady_state's step count too.
    let o = SteadyOptions::default();
    let fine_o = SteadyOptions {
        steps_per_cycle: o.steps_per_cycle * 4,
        max_step_s: o.max_step_s / 4.0,
        ..o
    };
    for f in [40.0, 80.0, 150.0] {
        let sp = DriveSetpoint::paper(f, -100.0 * UM, 100.0 * UM);
        let a = steady_state(&p, &sp, &o).expect("default");
        let b = steady_state(&p, &sp, &fine_o).expect("fine");
        assert!(
            deg(a.left.total_rad - b.left.total_rad).abs() < 0.1,
            "{f} Hz"
        );
        assert!(
            deg(a.right.total_rad - b.right.total_rad).abs() < 0.1,
            "{f} Hz"
        );
    }
}

#[test]
fn steady_state_is_detected_not_assumed() {
    let p = FlyParams::paper();
    let sp = DriveSetpoint::paper(80.0, 0.0, 0.0);
    let a = steady_state(&p, &sp, &SteadyOptions::default()).expect("default");
    let tight = SteadyOptions {
        settle_tol_rad: 1e-8,
        ..SteadyOptions::default()
    };
    let b = steady_state(&p, &sp, &tight).expect("tight");
    assert!(b.cycles_to_settle > a.cycles_to_settle);
    assert!(deg(a.left.total_rad - b.left.total_rad).abs() < 0.02);
    assert!((a.lift_n - b.lift_n).abs() / b.lift_n < 1e-3);
    let never = SteadyOptions {
        max_cycles: 4,
        settle_tol_rad: 1e-12,
        ..SteadyOptions::default()
    };
    assert!(matches!(
        steady_state(&p, &sp, &never),
        Err(ModelError::NotSettled { .. })
    ));
}

#[test]
fn steps_are_deterministic_and_leave_the_state_alone_on_bad_input() {
    let p = FlyParams::paper();
    let input = ActuatorInput {
        delta1_m: 200.0 * UM,
        delta2_m: 50.0 * UM,
        delta3_m: -50.0 * UM,
    };
    let mut a = FlyState::rest(&p);
    let mut b = FlyState::rest(&p);
    for _ in 0..1000 {
        step(&p, &mut a, &input, p.step_s).expect("a");
        step(&p, &mut b, &input, p.step_s).expect("b");
    }
    assert_eq!(a, b);
    let before = a;
    let bad = ActuatorInput {
        delta2_m: f64::INFINITY,
        ..input
    };
    assert!(matches!(
        step(&p, &mut a, &bad, p.step_s),
        Err(ModelError::NonFiniteInput {
            name: "delta2_m",
            ..
        })
    ));
    assert!(matches!(
        step(&p, &mut a, &input, -1.0),
        Err(ModelError::InvalidStep { .. })
    ));
    assert_eq!(a, before);
}

#[test]
fn driving_a_wing_past_the_singularity_is_an_error_naming_the_wing() {
    let mut p = FlyParams::paper();
    p.power_damping_n_s_per_m = 0.0;
    p.aero.c_kg_m = 0.0;
    let mut s = FlyState::rest(&p);
    let mut err = None;
    for i in 0..200_000 {
        let t = i as f64 * p.step_s;
        let input = ActuatorInput {
            delta1_m: 300.0 * UM * (std::f64::consts::TAU * 80.0 * t).sin(),
            delta2_m: 0.0,
            delta3_m: 100.0 * UM,
        };
        if let Err(e) = step(&p, &mut s, &input, p.step_s) {
            err = Some(e);
            break;
        }
    }
    let e = err.expect("undamped resonance must reach the linkage singularity");
    assert!(matches!(e, ModelError::Linkage { .. }), "{e}");
}

#[test]
fn yaw_and_pitch_signs_follow_rep103() {
    let p = FlyParams::paper();
    let o = SteadyOptions::default();
    // Symmetric: no yaw.
    let sym = steady_state(&p, &DriveSetpoint::paper(80.0, 0.0, 0.0), &o).expect("sym");
    assert!(sym.torque_yaw_nm.abs() < 1e-12);
    // Left wing closed (delta2 > 0): less lift on +y, so the right wing's lift turns the body
    // about +z (tau_z = r_y x F_x with r_y < 0 for the right wing).
    let yaw = steady_state(&p, &DriveSetpoint::paper(80.0, 100.0 * UM, 0.0), &o).expect("yaw");
    assert!(yaw.left_lift_n < yaw.right_lift_n);
    assert!(yaw.torque_yaw_nm > 0.3e-6, "{}", yaw.torque_yaw_nm);
    // A positive power offset moves the mean stroke dorsal (+z); lift at +z pitches about +y.
    let up = DriveSetpoint {
        offset_m: 50.0 * UM,
        amplitude_m: 250.0 * UM,
        ..DriveSetpoint::paper(80.0, 0.0, 0.0)
    };
    let down = DriveSetpoint {
        offset_m: -50.0 * UM,
        ..up
    };
    let (u, d) = (
        steady_state(&p, &up, &o).expect("up"),
        steady_state(&p, &down, &o).expect("down"),
    );
    assert!(u.left.mean_rad > d.left.mean_rad);
    assert!(
        u.torque_pitch_nm > d.torque_pitch_nm,
        "{} {}",
        u.torque_pitch_nm,
        d.torque_pitch_nm
    );
}

#[test]
fn instantaneous_output_is_consistent() {
    let p = FlyParams::paper();
    let mut s = FlyState::rest(&p);
    s.left.omega_rad_s = 400.0;
    s.right.omega_rad_s = 400.0;
    let o = output(&p, &s, &ActuatorInput::default());
    // Mid-stroke: alpha = 45 deg (eq. 11), lift = drag = c w^2 a / 2 (b term vanishes).
    assert!((deg(o.left.angle_of_attack_rad) - 45.0).abs() < 1e-9);
    let expect = p.aero.c_kg_m * 400.0f64.powi(2) * p.aero.a * 0.5;
    assert!((o.left.lift_n - expect).abs() / expect < 1e-12);
    assert!((o.left.drag_n - expect).abs() / expect < 1e-12);
    // Mirror-symmetric wings: lifts add, lateral forces and yaw cancel.
    assert!((o.body_wrench.force_n[0] - 2.0 * expect).abs() < 1e-15);
    assert!(o.body_wrench.force_n[1].abs() < 1e-15 && o.body_wrench.torque_nm[2].abs() < 1e-15);
    assert!(
        (o.left.center_of_pressure_m[1] - (p.body.wing_base_y_m + p.wing.r_cp_m)).abs() < 1e-15
    );
}

#[test]
fn targets_within_tolerances_except_the_documented_misses() {
    // docs/model.md, "Targets": the defended set misses exactly these four.
    let known_misses = [
        "fig8_mean_change_deg",
        "fig9_resonance_plus100_hz",
        "fig9_crossover_hz",
        "fig10b_max_yaw_torque_mn_mm",
    ];
    let p = FlyParams::paper();
    let t = targets(&p, &predictions(&p, &SteadyOptions::default(), &mut || {}));
    assert_eq!(t.len(), 19);
    for row in &t {
        let expected = !known_misses.contains(&row.name.as_str());
        assert_eq!(row.pass, expected, "{row:?}");
    }
}

#[test]
fn stored_calibration_is_what_the_calibration_finds_from_its_start() {
    use fly_model::calibrate::{calibrate, start_point, Preset, MAX_EVALUATIONS};
    use fly_model::params::CALIBRATED_PAPER;
    let o = SteadyOptions::default();
    let again = calibrate(
        Preset::Paper,
        start_point(Preset::Paper),
        MAX_EVALUATIONS,
        &o,
        &mut |_, _| {},
    );
    let (p, q) = (CALIBRATED_PAPER, again.set);
    let close = |a: f64, b: f64| (a / b - 1.0).abs() < 1e-9;
    assert!(
        close(q.j_yy, p.j_yy)
            && close(q.b_act, p.b_act)
            && close(q.c, p.c)
            && q.j_ratio == p.j_ratio,
        "{q:?}"
    );
    assert!(again.objective < 2.0, "{}", again.objective);
}

#[test]
fn bad_setpoints_name_the_value_and_range() {
    let p = FlyParams::paper();
    let o = SteadyOptions::default();
    let base = DriveSetpoint::paper(80.0, 0.0, 0.0);
    let e = steady_state(
        &p,
        &DriveSetpoint {
            frequency_hz: f64::NAN,
            ..base
        },
        &o,
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            ModelError::InvalidSetpoint {
                name: "frequency_hz",
                ..
            }
        ),
        "{e}"
    );
    let e = steady_state(
        &p,
        &DriveSetpoint {
            delta3_m: 200.0 * UM,
            ..base
        },
        &o,
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("delta3_m") && e.to_string().contains("0.00011"),
        "{e}"
    );
    let e = steady_state(
        &p,
        &DriveSetpoint {
            offset_m: 200.0 * UM,
            ..base
        },
        &o,
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            ModelError::InvalidSetpoint {
                name: "offset_m",
                ..
            }
        ),
        "{e}"
    );
    // Within Table I but through the linkage singularity: a typed linkage error.
    let e = steady_state(
        &p,
        &DriveSetpoint {
            amplitude_m: 415.0 * UM,
            delta2_m: 110.0 * UM,
            ..base
        },
        &o,
    )
    .unwrap_err();
    assert!(matches!(e, ModelError::Linkage { .. }), "{e}");
}

#[test]
fn the_80_hz_peak_is_drag_limited_not_the_linear_resonance() {
    // docs/model.md, "Resonance": with the calibrated inertia the linear natural frequency
    // sqrt(k g'^2 / J_yy) of the transmission lies far above 80 Hz; the peak at 80 Hz is where
    // the air's drag, growing with the stroke, caps the amplitude. Driven gently, the peak moves
    // up to the linear one with the actuator's damping ratio.
    let p = FlyParams::paper();
    let l = &p.linkage;
    let k = p.power.stiffness_n_per_m;
    let tau = std::f64::consts::TAU;
    for d2 in [-100.0 * UM, 0.0, 100.0 * UM] {
        let (_, g) = kinematics::inverse_with_slope(l, 0.0, d2).expect("g");
        let f_n = (k * g * g / p.wing.j_yy_kg_m2).sqrt() / tau;
        assert!(f_n > 115.0, "{d2}: {f_n} Hz");
    }
    // "J_yy = k / T^2 at 80 Hz" would be three times the calibrated wing.
    let (_, g0) = kinematics::inverse_with_slope(l, 0.0, 0.0).expect("g0");
    let w80 = tau * 80.0;
    assert!(k * g0 * g0 / (w80 * w80) > 2.5 * p.wing.j_yy_kg_m2);
    let o = SteadyOptions::default();
    let full = resonance_hz(&p, 0.0, 60.0, 100.0, 9, &o).expect("peak");
    assert!((full - 80.0).abs() < 5.0, "{full}");
    let gentle = |amp: f64| {
        let f = linspace(80.0, 160.0, 17);
        let total_rad = f
            .iter()
            .map(|&f| {
                let sp = DriveSetpoint {
                    amplitude_m: amp,
                    ..DriveSetpoint::paper(f, 0.0, 0.0)
                };
                steady_state(&p, &sp, &o).ok().map(|c| c.left.total_rad)
            })
            .collect();
        FrequencySweep {
            delta2_m: 0.0,
            frequency_hz: f,
            total_rad,
        }
        .resonance_hz()
        .expect("peak")
    };
    let w_n = (k * g0 * g0 / p.wing.j_yy_kg_m2).sqrt();
    let zeta = p.power_damping_n_s_per_m * g0 * g0 / (2.0 * p.wing.j_yy_kg_m2 * w_n);
    let linear_peak = w_n * (1.0 - 2.0 * zeta * zeta).sqrt() / tau;
    let small = gentle(15.0 * UM);
    assert!(
        (small - linear_peak).abs() < 0.08 * linear_peak && small > 1.4 * full,
        "+-15 um: {small} Hz, linear {linear_peak} Hz, +-300 um: {full} Hz"
    );
}

#[test]
fn the_quadratic_fit_of_eq9_enlarges_the_fig8_mean_shift() {
    // docs/model.md, "Where the defended set misses": the paper's quadratic fit does not
    // symmetrise the stroke; with it the Fig. 8 mean stroke moves further over +-100 um, in
    // both the time average and the mid-range.
    let p = FlyParams::paper();
    let o = SteadyOptions::default();
    let exact = |d2: f64| one_wing(&p, 80.0, d2, &o).expect("exact").left;
    let fit = |d2: f64| {
        left_wing_quadratic_fit(&p, &DriveSetpoint::paper(80.0, d2, d2), &o).expect("fit")
    };
    let (e_lo, e_hi, f_lo, f_hi) = (
        exact(-100.0 * UM),
        exact(100.0 * UM),
        fit(-100.0 * UM),
        fit(100.0 * UM),
    );
    let change = |a: &kinematics::StrokeStats, b: &kinematics::StrokeStats| {
        (
            deg(a.mean_rad - b.mean_rad),
            deg(a.mid_range_rad() - b.mid_range_rad()),
        )
    };
    let (e_mean, e_mid) = change(&e_lo, &e_hi);
    let (f_mean, f_mid) = change(&f_lo, &f_hi);
    assert!(
        f_mean > e_mean + 3.0,
        "time average: fit {f_mean}, exact {e_mean}"
    );
    assert!(f_mid > e_mid + 3.0, "mid-range: fit {f_mid}, exact {e_mid}");
    // The fit's own error stays a few degrees of stroke (the exact inverse costs the same).
    assert!(deg(f_lo.total_rad - e_lo.total_rad).abs() < 5.0);
}

#[test]
fn fig9_preset_minus100_response_is_flat_so_its_peak_depends_on_the_grid() {
    // docs/model.md, "Fig. 9": at delta2 = -100 um the fig9 preset's total stroke changes by
    // less than a degree from 40 to 65 Hz, so where a sweep puts "the resonance" depends on its
    // grid.
    let p = FlyParams::preset("fig9").expect("fig9");
    let o = SteadyOptions::default();
    let totals: Vec<f64> = linspace(40.0, 65.0, 26)
        .iter()
        .map(|&f| {
            deg(one_wing(&p, f, -100.0 * UM, &o)
                .expect("settled")
                .left
                .total_rad)
        })
        .collect();
    let spread = totals.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - totals.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(spread < 1.0, "{spread} deg over 40-65 Hz");
    let coarse = resonance_hz(&p, -100.0 * UM, 30.0, 150.0, 25, &o).expect("coarse");
    let fine = resonance_hz(&p, -100.0 * UM, 30.0, 90.0, 61, &o).expect("fine");
    assert!((coarse - fine).abs() > 5.0, "{coarse} vs {fine} Hz");
}
