//! `flystand view` in a stand: started, and its URLs read from its announcement
//! ([`fly_view::Serving::parse`]).

use std::time::Duration;

use fly_view::Serving;

use super::{bin_path, wait_until, Proc, Stand};

/// The URLs `p` (a `flystand view`, or a `flystand launch --view`) announced, once it has.
pub fn serving(p: &Proc) -> Serving {
    let mut found = None;
    wait_until(Duration::from_secs(60), "the view's announcement", || {
        found = Serving::parse(&p.log());
        found.is_some()
    })
    .unwrap_or_else(|e| panic!("{e}\n{}", p.log()));
    found.expect("parsed")
}

/// `flystand view ARGS` as child `name` of `stand`: its URLs.
pub fn start(stand: &mut Stand, name: &str, args: &[&str]) -> Serving {
    start_env(stand, name, args, &[])
}

/// Like [`start`], with extra environment variables (a secured view).
pub fn start_env(stand: &mut Stand, name: &str, args: &[&str], env: &[(&str, &str)]) -> Serving {
    let mut all = vec!["view"];
    all.extend_from_slice(args);
    let p = stand.spawn_env(name, bin_path("flystand"), &all, env);
    serving(p)
}
