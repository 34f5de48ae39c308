//! The coupled transmission (docs/model.md, "One power actuator, two wings"): one power actuator
//! on the central link drives both wings; the central link's rocking and lateral compliance let a
//! control actuator move the opposite wing (Table II). Each test pins physics: the reduction to
//! the per-wing model, mirror symmetry, energy, and the paper's numbers.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use fly_model::dynamics::central_link_lateral_m;
use fly_model::kinematics;
use fly_model::{
    steady_state, step, ActuatorInput, CycleAverage, DriveSetpoint, FlyParams, FlyState,
    ModelError, ParamError, Preset, SteadyOptions,
};

const UM: f64 = 1e-6;

fn deg(x: f64) -> f64 {
    x.to_degrees()
}

/// Settled response at `f` Hz, +-300 um, delta2 on the left, delta3 = 0.
fn settled(p: &FlyParams, f: f64, d2: f64) -> CycleAverage {
    steady_state(
        p,
        &DriveSetpoint::paper(f, d2, 0.0),
        &SteadyOptions::default(),
    )
    .expect("settled")
}

/// (left, right) change of the total stroke [deg] from delta2 = +100 to -100 um (Table II's
/// columns: the left grows as its pivot moves in; the right's change with the same sign
/// convention, R(+100) - R(-100), is +4 deg in Table II).
fn table_two(p: &FlyParams, f: f64) -> (f64, f64, CycleAverage, CycleAverage) {
    let plus = settled(p, f, 100.0 * UM);
    let minus = settled(p, f, -100.0 * UM);
    (
        deg(minus.left.total_rad - plus.left.total_rad),
        deg(plus.right.total_rad - minus.right.total_rad),
        plus,
        minus,
    )
}

/// A conservative coupled fly: no actuator damping, no air, J_zz = J_yy (constant inertia), so
/// kinetic plus elastic energy must stay constant.
fn conservative(rho: f64, compliance: f64) -> FlyParams {
    let mut p = FlyParams::paper();
    p.power_damping_n_s_per_m = 0.0;
    p.aero.c_kg_m = 0.0;
    p.wing.j_zz_kg_m2 = p.wing.j_yy_kg_m2;
    p.coupling.power_wing_share = 0.5;
    p.coupling.central_link_rocking_ratio = rho;
    p.coupling.central_link_lateral_compliance_m_per_n = compliance;
    p
}

/// Kinetic energy of both wings plus the elastic energy of actuator, central link and its
/// lateral spring, with the actuator's force held at k delta1_cmd [J].
fn energy(p: &FlyParams, s: &FlyState, input: &ActuatorInput) -> f64 {
    let y = central_link_lateral_m(p, s, input).expect("lateral");
    let l = &p.linkage;
    let dl = kinematics::inverse(l, s.left.theta_rad, input.delta2_m - y).expect("left");
    let dr = kinematics::inverse(l, s.right.theta_rad, input.delta3_m + y).expect("right");
    let k = p.power.stiffness_n_per_m * p.coupling.power_wing_share;
    let kd = p.coupling.central_link_rocking_ratio * k;
    let c = input.delta1_m;
    let mean = 0.5 * (dl + dr);
    let diff = dl - dr;
    // Common mode: both halves of the actuator at the mean; differential: k_d on Delta / 2 per side.
    let elastic = k * (mean - c).powi(2) + 0.25 * kd * diff * diff;
    let lateral = match p.coupling.central_link_lateral_compliance_m_per_n {
        x if x > 0.0 => 0.5 * y * y / x,
        _ => 0.0,
    };
    let kinetic =
        0.5 * p.wing.j_yy_kg_m2 * (s.left.omega_rad_s.powi(2) + s.right.omega_rad_s.powi(2));
    kinetic + elastic + lateral
}

