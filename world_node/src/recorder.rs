//! `trajectory.csv`: one row per recorded step, t, then per agent position, velocity and the
//! input applied from that state.
//!
//! Rows are buffered and reach the file whole, [`WRITE_CHUNK`] bytes or so at a time, each in
//! one `write`: a process killed at any moment leaves a file that ends with a complete row.
//! [`Recorder::commit`] writes what is buffered and returns the file's length, which a
//! checkpoint keeps; [`Recorder::resume`] cuts the file back to that length, so the rows a
//! restarted world writes again replace those written after the checkpoint.

use std::fmt::Write as _;
use std::fs::{File, OpenOptions};
use std::io::{Seek, SeekFrom, Write};
use std::path::Path;

use crate::sim::SimError;
use crate::world::World;

/// Buffered bytes above which the rows are written out.
pub const WRITE_CHUNK: usize = 64 * 1024;

/// The file name in the run's output folder.
pub const TRAJECTORY_FILE: &str = "trajectory.csv";

/// Writes `trajectory.csv` (or nothing, without an output folder).
pub struct Recorder {
    file: Option<File>,
    every: usize,
    buffer: String,
    /// Bytes already in the file.
    written: u64,
}

impl Recorder {
    /// A new `trajectory.csv` in `out_dir` (created if needed) with its header row.
    pub fn new(
        out_dir: Option<&Path>,
        n: usize,
        dim: usize,
        every: usize,
    ) -> Result<Recorder, SimError> {
        let Some(dir) = out_dir else {
            return Ok(Recorder::nowhere(every));
        };
        let path = dir.join(TRAJECTORY_FILE);
        let fail = output_error(&path);
        std::fs::create_dir_all(dir).map_err(&fail)?;
        let file = File::create(&path).map_err(&fail)?;
        let mut r = Recorder {
            file: Some(file),
            every,
            buffer: String::new(),
            written: 0,
        };
        r.buffer.push_str(&header(n, dim));
        Ok(r)
    }

    /// The `trajectory.csv` of an interrupted run, cut back to the `length` a checkpoint
    /// recorded; new rows follow it.
    pub fn resume(out_dir: &Path, every: usize, length: u64) -> Result<Recorder, SimError> {
        let path = out_dir.join(TRAJECTORY_FILE);
        let fail = output_error(&path);
        let mut file = OpenOptions::new().write(true).open(&path).map_err(&fail)?;
        let found = file.metadata().map_err(&fail)?.len();
        if found < length {
            return Err(fail(std::io::Error::other(format!(
                "{found} bytes, shorter than the {length} bytes the checkpoint recorded"
            ))));
        }
        file.set_len(length).map_err(&fail)?;
        file.seek(SeekFrom::End(0)).map_err(&fail)?;
        Ok(Recorder {
            file: Some(file),
            every,
            buffer: String::new(),
            written: length,
        })
    }

    fn nowhere(every: usize) -> Recorder {
        Recorder {
            file: None,
            every,
            buffer: String::new(),
            written: 0,
        }
    }

    /// Records step k's state and the input applied from it (every `every` steps, and
    /// always when `force`).
    pub fn record(&mut self, world: &World, inputs: &[f64], force: bool) -> std::io::Result<()> {
        if self.file.is_none() {
            return Ok(());
        }
        if !force && !world.step_index().is_multiple_of(self.every as u64) {
            return Ok(());
        }
        // Formatted straight into the buffer (the same digits as `to_string`, no allocation per
        // number: `simulate` records every step by default).
        let dim = world.dimension();
        let _ = write!(self.buffer, "{}", world.time());
        for i in 0..world.n_agents() {
            let u = &inputs[i * dim..(i + 1) * dim];
            for part in [world.position(i), world.velocity(i), u] {
                for x in part {
                    let _ = write!(self.buffer, ",{x}");
                }
            }
        }
        self.buffer.push('\n');
        if self.buffer.len() >= WRITE_CHUNK {
            self.write_buffer()?;
        }
        Ok(())
    }

    /// Writes every buffered row; returns the file's length (0 without a file).
    pub fn commit(&mut self) -> std::io::Result<u64> {
        self.write_buffer()?;
        Ok(self.written)
    }

    /// Writes every buffered row.
    pub fn finish(&mut self) -> std::io::Result<()> {
        self.write_buffer()
    }

    fn write_buffer(&mut self) -> std::io::Result<()> {
        let Some(file) = self.file.as_mut() else {
            return Ok(());
        };
        if !self.buffer.is_empty() {
            file.write_all(self.buffer.as_bytes())?;
            self.written += self.buffer.len() as u64;
            self.buffer.clear();
        }
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;
    use formation_core::Scenario;
    use std::path::PathBuf;

    fn example2() -> Scenario {
        Scenario::from_toml_str(include_str!("../../scenarios/example2.toml")).unwrap()
    }

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("recorder_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    /// Records steps 0..steps of Example 2 (inputs from the world itself).
    fn record_steps(r: &mut Recorder, world: &mut World, steps: u64) {
        let mut u = vec![0.0; 12];
        for _ in 0..steps {
            world.all_inputs(&mut u);
            r.record(world, &u, false).unwrap();
            world.step(&u);
        }
    }

    #[test]
    fn the_file_only_ever_holds_whole_rows() {
        let s = example2();
        let dir = temp_dir("whole");
        let mut world = World::new(&s, &s.theta);
        let mut r = Recorder::new(Some(&dir), 6, 2, 1).unwrap();
        let path = dir.join(TRAJECTORY_FILE);
        for _ in 0..200 {
            record_steps(&mut r, &mut world, 1);
            // What a process killed now would leave.
            let on_disk = std::fs::read(&path).unwrap();
            assert!(on_disk.is_empty() || on_disk.ends_with(b"\n"));
        }
        assert!(
            std::fs::metadata(&path).unwrap().len() > 0,
            "a chunk went out"
        );
        r.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 201);
        assert!(text.starts_with("t,x1_0,x1_1,v1_0,v1_1,u1_0,u1_1,x2_0"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_resumed_recorder_replaces_the_rows_after_the_checkpoint() {
        let s = example2();
        let (a, b) = (temp_dir("straight"), temp_dir("resumed"));
        let mut world = World::new(&s, &s.theta);
        let mut straight = Recorder::new(Some(&a), 6, 2, 3).unwrap();
        record_steps(&mut straight, &mut world, 90);
        straight.finish().unwrap();

        let mut world = World::new(&s, &s.theta);
        let mut first = Recorder::new(Some(&b), 6, 2, 3).unwrap();
        record_steps(&mut first, &mut world, 40);
        let length = first.commit().unwrap();
        let at_checkpoint = world.clone();
        // Rows after the checkpoint, then the crash.
        record_steps(&mut first, &mut world, 25);
        first.finish().unwrap();
        drop(first);
        let mut world = at_checkpoint;
        let mut resumed = Recorder::resume(&b, 3, length).unwrap();
        record_steps(&mut resumed, &mut world, 50);
        resumed.finish().unwrap();
        let read = |d: &Path| std::fs::read(d.join(TRAJECTORY_FILE)).unwrap();
        assert!(read(&a) == read(&b), "resumed trajectory differs");
        let err = Recorder::resume(&b, 3, 1 << 40).err().unwrap().to_string();
        assert!(
            err.contains("shorter than the 1099511627776 bytes"),
            "{err}"
        );
        for d in [a, b] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }
}
