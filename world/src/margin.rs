//! `simulate --margin`: the certified robust margin of the current uncertain graph G(t,
//! theta) at t0 and after every edge event (`formation_certifier::margin`), written to
//! `margin.csv`; the run's smallest certified bound goes into `summary.json`.
//!
//! The monitor only reads the edge changes the world reports: the trajectory is the same
//! with and without it.

use std::fmt::Write as _;
use std::path::Path;

use formation_certifier::margin::{
    critical_links, CriticalLinks, Margin, MarginMonitor, MarginOptions,
};
use formation_core::Scenario;

use crate::edges::EdgeChanges;
use crate::error::SimError;
use crate::recorder::write_atomically;
use crate::world::World;

pub const MARGIN_FILE: &str = "margin.csv";
pub const MARGIN_HEADER: &str = "t,step,lower,upper,method,edges,compute_seconds\n";
pub const CRITICAL_FILE: &str = "critical_links.csv";
pub const CRITICAL_HEADER: &str = "t,step,kind,rank,i,j,lower,upper,bridge\n";

/// How many of the most critical links each row lists besides the bridges.
pub const CRITICAL_TOP: usize = 3;

/// One row of `margin.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct MarginRow {
    pub t: f64,
    pub step: u64,
    pub margin: Margin,
    pub critical: CriticalLinks,
}

/// The margin series of a run.
pub struct MarginSeries {
    monitor: MarginMonitor,
    pub rows: Vec<MarginRow>,
}

impl MarginSeries {
    /// The series of a run of `s`, its first row the margin of G(t0, theta).
    pub fn start(s: &Scenario, world: &World) -> Self {
        Self::start_at(s, world.time(), world.step_index())
    }

    /// [`Self::start`] at time `t` and step `step` (the certifier node's monitor, which
    /// has no world: G(t0, theta) at t0).
    pub fn start_at(s: &Scenario, t: f64, step: u64) -> Self {
        let mut monitor = MarginMonitor::new(s, MarginOptions::default());
        let margin = monitor.certify_current();
        let critical = critical_links(&monitor, &margin, CRITICAL_TOP);
        MarginSeries {
            monitor,
            rows: vec![MarginRow {
                t,
                step,
                margin,
                critical,
            }],
        }
    }

    /// Follows one `/formation/edge_events` graph at (t, step): its edges (0-based pairs)
    /// with `edge_uncertain` ([`MarginMonitor::follow_flagged`]); the new row when E(t)
    /// changed. Following every event gives the rows [`Self::observe`] gives in process.
    /// A graph of a step not after the latest row's is skipped: a world resumed from its
    /// checkpoint replays the steps since, bit for bit, and publishes their events again (a
    /// replayed event that gave no row holds the current graph and gives none again).
    pub fn follow(
        &mut self,
        t: f64,
        step: u64,
        edges: &[(usize, usize, bool)],
    ) -> Option<&MarginRow> {
        if self.rows.last().is_some_and(|r| step <= r.step) {
            return None;
        }
        let margin = self.monitor.follow_flagged(edges)?;
        let critical = critical_links(&self.monitor, &margin, CRITICAL_TOP);
        self.rows.push(MarginRow {
            t,
            step,
            margin,
            critical,
        });
        self.rows.last()
    }

    /// Certifies the graph after a step's edge changes (nothing when there were none).
    pub fn observe(&mut self, world: &World, changes: &EdgeChanges) {
        if changes.is_empty() {
            return;
        }
        let margin = self.monitor.apply(&changes.added, &changes.removed);
        let critical = critical_links(&self.monitor, &margin, CRITICAL_TOP);
        self.rows.push(MarginRow {
            t: world.time(),
            step: world.step_index(),
            margin,
            critical,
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

    /// `critical_links.csv`: per row of `margin.csv`, every bridge (`kind` bridge, rank 0)
    /// and the [`CRITICAL_TOP`] links whose loss drops the certified margin most (`kind`
    /// top, rank 1, 2, ...), 1-based ids, the margin without the link (`lower` empty when not
    /// proven) and how it is known to be a bridge (`certain`, `certified`, `sampled`, or
    /// empty).
    pub fn critical_csv(&self) -> String {
        let mut text = CRITICAL_HEADER.to_string();
        for r in &self.rows {
            let listed = r.critical.bridges.iter().map(|c| ("bridge", 0, c));
            let top = (1..).zip(&r.critical.top).map(|(k, c)| ("top", k, c));
            for (kind, rank, c) in listed.chain(top) {
                let lower = c.lower.map_or(String::new(), |l| l.to_string());
                let bridge = c.bridge.map_or("", |b| b.as_str());
                let _ = writeln!(
                    text,
                    "{},{},{kind},{rank},{},{},{lower},{},{bridge}",
                    r.t,
                    r.step,
                    c.i + 1,
                    c.j + 1,
                    c.upper
                );
            }
        }
        text
    }

    /// Writes `margin.csv` and `critical_links.csv` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<(), SimError> {
        for (name, text) in [
            (MARGIN_FILE, self.csv()),
            (CRITICAL_FILE, self.critical_csv()),
        ] {
            let path = dir.join(name);
            write_atomically(&path, &text).map_err(|source| SimError::Output {
                path: path.display().to_string(),
                source,
            })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::graph_state;

    fn edges_of(world: &World) -> Vec<(usize, usize, bool)> {
        let g = graph_state(world, 1, "", &[]);
        (0..g.edge_i.len())
            .map(|e| {
                let (i, j) = (g.edge_i[e] as usize - 1, g.edge_j[e] as usize - 1);
                (i, j, g.edge_uncertain[e])
            })
            .collect()
    }

    /// Following the world's graph messages gives the in-process rows, also when the events
    /// of a stretch of steps arrive twice (a world resumed from an older checkpoint replays
    /// them) and when one event is missed (its row is lost, the next graph is still right).
    #[test]
    fn following_graph_messages_gives_the_in_process_series() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/example2.toml");
        let s = Scenario::load(&path).unwrap();
        let mut world = World::new(&s, &s.theta);
        let mut in_process = MarginSeries::start(&s, &world);
        let mut events = Vec::new();
        let mut inputs = vec![0.0; s.n_agents() * s.dimension];
        for _ in 0..300 {
            world.all_inputs(&mut inputs);
            let changes = world.step(&inputs);
            in_process.observe(&world, &changes);
            if !changes.is_empty() {
                events.push((world.time(), world.step_index(), edges_of(&world)));
            }
        }
        assert!(events.len() >= 4, "Example 2 changes its edges by step 300");
        let rows = |series: &MarginSeries| -> Vec<(u64, Option<f64>, usize)> {
            series
                .rows
                .iter()
                .map(|r| (r.step, r.margin.lower, r.margin.edges))
                .collect()
        };
        // Every event once, then the first three again (a replay) and the rest again.
        let mut followed = MarginSeries::start_at(&s, 0.0, 0);
        let replayed = events.iter().chain(&events[..3]).chain(&events[1..]);
        for (t, step, edges) in replayed {
            followed.follow(*t, *step, edges);
        }
        assert_eq!(rows(&followed), rows(&in_process));
        // The second event missed: its row is lost, every later row is the same.
        let mut missing = MarginSeries::start_at(&s, 0.0, 0);
        for (k, (t, step, edges)) in events.iter().enumerate() {
            if k != 1 {
                missing.follow(*t, *step, edges);
            }
        }
        let mut want = rows(&in_process);
        want.remove(2);
        assert_eq!(rows(&missing), want);
    }
}
