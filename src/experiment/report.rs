//! The results folder of a run, rebuilt from the bag alone: `torque_map.csv`,
//! `torque_map.json` (the controller's file format), `analysis.json`, PNG plots and
//! `report.md` with the measured numbers beside the paper's and the model's.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use fly_node::torque_map::MapFile as _;

use super::analysis::{self, PointResult, Run, SectionRole};
use crate::plots::{self, Look, Series};

const DEG: f64 = 180.0 / std::f64::consts::PI;

/// What was written.
#[derive(Debug, Clone, Default)]
pub struct Written {
    pub report: PathBuf,
    pub torque_map_csv: PathBuf,
    /// None when the run has no yaw and pitch characterization (or the map is not invertible).
    pub torque_map_json: Option<PathBuf>,
    pub plots: Vec<PathBuf>,
    /// Why the map file was not written.
    pub map_problem: Option<String>,
}

/// One comparison row: measured (with spread), model, paper.
struct Cmp {
    what: String,
    unit: &'static str,
    paper: Option<f64>,
    measured: Option<(f64, f64)>,
    model: Option<f64>,
}

fn fmt_opt(x: Option<f64>, prec: usize) -> String {
    x.filter(|v| v.is_finite())
        .map_or("-".into(), |v| format!("{v:.prec$}"))
}

fn at<'a>(pts: &[&'a PointResult], f: fn(&PointResult) -> f64, v: f64) -> Option<&'a PointResult> {
    pts.iter().copied().find(|p| (f(p) - v).abs() < 1e-9)
}

/// Peak of y(x) with a parabola through the largest sample and its neighbours.
pub fn peak(xy: &[(f64, f64)]) -> Option<f64> {
    let k = (0..xy.len()).max_by(|&a, &b| xy[a].1.total_cmp(&xy[b].1))?;
    if k == 0 || k + 1 == xy.len() {
        return Some(xy[k].0);
    }
    let ((x0, y0), (x1, y1), (x2, y2)) = (xy[k - 1], xy[k], xy[k + 1]);
    let d = (x0 - x1) * (x0 - x2) * (x1 - x2);
    let a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / d;
    let b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / d;
    if a >= 0.0 || !a.is_finite() {
        return Some(x1);
    }
    Some((-b / (2.0 * a)).clamp(x0, x2))
}

