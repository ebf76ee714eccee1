//! The world's checkpoint: everything a restarted `world_node run --resume` needs to go on
//! exactly where the checkpoint was taken.
//!
//! - **What.** The world's changing state ([`WorldSnapshot`]: step, positions, velocities,
//!   edge set with its weights), the metric accumulators ([`RunMetrics`]), the rejected
//!   commands counted so far, the length of `trajectory.csv` at that step, the world's
//!   incarnation, and the certificate it accepted (opaque bytes the binary relays again).
//! - **Whose.** The scenario file's digest and the run settings (theta, dt, steps,
//!   record_every) are kept and must match on resume: a checkpoint of another run is refused.
//! - **How.** JSON (floats round-trip exactly; non-finite ones as text) behind a header line
//!   with its length and SHA-256, written in place into one of two slot files,
//!   `checkpoint.0` and `checkpoint.1`, alternately ([`CheckpointWriter`]). A process killed
//!   mid-write spoils only the slot it was writing, whose checksum then fails; the other
//!   holds the previous checkpoint. [`Checkpoint::load`] takes the valid slot with the
//!   highest `sequence`. Decision: not the usual temporary file renamed over the old one,
//!   because on this ext4 a rename over an existing file costs about 1.9 ms (the kernel
//!   flushes the new file's data first), more than a lockstep step of Example 2; an in-place
//!   write costs microseconds. No fsync: it is for a crashed or killed process, not a lost
//!   machine.
//!
//! In lockstep, resuming from a checkpoint of step k and running on gives the same files as
//! never stopping: the world at k is the same, the agents' commands of step k are functions of
//! it, and the recorder cuts `trajectory.csv` back to the rows before k.

use std::fs::{File, OpenOptions};
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

use formation_core::Scenario;
use serde::{Deserialize, Serialize};

use crate::commands::Rejections;
use crate::metrics::RunMetrics;
use crate::sim::RunSettings;
use crate::world::{World, WorldSnapshot};

/// The two slot files in the run's output folder.
pub const CHECKPOINT_FILES: [&str; 2] = ["checkpoint.0", "checkpoint.1"];

/// The first word of a slot's header line.
const MAGIC: &str = "formation-checkpoint";

/// Bumped when the layout changes: an older checkpoint is refused, not misread.
/// 2: the metrics keep the active collision barriers as a list of pairs (was N x N flags).
/// 3: the metrics keep the current W of (17) (metrics.csv records it).
pub const CHECKPOINT_VERSION: u32 = 3;

/// Steps between two checkpoints of `world_node run` by default. Measured on Example 2 (the
/// README's reliability table): a checkpoint costs about 1% of a lockstep step, so every 10th
/// step costs about 0.1%.
pub const DEFAULT_CHECKPOINT_EVERY: u64 = 10;

/// One checkpoint (module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    pub version: u32,
    /// One more for every checkpoint of the run, across incarnations: the newest slot wins.
    pub sequence: u64,
    pub scenario_digest: String,
    pub theta: Vec<f64>,
    pub dt: f64,
    pub steps: u64,
    pub record_every: usize,
    /// 0 for the run's first world process, one more after each resume.
    pub incarnation: u32,
    pub world: WorldSnapshot,
    pub metrics: RunMetrics,
    pub rejected_commands: Rejections,
    /// Bytes of `trajectory.csv` holding the rows of the steps before `world.step_index`.
    pub trajectory_bytes: u64,
    /// The accepted certificate as the binary encodes it (hex), to relay it again.
    pub certificate: String,
}

/// Why a checkpoint cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("no usable checkpoint: {0}")]
    Unreadable(String),
    #[error("{path}: a checkpoint of another run: {reason}")]
    OtherRun { path: String, reason: String },
}

impl Checkpoint {
    /// The slot files in `out_dir`.
    pub fn paths(out_dir: &Path) -> [PathBuf; 2] {
        CHECKPOINT_FILES.map(|f| out_dir.join(f))
    }

    /// Removes the slot files (the run is over).
    pub fn remove(out_dir: &Path) {
        for p in Checkpoint::paths(out_dir) {
            let _ = std::fs::remove_file(p);
        }
    }

