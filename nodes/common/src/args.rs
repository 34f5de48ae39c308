//! The ROS 2 command line (`--ros-args ... [--]`), parsed without side effects.
//!
//! Supported inside `--ros-args`: `-r`/`--remap [node:]from:=to` (including `__ns` and `__node`),
//! `-p`/`--param [node:]name:=value` (value parsed as a YAML scalar, as rcl does),
//! `--params-file FILE`, `--log-level [name:=]LEVEL`, `-e`/`--enclave NAME` (the SROS2 enclave,
//! [`crate::security`]). Everything outside `--ros-args` sections is
//! handed back as user arguments; a node takes none ([`RosArgs::no_user_args`]: a `-p x:=y` or
//! `--params-file F` before `--ros-args` is an error, not ignored). Any other ROS flag is an
//! error (never silently ignored).

use std::path::PathBuf;

use thiserror::Error;

/// A remap rule `from:=to`, optionally restricted to one node (`node:from:=to`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// Only applies to the node with this original name, if set.
    pub node: Option<String>,
    /// Name to match (before resolution), or `__ns` / `__node`.
    pub from: String,
    /// Replacement name.
    pub to: String,
}

/// A `-p name:=value` override, optionally restricted to one node.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamOverride {
    /// Only applies to the node with this original name, if set.
    pub node: Option<String>,
    /// Parameter name.
    pub name: String,
    /// Value as parsed from YAML.
    pub value: serde_norway::Value,
    /// The text as given, for error messages.
    pub text: String,
}

/// Everything found on a command line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// Arguments outside `--ros-args` sections (program name excluded).
    pub user_args: Vec<String>,
    /// Remap rules in command-line order (`__ns` and `__node` included).
    pub remaps: Vec<Remap>,
    /// `-p` overrides in command-line order.
    pub params: Vec<ParamOverride>,
    /// `--params-file` paths in command-line order.
    pub params_files: Vec<PathBuf>,
    /// `--log-level LEVEL`: the default level of every logger.
    pub log_level: Option<log::LevelFilter>,
    /// `--log-level NAME:=LEVEL`, in command-line order: one logger's level (the node's own
    /// name, `rustdds`, `ros2_client`).
    pub logger_levels: Vec<(String, log::LevelFilter)>,
    /// `-e`/`--enclave NAME`: the security enclave (the last one given wins, as in rcl).
    pub enclave: Option<String>,
}

/// A malformed ROS 2 command line.
#[derive(Debug, Error, PartialEq)]
pub enum ArgsError {
    /// A flag that needs a value came last.
    #[error("`{flag}` needs a value after it")]
    MissingValue { flag: String },
    /// A remap or parameter without `:=`.
    #[error("`{flag} {text}`: expected `name:=value`")]
    NoAssign { flag: String, text: String },
    /// An empty name on either side of `:=`.
    #[error("`{flag} {text}`: empty name")]
    EmptyName { flag: String, text: String },
    /// A `-p` value that is not valid YAML.
    #[error("`-p {text}`: value is not valid YAML: {reason}")]
    BadParamValue { text: String, reason: String },
    /// A log level that is not one of debug/info/warn/error/fatal.
    #[error("`--log-level {text}`: expected LEVEL or NAME:=LEVEL, LEVEL one of debug, info, warn, error, fatal")]
    BadLogLevel { text: String },
    /// A ROS flag this implementation does not support.
    #[error(
        "unsupported ROS argument `{flag}` (supported: -r/--remap, -p/--param, --params-file, --log-level, -e/--enclave)"
    )]
    Unsupported { flag: String },
    /// An argument outside `--ros-args` given to a node, which takes none.
    #[error(
        "unknown argument `{arg}`: a node takes only ROS arguments, after --ros-args \
         (e.g. `--ros-args --params-file FILE -p name:=value`)"
    )]
    UnknownArgument { arg: String },
}

