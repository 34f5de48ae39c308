use fly_model::reproduce::{predictions, targets};
use fly_model::{FlyParams, SteadyOptions};
fn main() {
    for name in ["paper", "fig9"] {
        let p = FlyParams::preset(name).unwrap();
        let t0 = std::time::Instant::now();
        let pred = predictions(&p, &SteadyOptions::default(), &mut || {});
        println!("== {name} ({:?})", t0.elapsed());
        for t in targets(&p, &pred) {
            println!(
                "  {:<34} paper {:>8.3} model {:>10.3?} tol {:>6} {}",
                t.name,
                t.paper,
                t.model,
                t.tolerance,
                if t.pass { "PASS" } else { "MISS" }
            );
        }
        for s in &pred.fig9 {
            println!(
                "  d2 {:>5.0}: {:?}",
                s.delta2_m * 1e6,
                s.total_rad
                    .iter()
                    .map(|v| v.map(|x| x.to_degrees().round()))
                    .collect::<Vec<_>>()
            );
        }
        for c in &pred.control_80hz {
            if let Some(d) = c.dynamic {
                print!(
                    "{:.0}:{:.2}/{:.2}/{:.1} ",
                    c.delta2_m * 1e6,
                    d.left_lift_n * 1e3,
                    d.torque_yaw_nm * 1e6,
                    d.left.mean_rad.to_degrees()
                );
            } else {
                print!("{:.0}:ERR ", c.delta2_m * 1e6);
            }
        }
        println!();
    }
}