#[test]
fn the_coupled_transmission_conserves_energy_without_losses() {
    for (rho, compliance) in [(1.0, 0.0), (4.0, 0.0), (4.0, 3e-4), (1.0, 1e-3)] {
        let p = conservative(rho, compliance);
        let input = ActuatorInput {
            delta1_m: 0.0,
            delta2_m: 60.0 * UM,
            delta3_m: -30.0 * UM,
        };
        let mut s = FlyState::at_equilibrium(&p, &input).expect("rest");
        // Left wing released from 40 deg, right from rest: energy flows between them.
        s.left.theta_rad += 0.7;
        let e0 = energy(&p, &s, &input);
        let mut worst: f64 = 0.0;
        let mut right_peak: f64 = 0.0;
        let rest_right = s.right.theta_rad;
        for _ in 0..20_000 {
            step(&p, &mut s, &input, 2.0e-5).expect("step");
            worst = worst.max((energy(&p, &s, &input) - e0).abs() / e0);
            right_peak = right_peak.max((s.right.theta_rad - rest_right).abs());
        }
        assert!(
            worst < 1e-6,
            "rho {rho} C {compliance}: energy drift {worst}"
        );
        // Only a coupled transmission hands the left wing's energy to the right one.
        if rho == 1.0 && compliance == 0.0 {
            // (Rounding of the kinematic rest angle only.)
            assert!(right_peak < 1e-12, "{right_peak}");
        } else {
            assert!(right_peak > 0.01, "rho {rho} C {compliance}: {right_peak}");
        }
    }
}

#[test]
fn the_central_link_sits_where_the_elastic_energy_is_least() {
    // A massless central link on springs: at fixed wing angles its lateral position minimises
    // the elastic energy (the envelope theorem gives the wings' equations from it).
    let p = conservative(100.0, 2.5e-4);
    let input = ActuatorInput {
        delta1_m: 120.0 * UM,
        delta2_m: 90.0 * UM,
        delta3_m: 0.0,
    };
    let base = FlyState::at_equilibrium(&p, &input).expect("rest");
    for (dl, dr) in [(0.6, 0.5), (-0.4, -0.2), (0.3, -0.3)] {
        let mut s = base;
        s.left.theta_rad += dl;
        s.right.theta_rad += dr;
        let y = central_link_lateral_m(&p, &s, &input).expect("lateral");
        assert!(
            y.abs() > 1e-9,
            "a loaded, asymmetric link is pushed sideways: {y}"
        );
        let l = &p.linkage;
        let k = p.power.stiffness_n_per_m * p.coupling.power_wing_share;
        let kd = p.coupling.central_link_rocking_ratio * k;
        let c = p.coupling.central_link_lateral_compliance_m_per_n;
        let v = |y: f64| {
            let a = kinematics::inverse(l, s.left.theta_rad, input.delta2_m - y).expect("l");
            let b = kinematics::inverse(l, s.right.theta_rad, input.delta3_m + y).expect("r");
            k * (0.5 * (a + b) - input.delta1_m).powi(2)
                + 0.25 * kd * (a - b).powi(2)
                + 0.5 * y * y / c
        };
        for e in [1e-7, -1e-7, 1e-6, -1e-6] {
            assert!(v(y + e) > v(y), "y {y}: V({}) <= V(y)", y + e);
        }
    }
}

