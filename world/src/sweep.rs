//! `world_node sweep`: the paper's guarantee is for every theta in Omega, a run simulates one
//! theta. A sweep simulates many, in process and in parallel, and reports the worst case of
//! each objective of Problem 1 with the theta where it happened.
//!
//! The points: the realised theta, then any named points the caller adds (the command line
//! adds the certifier's sampled minimiser of the restricted eigenvalue of G(t0, theta): the
//! refutation witness when the graph is not robustly connected, else the worst-margin
//! point), then K points of Omega from the deterministic sampler the certifier and Remark 2
//! use (`formation_core::scenario::design::omega_samples`: uniform in `uncertainty.bounds`,
//! rejection by the constraints, a ChaCha8 stream from the seed). Each point is a whole
//! [`crate::simulate`] with no output files; the results are in point order whatever the
//! number of threads, so the same seed gives the same `sweep.json` (no wall times in it).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use formation_core::scenario::design::{omega_samples, MAX_TRIES_PER_SAMPLE};
use formation_core::Scenario;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::metrics::{connectivity, CONNECTIVITY_TOLERANCE};
use crate::sim::{simulate, SimOptions, Summary, OBJECTIVE_TOLERANCE};
use crate::World;

/// The most samples a sweep takes (each is a whole run).
pub const MAX_SAMPLES: usize = 10_000_000;

/// A point the caller wants simulated besides the samples, with where it comes from.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedPoint {
    pub source: String,
    pub theta: Vec<f64>,
}

/// What to sweep.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    pub samples: usize,
    pub seed: u64,
    pub jobs: usize,
    pub extra: Vec<NamedPoint>,
    /// Certify each run's robust margin at every edge event (`simulate --margin`): each
    /// point's smallest certified bound, and the worst point.
    pub margin: bool,
}

/// Bad input (exit 2, naming the flag or field) or an output file that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("{field}: {reason}")]
    BadInput { field: String, reason: String },
    #[error("{path}: {reason}")]
    Output { path: String, reason: String },
}

/// An output file of the sweep that could not be written, and why.
pub fn output_error(path: &Path, reason: impl std::fmt::Display) -> SweepError {
    SweepError::Output {
        path: path.display().to_string(),
        reason: reason.to_string(),
    }
}

fn bad(field: &str, reason: impl Into<String>) -> SweepError {
    SweepError::BadInput {
        field: field.into(),
        reason: reason.into(),
    }
}

/// One simulated theta and what its run gave.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SweepPoint {
    pub index: usize,
    /// "realised", "sampled", or the caller's name ("worst_margin").
    pub source: String,
    pub theta: Vec<f64>,
    /// Restricted smallest eigenvalue of L(G(t0, theta)): <= 0 means the initial graph is
    /// not connected at this theta.
    pub initial_connectivity: f64,
    pub completed: bool,
    pub objectives_met: bool,
    pub collision: bool,
    pub min_distance: f64,
    pub connected_throughout: bool,
    pub min_algebraic_connectivity: f64,
    pub formation_edges_kept: bool,
    pub final_formation_error: f64,
    pub final_velocity_disagreement: f64,
    pub max_input_norm: f64,
    pub stop_reason: Option<String>,
    /// `--margin`: the smallest certified lower bound on min over Omega of lambda_2 of the
    /// current graph over this run's edge events (summary.json's `robust_margin_min`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust_margin_min: Option<f64>,
}

/// The worst point for one objective.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct WorstCase {
    pub objective: String,
    /// What "met" means, in words.
    pub goal: String,
    pub value: f64,
    pub met: bool,
    pub index: usize,
    pub theta: Vec<f64>,
}

/// How many points did what.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct SweepCounts {
    pub points: usize,
    pub objectives_met: usize,
    pub stopped_early: usize,
    pub collision: usize,
    pub disconnected_some_time: usize,
    pub formation_edge_broken: usize,
    pub not_converged: usize,
    pub initially_disconnected: usize,
    pub initially_disconnected_objectives_met: usize,
}

/// `sweep.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SweepReport {
    pub scenario: String,
    pub parameters: Vec<String>,
    pub seed: u64,
    pub samples_requested: usize,
    pub samples_drawn: usize,
    pub d_s: f64,
    /// Final formation error and velocity spread below which convergence counts as met.
    pub tolerance: f64,
    pub counts: SweepCounts,
    pub worst: Vec<WorstCase>,
    pub points: Vec<SweepPoint>,
}

