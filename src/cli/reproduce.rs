//! `flystand reproduce`: every figure and table of the paper's Sections II-III from the model
//! (Figs. 4, 5, 7, 8, 9, 10; the model rows of Tables III and IV) into an output folder:
//! `targets.json`, `targets.md`, one CSV per figure/table and PNG plots. The computation lives in
//! `fly_model::reproduce`; this module writes files and shows progress.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use crate::plots::{self, Look, Series};
use anyhow::{Context, Result};
use fly_model::calibrate::{self, Preset};
use fly_model::kinematics;
use fly_model::params::{CALIBRATED_FIG9, CALIBRATED_PAPER};
use fly_model::reproduce::{
    self as rep, linspace, Predictions, Target, CONTROL_EXTREME_M, DRIVE_AMPLITUDE_M,
};
use fly_model::{FlyParams, SteadyOptions};
use indicatif::{ProgressBar, ProgressStyle};

#[derive(clap::Args)]
pub struct Args {
    /// Output folder (created if missing).
    #[arg(long, default_value = "reproduce")]
    out: PathBuf,
    /// Print the targets table as JSON to stdout.
    #[arg(long)]
    json: bool,
    /// Re-run the calibration of both presets first and write `calibration.json`.
    #[arg(long)]
    calibrate: bool,
    /// Skip the PNG plots (CSV and JSON only).
    #[arg(long)]
    no_plots: bool,
}

const PRESETS: [&str; 2] = ["paper", "fig9"];
const UM: f64 = 1e-6;

fn bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{msg:>24} [{bar:40}] {pos}/{len} {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_message(what.to_string());
    pb
}

fn write(path: &Path, text: &str) -> Result<()> {
    fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| format!("{v:.6}"))
}

pub fn run(args: Args) -> Result<()> {
    fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let opts = SteadyOptions::default();
    if args.calibrate {
        run_calibration(&args.out, &opts)?;
    }
    let mut all_targets: Vec<(String, Target)> = vec![];
    let mut paper_pred = None;
    for name in PRESETS {
        let p = FlyParams::preset(name)?;
        let pb = bar(rep::predictions_steps() as u64, &format!("sweeps ({name})"));
        let pred = rep::predictions(&p, &opts, &mut || pb.inc(1));
        pb.finish_and_clear();
        for t in rep::targets(&p, &pred) {
            all_targets.push((name.to_string(), t));
        }
        if name == "paper" {
            paper_pred = Some(pred);
        }
    }
    let p = FlyParams::paper();
    if let Some(pred) = &paper_pred {
        write_figures(&args.out, &p, pred, &opts, !args.no_plots)?;
    }
    let json: Vec<serde_json::Value> = all_targets
        .iter()
        .map(|(preset, t)| {
            let mut v = serde_json::to_value(t).unwrap_or_default();
            if let Some(o) = v.as_object_mut() {
                o.insert("preset".into(), preset.clone().into());
            }
            v
        })
        .collect();
    let text = serde_json::to_string_pretty(&json)?;
    write(&args.out.join("targets.json"), &text)?;
    write(
        &args.out.join("targets.md"),
        &targets_markdown(&all_targets),
    )?;
    if args.json {
        println!("{text}");
    } else {
        let pass = all_targets
            .iter()
            .filter(|(n, t)| n == "paper" && t.pass)
            .count();
        let total = all_targets.iter().filter(|(n, _)| n == "paper").count();
        eprintln!(
            "flystand reproduce: {pass}/{total} targets pass with the defended set; wrote {}",
            args.out.display()
        );
    }
    Ok(())
}

/// The targets of both presets side by side, as a markdown table.
fn targets_markdown(all: &[(String, Target)]) -> String {
    let mut s = String::from("| target | paper | unit | tolerance | `paper` model | dev. | pass | `fig9` model | dev. | pass |\n|---|---|---|---|---|---|---|---|---|---|\n");
    let fmt = |v: Option<f64>| v.map_or("fails".to_string(), |v| format!("{v:.3}"));
    for (preset, t) in all.iter().filter(|(p, _)| p == "paper") {
        let _ = preset;
        let alt = all
            .iter()
            .find(|(p, a)| p == "fig9" && a.name == t.name)
            .map(|(_, a)| a);
        let _ = writeln!(
            s,
            "| {} ({}) | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            t.name,
            t.source,
            t.paper,
            t.unit,
            format_args!("{:.3}", t.tolerance),
            fmt(t.model),
            fmt(t.deviation),
            if t.pass { "yes" } else { "**no**" },
            fmt(alt.and_then(|a| a.model)),
            fmt(alt.and_then(|a| a.deviation)),
            if alt.is_some_and(|a| a.pass) {
                "yes"
            } else {
                "**no**"
            },
        );
    }
    s
}

