//! The heartbeat a node leaves for its supervisor (`formation_launch`'s watchdog): a small
//! JSON file the node rewrites whole (temporary name, then rename) about every
//! [`HEARTBEAT_PERIOD_SECONDS`] while it runs, waits included. A heartbeat that stops changing
//! means the process is frozen (SIGSTOP, a stuck kernel call): every thread of it stopped.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use serde::{Deserialize, Serialize};

/// How often a node rewrites its heartbeat.
pub const HEARTBEAT_PERIOD_SECONDS: f64 = 0.5;

/// The world's heartbeat, in the run's output folder.
pub const WORLD_HEARTBEAT_FILE: &str = "heartbeat.json";

/// The certifier's heartbeat, in the run's output folder.
pub const CERTIFIER_HEARTBEAT_FILE: &str = "certifier_heartbeat.json";

/// One beat.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Heartbeat {
    /// Counts the beats of this process; a beat the supervisor has not seen yet differs.
    pub seq: u64,
    /// The world's current step (0 for the certifier).
    #[serde(default)]
    pub step: u64,
    /// What the node is doing: `certificate` (waiting for it), `stepping`, `stall` (lockstep,
    /// waiting past a step timeout), `final` (after the final status), `certifying`, `verdict`.
    #[serde(default)]
    pub phase: String,
    /// Real time: the agents (1-based ids) whose latest command is overdue at this beat (the
    /// world applies their fallback meanwhile).
    #[serde(default)]
    pub overdue_agents: Vec<u32>,
    /// Lockstep: the agents the world has waited for past a step timeout at this step, for the
    /// supervisor to kill and restart (`world_node run --stall-grace`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stalled: Option<Stalled>,
}

/// A lockstep stall: the step and the agents whose commands for it never came.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Stalled {
    pub step: u64,
    pub agents: Vec<u32>,
}

/// Writes `beat` to `path` whole: a temporary name in the same folder, then a rename (no
/// fsync: a beat matters only while the node runs).
pub fn write_beat(path: &Path, beat: &Heartbeat) -> std::io::Result<()> {
    let text = serde_json::to_string(beat).map_err(std::io::Error::other)?;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    std::fs::write(&tmp, format!("{text}\n"))?;
    std::fs::rename(&tmp, path)
}

/// A node's heartbeat: its main loop sets what it is doing ([`Pulse::set`]), a thread of
/// the node's own writes it every [`HEARTBEAT_PERIOD_SECONDS`], with a new `seq`, so the beat
/// goes on through legitimate waits and stops only when the whole process does.
#[derive(Clone, Debug, Default)]
pub struct Pulse {
    beat: Arc<Mutex<Heartbeat>>,
}

impl Pulse {
    /// Starts the writer thread for `path`; without a path the pulse writes nothing.
    pub fn start(path: Option<PathBuf>, phase: &str) -> Pulse {
        let pulse = Pulse::default();
        pulse.set(|b| b.phase = phase.into());
        if let Some(path) = path {
            let shared = pulse.clone();
            std::thread::spawn(move || shared.write_forever(&path));
        }
        pulse
    }

    /// Changes the beat (the next write carries it).
    pub fn set(&self, change: impl FnOnce(&mut Heartbeat)) {
        change(&mut self.beat.lock().unwrap_or_else(PoisonError::into_inner));
    }

    /// The next beat: the current one with a new `seq`.
    fn next(&self) -> Heartbeat {
        let mut beat = self.beat.lock().unwrap_or_else(PoisonError::into_inner);
        beat.seq += 1;
        beat.clone()
    }

    fn write_forever(&self, path: &Path) {
        let mut warned = false;
        loop {
            if let Err(e) = write_beat(path, &self.next()) {
                if !warned {
                    eprintln!("warning: heartbeat {}: {e}", path.display());
                    warned = true;
                }
            }
            std::thread::sleep(Duration::from_secs_f64(HEARTBEAT_PERIOD_SECONDS));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pulse_numbers_its_beats_and_carries_what_was_set() {
        let pulse = Pulse::start(None, "certificate");
        assert_eq!(pulse.next().seq, 1);
        pulse.set(|b| {
            b.phase = "stepping".into();
            b.step = 12;
        });
        let beat = pulse.next();
        assert_eq!(
            (beat.seq, beat.step, beat.phase.as_str()),
            (2, 12, "stepping")
        );
    }

    #[test]
    fn a_beat_is_written_whole_and_reads_back() {
        let dir = std::env::temp_dir().join(format!("heartbeat-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(WORLD_HEARTBEAT_FILE);
        let beat = Heartbeat {
            seq: 4,
            overdue_agents: vec![3],
            ..Heartbeat::default()
        };
        write_beat(&path, &beat).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(serde_json::from_str::<Heartbeat>(&text).unwrap(), beat);
        assert!(!dir.join("heartbeat.json.tmp").exists());
        // An unwritable place is an error, not a panic.
        assert!(write_beat(&dir.join("no/such/dir/hb.json"), &beat).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_writer_thread_beats_on_its_own() {
        let dir = std::env::temp_dir().join(format!("heartbeat-thread-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(WORLD_HEARTBEAT_FILE);
        let _pulse = Pulse::start(Some(path.clone()), "stepping");
        // Two beats with different seq: waits for the thread (bounded), not a fixed sleep.
        let mut seen = std::collections::BTreeSet::new();
        for _ in 0..200 {
            if let Ok(b) = std::fs::read_to_string(&path)
                .map_err(|_| ())
                .and_then(|t| serde_json::from_str::<Heartbeat>(&t).map_err(|_| ()))
            {
                seen.insert(b.seq);
            }
            if seen.len() >= 2 {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(seen.len() >= 2, "beats seen: {seen:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_beat_without_the_optional_fields_reads_with_defaults() {
        let beat: Heartbeat = serde_json::from_str(r#"{"seq": 3}"#).unwrap();
        assert_eq!(beat.seq, 3);
        assert!(beat.overdue_agents.is_empty() && beat.stalled.is_none());
    }

    #[test]
    fn a_beat_reads_back_as_written() {
        let beat = Heartbeat {
            seq: 7,
            step: 1200,
            phase: "stall".into(),
            overdue_agents: vec![2],
            stalled: Some(Stalled {
                step: 1200,
                agents: vec![4, 5],
            }),
        };
        let text = serde_json::to_string(&beat).unwrap();
        assert_eq!(serde_json::from_str::<Heartbeat>(&text).unwrap(), beat);
    }
}