#[test]
fn the_symmetric_stroke_keeps_the_central_link_centred_and_each_wing_one_sided() {
    // delta2 = delta3: by mirror symmetry the central link neither shifts nor rocks, so each
    // wing is the one-sided model with the actuator's share (eq. 18 with sigma k, sigma b).
    let mut coupled = Preset::TestDevice.params();
    coupled.coupling.right_pivot_grounded = 0.0;
    coupled.coupling.power_wing_share = 0.5;
    let mut one_sided = FlyParams::paper();
    one_sided.coupling.power_wing_share = 0.5;
    let o = SteadyOptions::default();
    for (f, d2) in [(80.0, 100.0 * UM), (60.0, -70.0 * UM)] {
        let sp = DriveSetpoint::paper(f, d2, d2);
        let a = steady_state(&coupled, &sp, &o).expect("coupled");
        let b = steady_state(&one_sided, &sp, &o).expect("one-sided");
        // The coupled integration sub-steps (rho = 100): the same solution to RK4's accuracy.
        assert!(
            deg(a.left.total_rad - b.left.total_rad).abs() < 0.01,
            "{f} Hz"
        );
        assert!(
            deg(a.left.mean_rad - b.left.mean_rad).abs() < 0.01,
            "{f} Hz"
        );
        assert_eq!(a.left.total_rad, a.right.total_rad, "{f} Hz: mirror");
        assert!(a.torque_yaw_nm.abs() < 1e-15, "{f} Hz: {}", a.torque_yaw_nm);
    }
    let input = ActuatorInput {
        delta1_m: 200.0 * UM,
        delta2_m: -60.0 * UM,
        delta3_m: -60.0 * UM,
    };
    let mut s = FlyState::rest(&coupled);
    for _ in 0..2000 {
        step(&coupled, &mut s, &input, coupled.step_s).expect("step");
        assert_eq!(
            central_link_lateral_m(&coupled, &s, &input).expect("y"),
            0.0
        );
        assert_eq!(s.left, s.right);
    }
}

#[test]
fn mirrored_control_inputs_mirror_the_wings_of_the_coupled_transmission() {
    let mut p = Preset::TestDevice.params();
    p.coupling.right_pivot_grounded = 0.0;
    let o = SteadyOptions::default();
    let a = steady_state(&p, &DriveSetpoint::paper(80.0, 80.0 * UM, -20.0 * UM), &o).expect("a");
    let b = steady_state(&p, &DriveSetpoint::paper(80.0, -20.0 * UM, 80.0 * UM), &o).expect("b");
    for (x, y) in [(a.left, b.right), (a.right, b.left)] {
        assert!((x.total_rad - y.total_rad).abs() < 1e-9);
        assert!((x.mean_rad - y.mean_rad).abs() < 1e-9);
    }
    assert!((a.torque_yaw_nm + b.torque_yaw_nm).abs() < 1e-6 * a.torque_yaw_nm.abs());
    assert!(a.torque_yaw_nm.abs() > 1e-7, "{}", a.torque_yaw_nm);
}

#[test]
fn table_two_a_left_control_actuator_moves_the_grounded_right_wing() {
    // Table II (80 Hz, +-300 um, delta2 = +-100 um): left 89 / 118 deg (change 29), right 102 /
    // 98 deg (change 4, the right wing larger when the left one is closed). The test device's
    // lateral compliance is chosen for the size of the right wing's change; its sign, and that
    // it is small beside the left's, are the model's.
    let p = Preset::TestDevice.params();
    let (left, right, plus, minus) = table_two(&p, 80.0);
    assert!(
        right > 2.0 && right < 6.0,
        "right wing's change {right} deg (Table II: 4)"
    );
    // The left wing: Table II's change within the 5 deg of the dynamic targets.
    assert!(
        (left - 29.0).abs() < 5.0,
        "left wing's change {left} deg (Table II: 29)"
    );
    assert!(
        right < 0.25 * left,
        "negligible beside the proximal wing (Section IV)"
    );
    // The right wing is on the opposite side of the body from the left one: less yaw than the
    // left wing alone would make when the right one follows it.
    assert!(plus.right_lift_n > minus.right_lift_n);
    // A laterally rigid central link moves the right wing less: part of Table II's 4 deg is the
    // lateral compliance, part the actuator the two wings share.
    let mut rigid = p;
    rigid.coupling.central_link_lateral_compliance_m_per_n = 0.0;
    let (_, right_rigid, _, _) = table_two(&rigid, 80.0);
    assert!(
        right_rigid > 0.0 && right_rigid < right - 1.0,
        "{right_rigid} vs {right}"
    );
    // Independent wings (the per-wing model) cannot move it at all.
    let (_, independent, _, _) = table_two(&FlyParams::paper(), 80.0);
    assert_eq!(independent, 0.0);
}

