//! Prints a preset's flat parameters as JSON (input of model/reference/fly_reference.py).
fn main() {
    let name = std::env::args().nth(1).unwrap_or_else(|| "paper".into());
    match fly_model::FlyParams::preset(&name) {
        Ok(p) => println!(
            "{}",
            serde_json::to_string_pretty(&p.to_flat()).unwrap_or_default()
        ),
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    }
}
