//! Figures of a finished run, from its files alone (`summary.json`, `trajectory.csv`,
//! `metrics.csv`, `edges.csv`), so they work for in-process and distributed runs alike:
//! snapshots of the team and its graph (the paper's Figs. 3 and 6), the paths (Figs. 4 and
//! 7), the minimum pairwise distance against d_s (Figs. 5 and 8), the velocity disagreement
//! (log scale), lambda_2 of the current graph, |u_i| and W of (17) over time. Each figure
//! is an SVG with a PNG beside it ([`raster`]); `report.html` shows them all with the
//! summary table ([`html`]). Everything is drawn in memory first: bad input writes nothing.
//! A sweep's points over Omega are drawn here too ([`write_sweep`]).

pub mod charts;
pub mod data;
pub mod html;
pub mod margin_chart;
pub mod palette;
pub mod raster;
pub mod snapshots;

use std::path::{Path, PathBuf};

pub use charts::sweep_scatter;
use charts::{
    action_horizon, agent_color, line_chart, paths_chart, thinned_rows, Curve, LineChart,
};
pub use data::{EdgeLog, MetricsLog, Trajectory};
use plotters::style::{Color, RGBAColor, BLUE, RED};
use snapshots::{default_times, row_at, snapshots_chart, Snapshot};

use crate::recorder::{EDGES_FILE, METRICS_FILE, TRAJECTORY_FILE};
use crate::report;
use crate::sim::{ModelRadii, Summary};
use crate::sweep::{output_error, SweepError, SweepReport};

/// A run that cannot be plotted: the flag (or file) at fault and why.
#[derive(Debug, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct PlotError {
    pub field: String,
    pub reason: String,
}

impl PlotError {
    /// A file of the run folder (`--run`) that is missing or malformed.
    pub fn file(path: &Path, reason: impl ToString) -> PlotError {
        PlotError {
            field: "--run".into(),
            reason: format!("{}: {}", path.display(), reason.to_string()),
        }
    }

    fn flag(field: &str, reason: impl ToString) -> PlotError {
        PlotError {
            field: field.into(),
            reason: reason.to_string(),
        }
    }
}

/// What `world_node plot` may be told.
#[derive(Clone, Debug, Default)]
pub struct PlotOptions {
    /// Times of the snapshots (default [`snapshots::default_times`]).
    pub snapshot_times: Option<Vec<f64>>,
}

/// The most snapshot panels of one figure.
pub const MAX_SNAPSHOTS: usize = 12;

/// Points of a path at most (rows thinned evenly beyond).
pub const CURVE_POINTS: usize = 4000;

/// Pair distances the distance and disagreement curves may cost (O(N^2) a row): rows beyond
/// this budget are thinned evenly.
pub const PAIR_BUDGET: usize = 200_000_000;

/// The figures, in the report's order: file stem and caption.
pub const FIGURES: [(&str, &str); 7] = [
    (
        "snapshots",
        "agents and communication graph at chosen times (Figs. 3, 6)",
    ),
    ("trajectories", "paths of the agents (Figs. 4, 7)"),
    (
        "min_distance",
        "minimum pairwise distance against d_s (Figs. 5, 8)",
    ),
    (
        "velocity_disagreement",
        "max |rho_i - rho_j| over time, log scale",
    ),
    (
        "algebraic_connectivity",
        "lambda_2 of the current weighted graph over time",
    ),
    ("input_norms", "|u_i| over time"),
    ("lyapunov", "W of (17) over time"),
];

/// The run folder's files, read and checked against each other.
pub struct RunRecords {
    pub summary: Summary,
    pub radii: ModelRadii,
    pub trajectory: Trajectory,
    pub metrics: MetricsLog,
    pub edges: EdgeLog,
}

impl RunRecords {
    pub fn load(dir: &Path) -> Result<RunRecords, PlotError> {
        if !dir.is_dir() {
            return Err(PlotError::flag(
                "--run",
                format!("{}: not a folder", dir.display()),
            ));
        }
        let summary_path = dir.join("summary.json");
        let summary =
            Summary::load(&summary_path).map_err(|e| PlotError::file(&summary_path, e))?;
        let radii = summary.radii.clone().ok_or_else(|| {
            PlotError::file(
                &summary_path,
                "no `radii` (a run older than the figures; run it again)",
            )
        })?;
        let trajectory = Trajectory::load_csv(&dir.join(TRAJECTORY_FILE))?;
        if trajectory.n != summary.n_agents {
            return Err(PlotError::file(
                &dir.join(TRAJECTORY_FILE),
                format!(
                    "{} agents, summary.json says {}",
                    trajectory.n, summary.n_agents
                ),
            ));
        }
        let metrics_path = dir.join(METRICS_FILE);
        let metrics = MetricsLog::load_csv(&metrics_path)?;
        metrics.check_rows(&trajectory, &metrics_path)?;
        let edges = EdgeLog::load_csv(&dir.join(EDGES_FILE), summary.n_agents)?;
        Ok(RunRecords {
            summary,
            radii,
            trajectory,
            metrics,
            edges,
        })
    }