/// The points of a sweep: realised theta, the caller's, then the samples.
pub fn sweep_points(s: &Scenario, o: &SweepOptions) -> Result<Vec<NamedPoint>, SweepError> {
    if o.samples == 0 || o.samples > MAX_SAMPLES {
        return Err(bad(
            "--samples",
            format!("{} is outside [1, {MAX_SAMPLES}]", o.samples),
        ));
    }
    if o.jobs == 0 {
        return Err(bad("--jobs", "must be at least 1"));
    }
    if s.n_params() == 0 {
        return Err(bad(
            "uncertainty.parameters",
            "the scenario has no uncertain parameter: there is nothing to sweep",
        ));
    }
    if let Some(p) = o.extra.iter().find(|p| !s.in_omega(&p.theta)) {
        return Err(bad(&p.source, format!("{:?} is not in Omega", p.theta)));
    }
    // The sampler always starts with the realised theta; the samples are the rest.
    let drawn: Vec<Vec<f64>> = omega_samples(s, o.samples + 1, o.seed)
        .into_iter()
        .skip(1)
        .collect();
    if drawn.is_empty() {
        return Err(bad(
            "uncertainty.constraints",
            format!(
                "no point of Omega in {} draws from uncertainty.bounds {:?}: Omega is empty \
                 or too thin to sample",
                MAX_TRIES_PER_SAMPLE * (o.samples + 1),
                s.bounds
            ),
        ));
    }
    let named = |source: &str, theta: Vec<f64>| NamedPoint {
        source: source.into(),
        theta,
    };
    let mut points = vec![named("realised", s.theta.clone())];
    points.extend(o.extra.iter().cloned());
    points.extend(drawn.into_iter().map(|t| named("sampled", t)));
    Ok(points)
}

