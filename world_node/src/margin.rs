//! `simulate --margin`: the certified robust margin of the current uncertain graph G(t,
//! theta) at t0 and after every edge event (`certifier_node::margin`), written to
//! `margin.csv`; the run's smallest certified bound goes into `summary.json`.
//!
//! The monitor only reads the edge changes the world reports: the trajectory is the same
//! with and without it.

use std::fmt::Write as _;
use std::path::Path;

use certifier_node::margin::{Margin, MarginMonitor, MarginOptions};
use formation_core::Scenario;

use crate::edges::EdgeChanges;
use crate::sim::{write_atomically, SimError};
use crate::world::World;

pub const MARGIN_FILE: &str = "margin.csv";
pub const MARGIN_HEADER: &str = "t,step,lower,upper,method,edges,compute_seconds\n";

/// One row of `margin.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct MarginRow {
    pub t: f64,
    pub step: u64,
    pub margin: Margin,
}

/// The margin series of a run.
pub struct MarginSeries {
    monitor: MarginMonitor,
    pub rows: Vec<MarginRow>,
}

impl MarginSeries {
    /// The series of a run of `s`, its first row the margin of G(t0, theta).
    pub fn start(s: &Scenario, world: &World) -> Self {
        let mut monitor = MarginMonitor::new(s, MarginOptions::default());
        let margin = monitor.certify_current();
        MarginSeries {
            monitor,
            rows: vec![MarginRow {
                t: world.time(),
                step: world.step_index(),
                margin,
            }],
        }
    }

    /// Certifies the graph after a step's edge changes (nothing when there were none).
    pub fn observe(&mut self, world: &World, changes: &EdgeChanges) {
        if changes.is_empty() {
            return;
        }
        let margin = self.monitor.apply(&changes.added, &changes.removed);
        self.rows.push(MarginRow {
            t: world.time(),
            step: world.step_index(),
            margin,
        });
    }

    pub fn monitor(&self) -> &MarginMonitor {
        &self.monitor
    }

    /// The smallest certified lower bound and its time (`None` when no row proved one).
    pub fn minimum(&self) -> Option<(f64, f64)> {
        self.rows
            .iter()
            .filter_map(|r| r.margin.lower.map(|l| (l, r.t)))
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// True when some row's margin is not proven positive.
    pub fn alarming(&self) -> bool {
        self.rows.iter().any(|r| r.margin.is_alarming())
    }

    /// `margin.csv`: `lower` is empty where nothing was proven.
    pub fn csv(&self) -> String {
        let mut text = MARGIN_HEADER.to_string();
        for r in &self.rows {
            let m = &r.margin;
            let lower = m.lower.map_or(String::new(), |l| l.to_string());
            let _ = writeln!(
                text,
                "{},{},{lower},{},{},{},{:.6}",
                r.t,
                r.step,
                m.upper,
                m.method.as_str(),
                m.edges,
                m.compute_seconds
            );
        }
        text
    }

    /// Writes `margin.csv` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<(), SimError> {
        let path = dir.join(MARGIN_FILE);
        write_atomically(&path, &self.csv()).map_err(|source| SimError::Output {
            path: path.display().to_string(),
            source,
        })
    }
}