fn run_calibration(out: &Path, opts: &SteadyOptions) -> Result<()> {
    let mut results = vec![];
    for (preset, stored, name) in [
        (Preset::Paper, CALIBRATED_PAPER, "paper"),
        (Preset::Fig9, CALIBRATED_FIG9, "fig9"),
    ] {
        let pb = bar(
            calibrate::MAX_EVALUATIONS as u64,
            &format!("calibrating {name}"),
        );
        let c = calibrate::calibrate(
            preset,
            calibrate::start_point(preset),
            calibrate::MAX_EVALUATIONS,
            opts,
            &mut |e, f| {
                pb.set_position(e as u64);
                pb.set_message(format!("calibrating {name} ({f:.3})"));
            },
        );
        pb.finish_and_clear();
        eprintln!(
            "calibration {name}: {:?} (objective {:.4}); stored: {:?}",
            c.set, c.objective, stored
        );
        results.push(
            serde_json::json!({ "preset": name, "calibrated": c, "start": calibrate::start_point(preset), "stored": stored }),
        );
    }
    write(
        &out.join("calibration.json"),
        &serde_json::to_string_pretty(&results)?,
    )
}

fn write_figures(
    out: &Path,
    p: &FlyParams,
    pred: &Predictions,
    opts: &SteadyOptions,
    plots: bool,
) -> Result<()> {
    let l = &p.linkage;
    let deg = f64::to_degrees;
    // Fig. 4: control power map.
    let xs = linspace(-1.5, 1.0, 51); // (L2 - L4) / L3
    let ys = linspace(0.5, 2.5, 41); // L1 / L3
    let map = kinematics::control_power_map(l.l3_m, &ys, &xs, DRIVE_AMPLITUDE_M, CONTROL_EXTREME_M);
    let mut csv = String::from("l1_over_l3,l2_minus_l4_over_l3,control_power_rad_per_m\n");
    for (y, row) in ys.iter().zip(&map) {
        for (x, v) in xs.iter().zip(row) {
            let _ = writeln!(csv, "{y},{x},{}", opt(*v));
        }
    }
    write(&out.join("fig4_control_power.csv"), &csv)?;
    // Fig. 5a: theta vs delta1 for several delta2.
    let d1s = linspace(-DRIVE_AMPLITUDE_M, DRIVE_AMPLITUDE_M, 61);
    let d2s_a = linspace(-CONTROL_EXTREME_M, CONTROL_EXTREME_M, 5);
    let mut csv = String::from("delta1_um,delta2_um,stroke_deg\n");
    let mut fig5a = vec![];
    for &d2 in &d2s_a {
        let pts: Vec<(f64, Option<f64>)> = d1s
            .iter()
            .map(|&d1| (d1 / UM, kinematics::stroke_angle(l, d1, d2).ok().map(deg)))
            .collect();
        for (x, y) in &pts {
            let _ = writeln!(csv, "{x},{},{}", d2 / UM, opt(*y));
        }
        fig5a.push(Series::gapped_line(
            format!("delta2 = {:.0} um", d2 / UM),
            pts,
        ));
    }
    write(&out.join("fig5a_stroke_vs_delta1.csv"), &csv)?;
    // Figs. 5b, 8, 10 from the control sweep.
    let mut csv = String::from(
        "delta2_um,kin_max_deg,kin_min_deg,kin_mean_deg,kin_total_deg,dyn_max_deg,dyn_min_deg,dyn_mean_deg,dyn_total_deg,left_lift_mn,right_lift_mn,yaw_torque_mn_mm,pitch_torque_mn_mm\n",
    );
    for c in &pred.control_80hz {
        let k = c.kinematic;
        let d = c.dynamic;
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            c.delta2_m / UM,
            opt(k.map(|s| deg(s.max_rad))),
            opt(k.map(|s| deg(s.min_rad))),
            opt(k.map(|s| deg(s.mean_rad))),
            opt(k.map(|s| deg(s.total_rad))),
            opt(d.map(|s| deg(s.left.max_rad))),
            opt(d.map(|s| deg(s.left.min_rad))),
            opt(d.map(|s| deg(s.left.mean_rad))),
            opt(d.map(|s| deg(s.left.total_rad))),
            opt(d.map(|s| s.left_lift_n * 1e3)),
            opt(d.map(|s| s.right_lift_n * 1e3)),
            opt(d.map(|s| s.torque_yaw_nm * 1e6)),
            opt(d.map(|s| s.torque_pitch_nm * 1e6)),
        );
    }
    write(&out.join("fig5b_fig8_fig10_control_sweep_80hz.csv"), &csv)?;
    // Fig. 7: time history.
    let th = rep::time_history(p, 80.0, 0.0, 3, opts)?;
    let mut csv = String::from("time_ms,stroke_deg,kinematic_deg\n");
    for ((t, a), k) in th.time_s.iter().zip(&th.theta_rad).zip(&th.kinematic_rad) {
        let _ = writeln!(csv, "{},{},{}", t * 1e3, deg(*a), deg(*k));
    }
    write(&out.join("fig7_time_history_80hz.csv"), &csv)?;
    // Fig. 9.
    let mut csv = String::from("frequency_hz,delta2_um,total_deg\n");
    for s in &pred.fig9 {
        for (f, v) in s.frequency_hz.iter().zip(&s.total_rad) {
            let _ = writeln!(csv, "{f},{},{}", s.delta2_m / UM, opt(v.map(deg)));
        }
    }
    write(&out.join("fig9_frequency_response.csv"), &csv)?;
    // Tables III and IV (model rows).
    let find = |d2: f64| {
        pred.control_80hz
            .iter()
            .find(|c| (c.delta2_m - d2).abs() < 1e-9)
    };
    let kin_row = |d2: f64| find(d2).and_then(|c| c.kinematic).map(|s| deg(s.total_rad));
    let dyn_row = |d2: f64| {
        find(d2)
            .and_then(|c| c.dynamic)
            .map(|s| deg(s.left.total_rad))
    };
    let row = |name: &str, a: Option<f64>, b: Option<f64>| {
        format!(
            "{name},{},{},{}\n",
            opt(a),
            opt(b),
            opt(a.zip(b).map(|(a, b)| b - a))
        )
    };
    let mut t3 = String::from("method,total_plus100_deg,total_minus100_deg,change_deg\n");
    t3 += &row(
        "kinematics",
        kin_row(CONTROL_EXTREME_M),
        kin_row(-CONTROL_EXTREME_M),
    );
    t3 += &row(
        "dynamics_80hz",
        dyn_row(CONTROL_EXTREME_M),
        dyn_row(-CONTROL_EXTREME_M),
    );
    write(&out.join("table3_80hz.csv"), &t3)?;
    let d1 = |i: usize| pred.dyn_1hz[i].map(|c| deg(c.left.total_rad));
    let mut t4 = String::from("method,total_plus100_deg,total_minus100_deg,change_deg\n");
    t4 += &row(
        "kinematics",
        kin_row(CONTROL_EXTREME_M),
        kin_row(-CONTROL_EXTREME_M),
    );
    t4 += &row("dynamics_1hz", d1(0), d1(1));
    write(&out.join("table4_1hz.csv"), &t4)?;
    if !plots {
        return Ok(());
    }
    let pb = bar(7, "plots");
    plots::heat_map(
        &out.join("fig4_control_power.png"),
        &Look::FIGURE,
        "Fig. 4: |control power C| (grey: singular)",
        "(L2 - L4) / L3",
        "L1 / L3",
        &xs,
        &ys,
        &map,
    )?;
    pb.inc(1);
    plots::chart(
        &out.join("fig5a_stroke_vs_delta1.png"),
        &Look::FIGURE,
        "Fig. 5a: kinematic stroke angle",
        "delta1 [um]",
        "stroke angle [deg]",
        &fig5a,
    )?;
    pb.inc(1);
    let sweep = |f: &dyn Fn(&fly_model::reproduce::ControlPoint) -> Option<f64>| -> Vec<(f64, Option<f64>)> {
        pred.control_80hz.iter().map(|c| (c.delta2_m / UM, f(c))).collect()
    };
    let kin_series = vec![
        Series::gapped_line("max", sweep(&|c| c.kinematic.map(|s| deg(s.max_rad)))),
        Series::gapped_line("min", sweep(&|c| c.kinematic.map(|s| deg(s.min_rad)))),
        Series::gapped_line("mean", sweep(&|c| c.kinematic.map(|s| deg(s.mean_rad)))),
        Series::gapped_line("total", sweep(&|c| c.kinematic.map(|s| deg(s.total_rad)))),
    ];
    plots::chart(
        &out.join("fig5b_kinematic_stats.png"),
        &Look::FIGURE,
        "Fig. 5b: kinematic stroke, delta1 = +-300 um",
        "delta2 [um]",
        "[deg]",
        &kin_series,
    )?;
    pb.inc(1);
    let t_ms: Vec<f64> = th.time_s.iter().map(|t| t * 1e3).collect();
    plots::chart(
        &out.join("fig7_time_history_80hz.png"),
        &Look::FIGURE,
        "Fig. 7: wing trajectory at 80 Hz, delta2 = 0",
        "time [ms]",
        "stroke angle [deg]",
        &[
            Series::gapped_line(
                "dynamics",
                t_ms.iter()
                    .zip(&th.theta_rad)
                    .map(|(t, a)| (*t, Some(deg(*a))))
                    .collect(),
            ),
            Series::gapped_line(
                "kinematics",
                t_ms.iter()
                    .zip(&th.kinematic_rad)
                    .map(|(t, a)| (*t, Some(deg(*a))))
                    .collect(),
            ),
        ],
    )?;
    pb.inc(1);
    let dyn_series = vec![
        Series::gapped_line("max", sweep(&|c| c.dynamic.map(|s| deg(s.left.max_rad)))),
        Series::gapped_line("min", sweep(&|c| c.dynamic.map(|s| deg(s.left.min_rad)))),
        Series::gapped_line("mean", sweep(&|c| c.dynamic.map(|s| deg(s.left.mean_rad)))),
        Series::gapped_line(
            "total",
            sweep(&|c| c.dynamic.map(|s| deg(s.left.total_rad))),
        ),
    ];
    plots::chart(
        &out.join("fig8_dynamic_stats_80hz.png"),
        &Look::FIGURE,
        "Fig. 8: dynamic stroke at 80 Hz",
        "delta2 [um]",
        "[deg]",
        &dyn_series,
    )?;
    pb.inc(1);
    let fig9: Vec<Series> = pred
        .fig9
        .iter()
        .map(|s| {
            Series::gapped_line(
                format!("delta2 = {:.0} um", s.delta2_m / UM),
                s.frequency_hz
                    .iter()
                    .zip(&s.total_rad)
                    .map(|(f, v)| (*f, v.map(deg)))
                    .collect(),
            )
        })
        .collect();
    plots::chart(
        &out.join("fig9_frequency_response.png"),
        &Look::FIGURE,
        "Fig. 9: total stroke vs drive frequency",
        "frequency [Hz]",
        "total stroke [deg]",
        &fig9,
    )?;
    pb.inc(1);
    plots::chart(
        &out.join("fig10_lift_yaw_80hz.png"),
        &Look::FIGURE,
        "Fig. 10: one wing's lift [mN] and yaw torque [mN mm], delta3 = 0",
        "delta2 [um]",
        "mN | mN mm",
        &[
            Series::gapped_line(
                "left lift [mN]",
                sweep(&|c| c.dynamic.map(|s| s.left_lift_n * 1e3)),
            ),
            Series::gapped_line(
                "yaw torque [mN mm]",
                sweep(&|c| c.dynamic.map(|s| s.torque_yaw_nm * 1e6)),
            ),
        ],
    )?;
    pb.finish_and_clear();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduce_writes_targets_and_every_figure_csv() {
        let dir = tempfile::tempdir().expect("tempdir");
        run(Args {
            out: dir.path().to_path_buf(),
            json: false,
            calibrate: false,
            no_plots: true,
        })
        .expect("reproduce");
        let text = fs::read_to_string(dir.path().join("targets.json")).expect("targets.json");
        let v: serde_json::Value = serde_json::from_str(&text).expect("json");
        let rows = v.as_array().expect("array");
        assert_eq!(rows.len(), 2 * 19);
        for key in [
            "preset",
            "name",
            "paper",
            "model",
            "deviation",
            "tolerance",
            "pass",
        ] {
            assert!(rows.iter().all(|r| r.get(key).is_some()), "{key}");
        }
        for f in [
            "fig4_control_power.csv",
            "fig5a_stroke_vs_delta1.csv",
            "fig5b_fig8_fig10_control_sweep_80hz.csv",
            "fig7_time_history_80hz.csv",
            "fig9_frequency_response.csv",
            "table3_80hz.csv",
            "table4_1hz.csv",
            "targets.md",
        ] {
            let body = fs::read_to_string(dir.path().join(f)).expect(f);
            assert!(body.lines().count() > 2, "{f}");
        }
    }
}
