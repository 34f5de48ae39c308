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

fn stroke(a: &StrokeArgs) -> Result<()> {
    let p = FlyParams::preset(&a.preset)?;
    let s = kinematics::stroke_stats(&p.linkage, a.delta1_um * 1e-6, a.delta2_um * 1e-6)
        .with_context(|| format!("kinematic stroke at delta1 = +-{} um, delta2 = {} um", a.delta1_um, a.delta2_um))?;
    let (max, min, mean, total) = (s.max_rad.to_degrees(), s.min_rad.to_degrees(), s.mean_rad.to_degrees(), s.total_rad.to_degrees());
    if a.json {
        let v = serde_json::json!({
            "delta1_um": a.delta1_um, "delta2_um": a.delta2_um,
            "max_deg": max, "min_deg": min, "mean_deg": mean, "total_deg": total,
        });
        println!("{v}");
    } else {
        println!("delta1 = +-{} um, delta2 = {} um (kinematics, eq. 1):", a.delta1_um, a.delta2_um);
        println!("  max   {max:8.3} deg\n  min   {min:8.3} deg\n  mean  {mean:8.3} deg\n  total {total:8.3} deg");
    }
    Ok(())
}
