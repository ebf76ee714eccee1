//! The run's records, beside each other in its output folder:
//!
//! - `trajectory.csv`: one row per recorded step, t, then per agent position, velocity and
//!   the input applied from that state;
//! - `metrics.csv`: the same rows' t and step with the connectivity metric (lambda_2 of the
//!   current graph) and W of (17), as the run's metrics computed them;
//! - `edges.csv`: the edge set of Fig. 2 as an event log, the initial edges (event
//!   `initial`, weight G_ij(t0, theta)) at step 0, then every edge `added` (weight 1) or
//!   `removed` at the step the hysteresis changed it; `formation` is 1 for pairs of E^f.
//!   The graph at step k is the initial set plus the events of the steps up to k (the
//!   hysteresis depends on history, so it cannot be recomputed from thinned rows).
//!
//! Rows are buffered and reach each file whole, [`WRITE_CHUNK`] bytes or so at a time, each
//! in one `write`: a process killed at any moment leaves files that end with a complete
//! row. [`Recorder::commit`] writes what is buffered and returns the trajectory's length,
//! which a checkpoint keeps; [`Recorder::resume`] cuts the trajectory back to that length,
//! and at the first record after it the other two logs back to the resumed step (both
//! carry the step of each row), so the rows a restarted world writes again replace those
//! written after the checkpoint.

use std::fmt::Write as _;
use std::fs::{File, OpenOptions};
use std::io::{Seek, SeekFrom, Write};
use std::path::Path;

use crate::edges::EdgeChanges;
use crate::error::SimError;
use crate::metrics::RunMetrics;
use crate::world::World;

/// Buffered bytes above which the rows are written out.
pub const WRITE_CHUNK: usize = 64 * 1024;

/// The file names in the run's output folder.
pub const TRAJECTORY_FILE: &str = "trajectory.csv";
pub const METRICS_FILE: &str = "metrics.csv";
pub const EDGES_FILE: &str = "edges.csv";

/// The header rows of `metrics.csv` and `edges.csv`.
pub const METRICS_HEADER: &str = "t,step,algebraic_connectivity,lyapunov\n";
pub const EDGES_HEADER: &str = "t,step,i,j,event,weight,formation\n";

/// Writes the run's records (or nothing, without an output folder).
pub struct Recorder {
    every: usize,
    logs: Option<Logs>,
    /// The metrics' lambda_2 and W of the state being recorded ([`Recorder::observe`]).
    observed: (f64, f64),
}

struct Logs {
    trajectory: LogFile,
    metrics: LogFile,
    edges: LogFile,
    start: Start,
}

/// What the first record of this process does to the event logs.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Start {
    /// A new run: log the initial edge set.
    Fresh,
    /// A resumed run: cut the logs back to the world's step.
    Resumed,
    Done,
}

/// One append-only CSV file and the rows not yet written.
struct LogFile {
    file: File,
    path: String,
    buffer: String,
    /// Bytes already in the file.
    written: u64,
}

impl LogFile {
    fn create(dir: &Path, name: &str, header: &str) -> Result<LogFile, SimError> {
        let path = dir.join(name);
        let file = File::create(&path).map_err(output_error(&path))?;
        Ok(LogFile {
            file,
            path: path.display().to_string(),
            buffer: header.to_string(),
            written: 0,
        })
    }

    /// The file cut back to `length` bytes (refused when it is shorter).
    fn reopen(dir: &Path, name: &str, length: Option<u64>) -> Result<LogFile, SimError> {
        let path = dir.join(name);
        let fail = output_error(&path);
        let mut file = OpenOptions::new().write(true).open(&path).map_err(&fail)?;
        let found = file.metadata().map_err(&fail)?.len();
        let length = length.unwrap_or(found);
        if found < length {
            return Err(fail(std::io::Error::other(format!(
                "{found} bytes, shorter than the {length} bytes the checkpoint recorded"
            ))));
        }
        file.set_len(length).map_err(&fail)?;
        file.seek(SeekFrom::End(0)).map_err(&fail)?;
        Ok(LogFile {
            file,
            path: path.display().to_string(),
            buffer: String::new(),
            written: length,
        })
    }