    /// The time of the last recorded row (a run that stopped early ends before t_final).
    pub fn last_time(&self) -> f64 {
        let t = &self.trajectory.times;
        t[t.len() - 1]
    }

    /// The snapshot panels at `times` (checked: finite, within the run, at most
    /// [`MAX_SNAPSHOTS`]); the same row twice is shown once.
    pub fn snapshots(&self, times: &[f64]) -> Result<Vec<Snapshot>, PlotError> {
        let bad = |reason: String| PlotError::flag("--snapshot-times", reason);
        if times.is_empty() || times.len() > MAX_SNAPSHOTS {
            return Err(bad(format!(
                "{} times, give 1 to {MAX_SNAPSHOTS}",
                times.len()
            )));
        }
        let t = &self.trajectory.times;
        let end = t[t.len() - 1];
        let mut rows = Vec::new();
        for &time in times {
            if !time.is_finite() || time < 0.0 || time > end * (1.0 + 1e-12) + 1e-12 {
                return Err(bad(format!("{time} is not a time of the run, [0, {end}]")));
            }
            let row =
                row_at(t, time).ok_or_else(|| bad(format!("{time}: before the first row")))?;
            if !rows.contains(&row) {
                rows.push(row);
            }
        }
        Ok(rows
            .into_iter()
            .map(|row| {
                let step = self.metrics.steps[row];
                Snapshot {
                    row,
                    step,
                    graph: self.edges.graph_at(step),
                }
            })
            .collect())
    }
}

/// Parses `--snapshot-times` (comma-separated seconds).
pub fn parse_times(text: &str) -> Result<Vec<f64>, PlotError> {
    text.split(',')
        .map(|part| {
            part.trim().parse::<f64>().map_err(|_| {
                PlotError::flag(
                    "--snapshot-times",
                    format!("'{}' is not a number", part.trim()),
                )
            })
        })
        .collect()
}

/// The SVG of each of [`FIGURES`]. The time charts share one zoom ([`action_horizon`] of
/// the largest |u_i|): the first seconds beside the whole run.
pub fn draw_figures(
    r: &RunRecords,
    shots: &[Snapshot],
) -> Result<Vec<(&'static str, String)>, String> {
    let t = &r.trajectory;
    let s = &r.summary;
    let name = s.scenario.as_str();
    let t_end = t.times[t.times.len() - 1];
    let rows = thinned_rows(t.times.len(), PAIR_BUDGET / (t.n * t.n / 2).max(1));
    let times: Vec<f64> = rows.iter().map(|&k| t.times[k]).collect();
    let norms = input_norms(t);
    let zoom = action_horizon(&t.times, &over_agents(&norms, max_of), t_end);
    let single = |label: &str, values: &[f64], times: &[f64]| Curve {
        label: label.into(),
        points: times.iter().copied().zip(values.iter().copied()).collect(),
        color: BLUE.to_rgba(),
    };
    let chart = |title: &str, y_label: &str, curves: Vec<Curve>, level, log_y| LineChart {
        title: format!("{name}: {title}"),
        y_label: y_label.into(),
        curves,
        level,
        log_y,
        zoom,
    };
    let min_distance = chart(
        "minimum pairwise distance",
        "min |x_i - x_j| (m)",
        vec![single("min |x_i - x_j|", &t.min_distances(&rows), &times)],
        Some((format!("d_s = {} m", s.d_s), s.d_s)),
        false,
    );
    let spread = chart(
        "velocity disagreement (log scale)",
        "max |rho_i - rho_j| (m/s)",
        vec![single(
            "max |rho_i - rho_j|",
            &t.velocity_disagreements(&rows),
            &times,
        )],
        None,
        true,
    );
    let m = &r.metrics;
    let lambda2 = chart(
        "lambda_2 of the current weighted graph",
        "lambda_2",
        vec![single("lambda_2", &m.connectivity, &m.times)],
        None,
        false,
    );
    let lyapunov = chart(
        "W of (17) (log scale)",
        "W",
        vec![single("W", &m.lyapunov, &m.times)],
        s.mu_max
            .map(|mu| (format!("mu_max = {}", report::significant(mu, 4)), mu)),
        true,
    );
    let inputs = chart(
        "input norms |u_i|",
        "|u_i| (m/s^2)",
        input_curves(t, &norms),
        None,
        false,
    );
    let path_rows = thinned_rows(t.times.len(), CURVE_POINTS);
    Ok(vec![
        ("snapshots", snapshots_chart(t, shots, &r.radii, name)?),
        ("trajectories", paths_chart(t, &path_rows, name)?),
        ("min_distance", line_chart(&min_distance, t_end)?),
        ("velocity_disagreement", line_chart(&spread, t_end)?),
        ("algebraic_connectivity", line_chart(&lambda2, t_end)?),
        ("input_norms", line_chart(&inputs, t_end)?),
        ("lyapunov", line_chart(&lyapunov, t_end)?),
    ])
}

/// |u_i| of every agent at every row: `norms[i][row]`.
fn input_norms(t: &Trajectory) -> Vec<Vec<f64>> {
    let all: Vec<usize> = (0..t.times.len()).collect();
    (0..t.n).map(|i| t.input_norms(i, &all)).collect()
}

