//! Re-runs the calibration of the `paper` and `fig9` presets and prints the values to paste into
//! `model/src/params.rs` (also `flystand reproduce --calibrate`).
use fly_model::calibrate::{calibrate, start_point, Preset, MAX_EVALUATIONS};
use fly_model::params::{CalibratedSet, CALIBRATED_FIG9, CALIBRATED_PAPER};
use fly_model::SteadyOptions;

fn main() {
    let opts = SteadyOptions::default();
    let max: u32 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(MAX_EVALUATIONS);
    let from_estimate = std::env::args().any(|a| a == "--from-start");
    for (preset, current) in [
        (Preset::Paper, CALIBRATED_PAPER),
        (Preset::Fig9, CALIBRATED_FIG9),
    ] {
        let start: CalibratedSet = if from_estimate {
            start_point(preset)
        } else {
            current
        };
        let c = calibrate(preset, start, max, &opts, &mut |e, f| {
            eprint!("\r{preset:?}: {e} evaluations, objective {f:.4}   ")
        });
        eprintln!();
        println!(
            "{preset:?}: {:?}  objective {:.4} after {} evaluations",
            c.set, c.objective, c.evaluations
        );
        for r in &c.residuals {
            println!(
                "  {:<28} paper {:>8.3}  model {:>8.3?}",
                r.name, r.paper, r.model
            );
        }
    }
}
