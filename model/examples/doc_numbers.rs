//! Prints the numbers docs/model.md cites for the resonance and the J_yy basis, the mean stroke
//! (time average and mid-range; exact inverse and the paper's quadratic fit), the `fig9` preset's
//! delta2 = -100 um curve, and Table II through the coupled transmission, all recomputed from the
//! model: `cargo run --release -p fly_model --example doc_numbers`.
use std::error::Error;

use fly_model::kinematics::{self, StrokeStats};
use fly_model::reproduce::{
    linspace, one_wing, resonance_hz, FrequencySweep, CONTROL_EXTREME_M, DRIVE_AMPLITUDE_M,
};
use fly_model::steady::left_wing_quadratic_fit;
use fly_model::{steady_state, DriveSetpoint, FlyParams, Preset, SteadyOptions};

type Res<T> = Result<T, Box<dyn Error>>;

fn deg(x: f64) -> f64 {
    x.to_degrees()
}

fn spread(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - v.iter().cloned().fold(f64::INFINITY, f64::min)
}

fn natural_frequency(p: &FlyParams) -> Res<()> {
    let l = &p.linkage;
    let k = p.power.stiffness_n_per_m;
    let tau = std::f64::consts::TAU;
    let w80 = tau * 80.0;
    println!("== J_yy basis and linear natural frequency sqrt(k g'^2 / I) (paper preset) ==");
    for d2 in [-CONTROL_EXTREME_M, 0.0, CONTROL_EXTREME_M] {
        let rest = kinematics::stroke_angle(l, 0.0, d2)?;
        for (name, th) in [("theta = 0", 0.0), ("rest", rest)] {
            let (_, g) = kinematics::inverse_with_slope(l, th, d2)?;
            let j80 = k * g * g / (w80 * w80);
            let i45 = 0.5 * (p.wing.j_yy_kg_m2 + p.wing.j_zz_kg_m2);
            println!(
                "delta2 {:+4.0} um, {name:9} ({:+5.2} deg): g' {:.1} um/rad, k g'^2 / (2 pi 80 Hz)^2 \
                 = {:.3e} kg m^2 ({:.2} J_yy); f_n {:.1} Hz (I = J_yy), {:.1} Hz (psi = 45 deg)",
                d2 * 1e6,
                deg(th),
                g * 1e6,
                j80,
                j80 / p.wing.j_yy_kg_m2,
                (k * g * g / p.wing.j_yy_kg_m2).sqrt() / tau,
                (k * g * g / i45).sqrt() / tau,
            );
        }
    }
    let f9 = Preset::Fig9.params();
    let (_, g0) = kinematics::inverse_with_slope(l, 0.0, 0.0)?;
    let w_n = (k * g0 * g0 / p.wing.j_yy_kg_m2).sqrt();
    let zeta = p.power_damping_n_s_per_m * g0 * g0 / (2.0 * p.wing.j_yy_kg_m2 * w_n);
    println!(
        "actuator damping ratio at delta2 = 0: {zeta:.3}, linear peak f_n sqrt(1 - 2 zeta^2) = \
         {:.1} Hz; fig9 f_n {:.1} Hz",
        w_n * (1.0 - 2.0 * zeta * zeta).sqrt() / tau,
        (k * g0 * g0 / f9.wing.j_yy_kg_m2).sqrt() / tau
    );
    Ok(())
}

fn peak_against_amplitude(p: &FlyParams, o: &SteadyOptions) {
    println!("== response peak at delta2 = 0 against the drive amplitude (drag grows with it) ==");
    for amp_um in [300.0, 150.0, 50.0, 15.0] {
        let fs = linspace(40.0, 200.0, 33);
        let total_rad: Vec<Option<f64>> = fs
            .iter()
            .map(|&f| {
                let sp = DriveSetpoint {
                    amplitude_m: amp_um * 1e-6,
                    ..DriveSetpoint::paper(f, 0.0, 0.0)
                };
                steady_state(p, &sp, o).ok().map(|c| c.left.total_rad)
            })
            .collect();
        let first = total_rad[0].unwrap_or(f64::NAN);
        let top = total_rad.iter().flatten().cloned().fold(0.0, f64::max);
        let sweep = FrequencySweep {
            delta2_m: 0.0,
            frequency_hz: fs,
            total_rad,
        };
        println!(
            "+-{amp_um:3.0} um: peak {:.1} Hz, peak / 40 Hz stroke {:.2}",
            sweep.resonance_hz().unwrap_or(f64::NAN),
            top / first
        );
    }
}