#[test]
fn lateral_compliance_alone_moves_the_opposite_wing_against_table_two() {
    // Without the shared actuator (each wing its own, rho = 1), the central link's lateral shift
    // alone changes the right wing the other way: the right wing shrinks when the left pivot
    // moves out. Table II's sign needs the two wings to share the actuator through the link.
    let mut p = FlyParams::paper();
    p.coupling.central_link_lateral_compliance_m_per_n = 2.5e-4;
    p.coupling.right_pivot_grounded = 1.0;
    let (_, right, _, _) = table_two(&p, 80.0);
    assert!(right < -0.5, "{right}");
}

#[test]
fn at_one_hertz_the_opposite_wing_does_not_move() {
    // Quasi-static (Table IV): no inertial or aerodynamic load, so no coupler force moves the
    // central link and the right wing keeps its kinematic stroke; the left one follows eq. (1).
    let p = Preset::TestDevice.params();
    let (left, right, plus, _) = table_two(&p, 1.0);
    let l = &p.linkage;
    let kin = |d2: f64| {
        kinematics::stroke_stats(l, 300.0 * UM, d2)
            .expect("kin")
            .total_rad
    };
    assert!(right.abs() < 0.05, "{right}");
    assert!(
        (left - deg(kin(-100.0 * UM) - kin(100.0 * UM))).abs() < 0.5,
        "{left}"
    );
    assert!((deg(plus.right.total_rad - kin(0.0))).abs() < 0.5);
}

#[test]
fn a_grounded_right_pivot_ignores_delta3() {
    let p = Preset::TestDevice.params();
    let run = |d3: f64| {
        let mut s = FlyState::rest(&p);
        for i in 0..3000 {
            let t = i as f64 * p.step_s;
            let input = ActuatorInput {
                delta1_m: 300.0 * UM * (std::f64::consts::TAU * 80.0 * t).sin(),
                delta2_m: 50.0 * UM,
                delta3_m: d3,
            };
            step(&p, &mut s, &input, p.step_s).expect("step");
        }
        s
    };
    assert_eq!(run(0.0), run(100.0 * UM));
    assert_eq!(run(0.0), run(-100.0 * UM));
    let o = SteadyOptions::default();
    let a = steady_state(&p, &DriveSetpoint::paper(80.0, 50.0 * UM, 0.0), &o).expect("a");
    let b = steady_state(&p, &DriveSetpoint::paper(80.0, 50.0 * UM, 90.0 * UM), &o).expect("b");
    assert_eq!(a, b);
}

#[test]
fn losses_lower_the_stroke_as_their_physics_says() {
    // power_force_factor: the actuator delivers phi k delta1_cmd, so quasi-statically the wing
    // follows eq. (1) at phi delta1 (Table IV's 1 Hz equality, with a weaker actuator).
    let mut p = FlyParams::paper();
    p.losses.power_force_factor = 0.7;
    let one_hz = settled(&p, 1.0, 0.0);
    let kin = kinematics::stroke_stats(&p.linkage, 0.7 * 300.0 * UM, 0.0).expect("kin");
    assert!(deg(one_hz.left.total_rad - kin.total_rad).abs() < 0.5);
    // Flexure stiffness: the static wing sits where actuator and flexures balance, short of the
    // kinematic angle, with no acceleration left.
    let mut q = FlyParams::paper();
    q.losses.flexure_stiffness_n_m_per_rad = 2e-5;
    let input = ActuatorInput {
        delta1_m: 200.0 * UM,
        delta2_m: 0.0,
        delta3_m: 0.0,
    };
    let s = FlyState::at_equilibrium(&q, &input).expect("balance");
    let kin = kinematics::stroke_angle(&q.linkage, 200.0 * UM, 0.0).expect("kin");
    assert!(
        s.left.theta_rad > 0.0 && s.left.theta_rad < kin - 0.05,
        "{}",
        s.left.theta_rad
    );
    let mut moved = s;
    for _ in 0..100 {
        step(&q, &mut moved, &input, q.step_s).expect("step");
    }
    assert!((moved.left.theta_rad - s.left.theta_rad).abs() < 1e-9);
    // Flexure damping takes energy: a smaller stroke at resonance.
    let mut r = FlyParams::paper();
    r.losses.flexure_damping_n_m_s_per_rad = 2e-8;
    let (a, b) = (
        settled(&FlyParams::paper(), 80.0, 0.0),
        settled(&r, 80.0, 0.0),
    );
    assert!(b.left.total_rad < a.left.total_rad - 0.05);
}

