//! `--ros-args` as rcl reads them, for every node binary: `-r __ns:=/team2`, `-r __node:=NAME`,
//! `-r from:=to`, `-p name:=value`, `--params-file FILE.yaml` (rcl's layout, `NODE:
//! ros__parameters: {...}`, with the `/**` and `*` wildcards), `-e ENCLAVE`. The parsing is the
//! `ros2args` crate's; this module decides what they mean for our binaries:
//!
//! - **Parameters are the binary's flags.** `-p t_final:=5` is `--t-final 5` (underscores are
//!   dashes), `-p respawn:=true` a switch that is set, `-p ids:=[1, 2]` the flag given twice.
//!   A parameter the binary has no flag for is refused, naming it and listing the ones it has.
//!   The order of precedence, lowest first: params files (in their order), `-p` (in its), the
//!   flags on the command line. (rcl lets the last of `-p` and a file win by position; we
//!   give `-p` precedence over every file, which is what a user overriding a file expects.)
//! - **A params file's node keys are fully qualified** (rcl: `world:` means `/world`), so
//!   write `/formation/world:`, `/**/world:` or `/**:`.
//! - **The namespace moves the team.** Our topics are relative to the node's namespace, whose
//!   default is `/formation`: `-r __ns:=/team2` puts the node at `/team2/world` and its topics
//!   at `/team2/agent_1/state`, ... Absolute topics (`/clock`, `/tf`, `/tf_static`,
//!   `/rosout`) stay where they are unless remapped (`-r /tf:=tf` moves `/tf` under the
//!   namespace), as in rcl.

use std::ffi::OsString;
use std::path::PathBuf;
use std::sync::OnceLock;

use ros2args::{ParamAssignment, Ros2Args};

use formation_core::Exit;

use crate::bad_input::BadInput;

/// The flag the errors of this module name.
const FLAG: &str = "--ros-args";

/// What `--ros-args` sections said, for one node.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct RosArgs {
    /// `-r __ns:=NS`: the node's namespace (absolute).
    pub namespace: Option<String>,
    /// `-r __node:=NAME` (or `__name`): the node's name.
    pub node_name: Option<String>,
    /// The topic remaps, `from` and `to` as written (relative ones are resolved against the
    /// node's namespace when used).
    pub remaps: Vec<(String, String)>,
    /// `-e ENCLAVE`: the enclave's name in `ROS_SECURITY_KEYSTORE` (as rcl's; the
    /// `ROS_SECURITY_ENCLAVE_OVERRIDE` variable wins over it, `--enclave DIR` over both).
    pub enclave: Option<String>,
    params: Vec<ParamAssignment>,
    params_files: Vec<PathBuf>,
}

/// The command line split: the binary's own arguments and the ROS ones.
#[derive(Debug, Clone)]
pub struct Split {
    pub app_args: Vec<String>,
    pub ros: Ros2Args,
}

/// Splits `args` (the program name first) into the binary's arguments and the `--ros-args`
/// sections (each up to `--` or the next `--ros-args`). An argument that is not UTF-8 or a
/// malformed ROS argument is refused.
pub fn split(args: Vec<OsString>) -> Result<Split, BadInput> {
    let texts = args
        .into_iter()
        .enumerate()
        .map(|(k, a)| {
            a.into_string().map_err(|a| {
                BadInput::new("arguments", format!("argument {k} is not UTF-8: {a:?}"))
            })
        })
        .collect::<Result<Vec<String>, BadInput>>()?;
    let (ros, app_args) = Ros2Args::from_args(&texts).map_err(|e| BadInput::new(FLAG, e))?;
    Ok(Split { app_args, ros })
}

/// The ROS arguments that apply to the node whose default name is `default_name`: rules
/// without a node prefix, and those prefixed with that name (`agent_3:__ns:=/x`).
pub fn for_node(ros: &Ros2Args, default_name: &str) -> Result<RosArgs, BadInput> {
    let mut out = RosArgs {
        enclave: ros.enclave.clone(),
        params_files: ros.param_files.clone(),
        ..RosArgs::default()
    };
    for rule in ros
        .remap_rules
        .iter()
        .filter(|r| r.applies_to_node(default_name))
    {
        match rule.from.as_str() {
            "__ns" => {
                ros2args::validate_namespace(&rule.to)
                    .map_err(|e| BadInput::new(FLAG, format!("-r __ns:={}: {e}", rule.to)))?;
                out.namespace = Some(rule.to.clone());
            }
            "__node" | "__name" => {
                ros2args::validate_node_name(&rule.to)
                    .map_err(|e| BadInput::new(FLAG, format!("-r __node:={}: {e}", rule.to)))?;
                out.node_name = Some(rule.to.clone());
            }
            from if from.starts_with("__") => {
                return Err(BadInput::new(
                    FLAG,
                    format!("-r {from}:=...: unknown special name (known: __ns, __node)"),
                ));
            }
            from => {
                for name in [from, rule.to.as_str()] {
                    ros2args::validate_topic_name(name)
                        .map_err(|e| BadInput::new(FLAG, format!("-r {from}:={}: {e}", rule.to)))?;
                }
                out.remaps.push((from.to_string(), rule.to.clone()));
            }
        }
    }
    out.params = ros
        .param_assignments
        .iter()
        .filter(|p| p.applies_to_node(default_name))
        .cloned()
        .collect();
    Ok(out)
}