    /// Writes the buffered rows. When the write fails (a full disk), the part of them that
    /// made it is cut off again, so the file always ends with a whole row, and the error
    /// names the file and what it kept.
    fn flush(&mut self) -> std::io::Result<()> {
        if self.buffer.is_empty() {
            return Ok(());
        }
        if let Err(e) = self.file.write_all(self.buffer.as_bytes()) {
            let kept = self.written;
            let cut = self
                .file
                .set_len(kept)
                .and_then(|()| self.file.seek(SeekFrom::Start(kept)));
            let whole = match cut {
                Ok(_) => format!("it ends with a whole row, {kept} bytes"),
                Err(c) => format!("cutting it back to its {kept} bytes of whole rows failed: {c}"),
            };
            return Err(std::io::Error::new(
                e.kind(),
                format!("{}: {e} ({whole})", self.path),
            ));
        }
        self.written += self.buffer.len() as u64;
        self.buffer.clear();
        Ok(())
    }

    fn flush_if_full(&mut self) -> std::io::Result<()> {
        if self.buffer.len() >= WRITE_CHUNK {
            self.flush()?;
        }
        Ok(())
    }

    /// Keeps the header and the rows whose step (second column) is below `limit`.
    fn keep_steps_below(&mut self, limit: u64) -> std::io::Result<()> {
        self.flush()?;
        let text = std::fs::read_to_string(&self.path)?;
        let mut keep = 0;
        for (n, line) in text.split_inclusive('\n').enumerate() {
            let step = line.split(',').nth(1).and_then(|s| s.parse::<u64>().ok());
            let kept = line.ends_with('\n')
                && match step {
                    Some(k) => k < limit,
                    None => n == 0,
                };
            if !kept {
                break;
            }
            keep += line.len();
        }
        self.file.set_len(keep as u64)?;
        self.file.seek(SeekFrom::End(0))?;
        self.written = keep as u64;
        Ok(())
    }
}

impl Recorder {
    /// New `trajectory.csv`, `metrics.csv` and `edges.csv` in `out_dir` (created if
    /// needed) with their header rows.
    pub fn new(
        out_dir: Option<&Path>,
        n: usize,
        dim: usize,
        every: usize,
    ) -> Result<Recorder, SimError> {
        let Some(dir) = out_dir else {
            return Ok(Recorder::nowhere(every));
        };
        std::fs::create_dir_all(dir).map_err(output_error(&dir.join(TRAJECTORY_FILE)))?;
        let logs = Logs {
            trajectory: LogFile::create(dir, TRAJECTORY_FILE, &header(n, dim))?,
            metrics: LogFile::create(dir, METRICS_FILE, METRICS_HEADER)?,
            edges: LogFile::create(dir, EDGES_FILE, EDGES_HEADER)?,
            start: Start::Fresh,
        };
        Ok(Recorder::with(every, logs))
    }

    /// The records of an interrupted run: `trajectory.csv` cut back to the `length` a
    /// checkpoint recorded, the other logs at the first record (module docs); new rows
    /// follow.
    pub fn resume(out_dir: &Path, every: usize, length: u64) -> Result<Recorder, SimError> {
        let logs = Logs {
            trajectory: LogFile::reopen(out_dir, TRAJECTORY_FILE, Some(length))?,
            metrics: LogFile::reopen(out_dir, METRICS_FILE, None)?,
            edges: LogFile::reopen(out_dir, EDGES_FILE, None)?,
            start: Start::Resumed,
        };
        Ok(Recorder::with(every, logs))
    }

    fn with(every: usize, logs: Logs) -> Recorder {
        Recorder {
            every,
            logs: Some(logs),
            observed: (f64::NAN, f64::NAN),
        }
    }

    fn nowhere(every: usize) -> Recorder {
        Recorder {
            every,
            logs: None,
            observed: (f64::NAN, f64::NAN),
        }
    }

    /// Takes the metrics' lambda_2 and W of the world's current state, for the next row of
    /// `metrics.csv`.
    pub fn observe(&mut self, metrics: &RunMetrics) {
        self.observed = (metrics.current_connectivity(), metrics.current_lyapunov());
    }

    /// Whether step `k` gets a row (every `every` steps; the last step always does, through
    /// [`Recorder::record`]'s `force`).
    pub fn records(&self, k: u64) -> bool {
        k.is_multiple_of(self.every as u64)
    }

