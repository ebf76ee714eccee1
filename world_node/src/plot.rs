//! Figures of a finished run, from its `trajectory.csv` and `summary.json` (so they work for
//! in-process and distributed runs alike): the paths of the agents (the paper's Fig. 3/4),
//! the minimum pairwise distance against d_s (Fig. 5/8) and the velocity disagreement
//! max |rho_i - rho_j| (Fig. 4/7, log scale). SVG, no fonts or system libraries needed.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::sim::Summary;

/// A recorded trajectory: per row, the time and all agents' positions and velocities.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    pub n: usize,
    pub dim: usize,
    pub times: Vec<f64>,
    /// Row-major: `positions[r][i * dim + k]`.
    pub positions: Vec<Vec<f64>>,
    pub velocities: Vec<Vec<f64>>,
}

/// A run folder that cannot be plotted.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {reason}")]
pub struct PlotError {
    pub path: String,
    pub reason: String,
}

fn plot_err(path: &Path, reason: impl ToString) -> PlotError {
    PlotError {
        path: path.display().to_string(),
        reason: reason.to_string(),
    }
}

impl Trajectory {
    /// Reads `trajectory.csv` as written by [`crate::sim::Recorder`].
    pub fn load_csv(path: &Path) -> Result<Trajectory, PlotError> {
        let mut reader = csv::ReaderBuilder::new()
            .flexible(true)
            .from_path(path)
            .map_err(|e| plot_err(path, e))?;
        let header = reader.headers().map_err(|e| plot_err(path, e))?.clone();
        let dim = header.iter().filter(|h| h.starts_with("x1_")).count();
        if dim == 0 || (header.len() - 1) % (3 * dim) != 0 {
            return Err(plot_err(
                path,
                "not a trajectory.csv (columns t, x1_0.., v1_0.., u1_0.., ...)",
            ));
        }
        let n = (header.len() - 1) / (3 * dim);
        let mut t = Trajectory {
            n,
            dim,
            times: Vec::new(),
            positions: Vec::new(),
            velocities: Vec::new(),
        };
        for (row, record) in reader.records().enumerate() {
            let record = record.map_err(|e| plot_err(path, e))?;
            let values: Vec<f64> = record
                .iter()
                .map(str::parse)
                .collect::<Result<_, _>>()
                .map_err(|e| plot_err(path, format!("row {}: {e}", row + 2)))?;
            if values.len() != header.len() {
                return Err(plot_err(
                    path,
                    format!(
                        "row {} has {} columns, not {}",
                        row + 2,
                        values.len(),
                        header.len()
                    ),
                ));
            }
            t.times.push(values[0]);
            let agent = |i: usize, part: usize| {
                &values[1 + i * 3 * dim + part * dim..1 + i * 3 * dim + (part + 1) * dim]
            };
            t.positions
                .push((0..n).flat_map(|i| agent(i, 0).to_vec()).collect());
            t.velocities
                .push((0..n).flat_map(|i| agent(i, 1).to_vec()).collect());
        }
        if t.times.is_empty() {
            return Err(plot_err(path, "no rows"));
        }
        Ok(t)
    }