fn max_of(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}

fn mean_of(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// `f` over the agents at each row.
fn over_agents(norms: &[Vec<f64>], f: fn(&[f64]) -> f64) -> Vec<f64> {
    let rows = norms.first().map_or(0, Vec::len);
    (0..rows)
        .map(|k| f(&norms.iter().map(|v| v[k]).collect::<Vec<_>>()))
        .collect()
}

/// |u_i| per agent up to 12 agents; above, the max and the mean over the agents.
fn input_curves(t: &Trajectory, norms: &[Vec<f64>]) -> Vec<Curve> {
    let curve = |label: String, values: &[f64], color: RGBAColor| Curve {
        label,
        points: t
            .times
            .iter()
            .copied()
            .zip(values.iter().copied())
            .collect(),
        color,
    };
    if t.n <= 12 {
        return norms
            .iter()
            .enumerate()
            .map(|(i, v)| curve(format!("agent {}", i + 1), v, agent_color(i, t.n)))
            .collect();
    }
    vec![
        curve(
            "max over agents".into(),
            &over_agents(norms, max_of),
            RED.to_rgba(),
        ),
        curve(
            "mean over agents".into(),
            &over_agents(norms, mean_of),
            BLUE.to_rgba(),
        ),
    ]
}

/// What `world_node plot` wrote.
#[derive(Debug)]
pub struct PlotOutcome {
    pub files: Vec<PathBuf>,
    /// The font of the PNGs' text; `None`: the PNGs have no text.
    pub font: Option<String>,
}

/// Draws every figure of the run in `dir` (SVG and PNG) and `report.html`.
pub fn plot_run(dir: &Path, options: &PlotOptions) -> Result<PlotOutcome, PlotError> {
    let records = RunRecords::load(dir)?;
    let times = options
        .snapshot_times
        .clone()
        .unwrap_or_else(|| default_times(records.last_time()));
    let shots = records.snapshots(&times)?;
    let drawing = |e: String| PlotError::flag("--run", format!("drawing: {e}"));
    let mut svgs = draw_figures(&records, &shots).map_err(drawing)?;
    let margin = margin_chart::MarginLog::load(dir)?;
    if let Some(log) = &margin {
        let t = &records.trajectory.times;
        let svg = margin_chart::margin_chart(
            &records.summary.scenario,
            log,
            &records.metrics,
            t[t.len() - 1],
        )
        .map_err(drawing)?;
        svgs.push((margin_chart::MARGIN_FIGURE.0, svg));
    }
    let raster = raster::Rasterizer::with_system_fonts();
    let mut outputs: Vec<(String, Vec<u8>)> = Vec::new();
    for (stem, svg) in svgs {
        let png = raster
            .png(&svg)
            .map_err(|e| drawing(format!("{stem}.png: {e}")))?;
        outputs.push((format!("{stem}.svg"), svg.into_bytes()));
        outputs.push((format!("{stem}.png"), png));
    }
    let entries: Vec<html::FigureEntry> = FIGURES
        .iter()
        .chain(margin.as_ref().map(|_| &margin_chart::MARGIN_FIGURE))
        .map(|&(stem, caption)| html::FigureEntry { stem, caption })
        .collect();
    let mut tables = report::LaunchFiles::read(dir).map_or_else(Vec::new, |l| l.tables());
    if let Some(log) = &margin {
        tables.extend(margin_chart::critical_table(dir, log)?);
    }
    let page = html::report_html(&records.summary, &entries, &tables);
    outputs.push(("report.html".into(), page.into_bytes()));
    let files = write_all(dir, &outputs)?;
    Ok(PlotOutcome {
        files,
        font: raster.font,
    })
}

/// Writes every output beside a temporary name first, then renames them all: an error
/// leaves none of them half written.
fn write_all(dir: &Path, outputs: &[(String, Vec<u8>)]) -> Result<Vec<PathBuf>, PlotError> {
    let temp = |name: &str| dir.join(format!(".{name}.partial"));
    for (name, bytes) in outputs {
        std::fs::write(temp(name), bytes).map_err(|e| PlotError::file(&temp(name), e))?;
    }
    let mut files = Vec::new();
    for (name, _) in outputs {
        let path = dir.join(name);
        std::fs::rename(temp(name), &path).map_err(|e| PlotError::file(&path, e))?;
        files.push(path);
    }
    Ok(files)
}

/// A sweep's files in `dir`: `sweep.json` ([`SweepReport::write_json`]) and, for 2
/// parameters, the points over Omega beside it (`sweep_scatter.svg`, [`sweep_scatter`]).
pub fn write_sweep(report: &SweepReport, dir: &Path) -> Result<Vec<PathBuf>, SweepError> {
    let mut files = vec![report.write_json(dir)?];
    if report.parameters.len() == 2 {
        let svg = dir.join("sweep_scatter.svg");
        sweep_scatter(&svg, report).map_err(|e| output_error(&svg, e))?;
        files.push(svg);
    }
    Ok(files)
}
