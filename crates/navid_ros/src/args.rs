//! The standard ROS 2 command-line section: `--ros-args ... [--]`.
//!
//! Supported: `-r/--remap [node:]from:=to` (including `__node:=` and `__ns:=`),
//! `-p/--param name:=value`, `--params-file FILE`, `--log-level [name:=]LEVEL`, and the flags
//! `--enclave/-e X`, `--disable-rosout-logs`, `--disable-stdout-logs`,
//! `--disable-external-lib-logs` (accepted; the first two are honoured). Several `--ros-args`
//! sections may appear; everything outside them is returned as the program's own arguments.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ArgsError {
    #[error("--ros-args: '{flag}' needs a value")]
    MissingValue { flag: String },
    #[error("--ros-args: '{flag} {value}' is not of the form name:=value")]
    NotAssignment { flag: String, value: String },
    #[error("--ros-args: unknown argument '{0}'")]
    Unknown(String),
    #[error("--ros-args: log level '{0}' is not one of debug, info, warn, error, fatal")]
    BadLogLevel(String),
}

/// A `-r from:=to` rule, optionally restricted to one node (`node:from:=to`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RosArgs {
    /// Topic remaps, in command-line order (the first matching rule wins, as in rcl).
    pub remaps: Vec<Remap>,
    /// `__node:=` override.
    pub node_name: Option<String>,
    /// `__ns:=` override.
    pub namespace: Option<String>,
    /// `-p name:=value` overrides, value text as given (parsed as YAML later).
    pub params: Vec<(String, String)>,
    pub params_files: Vec<PathBuf>,
    /// Default log level (`--log-level info`).
    pub log_level: Option<LogLevel>,
    pub rosout_logs: bool,
    pub stdout_logs: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogLevel {
    Debug,
    Info,
    Warn,
    Error,
    Fatal,
}

impl LogLevel {
    pub fn parse(s: &str) -> Result<Self, ArgsError> {
        match s.to_ascii_lowercase().as_str() {
            "debug" => Ok(Self::Debug),
            "info" => Ok(Self::Info),
            "warn" | "warning" => Ok(Self::Warn),
            "error" => Ok(Self::Error),
            "fatal" => Ok(Self::Fatal),
            _ => Err(ArgsError::BadLogLevel(s.to_string())),
        }
    }
}

/// Split `argv` (without the program name) into the program's own arguments and the ROS args.
pub fn split_ros_args<I, S>(args: I) -> Result<(Vec<String>, RosArgs), ArgsError>
where
    I: IntoIterator<Item = S>,
    S: Into<String>,
{
    let mut own = Vec::new();
    let mut ros = RosArgs { rosout_logs: true, stdout_logs: true, ..RosArgs::default() };
    let mut iter = args.into_iter().map(Into::into);
    while let Some(arg) = iter.next() {
        if arg != "--ros-args" {
            own.push(arg);
            continue;
        }
        while let Some(flag) = iter.next() {
            if flag == "--" {
                break;
            }
            if flag == "--ros-args" {
                continue;
            }
            let mut value = |flag: &str| iter.next().ok_or_else(|| ArgsError::MissingValue { flag: flag.to_string() });
            match flag.as_str() {
                "-r" | "--remap" => {
                    let v = value(&flag)?;
                    let (lhs, to) = assignment(&flag, &v)?;
                    // `node:from` restricts the rule to one node; `__node`/`__ns` may be prefixed too.
                    let (node, from) = match lhs.split_once(':') {
                        Some((node, from)) if !node.is_empty() => (Some(node.to_string()), from.to_string()),
                        _ => (None, lhs),
                    };
                    match from.as_str() {
                        "__node" | "__name" => ros.node_name = Some(to),
                        "__ns" => ros.namespace = Some(to),
                        _ => ros.remaps.push(Remap { node, from, to }),
                    }
                }
                "-p" | "--param" => {
                    let v = value(&flag)?;
                    ros.params.push(assignment(&flag, &v)?);
                }
                "--params-file" => ros.params_files.push(PathBuf::from(value(&flag)?)),
                "--log-level" => {
                    let v = value(&flag)?;
                    // `name:=level` sets one logger; navid has one logger per node, so both
                    // forms set the node's level.
                    let level = v.rsplit_once(":=").map(|(_, l)| l.to_string()).unwrap_or(v);
                    ros.log_level = Some(LogLevel::parse(&level)?);
                }
                "-e" | "--enclave" => {
                    value(&flag)?;
                }
                "--disable-rosout-logs" => ros.rosout_logs = false,
                "--disable-stdout-logs" => ros.stdout_logs = false,
                "--enable-rosout-logs" => ros.rosout_logs = true,
                "--enable-stdout-logs" => ros.stdout_logs = true,
                "--disable-external-lib-logs" | "--enable-external-lib-logs" => {}
                other => return Err(ArgsError::Unknown(other.to_string())),
            }
        }
    }
    Ok((own, ros))
}