fn comparisons(run: &Run) -> Vec<Cmp> {
    let mut out = Vec::new();
    let d2 = |p: &PointResult| p.inputs.delta2_m;
    let total = |p: &PointResult| (p.left.total_rad.mean * DEG, p.left.total_rad.std * DEG);
    let mtotal = |p: &PointResult| p.model.map(|m| m.left_total_rad * DEG);
    if let Some((name, pts)) = analysis::section_with(run, SectionRole::Delta2) {
        for (v, paper, label) in [(100e-6, 119.0, "+100"), (-100e-6, 144.0, "-100")] {
            if let Some(p) = at(&pts, d2, v) {
                out.push(Cmp {
                    what: format!(
                        "Table III: left total stroke, delta2 = {label} um, {:.0} Hz (`{name}`)",
                        p.inputs.frequency_hz
                    ),
                    unit: "deg",
                    paper: Some(paper),
                    measured: Some(total(p)),
                    model: mtotal(p),
                });
            }
        }
        if let (Some(a), Some(b)) = (at(&pts, d2, 100e-6), at(&pts, d2, -100e-6)) {
            let s = (a.left.total_rad.sem().hypot(b.left.total_rad.sem())) * DEG;
            out.push(Cmp {
                what: "Table III / Fig. 8: change of total stroke over +-100 um".into(),
                unit: "deg",
                paper: Some(25.0),
                measured: Some((total(b).0 - total(a).0, s)),
                model: mtotal(b).zip(mtotal(a)).map(|(x, y)| x - y),
            });
            out.push(Cmp {
                what: "Fig. 8: change of mean stroke over +-100 um ('very small')".into(),
                unit: "deg",
                paper: Some(0.0),
                measured: Some((
                    (a.left.mean_rad.mean - b.left.mean_rad.mean) * DEG,
                    a.left.mean_rad.sem().hypot(b.left.mean_rad.sem()) * DEG,
                )),
                model: a
                    .model
                    .zip(b.model)
                    .map(|(x, y)| (x.left_mean_rad - y.left_mean_rad) * DEG),
            });
        }
        if let Some(p) = at(&pts, d2, 0.0) {
            out.push(Cmp {
                what: "Section III / Fig. 10: total lift at delta2 = delta3 = 0".into(),
                unit: "mN",
                paper: Some(1.2),
                measured: Some((p.lift_n.mean * 1e3, p.lift_n.std * 1e3)),
                model: p.model.map(|m| m.lift_n * 1e3),
            });
        }
        let maxyaw = pts.iter().max_by(|a, b| {
            a.torque_yaw_nm
                .mean
                .abs()
                .total_cmp(&b.torque_yaw_nm.mean.abs())
        });
        if let Some(p) = maxyaw {
            out.push(Cmp {
                what: format!(
                    "Fig. 10b: largest |yaw torque| over the sweep (at delta2 = {:.0} um)",
                    p.inputs.delta2_m * 1e6
                ),
                unit: "mN mm",
                paper: Some(1.7),
                measured: Some((p.torque_yaw_nm.mean.abs() * 1e6, p.torque_yaw_nm.std * 1e6)),
                model: p.model.map(|m| m.torque_yaw_nm.abs() * 1e6),
            });
        }
    }
    if let Some((name, pts)) = analysis::section_with(run, SectionRole::QuasiStatic) {
        for (v, paper, label) in [(100e-6, 101.0, "+100"), (-100e-6, 134.0, "-100")] {
            if let Some(p) = at(&pts, d2, v) {
                out.push(Cmp {
                    what: format!(
                        "Table IV: left total stroke, delta2 = {label} um, {} Hz (`{name}`)",
                        p.inputs.frequency_hz
                    ),
                    unit: "deg",
                    paper: Some(paper),
                    measured: Some(total(p)),
                    model: mtotal(p),
                });
            }
        }
    }
    if let Some((name, pts)) = analysis::section_with(run, SectionRole::Frequency) {
        for (v, paper) in [(-100e-6, 55.0), (0.0, 80.0), (100e-6, 100.0)] {
            let mut sel: Vec<&PointResult> = pts
                .iter()
                .copied()
                .filter(|p| (p.inputs.delta2_m - v).abs() < 1e-9)
                .collect();
            if sel.len() < 3 {
                continue;
            }
            sel.sort_by(|a, b| a.inputs.frequency_hz.total_cmp(&b.inputs.frequency_hz));
            let meas: Vec<(f64, f64)> = sel
                .iter()
                .map(|p| (p.inputs.frequency_hz, p.left.total_rad.mean))
                .collect();
            let model: Option<Vec<(f64, f64)>> = sel
                .iter()
                .map(|p| p.model.map(|m| (p.inputs.frequency_hz, m.left_total_rad)))
                .collect();
            let step = sel[1].inputs.frequency_hz - sel[0].inputs.frequency_hz;
            out.push(Cmp {
                what: format!(
                    "Fig. 9: resonance (largest total stroke), delta2 = {:.0} um (`{name}`; grid {step:.0} Hz)",
                    v * 1e6
                ),
                unit: "Hz",
                paper: Some(paper),
                measured: peak(&meas).map(|f| (f, f64::NAN)),
                model: model.as_deref().and_then(peak),
            });
        }
    }
    out
}

/// Writes every output of `run` into `out`.
pub fn write_all(run: &Run, out: &Path) -> Result<Written> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut w = Written {
        report: out.join("report.md"),
        torque_map_csv: out.join("torque_map.csv"),
        ..Default::default()
    };
    std::fs::write(&w.torque_map_csv, analysis::torque_map_csv(run))
        .with_context(|| format!("writing {}", w.torque_map_csv.display()))?;
    let map = analysis::torque_map(run);
    match &map {
        Ok(m) => {
            let p = out.join("torque_map.json");
            m.save(&p)?;
            w.torque_map_json = Some(p);
        }
        Err(e) => w.map_problem = Some(format!("{e:#}")),
    }
    let json = serde_json::to_string_pretty(run)?;
    std::fs::write(out.join("analysis.json"), json)?;
    w.plots = plots(run, out)?;
    let md = markdown(run, &w, map.as_ref().ok());
    std::fs::write(&w.report, md).with_context(|| format!("writing {}", w.report.display()))?;
    Ok(w)
}