impl RosArgs {
    /// The node's namespace: `-r __ns`, else `default`.
    pub fn namespace_or<'a>(&'a self, default: &'a str) -> &'a str {
        self.namespace.as_deref().unwrap_or(default)
    }

    /// The node's name: `-r __node`, else `default`.
    pub fn node_name_or<'a>(&'a self, default: &'a str) -> &'a str {
        self.node_name.as_deref().unwrap_or(default)
    }

    /// The `-p` parameters alone (before the node's name is known).
    pub fn cli_params(&self) -> Result<Vec<(String, Value)>, BadInput> {
        self.params
            .iter()
            .map(|p| Ok((p.name.clone(), Value::of(p, "-p")?)))
            .collect()
    }

    /// The node's fully qualified name from the defaults `namespace` and `name`.
    pub fn node_fqn(&self, namespace: &str, name: &str) -> String {
        join(self.namespace_or(namespace), self.node_name_or(name))
    }

    /// The parameters for the node `fqn` (its fully qualified name), lowest precedence
    /// first: those of every params file whose key matches `fqn`, then `-p`.
    pub fn params_for(&self, fqn: &str) -> Result<Vec<(String, Value)>, BadInput> {
        let mut out = Vec::new();
        for file in &self.params_files {
            let assigned = ros2args::parse_param_file(file)
                .map_err(|e| BadInput::new("--params-file", format!("{}: {e}", file.display())))?;
            for p in assigned {
                let key = p.node_name.as_deref().unwrap_or("/**");
                if key_matches(key, fqn) {
                    out.push((p.name.clone(), Value::of(&p, &file.display().to_string())?));
                }
            }
        }
        for p in &self.params {
            out.push((p.name.clone(), Value::of(p, "-p")?));
        }
        Ok(out)
    }

    /// The fully qualified name a topic `ns/name` of ours takes on this node: its default
    /// namespace `default_ns` replaced by the node's (a topic outside it, such as `/clock`,
    /// is absolute and stays), then the first remap whose `from` resolves to it.
    pub fn topic_name(&self, default_ns: &str, topic_fqn: &str) -> String {
        let ns = self.namespace_or(default_ns);
        let moved = match topic_fqn.strip_prefix(default_ns) {
            Some(rest) if rest.starts_with('/') => join(ns, &rest[1..]),
            _ => topic_fqn.to_string(),
        };
        for (from, to) in &self.remaps {
            if resolve(ns, from) == moved {
                return resolve(ns, to);
            }
        }
        moved
    }
}

/// `relative` under `ns` (a name starting with `/` is absolute already).
fn resolve(ns: &str, name: &str) -> String {
    if name.starts_with('/') {
        name.to_string()
    } else {
        join(ns, name)
    }
}

fn join(ns: &str, relative: &str) -> String {
    if ns == "/" {
        format!("/{relative}")
    } else {
        format!("{ns}/{relative}")
    }
}

/// Whether a params file's node key matches the node `fqn`: keys are fully qualified (rcl
/// puts a `/` before one that has none), with `*` for one name and `**` for any number.
fn key_matches(key: &str, fqn: &str) -> bool {
    let key = if key.starts_with('/') {
        key.to_string()
    } else {
        format!("/{key}")
    };
    ros2args::match_wildcard_pattern(&key, fqn)
}

/// A parameter's value, as flags take it.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Bool(bool),
    /// A number or a string, as text.
    Text(String),
    /// Each item a flag of its own.
    List(Vec<String>),
}