    /// The header line and the JSON, as a slot holds them.
    pub fn encode(&self) -> std::io::Result<Vec<u8>> {
        let json = serde_json::to_string(self).map_err(std::io::Error::other)?;
        let sum = formation_core::scenario::digest(&json);
        Ok(format!("{MAGIC} {} {sum}\n{json}", json.len()).into_bytes())
    }

    /// The checkpoint of a slot's bytes (anything after the announced length is left over
    /// from a longer earlier write), or why there is none.
    pub fn decode(bytes: &[u8]) -> Result<Checkpoint, String> {
        let newline = bytes
            .iter()
            .position(|&b| b == b'\n')
            .ok_or("no header line")?;
        let header = std::str::from_utf8(&bytes[..newline]).map_err(|_| "header is not text")?;
        let fields: Vec<&str> = header.split(' ').collect();
        let [MAGIC, len, sum] = fields[..] else {
            return Err(format!("not a checkpoint header: '{header}'"));
        };
        let len: usize = len.parse().map_err(|_| format!("bad length '{len}'"))?;
        let body = bytes
            .get(newline + 1..newline + 1 + len)
            .ok_or("shorter than its header says (a write was cut)")?;
        let json = std::str::from_utf8(body).map_err(|_| "not text")?;
        if formation_core::scenario::digest(json) != sum {
            return Err("checksum mismatch (a write was cut)".into());
        }
        serde_json::from_str(json).map_err(|e| e.to_string())
    }

    /// The newest valid checkpoint in `out_dir`, if there is any slot, checked against the
    /// run it must belong to.
    pub fn load(
        out_dir: &Path,
        s: &Scenario,
        settings: &RunSettings,
    ) -> Result<Option<Checkpoint>, CheckpointError> {
        let mut found: Option<Checkpoint> = None;
        let mut problems = Vec::new();
        for path in Checkpoint::paths(out_dir) {
            let bytes = match std::fs::read(&path) {
                // An empty slot was opened but never written.
                Ok(b) if b.is_empty() => continue,
                Ok(b) => b,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
                Err(source) => {
                    let path = path.display().to_string();
                    return Err(CheckpointError::Io { path, source });
                }
            };
            match Checkpoint::decode(&bytes) {
                Ok(c) if found.as_ref().is_none_or(|f| c.sequence > f.sequence) => found = Some(c),
                Ok(_) => {}
                Err(why) => problems.push(format!("{}: {why}", path.display())),
            }
        }
        let Some(c) = found else {
            return match problems.is_empty() {
                true => Ok(None),
                false => Err(CheckpointError::Unreadable(problems.join("; "))),
            };
        };
        if let Some(reason) = c.mismatch(s, settings) {
            let path = out_dir.display().to_string();
            return Err(CheckpointError::OtherRun { path, reason });
        }
        Ok(Some(c))
    }

    /// What differs from the run of `s` with `settings`, if anything.
    fn mismatch(&self, s: &Scenario, settings: &RunSettings) -> Option<String> {
        let differs = |what: &str, ours: String, theirs: String| {
            Some(format!("{what} is {theirs}, this run's is {ours}"))
        };
        if self.version != CHECKPOINT_VERSION {
            return differs(
                "the version",
                CHECKPOINT_VERSION.to_string(),
                self.version.to_string(),
            );
        }
        if self.scenario_digest != s.digest {
            return differs(
                "the scenario digest",
                s.digest.clone(),
                self.scenario_digest.clone(),
            );
        }
        let ours = (
            &settings.theta,
            settings.dt,
            settings.steps,
            settings.record_every,
        );
        let theirs = (&self.theta, self.dt, self.steps, self.record_every);
        if ours != theirs {
            return differs(
                "(theta, dt, steps, record_every)",
                format!("{ours:?}"),
                format!("{theirs:?}"),
            );
        }
        if self.world.step_index > self.steps {
            return Some(format!(
                "step {} is past the run's {} steps",
                self.world.step_index, self.steps
            ));
        }
        None
    }

    /// The world it holds, for scenario `s`.
    pub fn world(&self, s: &Scenario) -> Result<World, String> {
        World::restore(s, &self.theta, self.dt, &self.world)
    }
}