fn mean_stroke(p: &FlyParams, o: &SteadyOptions) -> Res<()> {
    println!("== mean stroke over delta2 = -100..+100 um (21 points), 80 Hz, +-300 um ==");
    let d2s = linspace(-CONTROL_EXTREME_M, CONTROL_EXTREME_M, 21);
    let f9 = Preset::Fig9.params();
    let rows: Vec<(&str, Vec<StrokeStats>)> = vec![
        (
            "kinematics eq. (1) (Fig. 5b)",
            d2s.iter()
                .map(|&d| kinematics::stroke_stats(&p.linkage, DRIVE_AMPLITUDE_M, d))
                .collect::<Result<_, _>>()?,
        ),
        (
            "paper: dynamics, exact eq. (1)",
            d2s.iter()
                .map(|&d| one_wing(p, 80.0, d, o).map(|c| c.left))
                .collect::<Result<_, _>>()?,
        ),
        (
            "paper: dynamics, fit eq. (9)",
            d2s.iter()
                .map(|&d| left_wing_quadratic_fit(p, &DriveSetpoint::paper(80.0, d, d), o))
                .collect::<Result<_, _>>()?,
        ),
        (
            "fig9: dynamics, exact eq. (1)",
            d2s.iter()
                .map(|&d| one_wing(&f9, 80.0, d, o).map(|c| c.left))
                .collect::<Result<_, _>>()?,
        ),
    ];
    for (name, s) in &rows {
        let mean: Vec<f64> = s.iter().map(|x| deg(x.mean_rad)).collect();
        let mid: Vec<f64> = s.iter().map(|x| deg(x.mid_range_rad())).collect();
        let n = s.len() - 1;
        println!(
            "{name:31}: time average {:+.2} .. {:+.2} (change {:.2}); mid-range {:+.2} .. {:+.2} \
             (change {:.2}); total {:.1} .. {:.1} (change {:.2}) deg",
            mean[0],
            mean[n],
            spread(&mean),
            mid[0],
            mid[n],
            spread(&mid),
            deg(s[0].total_rad),
            deg(s[n].total_rad),
            deg(s[0].total_rad - s[n].total_rad)
        );
    }
    Ok(())
}

fn fig9_flat(o: &SteadyOptions) -> Res<()> {
    println!("== fig9 preset, delta2 = -100 um, total stroke 40-65 Hz ==");
    let f9 = Preset::Fig9.params();
    let fs = linspace(40.0, 65.0, 26);
    let tot: Vec<f64> = fs
        .iter()
        .map(|&f| one_wing(&f9, f, -CONTROL_EXTREME_M, o).map(|c| deg(c.left.total_rad)))
        .collect::<Result<_, _>>()?;
    println!(
        "{:.2} .. {:.2} deg: {}",
        tot.iter().cloned().fold(f64::INFINITY, f64::min),
        tot.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        fs.iter()
            .zip(&tot)
            .map(|(f, t)| format!("{f:.0}:{t:.2}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    for (name, lo, hi, n) in [
        ("targets' grid 30-150 Hz, 25 points", 30.0, 150.0, 25),
        ("calibration's grid 35-95 Hz, 13 points", 35.0, 95.0, 13),
        ("1 Hz grid 30-90 Hz", 30.0, 90.0, 61),
        ("2 Hz grid 31-89 Hz", 31.0, 89.0, 30),
    ] {
        let r = resonance_hz(&f9, -CONTROL_EXTREME_M, lo, hi, n, o).unwrap_or(f64::NAN);
        println!("{name}: resonance {r:.1} Hz");
    }
    Ok(())
}

fn table_two(o: &SteadyOptions) -> Res<()> {
    println!("== Table II (80 Hz, +-300 um, delta3 = 0; paper: left 89 / 118, right 102 / 98) ==");
    let td = Preset::TestDevice.params();
    let with = |f: &dyn Fn(&mut FlyParams)| {
        let mut q = td;
        f(&mut q);
        q
    };
    let cases = [
        ("test_device", td),
        (
            "  laterally rigid (C = 0)",
            with(&|q| q.coupling.central_link_lateral_compliance_m_per_n = 0.0),
        ),
        (
            "  rho = 400",
            with(&|q| q.coupling.central_link_rocking_ratio = 400.0),
        ),
        (
            "  Table I actuator shared (sigma = 0.5)",
            with(&|q| q.coupling.power_wing_share = 0.5),
        ),
        (
            "  own actuators (rho = 1), C only",
            with(&|q| q.coupling.central_link_rocking_ratio = 1.0),
        ),
        ("paper (independent wings)", Preset::Paper.params()),
    ];
    for (name, p) in cases {
        let a = steady_state(&p, &DriveSetpoint::paper(80.0, CONTROL_EXTREME_M, 0.0), o)?;
        let b = steady_state(&p, &DriveSetpoint::paper(80.0, -CONTROL_EXTREME_M, 0.0), o)?;
        println!(
            "{name:40}: left {:.1} / {:.1} (change {:.1}), right {:.1} / {:.1} (change {:+.2}) deg",
            deg(a.left.total_rad),
            deg(b.left.total_rad),
            deg(b.left.total_rad - a.left.total_rad),
            deg(a.right.total_rad),
            deg(b.right.total_rad),
            deg(a.right.total_rad - b.right.total_rad),
        );
    }
    Ok(())
}

fn main() -> Res<()> {
    let o = SteadyOptions::default();
    let p = FlyParams::paper();
    natural_frequency(&p)?;
    peak_against_amplitude(&p, &o);
    mean_stroke(&p, &o)?;
    fig9_flat(&o)?;
    table_two(&o)
}