/// Runs the sweep; `progress(done, total)` after each run (from any thread).
pub fn sweep(
    s: &Scenario,
    o: &SweepOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SweepReport, SweepError> {
    let points = sweep_points(s, o)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(o.jobs)
        .build()
        .map_err(|e| bad("--jobs", e.to_string()))?;
    let done = AtomicUsize::new(0);
    let total = points.len();
    let results: Result<Vec<SweepPoint>, SweepError> = pool.install(|| {
        points
            .par_iter()
            .enumerate()
            .map(|(index, p)| {
                let point = run_point(s, index, p, o.margin);
                progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
                point
            })
            .collect()
    });
    let points = results?;
    let samples_drawn = points.iter().filter(|p| p.source == "sampled").count();
    Ok(SweepReport {
        scenario: s.name.clone(),
        parameters: s.parameters.clone(),
        seed: o.seed,
        samples_requested: o.samples,
        samples_drawn,
        d_s: s.radii.d_s,
        tolerance: OBJECTIVE_TOLERANCE,
        counts: counts(&points),
        worst: worst_cases(s, &points),
        points,
    })
}

fn run_point(
    s: &Scenario,
    index: usize,
    p: &NamedPoint,
    margin: bool,
) -> Result<SweepPoint, SweepError> {
    let options = SimOptions {
        theta: Some(p.theta.clone()),
        margin,
        ..SimOptions::default()
    };
    let summary: Summary = simulate(s, &options).map_err(|e| bad(&p.source, e.to_string()))?;
    Ok(SweepPoint {
        index,
        source: p.source.clone(),
        theta: p.theta.clone(),
        initial_connectivity: connectivity(&World::new(s, &p.theta)),
        completed: summary.completed,
        objectives_met: summary.objectives_met(OBJECTIVE_TOLERANCE),
        collision: summary.collision,
        min_distance: summary.min_distance,
        connected_throughout: summary.connected_throughout,
        min_algebraic_connectivity: summary.min_algebraic_connectivity,
        formation_edges_kept: summary.formation_edges_kept,
        final_formation_error: summary.final_formation_error,
        final_velocity_disagreement: summary.final_velocity_disagreement,
        max_input_norm: summary.max_input_norm,
        stop_reason: summary.stop_reason,
        robust_margin_min: summary.robust_margin_min,
    })
}

fn counts(points: &[SweepPoint]) -> SweepCounts {
    let count = |f: &dyn Fn(&SweepPoint) -> bool| points.iter().filter(|p| f(p)).count();
    let disconnected = |p: &SweepPoint| p.initial_connectivity <= CONNECTIVITY_TOLERANCE;
    SweepCounts {
        points: points.len(),
        objectives_met: count(&|p| p.objectives_met),
        stopped_early: count(&|p| !p.completed),
        collision: count(&|p| p.collision),
        disconnected_some_time: count(&|p| !p.connected_throughout),
        formation_edge_broken: count(&|p| !p.formation_edges_kept),
        not_converged: count(&|p| {
            !(p.final_formation_error < OBJECTIVE_TOLERANCE
                && p.final_velocity_disagreement < OBJECTIVE_TOLERANCE)
        }),
        initially_disconnected: count(&disconnected),
        initially_disconnected_objectives_met: count(&|p| disconnected(p) && p.objectives_met),
    }
}

/// The worst point of each objective (the first one on ties), and whether it met it.
fn worst_cases(s: &Scenario, points: &[SweepPoint]) -> Vec<WorstCase> {
    let d_s = s.radii.d_s;
    let tol = OBJECTIVE_TOLERANCE;
    type Objective<'a> = (&'a str, String, fn(&SweepPoint) -> f64, bool, f64);
    // (name, goal, value, lower is worse, threshold); met is strict, as in Problem 1.
    let objectives: [Objective; 5] = [
        (
            "min distance",
            format!("> d_s = {d_s}"),
            |p| p.min_distance,
            true,
            d_s,
        ),
        (
            "connectivity (min restricted eigenvalue)",
            format!("> {CONNECTIVITY_TOLERANCE:e}"),
            |p| p.min_algebraic_connectivity,
            true,
            CONNECTIVITY_TOLERANCE,
        ),
        (
            "formation error at t_final",
            format!("< {tol:e}"),
            |p| p.final_formation_error,
            false,
            tol,
        ),
        (
            "velocity error at t_final",
            format!("< {tol:e}"),
            |p| p.final_velocity_disagreement,
            false,
            tol,
        ),
        (
            "max |u_i|",
            match s.u_max {
                Some(u) => format!("<= model.u_max = {u}"),
                None => "none (no model.u_max): reported".into(),
            },
            |p| p.max_input_norm,
            false,
            s.u_max.unwrap_or(f64::INFINITY),
        ),
    ];
    let margin: Objective = (
        "robust margin (min certified bound)",
        "> 0".into(),
        |p| p.robust_margin_min.unwrap_or(f64::NAN),
        true,
        0.0,
    );
    let with_margin = points.iter().any(|p| p.robust_margin_min.is_some());
    objectives
        .into_iter()
        .chain(with_margin.then_some(margin))
        .map(|(name, goal, value, lower_worse, threshold)| {
            let worse = |a: f64, b: f64| if lower_worse { a < b } else { a > b };
            let mut w = &points[0];
            for p in points {
                if worse(value(p), value(w)) || (value(w).is_nan() && !value(p).is_nan()) {
                    w = p;
                }
            }
            let v = value(w);
            let met = if name == "max |u_i|" {
                v <= threshold
            } else if lower_worse {
                v > threshold
            } else {
                v < threshold
            };
            WorstCase {
                objective: name.into(),
                goal,
                value: v,
                met,
                index: w.index,
                theta: w.theta.clone(),
            }
        })
        .collect()
}

impl SweepReport {
    /// The worst-case table and the counts, for the terminal.
    pub fn table(&self) -> String {
        let c = &self.counts;
        let mut t = format!(
            "sweep of {} over theta = ({}): {} points ({} sampled, seed {})\n",
            self.scenario,
            self.parameters.join(", "),
            c.points,
            self.samples_drawn,
            self.seed
        );
        t.push_str(&format!(
            "  objectives met at {} of {} points; stopped early {}, collision {}, disconnected \
             some time {}, formation edge broken {}, not converged {}\n",
            c.objectives_met,
            c.points,
            c.stopped_early,
            c.collision,
            c.disconnected_some_time,
            c.formation_edge_broken,
            c.not_converged
        ));
        t.push_str(&format!(
            "  initial graph disconnected at {} points, objectives met at {} of them\n",
            c.initially_disconnected, c.initially_disconnected_objectives_met
        ));
        t.push_str(&format!(
            "  {:<42} {:>14}  {:<4} {:<30} theta (point)\n",
            "worst case of", "value", "met", "goal"
        ));
        for w in &self.worst {
            let theta: Vec<String> = w.theta.iter().map(|x| format!("{x:.4}")).collect();
            t.push_str(&format!(
                "  {:<42} {:>14.6e}  {:<4} {:<30} ({}) (#{})\n",
                w.objective,
                w.value,
                if w.met { "yes" } else { "NO" },
                w.goal,
                theta.join(", "),
                w.index
            ));
        }
        t
    }

