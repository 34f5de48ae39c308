//! `flystand bag`: record, info, play, reindex, check and bless rosbag2 MCAP bags (logic: the
//! `fly_recorder` crate; the replay through the cores: `crate::replay`).

use std::path::{Path, PathBuf};

use crate::replay::{self, Manifest, Overrides, Setup};
use anyhow::{bail, Context};
use clap::Subcommand;
use fly_recorder::{cli as rec, reindex::ReindexOptions, BagInfo, BagReader};

/// Recordings tried per golden bag, for one whose nodes joined their inputs with the recorder.
const BLESS_ATTEMPTS: u32 = 5;

/// The golden bags together stay below this size [bytes] (issue #6).
pub const GOLDEN_BUDGET_BYTES: u64 = 5_000_000;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Record topics of the topic table into a bag (like `ros2 bag record`).
    Record {
        #[command(flatten)]
        args: rec::RecordArgs,
        /// ROS arguments for the recorder node (`--ros-args -r __ns:=/fly2`); last.
        #[arg(long = "ros-args", num_args = 0.., allow_hyphen_values = true)]
        ros_args: Option<Vec<String>>,
    },
    /// Files, size, duration, start/end, message count and topics of a bag.
    Info {
        /// Bag directory.
        bag: PathBuf,
    },
    /// Publish a bag's messages with their recorded QoS and timing.
    Play {
        #[command(flatten)]
        args: rec::PlayArgs,
        /// ROS arguments for the player node; last.
        #[arg(long = "ros-args", num_args = 0.., allow_hyphen_values = true)]
        ros_args: Option<Vec<String>>,
    },
    /// Rebuild a complete bag (summary, indexes, metadata.yaml) from a killed recording.
    Reindex {
        /// Bag directory.
        bag: PathBuf,
        /// Output directory (default <bag>_reindexed).
        #[arg(short = 'o', long, conflicts_with = "in_place")]
        output: Option<PathBuf>,
        /// Replace the original bag.
        #[arg(long)]
        in_place: bool,
        /// Replace an existing output directory.
        #[arg(long)]
        force: bool,
    },
    /// Replay a bag's recorded inputs through the pure cores and compare their outputs with the
    /// recorded ones (per node and topic: messages compared, identical, max |diff|).
    Check {
        /// A golden bag's name (bags/golden.yaml) or a bag directory.
        bag: String,
        /// Parameter file the recording used (default: the manifest's).
        #[arg(long)]
        params_file: Option<PathBuf>,
        /// Namespace of the stand (default: the manifest's).
        #[arg(long)]
        namespace: Option<String>,
        /// Replay with a changed parameter, `NODE:NAME:=VALUE` (e.g.
        /// `fly_controller:kp_yaw:=0.3`); repeatable.
        #[arg(short = 'p', long = "param", value_name = "NODE:NAME:=VALUE")]
        params: Vec<String>,
        /// Repository root (holding bags/golden.yaml).
        #[arg(long, default_value = ".")]
        root: PathBuf,
    },
    /// Re-record golden bags (bags/golden.yaml) on the node set, print what changed, and
    /// replace them. Opens DDS: run inside `unshare -n sh -c 'ip link set lo up && ...'`.
    Bless {
        /// Golden bags to re-record (default: all of the manifest).
        names: Vec<String>,
        /// Only print what changed; leave the golden bags as they are.
        #[arg(long)]
        dry_run: bool,
        /// Bless this existing recording instead of re-recording (one NAME; no DDS).
        #[arg(long, value_name = "RECORDED")]
        from: Option<PathBuf>,
        /// Repository root (holding bags/golden.yaml).
        #[arg(long, default_value = ".")]
        root: PathBuf,
        /// Folder of the node executables (default: beside this executable).
        #[arg(long)]
        exe_dir: Option<PathBuf>,
    },
}

