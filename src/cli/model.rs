//! `flystand model`: quick model questions at the bench. `flystand model stroke --delta2-um X`
//! prints the kinematic max, min, mean and total stroke (eq. 1, sinusoidal delta1 = +-delta1).

use anyhow::{Context, Result};
use fly_model::{kinematics, FlyParams};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Subcommand)]
enum Command {
    /// Kinematic stroke statistics [deg] for delta1 = +-delta1_um at fixed delta2.
    Stroke(StrokeArgs),
}

#[derive(clap::Args)]
struct StrokeArgs {
    /// Control actuator displacement delta2 [um] (positive outward).
    #[arg(long, allow_hyphen_values = true)]
    delta2_um: f64,
    /// Power actuator amplitude delta1 [um].
    #[arg(long, default_value_t = 300.0, allow_hyphen_values = true)]
    delta1_um: f64,
    /// Parameter preset (paper, fig9); only the linkage matters here.
    #[arg(long, default_value = "paper")]
    preset: String,
    /// Print JSON (keys max_deg, min_deg, mean_deg, total_deg).
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> Result<()> {
    match args.command {
        Command::Stroke(a) => stroke(&a),
    }
}

/// The kinematic stroke statistics as JSON (keys `max_deg`, `min_deg`, `mean_deg`, `total_deg`).
fn stroke_json(a: &StrokeArgs) -> Result<serde_json::Value> {
    let p = FlyParams::preset(&a.preset)?;
    let s = kinematics::stroke_stats(&p.linkage, a.delta1_um * 1e-6, a.delta2_um * 1e-6)
        .with_context(|| {
            format!(
                "kinematic stroke at delta1 = +-{} um, delta2 = {} um",
                a.delta1_um, a.delta2_um
            )
        })?;
    Ok(serde_json::json!({
        "delta1_um": a.delta1_um,
        "delta2_um": a.delta2_um,
        "max_deg": s.max_rad.to_degrees(),
        "min_deg": s.min_rad.to_degrees(),
        "mean_deg": s.mean_rad.to_degrees(),
        "total_deg": s.total_rad.to_degrees(),
    }))
}

fn stroke(a: &StrokeArgs) -> Result<()> {
    let v = stroke_json(a)?;
    if a.json {
        println!("{v}");
    } else {
        println!(
            "delta1 = +-{} um, delta2 = {} um (kinematics, eq. 1):",
            a.delta1_um, a.delta2_um
        );
        for key in ["max", "min", "mean", "total"] {
            let deg = v[format!("{key}_deg")].as_f64().unwrap_or(f64::NAN);
            println!("  {key:<5} {deg:8.3} deg");
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(d2: f64, d1: f64) -> StrokeArgs {
        StrokeArgs {
            delta2_um: d2,
            delta1_um: d1,
            preset: "paper".into(),
            json: true,
        }
    }

    #[test]
    fn stroke_json_gives_the_table_values() {
        let v = stroke_json(&args(-100.0, 300.0)).expect("stroke");
        assert!((v["total_deg"].as_f64().expect("total") - 134.0).abs() < 1.0);
        let v = stroke_json(&args(100.0, 300.0)).expect("stroke");
        assert!((v["total_deg"].as_f64().expect("total") - 101.0).abs() < 1.0);
        let max = v["max_deg"].as_f64().expect("max");
        let min = v["min_deg"].as_f64().expect("min");
        assert!((max - min - v["total_deg"].as_f64().expect("total")).abs() < 1e-9);
        assert!(v["mean_deg"].as_f64().is_some());
    }

    #[test]
    fn stroke_through_the_singularity_is_an_error() {
        let e = stroke_json(&args(110.0, 415.0)).unwrap_err();
        assert!(format!("{e:#}").contains("cannot be assembled"), "{e:#}");
    }
}
