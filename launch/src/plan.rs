//! The plan `launch.sh` writes (OUT/plan.json) and `formation_launch` runs: every process with
//! its command line (already wrapped for `--hosts`), its log, and the supervision policy.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// A run to supervise.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    /// The run's output folder (summary.json, certificate.json, heartbeats, processes.json).
    pub out: PathBuf,
    /// `world_node`, for the report and the figures at the end.
    pub world_node: PathBuf,
    /// The processes, started in this order.
    pub processes: Vec<ProcessSpec>,
    pub policy: Policy,
    /// What processes.json says about the run (copied into it).
    pub run: RunFacts,
    /// Files that exist only while the run does (netns.pid, netns.domain), removed at its end.
    #[serde(default)]
    pub remove_at_end: Vec<PathBuf>,
    /// No progress line on stderr.
    #[serde(default)]
    pub quiet: bool,
}

/// One process of the run.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessSpec {
    /// `world`, `certifier`, `recorder` or `agent_I`: the name decides the rules that apply.
    pub name: String,
    /// The command line, program first.
    pub argv: Vec<String>,
    /// stdout and stderr go here (truncated at the start, appended to on a restart).
    pub log: PathBuf,
    /// The heartbeat file the process rewrites (formation_core::heartbeat), if it has one.
    #[serde(default)]
    pub heartbeat: Option<PathBuf>,
}

/// The supervision policy (launch.sh's flags).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Policy {
    /// Restart crashed and frozen processes (off: --no-respawn).
    pub respawn: bool,
    /// Restarts per process within any `restart_window_seconds` (--max-restarts).
    pub max_restarts: u32,
    /// The window of `max_restarts` in seconds (--restart-window); 0: the whole run.
    pub restart_window_seconds: f64,
    /// Wall-clock limit of the whole run (--timeout).
    pub timeout_seconds: f64,
    /// A node that shows no progress for this long is frozen (--watchdog); 0: no watchdog.
    pub watchdog_seconds: f64,
    /// --record: the recorder may still take the world's last samples after its files.
    pub record: bool,
}

impl Default for Policy {
    fn default() -> Self {
        Policy {
            respawn: true,
            max_restarts: 3,
            restart_window_seconds: 600.0,
            timeout_seconds: 3600.0,
            watchdog_seconds: 5.0,
            record: false,
        }
    }
}

/// Facts about the run for processes.json.
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RunFacts {
    pub agents: u32,
    pub mode: String,
    pub isolated: bool,
    pub hosts: bool,
    pub impair: String,
    pub secure: bool,
}

impl Plan {
    /// A plan from its JSON text; the error names the field and the reason, and a plan
    /// without processes, with an empty command line or two processes of one name is refused.
    pub fn parse(text: &str) -> Result<Plan, String> {
        let plan: Plan = serde_json::from_str(text).map_err(|e| e.to_string())?;
        if plan.processes.is_empty() {
            return Err("processes: empty".into());
        }
        for (i, p) in plan.processes.iter().enumerate() {
            if p.argv.is_empty() {
                return Err(format!("processes[{i}].argv: empty"));
            }
            if plan.processes[..i].iter().any(|q| q.name == p.name) {
                return Err(format!("processes[{i}].name: {} appears twice", p.name));
            }
        }
        plan.policy.check()?;
        Ok(plan)
    }
}

impl Policy {
    fn check(&self) -> Result<(), String> {
        let fields = [
            ("restart_window_seconds", self.restart_window_seconds),
            ("timeout_seconds", self.timeout_seconds),
            ("watchdog_seconds", self.watchdog_seconds),
        ];
        for (field, value) in fields {
            if !(value.is_finite() && value >= 0.0) {
                return Err(format!(
                    "policy.{field}: expected seconds >= 0, got {value}"
                ));
            }
        }
        Ok(())
    }
}

impl ProcessSpec {
    /// The command line of the world's next incarnation: `--resume` added (once), before
    /// its `--ros-args` if it has them (everything after `--ros-args` is ROS's).
    pub fn argv_resuming(&self) -> Vec<String> {
        let mut argv = self.argv.clone();
        if !argv.iter().any(|a| a == "--resume") {
            let at = argv
                .iter()
                .position(|a| a == "--ros-args")
                .unwrap_or(argv.len());
            argv.insert(at, "--resume".to_string());
        }
        argv
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_resumed_world_gets_resume_before_its_ros_args() {
        let spec = |argv: &[&str]| ProcessSpec {
            name: "world".into(),
            argv: argv.iter().map(|a| a.to_string()).collect(),
            log: "/o/logs/world.log".into(),
            heartbeat: None,
        };
        let plain = spec(&["world_node", "run", "--out", "/o"]);
        assert_eq!(
            plain.argv_resuming(),
            ["world_node", "run", "--out", "/o", "--resume"]
        );
        let ros = spec(&["world_node", "run", "--ros-args", "-r", "__ns:=/t2"]);
        assert_eq!(
            ros.argv_resuming(),
            [
                "world_node",
                "run",
                "--resume",
                "--ros-args",
                "-r",
                "__ns:=/t2"
            ]
        );
        let again = spec(&["world_node", "run", "--resume"]);
        assert_eq!(again.argv_resuming(), again.argv);
    }

    fn text(processes: &str, policy: &str) -> String {
        format!(
            r#"{{"out": "/o", "world_node": "/b/world_node", "processes": [{processes}],
                "policy": {policy},
                "run": {{"agents": 1, "mode": "lockstep", "isolated": false, "hosts": false,
                         "impair": "", "secure": false}}}}"#
        )
    }

    const POLICY: &str = r#"{"respawn": true, "max_restarts": 3, "restart_window_seconds": 600,
        "timeout_seconds": 3600, "watchdog_seconds": 5, "record": false}"#;

    #[test]
    fn a_plan_reads_with_its_processes_in_order() {
        let procs = r#"{"name": "world", "argv": ["/b/world_node", "run"], "log": "/o/logs/world.log",
                        "heartbeat": "/o/heartbeat.json"},
                       {"name": "agent_1", "argv": ["/b/agent_node"], "log": "/o/logs/agent_1.log"}"#;
        let plan = Plan::parse(&text(procs, POLICY)).unwrap();
        assert_eq!(plan.processes.len(), 2);
        assert_eq!(plan.processes[1].name, "agent_1");
        assert!(plan.processes[1].heartbeat.is_none());
        assert_eq!(plan.policy, Policy::default());
    }

    #[test]
    fn a_bad_plan_is_refused_naming_the_field() {
        let no_argv = r#"{"name": "world", "argv": [], "log": "/o/w.log"}"#;
        assert!(Plan::parse(&text(no_argv, POLICY))
            .unwrap_err()
            .contains("processes[0].argv"));
        let twice =
            r#"{"name": "w", "argv": ["x"], "log": "a"}, {"name": "w", "argv": ["y"], "log": "b"}"#;
        assert!(Plan::parse(&text(twice, POLICY))
            .unwrap_err()
            .contains("appears twice"));
        let negative = POLICY.replace("\"watchdog_seconds\": 5", "\"watchdog_seconds\": -1");
        let one = r#"{"name": "w", "argv": ["x"], "log": "a"}"#;
        assert!(Plan::parse(&text(one, &negative))
            .unwrap_err()
            .contains("policy.watchdog_seconds"));
        let unknown = POLICY.replace("\"record\"", "\"recrod\"");
        assert!(Plan::parse(&text(one, &unknown))
            .unwrap_err()
            .contains("recrod"));
    }
}
