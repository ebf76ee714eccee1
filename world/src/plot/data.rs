//! The run's records as the figures read them: `trajectory.csv` (states and inputs),
//! `metrics.csv` (lambda_2 and W of (17) at the same rows) and `edges.csv` (the edge set of
//! Fig. 2 as an event log; module docs of [`crate::recorder`]).

use std::collections::BTreeMap;
use std::path::Path;

use super::PlotError;

/// A recorded trajectory: per row, the time and all agents' positions, velocities and inputs.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    pub n: usize,
    pub dim: usize,
    pub times: Vec<f64>,
    /// Row-major: `positions[r][i * dim + k]`.
    pub positions: Vec<Vec<f64>>,
    pub velocities: Vec<Vec<f64>>,
    pub inputs: Vec<Vec<f64>>,
}

/// Rows of a CSV file as numbers, each with as many values as the header has columns
/// (`parse` reads one field).
fn numeric_rows<T>(
    path: &Path,
    parse: impl Fn(&str) -> Result<T, String>,
) -> Result<(csv::StringRecord, Vec<Vec<T>>), PlotError> {
    let mut reader = csv::ReaderBuilder::new()
        .flexible(true)
        .from_path(path)
        .map_err(|e| PlotError::file(path, e))?;
    let header = reader
        .headers()
        .map_err(|e| PlotError::file(path, e))?
        .clone();
    let mut rows = Vec::new();
    for (row, record) in reader.records().enumerate() {
        let record = record.map_err(|e| PlotError::file(path, e))?;
        let at = |e: String| PlotError::file(path, format!("row {}: {e}", row + 2));
        if record.len() != header.len() {
            return Err(at(format!(
                "{} columns, not {}",
                record.len(),
                header.len()
            )));
        }
        rows.push(
            record
                .iter()
                .map(&parse)
                .collect::<Result<_, _>>()
                .map_err(at)?,
        );
    }
    Ok((header, rows))
}

fn number(field: &str) -> Result<f64, String> {
    field.parse::<f64>().map_err(|e| format!("'{field}': {e}"))
}

impl Trajectory {
    /// Reads `trajectory.csv` as written by [`crate::recorder::Recorder`].
    pub fn load_csv(path: &Path) -> Result<Trajectory, PlotError> {
        let (header, rows) = numeric_rows(path, number)?;
        let dim = header.iter().filter(|h| h.starts_with("x1_")).count();
        if dim == 0 || (header.len() - 1) % (3 * dim) != 0 {
            return Err(PlotError::file(
                path,
                "not a trajectory.csv (columns t, x1_0.., v1_0.., u1_0.., ...)",
            ));
        }
        if rows.is_empty() {
            return Err(PlotError::file(path, "no rows"));
        }
        let n = (header.len() - 1) / (3 * dim);
        let part = |values: &[f64], p: usize| -> Vec<f64> {
            (0..n)
                .flat_map(|i| {
                    let start = 1 + i * 3 * dim + p * dim;
                    values[start..start + dim].to_vec()
                })
                .collect()
        };
        Ok(Trajectory {
            n,
            dim,
            times: rows.iter().map(|r| r[0]).collect(),
            positions: rows.iter().map(|r| part(r, 0)).collect(),
            velocities: rows.iter().map(|r| part(r, 1)).collect(),
            inputs: rows.iter().map(|r| part(r, 2)).collect(),
        })
    }

    /// Agent i's slice of a row's flat values.
    pub fn agent<'a>(&self, flat: &'a [f64], i: usize) -> &'a [f64] {
        &flat[i * self.dim..(i + 1) * self.dim]
    }

    fn pair_max_min(&self, flat: &[f64]) -> (f64, f64) {
        let mut min = f64::INFINITY;
        let mut max: f64 = 0.0;
        for i in 0..self.n {
            for j in i + 1..self.n {
                let dist = norm_of_difference(self.agent(flat, i), self.agent(flat, j));
                min = min.min(dist);
                max = max.max(dist);
            }
        }
        (min, max)
    }

    /// Minimum pairwise distance of each of the given rows.
    pub fn min_distances(&self, rows: &[usize]) -> Vec<f64> {
        rows.iter()
            .map(|&r| self.pair_max_min(&self.positions[r]).0)
            .collect()
    }

    /// max_ij |rho_i - rho_j| of each of the given rows.
    pub fn velocity_disagreements(&self, rows: &[usize]) -> Vec<f64> {
        rows.iter()
            .map(|&r| self.pair_max_min(&self.velocities[r]).1)
            .collect()
    }

    /// |u_i| of agent i at each of the given rows.
    pub fn input_norms(&self, i: usize, rows: &[usize]) -> Vec<f64> {
        rows.iter()
            .map(|&r| norm_of_difference(self.agent(&self.inputs[r], i), &[]))
            .collect()
    }
}

/// |a - b|, with a missing `b` read as 0.
fn norm_of_difference(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .enumerate()
        .map(|(k, x)| (x - b.get(k).copied().unwrap_or(0.0)).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// `metrics.csv`: per recorded row, the time, the step, the connectivity metric and W.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricsLog {
    pub times: Vec<f64>,
    pub steps: Vec<u64>,
    pub connectivity: Vec<f64>,
    pub lyapunov: Vec<f64>,
}

impl MetricsLog {
    pub fn load_csv(path: &Path) -> Result<MetricsLog, PlotError> {
        let (header, rows) = numeric_rows(path, number)?;
        if header.iter().collect::<Vec<_>>().join(",") + "\n" != crate::recorder::METRICS_HEADER {
            return Err(PlotError::file(path, "not a metrics.csv (header)"));
        }
        Ok(MetricsLog {
            times: rows.iter().map(|r| r[0]).collect(),
            steps: rows.iter().map(|r| r[1] as u64).collect(),
            connectivity: rows.iter().map(|r| r[2]).collect(),
            lyapunov: rows.iter().map(|r| r[3]).collect(),
        })
    }

    /// Refuses a log whose rows are not the trajectory's (same count, same times).
    pub fn check_rows(&self, t: &Trajectory, path: &Path) -> Result<(), PlotError> {
        if self.times != t.times {
            return Err(PlotError::file(
                path,
                format!(
                    "{} rows whose times are not the {} of trajectory.csv",
                    self.times.len(),
                    t.times.len()
                ),
            ));
        }
        Ok(())
    }
}

/// What happened to an edge in one row of `edges.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EdgeEventKind {
    Initial,
    Added,
    Removed,
}