fn plots(run: &Run, out: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let um = |p: &PointResult| p.inputs.delta2_m * 1e6;
    if let Some((name, mut pts)) = analysis::section_with(run, SectionRole::Delta2) {
        pts.sort_by(|a, b| a.inputs.delta2_m.total_cmp(&b.inputs.delta2_m));
        let stat = |f: fn(&PointResult) -> (f64, f64)| -> Vec<(f64, f64, f64)> {
            pts.iter()
                .map(|p| {
                    let (m, s) = f(p);
                    (um(p), m * DEG, s * DEG)
                })
                .collect()
        };
        let model = |f: fn(&analysis::Prediction) -> f64| -> Vec<(f64, f64)> {
            pts.iter()
                .filter_map(|p| p.model.map(|m| (um(p), f(&m) * DEG)))
                .collect()
        };
        let p = out.join("stroke_vs_delta2.png");
        plots::chart(
            &p,
            &Look::REPORT,
            &format!("Left wing stroke vs delta2 (Figs. 8/14), section {name}"),
            "delta2 [um]",
            "stroke angle [deg]",
            &[
                Series::points(
                    "total (measured)",
                    stat(|p| (p.left.total_rad.mean, p.left.total_rad.std)),
                ),
                Series::points("max", stat(|p| (p.left.max_rad.mean, p.left.max_rad.std))),
                Series::points(
                    "mean",
                    stat(|p| (p.left.mean_rad.mean, p.left.mean_rad.std)),
                ),
                Series::points("min", stat(|p| (p.left.min_rad.mean, p.left.min_rad.std))),
                Series::line("total (model)", model(|m| m.left_total_rad)),
                Series::line("max (model)", model(|m| m.left_max_rad)),
                Series::line("mean (model)", model(|m| m.left_mean_rad)),
                Series::line("min (model)", model(|m| m.left_min_rad)),
            ],
        )?;
        files.push(p);
        let p = out.join("lift_yaw_vs_delta2.png");
        let lift: Vec<_> = pts
            .iter()
            .map(|p| (um(p), p.lift_n.mean * 1e3, p.lift_n.std * 1e3))
            .collect();
        let yaw: Vec<_> = pts
            .iter()
            .map(|p| (um(p), p.torque_yaw_nm.mean * 1e6, p.torque_yaw_nm.std * 1e6))
            .collect();
        plots::chart(
            &p,
            &Look::REPORT,
            &format!("Lift [mN] and yaw torque [mN mm] vs delta2 (Fig. 10), section {name}"),
            "delta2 [um]",
            "lift [mN] / yaw torque [mN mm]",
            &[
                Series::points("lift (measured)", lift),
                Series::points("yaw torque (measured)", yaw),
                Series::line(
                    "lift (model)",
                    pts.iter()
                        .filter_map(|p| p.model.map(|m| (um(p), m.lift_n * 1e3)))
                        .collect(),
                ),
                Series::line(
                    "yaw torque (model)",
                    pts.iter()
                        .filter_map(|p| p.model.map(|m| (um(p), m.torque_yaw_nm * 1e6)))
                        .collect(),
                ),
            ],
        )?;
        files.push(p);
    }
    if let Some((name, mut pts)) = analysis::section_with(run, SectionRole::Offset) {
        pts.sort_by(|a, b| a.inputs.offset_m.total_cmp(&b.inputs.offset_m));
        let x = |p: &PointResult| p.inputs.offset_m * 1e6;
        let p = out.join("pitch_vs_offset.png");
        plots::chart(
            &p,
            &Look::REPORT,
            &format!("Pitch torque vs power DC offset, section {name}"),
            "power offset [um]",
            "pitch torque [mN mm]",
            &[
                Series::points(
                    "measured",
                    pts.iter()
                        .map(|p| {
                            (
                                x(p),
                                p.torque_pitch_nm.mean * 1e6,
                                p.torque_pitch_nm.std * 1e6,
                            )
                        })
                        .collect(),
                ),
                Series::line(
                    "model",
                    pts.iter()
                        .filter_map(|p| p.model.map(|m| (x(p), m.torque_pitch_nm * 1e6)))
                        .collect(),
                ),
            ],
        )?;
        files.push(p);
    }
    if let Some((name, pts)) = analysis::section_with(run, SectionRole::Frequency) {
        let mut d2s: Vec<f64> = pts.iter().map(|p| p.inputs.delta2_m).collect();
        d2s.sort_by(f64::total_cmp);
        d2s.dedup();
        let mut series = Vec::new();
        for v in &d2s {
            let mut sel: Vec<&PointResult> = pts
                .iter()
                .copied()
                .filter(|p| p.inputs.delta2_m == *v)
                .collect();
            sel.sort_by(|a, b| a.inputs.frequency_hz.total_cmp(&b.inputs.frequency_hz));
            series.push(Series::points(
                format!("delta2 = {:.0} um", v * 1e6),
                sel.iter()
                    .map(|p| {
                        (
                            p.inputs.frequency_hz,
                            p.left.total_rad.mean * DEG,
                            p.left.total_rad.std * DEG,
                        )
                    })
                    .collect(),
            ));
            series.push(Series::line(
                format!("model, {:.0} um", v * 1e6),
                sel.iter()
                    .filter_map(|p| {
                        p.model
                            .map(|m| (p.inputs.frequency_hz, m.left_total_rad * DEG))
                    })
                    .collect(),
            ));
        }
        let p = out.join("frequency_response.png");
        plots::chart(
            &p,
            &Look::REPORT,
            &format!("Left total stroke vs drive frequency (Fig. 9), section {name}"),
            "frequency [Hz]",
            "total stroke [deg]",
            &series,
        )?;
        files.push(p);
    }
    for l in &run.loops {
        let p = out.join(format!("steps_{}.png", l.section));
        let s = |k: usize| {
            l.samples
                .iter()
                .map(|r| (r[0], r[k] * 1e6))
                .collect::<Vec<_>>()
        };
        plots::chart(
            &p,
            &Look::REPORT,
            &format!(
                "Torque steps, section {} (feedforward {}, {})",
                l.section, l.feedforward, l.mode
            ),
            "time [s]",
            "torque [mN mm]",
            &[
                Series::line("yaw setpoint", s(1)),
                Series::line("yaw measured", s(3)),
                Series::line("pitch setpoint", s(2)),
                Series::line("pitch measured", s(4)),
            ],
        )?;
        files.push(p);
    }
    Ok(files)
}