impl Value {
    fn of(p: &ParamAssignment, source: &str) -> Result<Value, BadInput> {
        if let Some(b) = p.as_bool() {
            return Ok(Value::Bool(b));
        }
        if let Some(text) = scalar_text(p.value()) {
            return Ok(Value::Text(text));
        }
        if let Some(items) = p.as_vec() {
            let texts: Option<Vec<String>> = items.iter().map(scalar_text).collect();
            if let Some(texts) = texts {
                return Ok(Value::List(texts));
            }
        }
        Err(BadInput::new(
            source,
            format!(
                "parameter {}: expected a boolean, a number, a string or a list of them",
                p.name
            ),
        ))
    }
}

/// A scalar's text: numbers as written (a YAML integer or real), strings as they are.
fn scalar_text(v: &yaml_rust2::Yaml) -> Option<String> {
    use yaml_rust2::Yaml;
    match v {
        Yaml::Integer(i) => Some(i.to_string()),
        Yaml::Real(text) => Some(text.clone()),
        Yaml::String(s) => Some(s.clone()),
        Yaml::Boolean(b) => Some(b.to_string()),
        _ => None,
    }
}

/// The command line clap parses: `app_args` with the flags that `params` stand for put
/// before the user's own (after the subcommand, if `cmd` has one and `app_args` names it),
/// so that the user's flags override them ([`overriding`] makes clap let the last win).
pub fn with_params(
    cmd: &clap::Command,
    app_args: &[String],
    params: &[(String, Value)],
) -> Result<Vec<String>, BadInput> {
    if params.is_empty() {
        return Ok(app_args.to_vec());
    }
    let (at, target) = match app_args
        .iter()
        .enumerate()
        .skip(1)
        .find_map(|(k, a)| cmd.find_subcommand(a).map(|sub| (k + 1, sub)))
    {
        Some((at, sub)) => (at, sub),
        None => (app_args.len().min(1), cmd),
    };
    let mut flags = Vec::new();
    for (name, value) in params {
        flags.extend(flags_of(target, name, value)?);
    }
    let mut out = app_args[..at].to_vec();
    out.extend(flags);
    out.extend_from_slice(&app_args[at..]);
    Ok(out)
}

/// The flags parameter `name` stands for on `cmd`.
fn flags_of(cmd: &clap::Command, name: &str, value: &Value) -> Result<Vec<String>, BadInput> {
    let long = name.replace('_', "-");
    let Some(arg) = cmd
        .get_arguments()
        .find(|a| a.get_long() == Some(long.as_str()))
    else {
        return Err(BadInput::new(
            &format!("-p {name}"),
            format!(
                "{} has no such parameter (its parameters: {})",
                cmd.get_name(),
                parameter_names(cmd).join(", ")
            ),
        ));
    };
    let flag = format!("--{long}");
    let takes_value = arg.get_action().takes_values();
    Ok(match (value, takes_value) {
        (Value::Bool(true), false) => vec![flag],
        (Value::Bool(false), false) => Vec::new(),
        (Value::Text(t), true) => vec![flag, t.clone()],
        (Value::Bool(b), true) => vec![flag, b.to_string()],
        (Value::List(items), true) => items
            .iter()
            .flat_map(|t| [flag.clone(), t.clone()])
            .collect(),
        (_, false) => {
            return Err(BadInput::new(
                &format!("-p {name}"),
                "is a switch: expected true or false",
            ))
        }
    })
}

/// The parameters `cmd` has: its long flags with underscores (help and version excepted).
pub fn parameter_names(cmd: &clap::Command) -> Vec<String> {
    cmd.get_arguments()
        .filter_map(|a| a.get_long())
        .filter(|l| !matches!(*l, "help" | "version"))
        .map(|l| l.replace('-', "_"))
        .collect()
}

/// `cmd` and its subcommands with `args_override_self`: a flag given twice takes its last
/// value (the parameters' flags come first, the user's after them).
pub fn overriding(cmd: clap::Command) -> clap::Command {
    let names: Vec<String> = cmd
        .get_subcommands()
        .map(|s| s.get_name().to_string())
        .collect();
    let mut cmd = cmd.args_override_self(true);
    for name in names {
        cmd = cmd.mut_subcommand(name, overriding);
    }
    cmd
}

/// The ROS arguments of this process's node, as rcl keeps them in its context: set once by
/// the binary's command-line parsing ([`node_args`]), read when the node starts
/// and names its topics.
static CURRENT: OnceLock<Installed> = OnceLock::new();

#[derive(Debug, Default)]
struct Installed {
    ros: RosArgs,
    parameters: Vec<(String, Param)>,
}

/// Installs the node's ROS arguments and its effective parameters (the values of its flags,
/// for the parameter services); a second call changes nothing.
pub fn install(ros: RosArgs, parameters: Vec<(String, Param)>) {
    let _ = CURRENT.set(Installed { ros, parameters });
}