/// Writes checkpoints into the two slots in turn (slot `sequence % 2`), in place.
pub struct CheckpointWriter {
    slots: [File; 2],
}

impl CheckpointWriter {
    /// Opens (creates) the slot files of `out_dir`; their contents stay until overwritten.
    pub fn open(out_dir: &Path) -> std::io::Result<CheckpointWriter> {
        let open = |p: &PathBuf| {
            OpenOptions::new()
                .write(true)
                .create(true)
                .truncate(false)
                .open(p)
        };
        let [a, b] = Checkpoint::paths(out_dir);
        Ok(CheckpointWriter {
            slots: [open(&a)?, open(&b)?],
        })
    }

    /// Writes `c` over the older slot.
    pub fn write(&mut self, c: &Checkpoint) -> std::io::Result<()> {
        let bytes = c.encode()?;
        self.slots[(c.sequence % 2) as usize].write_all_at(&bytes, 0)
    }
}

/// Serde for f64 that JSON cannot hold as a number: finite values as numbers, the others as
/// the text "inf", "-inf" or "NaN" (`#[serde(with = "crate::checkpoint::float")]`).
pub mod float {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        if x.is_finite() {
            s.serialize_f64(*x)
        } else {
            s.serialize_str(&x.to_string())
        }
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum NumberOrText {
        Number(f64),
        Text(String),
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        match NumberOrText::deserialize(d)? {
            NumberOrText::Number(x) => Ok(x),
            NumberOrText::Text(t) => t
                .parse::<f64>()
                .ok()
                .filter(|x| !x.is_finite())
                .ok_or_else(|| serde::de::Error::custom(format!("not a number: '{t}'"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commands::{Reason, Rejection};
    use crate::sim::SimOptions;

    fn example2() -> Scenario {
        Scenario::from_toml_str(include_str!("../../scenarios/example2.toml")).unwrap()
    }

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("checkpoint_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// Example 2 run in process to `steps`, as a checkpoint.
    fn checkpoint_after(s: &Scenario, settings: &RunSettings, steps: u64) -> Checkpoint {
        let mut world = World::new(s, &settings.theta);
        let mut metrics = RunMetrics::new(&world, s.radii.d_s, s.radii.r_z);
        let mut u = vec![0.0; 12];
        for _ in 0..steps {
            world.all_inputs(&mut u);
            metrics.observe_inputs(&u, 2);
            let changes = world.step(&u);
            metrics.observe_step(&world, &changes);
        }
        let mut rejected = Rejections::default();
        rejected.count(&Rejection {
            agent: 2,
            reason: Reason::TooLarge,
            detail: String::new(),
        });
        Checkpoint {
            version: CHECKPOINT_VERSION,
            sequence: steps,
            scenario_digest: s.digest.clone(),
            theta: settings.theta.clone(),
            dt: settings.dt,
            steps: settings.steps,
            record_every: settings.record_every,
            incarnation: 1,
            world: world.snapshot(),
            metrics,
            rejected_commands: rejected,
            trajectory_bytes: 12345,
            certificate: "00ff".into(),
        }
    }

    fn settings(s: &Scenario) -> RunSettings {
        RunSettings::resolve(s, &SimOptions::default()).unwrap()
    }

    #[test]
    fn a_checkpoint_round_trips_exactly_and_gives_the_same_world() {
        let s = example2();
        let settings = settings(&s);
        // Far enough that edges were added and removed (Example 2 has edge events by then).
        let c = checkpoint_after(&s, &settings, 1500);
        assert!(c.metrics.edges_added + c.metrics.edges_removed > 0);
        let dir = temp_dir("round_trip");
        CheckpointWriter::open(&dir).unwrap().write(&c).unwrap();
        let back = Checkpoint::load(&dir, &s, &settings).unwrap().unwrap();
        assert_eq!(back, c);
        let world = back.world(&s).unwrap();
        assert_eq!(world.snapshot(), c.world);
        assert_eq!(world.time(), 1500.0 * s.dt);
        // Going on from the restored world is going on from the original.
        let mut original = c.world(&s).unwrap();
        let mut restored = world;
        let mut u = vec![0.0; 12];
        for _ in 0..300 {
            original.all_inputs(&mut u);
            original.step(&u);
            restored.all_inputs(&mut u);
            restored.step(&u);
        }
        assert_eq!(restored.snapshot(), original.snapshot());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_cut_write_leaves_the_previous_checkpoint() {
        let s = example2();
        let settings = settings(&s);
        let dir = temp_dir("cut");
        let mut w = CheckpointWriter::open(&dir).unwrap();
        let older = checkpoint_after(&s, &settings, 21);
        let newer = checkpoint_after(&s, &settings, 30);
        w.write(&older).unwrap();
        w.write(&newer).unwrap();
        let load = || Checkpoint::load(&dir, &s, &settings);
        assert_eq!(load().unwrap().unwrap().sequence, 30);
        // A write of a later one, killed half-way through, over the slot of step 30.
        let bytes = checkpoint_after(&s, &settings, 32).encode().unwrap();
        let slot = &Checkpoint::paths(&dir)[0];
        let mut spoiled = std::fs::read(slot).unwrap();
        spoiled[..bytes.len() / 2].copy_from_slice(&bytes[..bytes.len() / 2]);
        std::fs::write(slot, &spoiled).unwrap();
        let err = Checkpoint::decode(&spoiled).unwrap_err();
        assert!(err.contains("a write was cut"), "{err}");
        assert_eq!(load().unwrap().unwrap(), older);
        // A shorter checkpoint written over a longer one: the rest is ignored.
        let mut short = older.clone();
        short.certificate.clear();
        short.sequence = 33;
        w.write(&short).unwrap();
        assert_eq!(load().unwrap().unwrap(), short);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn non_finite_metrics_survive_the_json() {
        let s = example2();
        let settings = settings(&s);
        let mut c = checkpoint_after(&s, &settings, 3);
        c.metrics.lyapunov_max = f64::INFINITY;
        c.metrics.min_distance = f64::NEG_INFINITY;
        c.metrics.formation_error = f64::NAN;
        let text = serde_json::to_string(&c).unwrap();
        let back: Checkpoint = serde_json::from_str(&text).unwrap();
        assert_eq!(back.metrics.lyapunov_max, f64::INFINITY);
        assert_eq!(back.metrics.min_distance, f64::NEG_INFINITY);
        assert!(back.metrics.formation_error.is_nan());
        let bad = text.replacen("\"inf\"", "\"fast\"", 1);
        let err = serde_json::from_str::<Checkpoint>(&bad).unwrap_err();
        assert!(err.to_string().contains("not a number: 'fast'"), "{err}");
    }

    #[test]
    fn a_checkpoint_of_another_run_is_refused_naming_the_difference() {
        let s = example2();
        let settings = settings(&s);
        let dir = temp_dir("other_run");
        assert!(Checkpoint::load(&dir, &s, &settings).unwrap().is_none());
        let c = checkpoint_after(&s, &settings, 2);
        let refused = |c: Checkpoint| {
            Checkpoint::remove(&dir);
            CheckpointWriter::open(&dir).unwrap().write(&c).unwrap();
            Checkpoint::load(&dir, &s, &settings)
                .unwrap_err()
                .to_string()
        };
        let other_dt = Checkpoint {
            dt: 0.02,
            ..c.clone()
        };
        assert!(refused(other_dt).contains("a checkpoint of another run: (theta, dt"));
        let other_file = Checkpoint {
            scenario_digest: "0".repeat(64),
            ..c.clone()
        };
        assert!(refused(other_file).contains("the scenario digest is 0000"));
        let newer = Checkpoint {
            version: 99,
            ..c.clone()
        };
        assert!(refused(newer).contains(&format!(
            "the version is 99, this run's is {CHECKPOINT_VERSION}"
        )));
        std::fs::write(&Checkpoint::paths(&dir)[0], "{\"version\": 1").unwrap();
        let err = Checkpoint::load(&dir, &s, &settings)
            .unwrap_err()
            .to_string();
        assert!(err.contains("no usable checkpoint"), "{err}");
        assert!(err.contains("checkpoint.0: no header line"), "{err}");
        let mut short = c.clone();
        short.world.positions.pop();
        assert_eq!(
            short.world(&s).unwrap_err(),
            "positions: 11 values, expected 12"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