fn markdown(
    run: &Run,
    w: &Written,
    map: Option<&fly_cores::controller::torque_map::TorqueMap>,
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Experiment report: `{}`\n", run.plan);
    let mut status = if run.complete && run.plant_model_failures == 0 {
        "complete".to_string()
    } else if run.complete {
        "**plant failed**: the schedule ran to its end".to_string()
    } else if let Some(r) = &run.aborted {
        format!("**stopped early**: {r}")
    } else {
        "**incomplete** (no plan-end mark: the run was killed)".to_string()
    };
    if run.plant_model_failures > 0 {
        let _ = write!(
            status,
            ", but fly_plant's model failed {} times (each reset the wings, e.g. driven past the linkage singularity; its `/diagnostics` `model_failures`): the strokes around them are not the fly's",
            run.plant_model_failures
        );
    }
    if run.drive_reach_clamps > 0 {
        let _ = write!(
            status,
            "; fly_drive clamped {} commands to the linkage's reach (`reach_clamps`)",
            run.drive_reach_clamps
        );
    }
    let _ = writeln!(
        s,
        "Status: {status}. Completed points: {} (started but not completed: {}). Strokes recorded: {} ({} flagged invalid by the estimator). Namespace `{}`. Clock mode `{}`{}.\n",
        run.points.len(),
        run.incomplete_points,
        run.strokes_total,
        run.strokes_invalid,
        run.namespace,
        run.clock_mode,
        if run.clock_mode == "lockstep" {
            " (one stand time: another run of the plan gives this report again)"
        } else {
            " (paced by the wall clock: runs differ)"
        }
    );
    for d in &run.damage {
        let _ = writeln!(s, "- bag damage: {d}");
    }
    let _ = writeln!(
        s,
        "Everything here is rebuilt from the bag alone (`flystand report BAG`). Measured values are means over the measured strokes of each point, +- the standard deviation over those strokes (spread, not the error of the mean). Model values are `fly_model::steady_state` with the stand's fly (the plan's `plant.model_preset`, here `{}`) at the same inputs.\n",
        run.plant_preset
    );
    let _ = writeln!(s, "## Paper, model and measurement\n");
    let _ = writeln!(s, "| quantity | unit | paper | model | measured (+- spread) | measured - paper | measured - model |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for c in comparisons(run) {
        let m = c.measured.map(|(v, e)| {
            if e.is_finite() {
                format!("{v:.3} +- {e:.3}")
            } else {
                format!("{v:.3}")
            }
        });
        let dp = c.measured.zip(c.paper).map(|(m, p)| m.0 - p);
        let dm = c.measured.zip(c.model).map(|(m, p)| m.0 - p);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} |",
            c.what,
            c.unit,
            fmt_opt(c.paper, 2),
            fmt_opt(c.model, 3),
            m.unwrap_or("-".into()),
            fmt_opt(dp, 3),
            fmt_opt(dm, 3)
        );
    }
    let _ = writeln!(s, "\nRows appear for the sections the plan ran (a delta2 sweep at the drive frequency, a quasi-static section, a frequency sweep).\n");
    let _ = writeln!(s, "## Torque map\n");
    let _ = writeln!(
        s,
        "All open-loop points: `{}`.",
        w.torque_map_csv
            .file_name()
            .map(|f| f.to_string_lossy().to_string())
            .unwrap_or_default()
    );
    match (map, &w.map_problem) {
        (Some(m), _) => {
            let (ylo, yhi) = m.yaw.torque_range_nm();
            let (plo, phi) = m.pitch.torque_range_nm();
            let _ = writeln!(
                s,
                "The controller's map file `torque_map.json` ({:?} yaw, {} Hz, {:.0} um): yaw {:.3} .. {:.3} mN mm over {} points, pitch {:.3} .. {:.3} mN mm over {} points (the longest monotone run through 0 of each sweep). Load it with `-p torque_map_file:=<path>` on fly_controller.\n",
                m.differential,
                m.frequency_hz,
                m.amplitude_m * 1e6,
                ylo * 1e6,
                yhi * 1e6,
                m.yaw.inputs_m().len(),
                plo * 1e6,
                phi * 1e6,
                m.pitch.inputs_m().len()
            );
        }
        (None, Some(p)) => {
            let _ = writeln!(s, "No controller map file: {p}.\n");
        }
        _ => {}
    }
    if !run.loops.is_empty() {
        let _ = writeln!(s, "## Closed-loop torque steps\n");
        let _ = writeln!(s, "| section | feedforward | mode | RMS error yaw, all strokes [mN mm] | pitch, all | yaw, after the loop delay | pitch, after the delay | yaw, settled window | pitch, settled window | strokes to within 10 % (mean) |");
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
        for l in &run.loops {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.1} |",
                l.section,
                l.feedforward,
                l.mode,
                l.rms_all_yaw_nm * 1e6,
                l.rms_all_pitch_nm * 1e6,
                l.rms_after_delay_yaw_nm * 1e6,
                l.rms_after_delay_pitch_nm * 1e6,
                l.rms_settled_yaw_nm * 1e6,
                l.rms_settled_pitch_nm * 1e6,
                l.mean_settle_strokes
            );
        }
        // Per controller mode: the model-only feedforward against the measured map.
        for a in run.loops.iter().filter(|l| l.feedforward == "model") {
            let Some(b) = run
                .loops
                .iter()
                .find(|l| l.feedforward == "measured" && l.mode == a.mode)
            else {
                continue;
            };
            let all = |l: &analysis::LoopTrace| l.rms_all_yaw_nm.hypot(l.rms_all_pitch_nm);
            let late = |l: &analysis::LoopTrace| {
                l.rms_after_delay_yaw_nm.hypot(l.rms_after_delay_pitch_nm)
            };
            let set = |l: &analysis::LoopTrace| l.rms_settled_yaw_nm.hypot(l.rms_settled_pitch_nm);
            let verdict = |ea: f64, eb: f64| {
                if eb < ea {
                    format!(
                        "the measured map improves it by {:.0} %",
                        100.0 * (1.0 - eb / ea)
                    )
                } else {
                    "the measured map does NOT improve it here".to_string()
                }
            };
            let _ = writeln!(
                s,
                "\nMode `{}` (RMS tracking error, yaw and pitch combined, mN mm): model-only feedforward `{}` {:.4} over all strokes, {:.4} after the loop delay (from stroke {} of each step), {:.4} settled; measured torque map `{}` {:.4}, {:.4}, {:.4}. All strokes: {}. After the delay: {}. Settled: {}.",
                a.mode,
                a.section,
                all(a) * 1e6,
                late(a) * 1e6,
                analysis::LOOP_DELAY_STROKES + 1,
                set(a) * 1e6,
                b.section,
                all(b) * 1e6,
                late(b) * 1e6,
                set(b) * 1e6,
                verdict(all(a), all(b)),
                verdict(late(a), late(b)),
                verdict(set(a), set(b)),
            );
        }
        if let Some((floor, n)) =
            map.and_then(|m| analysis::measurement_floor_nm(&run.points, m.frequency_hz))
        {
            let _ = writeln!(
                s,
                "\nMeasurement floor: the spread over strokes of yaw and pitch torque combined at a fixed input is {:.4} mN mm (median over the {n} open-loop points at the map's frequency). A settled error near it is set by the sensor and the estimator, not by the map.",
                floor * 1e6
            );
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "\n## Points\n");
    let _ = writeln!(s, "| section | # | f [Hz] | offset [um] | delta2 [um] | delta3 [um] | settled (strokes) | n | left total [deg] | model | right total [deg] | lift [mN] | model | yaw [mN mm] | model | pitch [mN mm] | model |");
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for p in run.points.iter().filter(|p| p.inputs.is_open_loop()) {
        let i = &p.inputs;
        let m = p.model;
        let _ = writeln!(
            s,
            "| {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {} ({}) | {} | {:.2} +- {:.2} | {} | {:.2} +- {:.2} | {:.4} +- {:.4} | {} | {:.4} +- {:.4} | {} | {:.4} +- {:.4} | {} |",
            p.section,
            p.index,
            i.frequency_hz,
            i.offset_m * 1e6,
            i.delta2_m * 1e6,
            i.delta3_m * 1e6,
            if p.settled { "yes" } else { "**no**" },
            p.settle_strokes,
            p.lift_n.n,
            p.left.total_rad.mean * DEG,
            p.left.total_rad.std * DEG,
            fmt_opt(m.map(|m| m.left_total_rad * DEG), 2),
            p.right.total_rad.mean * DEG,
            p.right.total_rad.std * DEG,
            p.lift_n.mean * 1e3,
            p.lift_n.std * 1e3,
            fmt_opt(m.map(|m| m.lift_n * 1e3), 4),
            p.torque_yaw_nm.mean * 1e6,
            p.torque_yaw_nm.std * 1e6,
            fmt_opt(m.map(|m| m.torque_yaw_nm * 1e6), 4),
            p.torque_pitch_nm.mean * 1e6,
            p.torque_pitch_nm.std * 1e6,
            fmt_opt(m.map(|m| m.torque_pitch_nm * 1e6), 4),
        );
    }
    let _ = writeln!(s, "\n## Plots\n");
    for p in &w.plots {
        if let Some(f) = p.file_name() {
            let f = f.to_string_lossy();
            let _ = writeln!(s, "![{f}]({f})");
        }
    }
    if !run.plan_yaml.is_empty() {
        let _ = writeln!(
            s,
            "\n## Plan (from the bag)\n\n```yaml\n{}\n```",
            run.plan_yaml.trim_end()
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use fly_msgs::fly::{ExperimentEvent, StrokeEstimate, WingStroke};
    use fly_recorder::{BagWriter, WriterOptions};

    /// Small seeded generator (xorshift64*), normal deviates by Box-Muller.
    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        }
        fn normal(&mut self) -> f64 {
            let (a, b) = (self.uniform(), self.uniform());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        }
    }

    const YAW_NOISE: f64 = 0.05e-6;

    /// A bag as the runner and the stand would leave it: marks plus strokes whose values are
    /// the model's steady state plus noise (yaw and pitch torque noise 0.05 uN m).
    fn synthetic_bag(dir: &Path, complete: bool) -> Vec<(String, analysis::Inputs)> {
        let mut w = BagWriter::create(dir, WriterOptions::default()).unwrap();
        let ev = w
            .add_topic(fly_recorder::topics::spec_for(
                &fly_msgs::topics::EXPERIMENT_EVENT,
                "/fly",
            ))
            .unwrap();
        let st = w
            .add_topic(fly_recorder::topics::spec_for(
                &fly_msgs::topics::STROKE,
                "/fly",
            ))
            .unwrap();
        let mut rng = Rng(0x1234_5678_9abc_def1);
        let mut t_ns: u64 = 1_000_000_000;
        let mut cycle = 0u64;
        let nan = f64::NAN;
        let put_event = |w: &mut BagWriter,
                         t: u64,
                         kind: u8,
                         section: &str,
                         i: u32,
                         inp: &analysis::Inputs,
                         detail: String| {
            let e = ExperimentEvent {
                kind,
                plan: "synthetic".into(),
                section: section.into(),
                point_index: i,
                power_frequency_hz: inp.frequency_hz,
                power_amplitude_m: inp.amplitude_m,
                power_offset_m: inp.offset_m,
                delta2_m: inp.delta2_m,
                delta3_m: inp.delta3_m,
                setpoint_yaw_nm: inp.setpoint_yaw_nm,
                setpoint_pitch_nm: inp.setpoint_pitch_nm,
                detail,
                ..Default::default()
            };
            w.write(ev, t, t, &fly_msgs::encode(&e).unwrap()).unwrap();
        };
        let none = analysis::Inputs {
            frequency_hz: nan,
            amplitude_m: nan,
            offset_m: nan,
            delta2_m: nan,
            delta3_m: nan,
            setpoint_yaw_nm: nan,
            setpoint_pitch_nm: nan,
        };
        put_event(
            &mut w,
            t_ns,
            ExperimentEvent::KIND_PLAN_START,
            "",
            0,
            &none,
            "name: synthetic\n".into(),
        );
        let mut points = Vec::new();
        let open = |d2: f64, off: f64| analysis::Inputs {
            frequency_hz: 80.0,
            amplitude_m: 300e-6,
            offset_m: off,
            delta2_m: d2,
            delta3_m: 0.0,
            setpoint_yaw_nm: nan,
            setpoint_pitch_nm: nan,
        };
        for d2 in [-100e-6, 0.0, 100e-6] {
            points.push(("yaw_delta2".to_string(), open(d2, 0.0)));
        }
        for off in [-50e-6, 0.0, 50e-6] {
            points.push(("pitch_offset".to_string(), open(0.0, off)));
        }
        let sections: Vec<String> = vec!["yaw_delta2".into(), "pitch_offset".into()];
        for sec in &sections {
            let pts: Vec<_> = points.iter().filter(|p| &p.0 == sec).cloned().collect();
            for (i, (_, inp)) in pts.iter().enumerate() {
                let m = analysis::predict(&fly_model::FlyParams::paper(), inp).unwrap();
                put_event(
                    &mut w,
                    t_ns,
                    ExperimentEvent::KIND_POINT_START,
                    sec,
                    i as u32,
                    inp,
                    String::new(),
                );
                let first = cycle + 5;
                for k in 0..25u64 {
                    t_ns += 12_500_000;
                    let stroke = StrokeEstimate {
                        cycle,
                        frequency_hz: 80.0,
                        left: WingStroke {
                            total_rad: m.left_total_rad + 0.002 * rng.normal(),
                            mean_rad: m.left_mean_rad + 0.002 * rng.normal(),
                            max_rad: m.left_max_rad,
                            min_rad: m.left_min_rad,
                            phase_rad: 0.0,
                        },
                        right: WingStroke {
                            total_rad: m.right_total_rad,
                            mean_rad: m.right_mean_rad,
                            ..Default::default()
                        },
                        lift_n: m.lift_n + 1e-6 * rng.normal(),
                        torque_yaw_nm: m.torque_yaw_nm + YAW_NOISE * rng.normal(),
                        torque_pitch_nm: m.torque_pitch_nm + YAW_NOISE * rng.normal(),
                        valid: k != 10, // one invalid stroke in the window, left out
                        ..Default::default()
                    };
                    w.write(st, t_ns, t_ns, &fly_msgs::encode(&stroke).unwrap())
                        .unwrap();
                    cycle += 1;
                }
                let marks = analysis::Marks {
                    settled: true,
                    settle_strokes: 5,
                    hold_first_cycle: first - 5,
                    first_cycle: first,
                    last_cycle: cycle - 1,
                };
                put_event(
                    &mut w,
                    t_ns,
                    ExperimentEvent::KIND_POINT_END,
                    sec,
                    i as u32,
                    inp,
                    marks.detail(),
                );
            }
        }
        // A started point that never ended (interrupted run).
        put_event(
            &mut w,
            t_ns,
            ExperimentEvent::KIND_POINT_START,
            "extra",
            0,
            &open(50e-6, 0.0),
            String::new(),
        );
        if complete {
            put_event(
                &mut w,
                t_ns,
                ExperimentEvent::KIND_PLAN_END,
                "",
                0,
                &none,
                String::new(),
            );
        }
        w.finish().unwrap();
        points
    }

    #[test]
    fn a_run_in_which_the_plant_failed_is_not_reported_complete() {
        use fly_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
        let tmp = tempfile::tempdir().unwrap();
        let bag = tmp.path().join("bag");
        let mut w = BagWriter::create(&bag, WriterOptions::default()).unwrap();
        let ev = w
            .add_topic(fly_recorder::topics::spec_for(
                &fly_msgs::topics::EXPERIMENT_EVENT,
                "/fly",
            ))
            .unwrap();
        let diag = w
            .add_topic(fly_recorder::topics::spec_for(
                &fly_msgs::topics::DIAGNOSTICS,
                "/fly",
            ))
            .unwrap();
        for (t, kind) in [
            (1u64, ExperimentEvent::KIND_PLAN_START),
            (3, ExperimentEvent::KIND_PLAN_END),
        ] {
            let e = ExperimentEvent {
                kind,
                plan: "p".into(),
                detail: "name: p\n".into(),
                ..Default::default()
            };
            w.write(ev, t, t, &fly_msgs::encode(&e).unwrap()).unwrap();
        }
        let status = |name: &str, key: &str, v: &str| DiagnosticStatus {
            name: name.into(),
            values: vec![KeyValue {
                key: key.into(),
                value: v.into(),
            }],
            ..Default::default()
        };
        for (t, failures) in [(2u64, "23"), (4, "0")] {
            let a = DiagnosticArray {
                status: vec![
                    status("fly_plant", "model_failures", failures),
                    status("fly_drive", "reach_clamps", "5"),
                ],
                ..Default::default()
            };
            w.write(diag, t, t, &fly_msgs::encode(&a).unwrap()).unwrap();
        }
        w.finish().unwrap();
        let run = analysis::analyse(&bag, false).unwrap();
        assert!(run.complete);
        assert_eq!((run.plant_model_failures, run.drive_reach_clamps), (23, 5));
        let md = markdown(&run, &Written::default(), None);
        let line = md.lines().find(|l| l.starts_with("Status:")).unwrap();
        assert!(
            line.contains("**plant failed**")
                && line.contains("failed 23 times")
                && line.contains("clamped 5 commands")
                && !line.starts_with("Status: complete"),
            "{line}"
        );
    }

    #[test]
    fn report_from_a_bag_matches_the_inputs_and_rebuilds_the_same_map() {
        let tmp = tempfile::tempdir().unwrap();
        let bag = tmp.path().join("bag");
        let points = synthetic_bag(&bag, false);
        let run = analysis::analyse(&bag, true).unwrap();
        assert_eq!(run.points.len(), points.len());
        assert_eq!(run.incomplete_points, 1);
        assert!(!run.complete);
        for (p, (sec, inp)) in run.points.iter().zip(&points) {
            assert_eq!(&p.section, sec);
            assert_eq!(p.inputs.delta2_m, inp.delta2_m);
            assert_eq!(p.invalid_strokes, 1);
            assert_eq!(p.torque_yaw_nm.n, 19);
            let m = p.model.expect("model prediction");
            // Measured means equal the model within 4 standard errors of the added noise.
            let tol = 4.0 * YAW_NOISE / (19f64).sqrt();
            assert!(
                (p.torque_yaw_nm.mean - m.torque_yaw_nm).abs() < tol,
                "{p:?}"
            );
            assert!(
                (p.torque_pitch_nm.mean - m.torque_pitch_nm).abs() < tol,
                "{p:?}"
            );
            assert!((p.left.total_rad.mean - m.left_total_rad).abs() < 4.0 * 0.002 / 19f64.sqrt());
            assert!(p.torque_yaw_nm.std > 0.5 * YAW_NOISE && p.torque_yaw_nm.std < 1.5 * YAW_NOISE);
        }
        assert_eq!(
            analysis::role(&run, "yaw_delta2"),
            analysis::SectionRole::Delta2
        );
        assert_eq!(
            analysis::role(&run, "pitch_offset"),
            analysis::SectionRole::Offset
        );
        let out = tmp.path().join("out");
        let w = write_all(&run, &out).unwrap();
        let map_path = w.torque_map_json.clone().expect("map written");
        let map = fly_cores::controller::torque_map::TorqueMap::load(&map_path).unwrap();
        assert_eq!(map.yaw.inputs_m().len(), 3);
        assert_eq!(
            map.differential,
            fly_cores::controller::torque_map::Differential::OneSided
        );
        // The map's yaw torques are the measured means.
        for (x, y) in map.yaw.inputs_m().iter().zip(map.yaw.torques_nm()) {
            let p = run
                .points
                .iter()
                .find(|p| p.section == "yaw_delta2" && p.inputs.delta2_m == *x)
                .unwrap();
            assert!(
                (*y - p.torque_yaw_nm.mean).abs() <= 1e-12 * y.abs(),
                "{y} vs {p:?}"
            );
        }
        let md = std::fs::read_to_string(&w.report).unwrap();
        assert!(
            md.contains("Table III: left total stroke, delta2 = +100 um"),
            "{md}"
        );
        assert!(md.contains("**incomplete**"), "{md}");
        // The floor is the spread the synthetic strokes were given (yaw and pitch noise).
        let (floor, n) = analysis::measurement_floor_nm(&run.points, 80.0).expect("floor");
        let want = YAW_NOISE.hypot(YAW_NOISE);
        assert!(
            n >= 3 && floor > 0.7 * want && floor < 1.3 * want,
            "{floor:e} over {n}"
        );
        assert!(analysis::measurement_floor_nm(&run.points, 120.0).is_none());
        assert!(md.contains("started but not completed: 1"), "{md}");
        let csv = std::fs::read_to_string(&w.torque_map_csv).unwrap();
        assert_eq!(csv.lines().count(), 1 + points.len());
        assert!(csv
            .lines()
            .next()
            .unwrap()
            .starts_with("section,point,role"));
        assert!(w.plots.len() >= 3);
        for p in &w.plots {
            let bytes = std::fs::read(p).unwrap();
            assert_eq!(&bytes[1..4], b"PNG", "{}", p.display());
        }
        // Rebuilding from the same bag writes the same map.
        let again = write_all(
            &analysis::analyse(&bag, false).unwrap(),
            &tmp.path().join("again"),
        )
        .unwrap();
        assert_eq!(
            std::fs::read_to_string(again.torque_map_json.unwrap()).unwrap(),
            std::fs::read_to_string(map_path).unwrap()
        );
    }

    #[test]
    fn peak_interpolates_a_parabola() {
        let xy: Vec<(f64, f64)> = [60.0, 70.0, 80.0, 90.0]
            .iter()
            .map(|&x: &f64| (x, -(x - 77.0).powi(2)))
            .collect();
        assert!((peak(&xy).unwrap() - 77.0).abs() < 1e-9);
    }
}