/// One row of `edges.csv`, ids 0-based here (1-based in the file).
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeEvent {
    pub step: u64,
    pub i: usize,
    pub j: usize,
    pub kind: EdgeEventKind,
    pub weight: Option<f64>,
    pub formation: bool,
}

/// An edge of the graph at some step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraphEdge {
    pub weight: f64,
    /// (i, j) is in E^f.
    pub formation: bool,
    /// Added after t0 (weight 1), as opposed to an edge of G(t0, theta).
    pub added: bool,
}

/// `edges.csv`: the initial edge set and every change, in step order.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeLog {
    pub events: Vec<EdgeEvent>,
}

/// The graph at a step: (i, j) with i < j, 0-based, to the edge.
pub type Graph = BTreeMap<(usize, usize), GraphEdge>;

impl EdgeLog {
    /// Reads and checks `edges.csv` of an `n`-agent run: ids in 1..=n with i < j, steps in
    /// order, `initial` only at step 0, an edge added only when absent and removed only
    /// when present.
    pub fn load_csv(path: &Path, n: usize) -> Result<EdgeLog, PlotError> {
        let (header, rows) = numeric_rows(path, |f| Ok(f.to_string()))?;
        if header.iter().collect::<Vec<_>>().join(",") + "\n" != crate::recorder::EDGES_HEADER {
            return Err(PlotError::file(path, "not an edges.csv (header)"));
        }
        let mut log = EdgeLog { events: Vec::new() };
        let mut graph = Graph::new();
        for (r, row) in rows.iter().enumerate() {
            let at = |e: String| PlotError::file(path, format!("row {}: {e}", r + 2));
            let event = parse_event(row, n).map_err(at)?;
            if log.events.last().is_some_and(|e| e.step > event.step) {
                return Err(at("steps out of order".into()));
            }
            apply(&mut graph, &event).map_err(at)?;
            log.events.push(event);
        }
        Ok(log)
    }

    /// The graph after every event up to and including `step`.
    pub fn graph_at(&self, step: u64) -> Graph {
        let mut graph = Graph::new();
        for e in self.events.iter().take_while(|e| e.step <= step) {
            // Consistency was checked on loading.
            let _ = apply(&mut graph, e);
        }
        graph
    }

    /// The steps at which the edge set changed after t0, in order, without repeats.
    pub fn change_steps(&self) -> Vec<u64> {
        let mut steps: Vec<u64> = self
            .events
            .iter()
            .filter(|e| e.kind != EdgeEventKind::Initial)
            .map(|e| e.step)
            .collect();
        steps.dedup();
        steps
    }
}

fn parse_event(row: &[String], n: usize) -> Result<EdgeEvent, String> {
    let id = |f: &str| -> Result<usize, String> {
        match f.parse::<usize>() {
            Ok(k) if (1..=n).contains(&k) => Ok(k - 1),
            _ => Err(format!("agent id '{f}' not in 1..={n}")),
        }
    };
    let (i, j) = (id(&row[2])?, id(&row[3])?);
    if i >= j {
        return Err(format!("pair ({}, {}) not with i < j", i + 1, j + 1));
    }
    let kind = match row[4].as_str() {
        "initial" => EdgeEventKind::Initial,
        "added" => EdgeEventKind::Added,
        "removed" => EdgeEventKind::Removed,
        other => return Err(format!("event '{other}' (initial, added or removed)")),
    };
    let weight = match row[5].as_str() {
        "" if kind == EdgeEventKind::Removed => None,
        w => Some(number(w).map_err(|e| format!("weight {e}"))?),
    };
    let formation = match row[6].as_str() {
        "0" => false,
        "1" => true,
        other => return Err(format!("formation '{other}' (0 or 1)")),
    };
    let step = row[1]
        .parse::<u64>()
        .map_err(|_| format!("step '{}'", row[1]))?;
    if kind == EdgeEventKind::Initial && step != 0 {
        return Err("an initial edge after step 0".into());
    }
    Ok(EdgeEvent {
        step,
        i,
        j,
        kind,
        weight,
        formation,
    })
}

fn apply(graph: &mut Graph, e: &EdgeEvent) -> Result<(), String> {
    let pair = (e.i, e.j);
    let present = graph.contains_key(&pair);
    match e.kind {
        EdgeEventKind::Removed if present => {
            graph.remove(&pair);
        }
        EdgeEventKind::Initial | EdgeEventKind::Added if !present => {
            let edge = GraphEdge {
                weight: e.weight.unwrap_or(crate::edges::NEW_EDGE_WEIGHT),
                formation: e.formation,
                added: e.kind == EdgeEventKind::Added,
            };
            graph.insert(pair, edge);
        }
        _ => {
            return Err(format!(
                "edge ({}, {}) {:?} when it is {}",
                e.i + 1,
                e.j + 1,
                e.kind,
                if present { "present" } else { "absent" }
            ))
        }
    }
    Ok(())
}