fn assignment(flag: &str, value: &str) -> Result<(String, String), ArgsError> {
    match value.split_once(":=") {
        Some((k, v)) if !k.is_empty() => Ok((k.to_string(), v.to_string())),
        _ => Err(ArgsError::NotAssignment { flag: flag.to_string(), value: value.to_string() }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_supported_form() {
        let (own, ros) = split_ros_args([
            "--verbose",
            "--ros-args",
            "-r",
            "__node:=x",
            "-r",
            "__ns:=/robot",
            "-p",
            "foo:=bar",
            "--params-file",
            "f.yaml",
            "-r",
            "/camera/image_raw:=/cam",
            "-r",
            "x:chatter:=talk",
            "--log-level",
            "debug",
            "--",
            "positional",
        ])
        .unwrap();
        assert_eq!(own, vec!["--verbose", "positional"]);
        assert_eq!(ros.node_name.as_deref(), Some("x"));
        assert_eq!(ros.namespace.as_deref(), Some("/robot"));
        assert_eq!(ros.params, vec![("foo".to_string(), "bar".to_string())]);
        assert_eq!(ros.params_files, vec![PathBuf::from("f.yaml")]);
        assert_eq!(ros.remaps[0], Remap { node: None, from: "/camera/image_raw".into(), to: "/cam".into() });
        assert_eq!(ros.remaps[1], Remap { node: Some("x".into()), from: "chatter".into(), to: "talk".into() });
        assert_eq!(ros.log_level, Some(LogLevel::Debug));
    }

    #[test]
    fn value_containing_assignment_marker_keeps_its_tail() {
        let (_, ros) = split_ros_args(["--ros-args", "-p", "label:=a:=b"]).unwrap();
        assert_eq!(ros.params, vec![("label".to_string(), "a:=b".to_string())]);
    }

    #[test]
    fn errors_name_the_problem() {
        assert_eq!(split_ros_args(["--ros-args", "-p"]), Err(ArgsError::MissingValue { flag: "-p".into() }));
        assert_eq!(
            split_ros_args(["--ros-args", "-p", "novalue"]),
            Err(ArgsError::NotAssignment { flag: "-p".into(), value: "novalue".into() })
        );
        assert_eq!(split_ros_args(["--ros-args", "--bogus"]), Err(ArgsError::Unknown("--bogus".into())));
        assert_eq!(split_ros_args(["--ros-args", "--log-level", "loud"]), Err(ArgsError::BadLogLevel("loud".into())));
    }

    #[test]
    fn no_ros_args_means_defaults() {
        let (own, ros) = split_ros_args(["a", "b"]).unwrap();
        assert_eq!(own, vec!["a", "b"]);
        assert!(ros.remaps.is_empty() && ros.params.is_empty() && ros.rosout_logs && ros.stdout_logs);
    }
}