#[test]
fn bad_coupling_parameters_are_named_with_their_range() {
    let mut p = FlyParams::paper();
    p.coupling.central_link_rocking_ratio = 0.0;
    let e = p.validate().unwrap_err().to_string();
    assert!(
        e.contains("central_link_rocking_ratio") && e.contains("(0, 400]"),
        "{e}"
    );
    let mut p = FlyParams::paper();
    p.coupling.right_pivot_grounded = 0.5;
    assert!(matches!(
        p.validate(),
        Err(ParamError::OutOfRange {
            name: "right_pivot_grounded",
            ..
        })
    ));
    let mut p = FlyParams::paper();
    p.coupling.central_link_lateral_compliance_m_per_n = -1e-4;
    let e = p.validate().unwrap_err().to_string();
    assert!(e.contains("central_link_lateral_compliance_m_per_n"), "{e}");
    // Within range but too soft for the coupler forces: a typed error, never NaN.
    let mut p = Preset::TestDevice.params();
    p.coupling.central_link_lateral_compliance_m_per_n = 1e-3;
    let e = steady_state(
        &p,
        &DriveSetpoint::paper(80.0, 100.0 * UM, 0.0),
        &SteadyOptions::default(),
    );
    assert!(
        matches!(
            e,
            Err(ModelError::CentralLink { .. }) | Err(ModelError::Linkage { .. })
        ),
        "{e:?}"
    );
}

#[test]
fn coupled_steps_are_within_a_tenth_of_a_degree_of_a_four_times_finer_step() {
    // The differential mode of a rigid link is ~10x faster than the strokes; the coupled
    // integration sub-steps it, so the default steps are as good as for the per-wing model.
    let p = Preset::TestDevice.params();
    let o = SteadyOptions::default();
    let fine = SteadyOptions {
        steps_per_cycle: o.steps_per_cycle * 4,
        max_step_s: o.max_step_s / 4.0,
        ..o
    };
    for f in [40.0, 80.0, 150.0] {
        for d2 in [-100.0 * UM, 100.0 * UM] {
            let sp = DriveSetpoint::paper(f, d2, 0.0);
            let a = steady_state(&p, &sp, &o).expect("default");
            let b = steady_state(&p, &sp, &fine).expect("fine");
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
    // `step` at the plant's 100 us against 25 us, 0.25 s from rest at 80 Hz.
    let run = |dt: f64| {
        let mut s = FlyState::rest(&p);
        let n = (0.25 / dt).round() as usize;
        let (mut hi, mut lo) = (f64::NEG_INFINITY, f64::INFINITY);
        for i in 0..n {
            let t = i as f64 * dt;
            let input = ActuatorInput {
                delta1_m: 300.0 * UM * (std::f64::consts::TAU * 80.0 * t).sin(),
                delta2_m: 100.0 * UM,
                delta3_m: 0.0,
            };
            step(&p, &mut s, &input, dt).expect("step");
            if t > 0.2 {
                hi = hi.max(s.right.theta_rad);
                lo = lo.min(s.right.theta_rad);
            }
        }
        deg(hi - lo)
    };
    let (coarse, finer) = (run(p.step_s), run(p.step_s / 4.0));
    assert!((coarse - finer).abs() < 0.1, "{coarse} vs {finer}");
}