impl RosArgs {
    /// Parse `args` (without the program name).
    pub fn parse<I, S>(args: I) -> Result<RosArgs, ArgsError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut out = RosArgs::default();
        let mut it = args.into_iter().map(Into::into);
        let mut in_ros = false;
        while let Some(arg) = it.next() {
            if arg == "--ros-args" {
                in_ros = true;
                continue;
            }
            if !in_ros {
                out.user_args.push(arg);
                continue;
            }
            let mut value_of = |flag: &str| {
                it.next().ok_or_else(|| ArgsError::MissingValue {
                    flag: flag.to_string(),
                })
            };
            match arg.as_str() {
                "--" => in_ros = false,
                "-r" | "--remap" => {
                    let text = value_of(&arg)?;
                    let (node, from, to) = split_assign(&arg, &text)?;
                    out.remaps.push(Remap { node, from, to });
                }
                "-p" | "--param" => {
                    let text = value_of(&arg)?;
                    let (node, name, value_text) = split_assign(&arg, &text)?;
                    let value =
                        parse_scalar(&value_text).map_err(|reason| ArgsError::BadParamValue {
                            text: text.clone(),
                            reason,
                        })?;
                    out.params.push(ParamOverride {
                        node,
                        name,
                        value,
                        text,
                    });
                }
                "--params-file" => out.params_files.push(PathBuf::from(value_of(&arg)?)),
                "--log-level" => {
                    let text = value_of(&arg)?;
                    let bad = || ArgsError::BadLogLevel { text: text.clone() };
                    match text.split_once(":=") {
                        Some((name, level)) if !name.is_empty() => out
                            .logger_levels
                            .push((name.to_string(), parse_level(level).ok_or_else(bad)?)),
                        Some(_) => return Err(bad()),
                        None => out.log_level = Some(parse_level(&text).ok_or_else(bad)?),
                    }
                }
                "-e" | "--enclave" => out.enclave = Some(value_of(&arg)?),
                _ => return Err(ArgsError::Unsupported { flag: arg }),
            }
        }
        Ok(out)
    }

    /// Refuses user arguments (a node's command line is ROS arguments only), naming the first.
    pub fn no_user_args(&self) -> Result<(), ArgsError> {
        match self.user_args.first() {
            Some(arg) => Err(ArgsError::UnknownArgument { arg: arg.clone() }),
            None => Ok(()),
        }
    }
}

/// Split `[node:]name:=value`. The node prefix is recognised only left of the `:=`.
fn split_assign(flag: &str, text: &str) -> Result<(Option<String>, String, String), ArgsError> {
    let (lhs, rhs) = text.split_once(":=").ok_or_else(|| ArgsError::NoAssign {
        flag: flag.to_string(),
        text: text.to_string(),
    })?;
    let (node, name) = match lhs.split_once(':') {
        Some((n, rest)) => (Some(n.to_string()), rest.to_string()),
        None => (None, lhs.to_string()),
    };
    let empty_rhs = rhs.is_empty() && flag != "-p" && flag != "--param";
    if name.is_empty() || empty_rhs || node.as_deref() == Some("") {
        return Err(ArgsError::EmptyName {
            flag: flag.to_string(),
            text: text.to_string(),
        });
    }
    Ok((node, name, rhs.to_string()))
}

/// A `-p` value: YAML, as rcl parses it (`1` int, `1.0` double, `true` bool, else string).
fn parse_scalar(text: &str) -> Result<serde_norway::Value, String> {
    if text.is_empty() {
        return Ok(serde_norway::Value::String(String::new()));
    }
    serde_norway::from_str(text).map_err(|e| e.to_string())
}