fn ros(args: Option<Vec<String>>) -> Vec<String> {
    match args {
        Some(mut a) => {
            a.insert(0, "--ros-args".into());
            a
        }
        None => Vec::new(),
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Cmd::Record { args, ros_args } => rec::run_record(args, ros(ros_args)),
        Cmd::Play { args, ros_args } => rec::run_play(args, ros(ros_args)),
        Cmd::Info { bag } => {
            let reader = BagReader::open_salvage(&bag)?;
            print!("{}", BagInfo::of(&reader));
            Ok(())
        }
        Cmd::Reindex {
            bag,
            output,
            in_place,
            force,
        } => {
            let report = fly_recorder::reindex(
                &bag,
                &ReindexOptions {
                    output,
                    in_place,
                    force,
                },
            )?;
            print!("{report}");
            Ok(())
        }
        Cmd::Check {
            bag,
            params_file,
            namespace,
            params,
            root,
        } => {
            let overrides = parse_overrides(&params)?;
            let report = check(&root, &bag, params_file, namespace, &overrides)?;
            print!("{report}");
            if !report.passed() {
                bail!("the replay of {bag} does not reproduce its recorded outputs");
            }
            Ok(())
        }
        Cmd::Bless {
            names,
            dry_run,
            from,
            root,
            exe_dir,
        } => bless(&root, names, dry_run, from, exe_dir),
    }
}

/// `NODE:NAME:=VALUE` arguments.
fn parse_overrides(params: &[String]) -> anyhow::Result<Overrides> {
    let mut o = Overrides::default();
    for p in params {
        let Some((node, rest)) = p.split_once(':') else {
            bail!("-p {p:?}: expected NODE:NAME:=VALUE (e.g. fly_controller:kp_yaw:=0.3)");
        };
        if !rest.contains(":=") || node.is_empty() {
            bail!("-p {p:?}: expected NODE:NAME:=VALUE (e.g. fly_controller:kp_yaw:=0.3)");
        }
        o.params.push((node.to_string(), rest.to_string()));
    }
    Ok(o)
}

fn check(
    root: &Path,
    bag: &str,
    params_file: Option<PathBuf>,
    namespace: Option<String>,
    overrides: &Overrides,
) -> anyhow::Result<replay::Report> {
    let manifest = Manifest::read(root).ok();
    let golden = manifest.as_ref().and_then(|m| m.get(bag).ok());
    let dir = match golden {
        Some(g) => root.join(manifest.as_ref().map(|m| m.bag_dir(g)).unwrap_or_default()),
        None => PathBuf::from(bag),
    };
    let params_file = params_file
        .or_else(|| manifest.as_ref().map(|m| m.params_file.clone()))
        .unwrap_or_else(|| PathBuf::from("config/stand.yaml"));
    let namespace = namespace
        .or_else(|| manifest.as_ref().map(|m| m.namespace.clone()))
        .unwrap_or_else(|| "/fly".into());
    let setup = Setup::new(root, &params_file, &namespace)?;
    Ok(replay::check(&dir, &setup, overrides)?)
}

/// Refuses to run the stand outside a private network namespace (only `lo`).
fn require_private_netns() -> anyhow::Result<()> {
    check_private(&fly_node::testing::interfaces())
}

fn check_private(ifs: &[String]) -> anyhow::Result<()> {
    fly_node::testing::check_private_netns(ifs, "run the stand for `bag bless`")
        .map_err(anyhow::Error::msg)
}

/// Runs a golden bag's plan with `flystand experiment` into `out`; returns the bag.
fn record(
    root: &Path,
    manifest: &Manifest,
    g: &replay::GoldenBag,
    out: &Path,
    exe_dir: Option<&Path>,
) -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the flystand executable")?;
    let mut cmd = std::process::Command::new(&exe);
    cmd.current_dir(root)
        .arg("experiment")
        .arg(&g.plan)
        .arg("--out")
        .arg(out)
        .arg("--params-file")
        .arg(&manifest.params_file)
        .arg("--namespace")
        .arg(&manifest.namespace);
    if let Some(d) = exe_dir {
        cmd.arg("--exe-dir").arg(d);
    }
    println!(
        "{}: recording with `flystand experiment {} --params-file {}`",
        g.name,
        g.plan.display(),
        manifest.params_file.display()
    );
    let result = cmd
        .stdin(std::process::Stdio::null())
        .output()
        .with_context(|| format!("running {}", exe.display()))?;
    if !result.status.success() {
        bail!(
            "recording {} failed ({}):\n{}{}",
            g.name,
            result.status,
            String::from_utf8_lossy(&result.stdout),
            String::from_utf8_lossy(&result.stderr)
        );
    }
    Ok(out.join("bag"))
}

/// Total size of the files under `dir` [bytes].
fn tree_bytes(dir: &Path) -> u64 {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return 0;
    };
    rd.flatten()
        .map(|e| match e.file_type() {
            Ok(t) if t.is_dir() => tree_bytes(&e.path()),
            _ => e.metadata().map_or(0, |m| m.len()),
        })
        .sum()
}