    /// Writes `sweep.json` into `dir` (created if missing) and returns its path; the figure
    /// beside it is the plot module's (`plot::write_sweep`).
    pub fn write_json(&self, dir: &Path) -> Result<PathBuf, SweepError> {
        std::fs::create_dir_all(dir).map_err(|e| output_error(dir, e))?;
        let json = dir.join("sweep.json");
        let text = serde_json::to_string_pretty(self).map_err(|e| output_error(&json, e))?;
        std::fs::write(&json, text + "\n").map_err(|e| output_error(&json, e))?;
        Ok(json)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example2() -> Scenario {
        Scenario::from_toml_str(include_str!("../../scenarios/example2.toml")).unwrap()
    }

    fn options(samples: usize) -> SweepOptions {
        SweepOptions {
            samples,
            seed: 3,
            jobs: 2,
            extra: Vec::new(),
            margin: false,
        }
    }

    /// `--margin`: every point carries its run's smallest certified margin (Example 2's is
    /// its t0 graph's, a tree whose margin only grows as edges are added), and the worst
    /// case names the smallest of them.
    #[test]
    fn a_sweep_with_margin_reports_each_points_margin_and_the_worst() {
        let s = Scenario::from_toml_str(
            &include_str!("../../scenarios/example2.toml")
                .replace("t_final = 60.0", "t_final = 2.0"),
        )
        .unwrap();
        let report = sweep(
            &s,
            &SweepOptions {
                margin: true,
                ..options(6)
            },
            &|_, _| {},
        )
        .unwrap();
        let margins: Vec<f64> = report
            .points
            .iter()
            .map(|p| p.robust_margin_min.unwrap())
            .collect();
        // G(t0, theta) does not depend on the point: the same t0 bound everywhere.
        assert!(margins.iter().all(|&m| m > 0.0 && m <= margins[0] + 1e-12));
        let worst = report.worst.last().unwrap();
        assert!(worst.objective.starts_with("robust margin"));
        let smallest = margins.iter().copied().fold(f64::INFINITY, f64::min);
        assert_eq!((worst.value, worst.met), (smallest, true));
        assert_eq!(report.points[worst.index].robust_margin_min, Some(smallest));
        let plain = sweep(&s, &options(2), &|_, _| {}).unwrap();
        assert!(plain
            .worst
            .iter()
            .all(|w| !w.objective.starts_with("robust")));
    }

    #[test]
    fn points_are_the_realised_theta_then_samples_of_omega() {
        let s = example2();
        let points = sweep_points(&s, &options(20)).unwrap();
        assert_eq!(points.len(), 21);
        assert_eq!(points[0].theta, s.theta);
        assert!(points[1..]
            .iter()
            .all(|p| p.source == "sampled" && s.in_omega(&p.theta)));
        let other = sweep_points(
            &s,
            &SweepOptions {
                seed: 4,
                ..options(20)
            },
        )
        .unwrap();
        assert_ne!(points[1].theta, other[1].theta);
    }

    #[test]
    fn bad_sweeps_are_refused_naming_the_field() {
        let s = example2();
        let field = |o: SweepOptions| match sweep_points(&s, &o) {
            Err(SweepError::BadInput { field, .. }) => field,
            other => panic!("expected bad input, got {other:?}"),
        };
        assert_eq!(field(options(0)), "--samples");
        assert_eq!(
            field(SweepOptions {
                jobs: 0,
                ..options(3)
            }),
            "--jobs"
        );
        let outside = SweepOptions {
            extra: vec![NamedPoint {
                source: "worst_margin".into(),
                theta: vec![2.0, 0.0],
            }],
            ..options(3)
        };
        assert_eq!(field(outside), "worst_margin");
    }

    #[test]
    fn the_worst_case_is_the_extreme_point_of_each_objective() {
        let s = example2();
        let mut o = options(4);
        o.jobs = 1;
        let r = sweep(&s, &o, &|_, _| {}).unwrap();
        let min_d = r
            .points
            .iter()
            .map(|p| p.min_distance)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(r.worst[0].value, min_d);
        let max_u = r
            .points
            .iter()
            .map(|p| p.max_input_norm)
            .fold(0.0, f64::max);
        assert_eq!(r.worst[4].value, max_u);
        assert_eq!(r.counts.points, 5);
        assert_eq!(r.worst[0].theta, r.points[r.worst[0].index].theta);
    }
}