    /// Records step k's state and the input applied from it (every `every` steps, and
    /// always when `force`).
    pub fn record(&mut self, world: &World, inputs: &[f64], force: bool) -> std::io::Result<()> {
        let k = world.step_index();
        let recorded = force || self.records(k);
        let Some(logs) = self.logs.as_mut() else {
            return Ok(());
        };
        logs.start_once(world)?;
        if !recorded {
            return Ok(());
        }
        // Formatted straight into the buffer (the same digits as `to_string`, no allocation per
        // number: `simulate` records every step by default).
        let dim = world.dimension();
        let row = &mut logs.trajectory.buffer;
        let _ = write!(row, "{}", world.time());
        for i in 0..world.n_agents() {
            let u = &inputs[i * dim..(i + 1) * dim];
            for part in [world.position(i), world.velocity(i), u] {
                for x in part {
                    let _ = write!(row, ",{x}");
                }
            }
        }
        row.push('\n');
        let (lambda2, w) = self.observed;
        let _ = writeln!(logs.metrics.buffer, "{},{k},{lambda2},{w}", world.time());
        logs.trajectory.flush_if_full()?;
        logs.metrics.flush_if_full()
    }

    /// Logs the edges the step into the world's current state added and removed.
    pub fn record_edges(&mut self, world: &World, changes: &EdgeChanges) -> std::io::Result<()> {
        let Some(logs) = self.logs.as_mut() else {
            return Ok(());
        };
        if changes.is_empty() {
            return Ok(());
        }
        for &(i, j) in &changes.removed {
            logs.edge_row(world, i, j, "removed", None);
        }
        for &(i, j) in &changes.added {
            logs.edge_row(world, i, j, "added", Some(crate::edges::NEW_EDGE_WEIGHT));
        }
        logs.edges.flush_if_full()
    }

    /// Writes every buffered row; returns the trajectory's length (0 without files).
    pub fn commit(&mut self) -> std::io::Result<u64> {
        self.finish()?;
        Ok(self.logs.as_ref().map_or(0, |l| l.trajectory.written))
    }

    /// Writes every buffered row.
    pub fn finish(&mut self) -> std::io::Result<()> {
        let Some(logs) = self.logs.as_mut() else {
            return Ok(());
        };
        for log in [&mut logs.trajectory, &mut logs.metrics, &mut logs.edges] {
            log.flush()?;
        }
        Ok(())
    }
}

impl Logs {
    /// The first record of this process: the initial edge set of a new run, or the event
    /// logs cut back to the step a resumed world starts from (its metrics row and the
    /// events up to it come again / are in the checkpoint's edge set).
    fn start_once(&mut self, world: &World) -> std::io::Result<()> {
        match self.start {
            Start::Fresh => {
                for (i, j, w) in world.edges().edges() {
                    self.edge_row(world, i, j, "initial", Some(w));
                }
            }
            Start::Resumed => {
                // Step k's row comes again; its edge events are in the checkpoint's set.
                let k = world.step_index();
                self.metrics.keep_steps_below(k)?;
                self.edges.keep_steps_below(k + 1)?;
            }
            Start::Done => return Ok(()),
        }
        self.start = Start::Done;
        Ok(())
    }

    /// One row of `edges.csv`, ids 1-based.
    fn edge_row(&mut self, world: &World, i: usize, j: usize, event: &str, w: Option<f64>) {
        let b = &mut self.edges.buffer;
        let _ = write!(
            b,
            "{},{},{},{},{event},",
            world.time(),
            world.step_index(),
            i + 1,
            j + 1
        );
        if let Some(w) = w {
            let _ = write!(b, "{w}");
        }
        let _ = writeln!(b, ",{}", u8::from(world.is_formation_pair(i, j)));
    }
}

fn header(n: usize, dim: usize) -> String {
    let mut names = vec!["t".to_string()];
    for i in 1..=n {
        for quantity in ["x", "v", "u"] {
            names.extend((0..dim).map(|k| format!("{quantity}{i}_{k}")));
        }
    }
    names.join(",") + "\n"
}

fn output_error(path: &Path) -> impl Fn(std::io::Error) -> SimError + '_ {
    move |source| SimError::Output {
        path: path.display().to_string(),
        source,
    }
}

/// Writes a file that is written once (a JSON report) so that it is either whole or absent,
/// never empty or cut short: into a temporary name in the same directory, then renamed over
/// `path`. On failure the temporary file is removed.
pub fn write_atomically(path: &Path, text: &str) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    let written = File::create(&tmp)
        .and_then(|mut f| f.write_all(text.as_bytes()).and_then(|()| f.sync_all()))
        .and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}