/// The installed ROS arguments (none if nothing was installed: a test, a tool).
pub fn current() -> &'static RosArgs {
    &CURRENT.get_or_init(Installed::default).ros
}

/// The installed effective parameters.
pub fn parameters() -> &'static [(String, Param)] {
    &CURRENT.get_or_init(Installed::default).parameters
}

/// A parameter's value as the parameter services report it (rcl_interfaces' types).
#[derive(Debug, Clone, PartialEq)]
pub enum Param {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    StringArray(Vec<String>),
}

impl Param {
    fn of_text(text: &str) -> Param {
        if let Ok(i) = text.parse::<i64>() {
            Param::Integer(i)
        } else if let Ok(x) = text.parse::<f64>() {
            Param::Double(x)
        } else {
            Param::String(text.to_string())
        }
    }
}

/// The values `matches` gives the flags of `cmd` (the subcommand that ran, if any), by
/// parameter name: switches as booleans, single values as integers, doubles or strings,
/// repeated values as string arrays; flags without a value (and no default) are left out.
pub fn effective_parameters(
    cmd: &clap::Command,
    matches: &clap::ArgMatches,
) -> Vec<(String, Param)> {
    let (cmd, matches) = match matches.subcommand() {
        Some((name, sub)) => match cmd.find_subcommand(name) {
            Some(sub_cmd) => (sub_cmd, sub),
            None => (cmd, matches),
        },
        None => (cmd, matches),
    };
    let mut out = Vec::new();
    for arg in cmd.get_arguments() {
        let (Some(long), id) = (arg.get_long(), arg.get_id().as_str()) else {
            continue;
        };
        if matches!(long, "help" | "version") {
            continue;
        }
        let name = long.replace('-', "_");
        let value = match arg.get_action() {
            clap::ArgAction::SetTrue | clap::ArgAction::SetFalse => matches
                .try_get_one::<bool>(id)
                .ok()
                .flatten()
                .map(|b| Param::Bool(*b)),
            _ => match matches.try_get_raw(id).ok().flatten() {
                Some(raw) => {
                    let texts: Vec<String> =
                        raw.map(|v| v.to_string_lossy().into_owned()).collect();
                    match texts.as_slice() {
                        [] => None,
                        [one] => Some(Param::of_text(one)),
                        _ => Some(Param::StringArray(texts)),
                    }
                }
                None => None,
            },
        };
        if let Some(value) = value {
            out.push((name, value));
        }
    }
    out
}

/// Prints `error: FLAG: REASON` and exits with 2 (bad input), before anything started.
fn refuse(e: BadInput) -> ! {
    eprintln!("error: {}: {}", e.flag, e.reason);
    std::process::exit(i32::from(Exit::BadInput.code()))
}

/// A node binary's command line, as `T::parse()` would read it, with `--ros-args`
/// (this module): the parameters (params files, then `-p`) become flags before the
/// user's own, and the node's ROS arguments are installed for [`crate::RosNode`].
/// `default_name` gives the node's name from the flags read so far (an agent's from its
/// `--id`). Bad input exits 2 with `error: FLAG: REASON`; clap's own errors and `--help` exit
/// as clap does.
pub fn node_args<T: clap::Parser>(default_name: impl Fn(&clap::ArgMatches) -> String) -> T {
    let split = split(std::env::args_os().collect()).unwrap_or_else(|e| refuse(e));
    let cmd = overriding(T::command());
    // The node's name may depend on a flag set by `-p` (an agent's --id): read the flags
    // with the node-independent `-p` first, leniently.
    let global = for_node(&split.ros, "").unwrap_or_else(|e| refuse(e));
    let first = global
        .cli_params()
        .and_then(|p| with_params(&cmd, &split.app_args, &p))
        .unwrap_or_else(|_| split.app_args.clone());
    let lenient = cmd.clone().ignore_errors(true).try_get_matches_from(&first);
    let name = lenient
        .map(|m| default_name(&m))
        .unwrap_or_else(|_| cmd.get_name().to_string());
    let ros = for_node(&split.ros, &name).unwrap_or_else(|e| refuse(e));
    let fqn = ros.node_fqn(crate::NAMESPACE, &name);
    let argv = ros
        .params_for(&fqn)
        .and_then(|p| with_params(&cmd, &split.app_args, &p))
        .unwrap_or_else(|e| refuse(e));
    let matches = cmd
        .clone()
        .try_get_matches_from(&argv)
        .unwrap_or_else(|e| e.exit());
    let args = T::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    install(ros, effective_parameters(&cmd, &matches));
    args
}

#[cfg(test)]
mod tests;
