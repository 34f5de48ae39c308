//! README's "Where things are" table is true to the folders: every path it names exists, and
//! every top-level folder and every workspace crate is named in it.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use std::path::Path;

fn table() -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README.md");
    let start = readme
        .find("## Where things are")
        .expect("a `## Where things are` section");
    let rest = &readme[start..];
    let end = rest[3..].find("\n## ").map_or(rest.len(), |e| e + 3);
    rest[..end].to_string()
}

/// Paths in backticks in the table (a `fly_*` glob stands for every crate it matches): names with
/// a `/`, and top-level files (`Cargo.toml`, `BENCHMARKS.md`); file names inside each crate
/// (`core.rs`) are not paths.
fn named_paths(t: &str) -> Vec<String> {
    t.split('`')
        .skip(1)
        .step_by(2)
        .filter(|s| s.contains('/') || s.starts_with(|c: char| c.is_ascii_uppercase()))
        .filter(|s| !s.contains(' ') && !s.starts_with("cargo") && !s.starts_with('['))
        .map(str::to_string)
        .collect()
}

#[test]
fn every_path_the_table_names_exists() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let t = table();
    let paths = named_paths(&t);
    assert!(paths.len() > 15, "too few paths found: {paths:?}");
    for p in paths {
        if let Some((dir, pat)) = p.trim_end_matches('/').rsplit_once('/') {
            if pat.contains('*') {
                let (prefix, suffix) = pat.split_once('*').unwrap_or((pat, ""));
                let n = std::fs::read_dir(root.join(dir))
                    .map(|d| {
                        d.filter_map(Result::ok)
                            .filter(|e| {
                                let f = e.file_name().to_string_lossy().to_string();
                                f.starts_with(prefix) && f.ends_with(suffix)
                            })
                            .count()
                    })
                    .unwrap_or(0);
                assert!(n > 0, "README names `{p}`, which matches nothing");
                continue;
            }
        }
        // `src/cli/<subcommand>.rs` style placeholders name their folder.
        let p = match p.find('<') {
            Some(i) => p[..i].to_string(),
            None => p,
        };
        assert!(
            root.join(&p).exists(),
            "README names `{p}`, which does not exist"
        );
    }
}

#[test]
fn every_top_level_folder_and_crate_is_in_the_table() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let t = table();
    for e in std::fs::read_dir(root)
        .expect("the repository")
        .filter_map(Result::ok)
    {
        let name = e.file_name().to_string_lossy().to_string();
        if !e.path().is_dir() || name.starts_with('.') || name == "target" || name == "results" {
            continue;
        }
        assert!(
            t.contains(&format!("`{name}/")),
            "top-level folder `{name}/` is missing from README's \"Where things are\""
        );
    }
    let manifest = std::fs::read_to_string(root.join("Cargo.toml")).expect("Cargo.toml");
    let members = manifest
        .split("members = [")
        .nth(1)
        .and_then(|s| s.split(']').next())
        .expect("workspace members");
    for m in members.split(',').map(|m| m.trim().trim_matches('"')) {
        if m.is_empty() || m == "." {
            continue;
        }
        let crate_dir = Path::new(m)
            .file_name()
            .map(|f| f.to_string_lossy().to_string());
        let named = t.contains(&format!("`{m}/`"))
            || crate_dir.is_some_and(|c| t.contains(&format!("`{c}`")));
        assert!(
            named,
            "workspace crate `{m}` is missing from README's \"Where things are\""
        );
    }
}