fn parse_level(text: &str) -> Option<log::LevelFilter> {
    Some(match text.to_ascii_lowercase().as_str() {
        "debug" => log::LevelFilter::Debug,
        "info" => log::LevelFilter::Info,
        "warn" | "warning" => log::LevelFilter::Warn,
        "error" | "fatal" => log::LevelFilter::Error,
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<RosArgs, ArgsError> {
        RosArgs::parse(s.split_whitespace())
    }

    #[test]
    fn full_ros_command_line() {
        let a = parse(
            "--verbose --ros-args -r __ns:=/fly2 -r __node:=drive2 -r wing_angle:=/other \
             -p frequency_hz:=120.5 -p enabled:=true -p label:=abc -p count:=3 \
             --params-file config/stand.yaml --log-level debug -- extra",
        )
        .unwrap();
        assert_eq!(a.user_args, vec!["--verbose", "extra"]);
        assert_eq!(a.remaps.len(), 3);
        assert_eq!(a.remaps[0].from, "__ns");
        assert_eq!(a.remaps[0].to, "/fly2");
        assert_eq!(a.remaps[2].to, "/other");
        assert_eq!(a.params[0].value, serde_norway::Value::from(120.5));
        assert_eq!(a.params[1].value, serde_norway::Value::Bool(true));
        assert_eq!(a.params[2].value, serde_norway::Value::from("abc"));
        assert_eq!(a.params[3].value, serde_norway::Value::from(3));
        assert_eq!(a.params_files, vec![PathBuf::from("config/stand.yaml")]);
        assert_eq!(a.log_level, Some(log::LevelFilter::Debug));
    }

    #[test]
    fn per_logger_levels_as_rcl_reads_them() {
        let a = parse(
            "--ros-args --log-level warn --log-level fly_drive:=debug --log-level rustdds:=error",
        )
        .unwrap();
        assert_eq!(a.log_level, Some(log::LevelFilter::Warn));
        assert_eq!(
            a.logger_levels,
            vec![
                ("fly_drive".to_string(), log::LevelFilter::Debug),
                ("rustdds".to_string(), log::LevelFilter::Error)
            ]
        );
        assert!(matches!(
            parse("--ros-args --log-level fly_drive:=loud").unwrap_err(),
            ArgsError::BadLogLevel { .. }
        ));
        assert!(matches!(
            parse("--ros-args --log-level :=debug").unwrap_err(),
            ArgsError::BadLogLevel { .. }
        ));
    }

    #[test]
    fn node_prefixed_rules() {
        let a = parse("--ros-args -r fly_drive:__ns:=/x -p fly_plant:rate_hz:=10").unwrap();
        assert_eq!(a.remaps[0].node.as_deref(), Some("fly_drive"));
        assert_eq!(a.remaps[0].from, "__ns");
        assert_eq!(a.params[0].node.as_deref(), Some("fly_plant"));
        assert_eq!(a.params[0].name, "rate_hz");
    }

    #[test]
    fn no_ros_args_means_all_user_args() {
        let a = parse("a b -p x:=1").unwrap();
        assert_eq!(a.user_args, vec!["a", "b", "-p", "x:=1"]);
        assert!(a.params.is_empty());
    }

    #[test]
    fn errors_name_the_culprit() {
        assert_eq!(
            parse("--ros-args -p").unwrap_err(),
            ArgsError::MissingValue { flag: "-p".into() }
        );
        assert!(matches!(
            parse("--ros-args -r foo").unwrap_err(),
            ArgsError::NoAssign { .. }
        ));
        assert!(matches!(
            parse("--ros-args -r :=x").unwrap_err(),
            ArgsError::EmptyName { .. }
        ));
        assert!(matches!(
            parse("--ros-args -p x:=[1,").unwrap_err(),
            ArgsError::BadParamValue { .. }
        ));
        assert!(matches!(
            parse("--ros-args --log-level loud").unwrap_err(),
            ArgsError::BadLogLevel { .. }
        ));
        let e = parse("--ros-args --enable-rosout-logs").unwrap_err();
        assert!(e.to_string().contains("--enable-rosout-logs"), "{e}");
        assert!(matches!(
            parse("--ros-args --enclave").unwrap_err(),
            ArgsError::MissingValue { .. }
        ));
    }

    #[test]
    fn the_enclave_is_read_short_and_long_and_the_last_wins() {
        assert_eq!(
            parse("--ros-args -e /fly/a").unwrap().enclave.as_deref(),
            Some("/fly/a")
        );
        let a = parse("--ros-args --enclave /fly/a --ros-args -e /fly/b").unwrap();
        assert_eq!(a.enclave.as_deref(), Some("/fly/b"));
        assert_eq!(parse("--ros-args -p a:=1").unwrap().enclave, None);
    }

    #[test]
    fn user_args_outside_ros_args_are_refused_naming_the_first() {
        for (line, culprit) in [
            ("--params-file bad.yaml", "--params-file"),
            ("-p x:=y --ros-args -p a:=1", "-p"),
            ("--ros-args -p a:=1 -- stray", "stray"),
        ] {
            let e = parse(line).unwrap().no_user_args().unwrap_err();
            assert_eq!(
                e,
                ArgsError::UnknownArgument {
                    arg: culprit.into()
                },
                "{line}"
            );
            assert!(e.to_string().contains("after --ros-args"), "{e}");
        }
        assert!(parse("--ros-args -p a:=1").unwrap().no_user_args().is_ok());
        assert!(parse("").unwrap().no_user_args().is_ok());
    }
}