    fn pair_max_min(&self, flat: &[f64]) -> (f64, f64) {
        let d = self.dim;
        let mut min = f64::INFINITY;
        let mut max: f64 = 0.0;
        for i in 0..self.n {
            for j in i + 1..self.n {
                let dist = (0..d)
                    .map(|k| (flat[i * d + k] - flat[j * d + k]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                min = min.min(dist);
                max = max.max(dist);
            }
        }
        (min, max)
    }

    /// Minimum pairwise distance of each row.
    pub fn min_distances(&self) -> Vec<f64> {
        self.positions
            .iter()
            .map(|p| self.pair_max_min(p).0)
            .collect()
    }

    /// max_ij |rho_i - rho_j| of each row.
    pub fn velocity_disagreements(&self) -> Vec<f64> {
        self.velocities
            .iter()
            .map(|v| self.pair_max_min(v).1)
            .collect()
    }
}

fn draw<E: std::fmt::Debug>(path: &Path, r: Result<(), E>) -> Result<(), PlotError> {
    r.map_err(|e| plot_err(path, format!("{e:?}")))
}

/// Writes `trajectories.svg`, `min_distance.svg` and `velocity_disagreement.svg` into `dir`.
pub fn plot_run(dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let summary_path = dir.join("summary.json");
    let summary = Summary::load(&summary_path).map_err(|e| plot_err(&summary_path, e))?;
    let t = Trajectory::load_csv(&dir.join("trajectory.csv"))?;
    let paths = [
        dir.join("trajectories.svg"),
        dir.join("min_distance.svg"),
        dir.join("velocity_disagreement.svg"),
    ];
    draw(&paths[0], paths_figure(&paths[0], &t, &summary.scenario))?;
    let min_d = t.min_distances();
    draw(
        &paths[1],
        series_figure(
            &paths[1],
            &t.times,
            &min_d,
            &summary.scenario,
            "minimum pairwise distance",
            Some(summary.d_s),
            false,
        ),
    )?;
    let spread = t.velocity_disagreements();
    draw(
        &paths[2],
        series_figure(
            &paths[2],
            &t.times,
            &spread,
            &summary.scenario,
            "max |rho_i - rho_j|",
            None,
            true,
        ),
    )?;
    Ok(paths.to_vec())
}

/// The sweep's points over Omega (2 parameters): green where every objective of Problem 1
/// was met, red where one was not; a filled disc where G(t0, theta) is connected, a ring
/// where it is not (the certificate's concern); a cross at each objective's worst case.
pub fn sweep_scatter(
    path: &Path,
    r: &crate::sweep::SweepReport,
) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::new(path, (800, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in &r.points {
        x0 = x0.min(p.theta[0]);
        x1 = x1.max(p.theta[0]);
        y0 = y0.min(p.theta[1]);
        y1 = y1.max(p.theta[1]);
    }
    let pad = 0.05 * (x1 - x0).max(y1 - y0).max(1e-6);
    let c = &r.counts;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: objectives met at {} of {} (green met, red not; ring: G(t0) disconnected)",
                r.scenario, c.objectives_met, c.points
            ),
            ("sans-serif", 16),
        )
        .margin(15)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(x0 - pad..x1 + pad, y0 - pad..y1 + pad)?;
    chart
        .configure_mesh()
        .x_desc(r.parameters[0].as_str())
        .y_desc(r.parameters[1].as_str())
        .draw()?;
    for p in &r.points {
        let color = if p.objectives_met {
            GREEN.mix(0.8)
        } else {
            RED.mix(0.9)
        };
        let style = if p.initial_connectivity > crate::metrics::CONNECTIVITY_TOLERANCE {
            color.filled()
        } else {
            color.stroke_width(1)
        };
        chart.draw_series(std::iter::once(Circle::new(
            (p.theta[0], p.theta[1]),
            3,
            style,
        )))?;
    }
    for w in &r.worst {
        chart.draw_series(std::iter::once(Cross::new(
            (w.theta[0], w.theta[1]),
            7,
            BLACK.stroke_width(2),
        )))?;
    }
    root.present()?;
    Ok(())
}

fn paths_figure(
    path: &Path,
    t: &Trajectory,
    title: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::new(path, (900, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    // In R^1 the path is x against t; otherwise the first two coordinates.
    let point = |row: usize, i: usize| -> (f64, f64) {
        let p = &t.positions[row][i * t.dim..(i + 1) * t.dim];
        if t.dim == 1 {
            (t.times[row], p[0])
        } else {
            (p[0], p[1])
        }
    };
    let all = (0..t.times.len()).flat_map(|r| (0..t.n).map(move |i| (r, i)));
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (r, i) in all {
        let (x, y) = point(r, i);
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let pad = 0.05 * (x1 - x0).max(y1 - y0).max(1.0);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{title}: agent paths (o start, x end)"),
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(x0 - pad..x1 + pad, y0 - pad..y1 + pad)?;
    chart
        .configure_mesh()
        .x_desc(if t.dim == 1 { "t" } else { "x_0" })
        .y_desc(if t.dim == 1 { "x_0" } else { "x_1" })
        .draw()?;
    let last = t.times.len() - 1;
    for i in 0..t.n {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(
                (0..t.times.len()).map(|r| point(r, i)),
                color.stroke_width(2),
            ))?
            .label(format!("agent {}", i + 1))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        chart.draw_series(std::iter::once(Circle::new(point(0, i), 5, color.filled())))?;
        chart.draw_series(std::iter::once(Cross::new(
            point(last, i),
            6,
            color.stroke_width(2),
        )))?;
    }
    if t.n <= 12 {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

fn series_figure(
    path: &Path,
    times: &[f64],
    values: &[f64],
    scenario: &str,
    what: &str,
    threshold: Option<f64>,
    log: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let t1 = times.last().copied().unwrap_or(1.0).max(1e-9);
    let vmax = values
        .iter()
        .copied()
        .fold(threshold.unwrap_or(0.0), f64::max)
        * 1.1
        + 1e-12;
    let caption = (format!("{scenario}: {what} over time"), ("sans-serif", 22));
    if log {
        let vmin = values
            .iter()
            .copied()
            .filter(|v| *v > 0.0)
            .fold(f64::INFINITY, f64::min)
            .max(1e-16);
        let mut chart = ChartBuilder::on(&root)
            .caption(caption.0, caption.1)
            .margin(15)
            .x_label_area_size(35)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..t1, (vmin * 0.5..vmax).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("t")
            .y_desc(what)
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        let points = times
            .iter()
            .zip(values)
            .filter(|(_, v)| **v > 0.0)
            .map(|(t, v)| (*t, *v));
        chart.draw_series(LineSeries::new(points, BLUE.stroke_width(2)))?;
    } else {
        let mut chart = ChartBuilder::on(&root)
            .caption(caption.0, caption.1)
            .margin(15)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t1, 0.0..vmax)?;
        chart.configure_mesh().x_desc("t").y_desc(what).draw()?;
        chart.draw_series(LineSeries::new(
            times.iter().copied().zip(values.iter().copied()),
            BLUE.stroke_width(2),
        ))?;
        if let Some(level) = threshold {
            chart
                .draw_series(LineSeries::new(
                    [(0.0, level), (t1, level)],
                    RED.stroke_width(2),
                ))?
                .label(format!("d_s = {level}"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()?;
        }
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectory_csv_round_trips_into_distances() {
        let dir = std::env::temp_dir().join(format!("plot_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("trajectory.csv");
        std::fs::write(
            &path,
            "t,x1_0,x1_1,v1_0,v1_1,u1_0,u1_1,x2_0,x2_1,v2_0,v2_1,u2_0,u2_1\n\
             0,0,0,1,0,0,0,3,4,0,0,0,0\n\
             0.1,0,0,0.5,0,0,0,0,2,0.5,0,0,0\n",
        )
        .unwrap();
        let t = Trajectory::load_csv(&path).unwrap();
        assert_eq!((t.n, t.dim), (2, 2));
        assert_eq!(t.min_distances(), vec![5.0, 2.0]);
        assert_eq!(t.velocity_disagreements(), vec![1.0, 0.0]);
        std::fs::write(&path, "t,x1_0,v1_0,u1_0\n0,1,2\n").unwrap();
        assert!(Trajectory::load_csv(&path)
            .unwrap_err()
            .to_string()
            .contains("columns"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