fn bless(
    root: &Path,
    names: Vec<String>,
    dry_run: bool,
    from: Option<PathBuf>,
    exe_dir: Option<PathBuf>,
) -> anyhow::Result<()> {
    let manifest = Manifest::read(root)?;
    let names = if names.is_empty() {
        manifest.names()
    } else {
        names
    };
    if from.is_some() && names.len() != 1 {
        bail!(
            "--from blesses one recording: name exactly one golden bag (got {})",
            names.len()
        );
    }
    let entries = names
        .iter()
        .map(|n| manifest.get(n))
        .collect::<Result<Vec<_>, _>>()?;
    if from.is_none() {
        require_private_netns()?;
    }
    let setup = Setup::new(root, &manifest.params_file, &manifest.namespace)?;
    let scratch = std::env::temp_dir().join(format!("flystand-bless-{}", std::process::id()));
    let result = (|| -> anyhow::Result<()> {
        for g in entries {
            let golden = root.join(manifest.bag_dir(g));
            // Prefer a recording whose nodes started on the bag's first input messages (a DDS
            // replay that plays the bag from its start into fresh nodes then matches it too).
            let mut attempt = 0;
            let (recorded, fresh) = loop {
                attempt += 1;
                let recorded = match &from {
                    Some(r) => r.clone(),
                    None => record(
                        root,
                        &manifest,
                        g,
                        &scratch.join(format!("{}-{attempt}", g.name)),
                        exe_dir.as_deref(),
                    )?,
                };
                let fresh = replay::check(&recorded, &setup, &Overrides::default())?;
                if from.is_some()
                    || attempt >= BLESS_ATTEMPTS
                    || (fresh.passed() && fresh.joined_apart.is_empty())
                {
                    break (recorded, fresh);
                }
                println!(
                    "{}: attempt {attempt}: {}; recording again",
                    g.name,
                    if fresh.passed() {
                        format!(
                            "{} joined the input apart from the recorder",
                            fresh.joined_apart.join(", ")
                        )
                    } else {
                        "does not replay".to_string()
                    }
                );
            };
            if !fresh.joined_apart.is_empty() {
                println!(
                    "{}: warning: {} joined the input apart from the recorder (the in-process replay infers where)",
                    g.name,
                    fresh.joined_apart.join(", ")
                );
            }
            // The new recording must replay through the current cores, or it is no golden bag.
            print!("{fresh}");
            if !fresh.passed() {
                bail!(
                    "{}: the new recording does not replay through the current cores; not blessed",
                    g.name
                );
            }
            if golden.join("metadata.yaml").is_file() {
                // What the code change did: the current golden's inputs through the new cores.
                println!(
                    "{}: the current golden replayed through the current cores:",
                    g.name
                );
                match replay::check(&golden, &setup, &Overrides::default()) {
                    Ok(old) => print!("{old}"),
                    // E.g. a message definition changed: that is the change being blessed.
                    Err(e) => println!("  cannot be replayed by the current code: {e}"),
                }
                println!("{}: message by message against the current golden:", g.name);
                print!("{}", fly_recorder::bless::diff(&golden, &recorded)?);
            } else {
                println!("{}: no golden bag yet", g.name);
            }
            if dry_run {
                println!("{}: dry run, {} left as it is", g.name, golden.display());
            } else {
                fly_recorder::bless::replace(&recorded, &golden)?;
                println!("blessed {} as {}", recorded.display(), golden.display());
            }
        }
        Ok(())
    })();
    let _ = std::fs::remove_dir_all(&scratch);
    result?;
    let total = tree_bytes(&root.join("bags"));
    println!("bags/ holds {total} bytes (budget {GOLDEN_BUDGET_BYTES})");
    if total > GOLDEN_BUDGET_BYTES {
        eprintln!("warning: the golden bags exceed {GOLDEN_BUDGET_BYTES} bytes together");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bless_refuses_a_namespace_with_more_than_loopback() {
        let e = check_private(&["eth0".into(), "lo".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("eth0") && e.contains("unshare -n sh -c"), "{e}");
        assert!(check_private(&[]).is_err());
        assert!(check_private(&["lo".into()]).is_ok());
    }

    #[test]
    fn parameter_overrides_name_node_and_parameter() {
        let o = parse_overrides(&["fly_controller:kp_yaw:=0.3".into()]).unwrap();
        assert_eq!(o.of("fly_controller"), ["kp_yaw:=0.3"]);
        assert!(o.of("fly_plant").is_empty());
        let e = parse_overrides(&["kp_yaw:=0.3".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("NODE:NAME:=VALUE"), "{e}");
    }
}
