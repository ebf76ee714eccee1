//! OUT/processes.json: what the supervisor saw of the run, for `world_node report` and the
//! tests. Every field launch.sh wrote stays, in the same spelling.

use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;

use crate::plan::RunFacts;
use crate::rules::{Restart, Supervisor};

/// The file's contents.
#[derive(Debug, Serialize)]
pub struct Processes {
    /// How many processes were started.
    pub processes: usize,
    /// agents, mode, isolated, hosts, impair, secure.
    #[serde(flatten)]
    pub run: RunFacts,
    /// Start to last exit, in seconds (to the millisecond).
    pub wall_seconds: f64,
    /// The run's exit code (launch.sh's).
    pub exit_code: i32,
    pub restarts: Vec<RestartEntry>,
    /// Per process, in start order: its last exit code (null: never reaped).
    #[serde(serialize_with = "ordered_map")]
    pub exit_codes: Vec<(String, Option<i32>)>,
}

/// One restart.
#[derive(Debug, Serialize)]
pub struct RestartEntry {
    pub name: String,
    pub exit_code: i32,
    pub at_seconds: f64,
    /// `crashed`, or `frozen` (the watchdog killed it).
    pub cause: &'static str,
}

impl Processes {
    /// The record of a finished run.
    pub fn of(sup: &Supervisor, run: &RunFacts, wall_seconds: f64) -> Processes {
        let exit_codes = sup.exit_codes();
        Processes {
            processes: exit_codes.len(),
            run: run.clone(),
            wall_seconds: millis(wall_seconds),
            exit_code: sup.code(),
            restarts: sup.restarts().iter().map(RestartEntry::of).collect(),
            exit_codes,
        }
    }

    /// Pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        let text = serde_json::to_string_pretty(self)
            .unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
        format!("{text}\n")
    }
}

impl RestartEntry {
    fn of(r: &Restart) -> RestartEntry {
        RestartEntry {
            name: r.name.clone(),
            exit_code: r.exit_code,
            at_seconds: millis(r.at_seconds),
            cause: if r.frozen { "frozen" } else { "crashed" },
        }
    }
}

/// Seconds rounded to the millisecond, as launch.sh printed them.
fn millis(seconds: f64) -> f64 {
    (seconds * 1000.0).round() / 1000.0
}

fn ordered_map<S: Serializer>(v: &[(String, Option<i32>)], s: S) -> Result<S::Ok, S::Error> {
    let mut map = s.serialize_map(Some(v.len()))?;
    for (name, code) in v {
        map.serialize_entry(name, code)?;
    }
    map.end()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::Policy;
    use crate::rules::Event;

    #[test]
    fn processes_json_has_every_field_the_report_reads() {
        let names: Vec<String> = ["certifier", "world", "agent_1"].map(String::from).into();
        let (mut sup, _) = Supervisor::start(Policy::default(), &names, "/o");
        let exit = |sup: &mut Supervisor, name: &str, code, now| {
            sup.handle(Event::Exited {
                name: name.into(),
                code,
                now,
            })
        };
        exit(&mut sup, "agent_1", 137, 2.5);
        exit(&mut sup, "certifier", 0, 3.0);
        exit(&mut sup, "agent_1", 0, 9.0);
        exit(&mut sup, "world", 0, 9.1);
        let run = RunFacts {
            agents: 1,
            mode: "lockstep".into(),
            isolated: true,
            ..RunFacts::default()
        };
        let text = Processes::of(&sup, &run, 9.12345).to_json();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["processes"], 3);
        assert_eq!(v["agents"], 1);
        assert_eq!(v["mode"], "lockstep");
        assert_eq!(v["isolated"], true);
        assert_eq!(v["hosts"], false);
        assert_eq!(v["impair"], "");
        assert_eq!(v["secure"], false);
        assert_eq!(v["wall_seconds"], 9.123);
        assert_eq!(v["exit_code"], 0);
        assert_eq!(v["restarts"][0]["name"], "agent_1");
        assert_eq!(v["restarts"][0]["exit_code"], 137);
        assert_eq!(v["restarts"][0]["at_seconds"], 2.5);
        assert_eq!(v["restarts"][0]["cause"], "crashed");
        assert_eq!(v["exit_codes"]["world"], 0);
        // In start order, as the report lists them.
        let order: Vec<&str> = ["\"certifier\": 0", "\"world\": 0", "\"agent_1\": 0"]
            .into_iter()
            .collect();
        let at: Vec<usize> = order.iter().map(|k| text.find(k).expect(k)).collect();
        assert!(at.windows(2).all(|w| w[0] < w[1]), "{text}");
    }

    #[test]
    fn a_process_never_reaped_has_a_null_code() {
        let names: Vec<String> = ["world"].map(String::from).into();
        let (sup, _) = Supervisor::start(Policy::default(), &names, "/o");
        let v: serde_json::Value =
            serde_json::from_str(&Processes::of(&sup, &RunFacts::default(), 1.0).to_json())
                .unwrap();
        assert!(v["exit_codes"]["world"].is_null());
        assert_eq!(v["exit_code"], 1, "no world code: Exit::Failure");
    }
}
