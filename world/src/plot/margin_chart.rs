//! The robust margin of a `simulate --margin` run (`margin.csv`, module
//! [`crate::margin`]): the certified band of min over Omega of lambda_2 of the current graph
//! (certified lower bound, sampled upper bound, each held from its edge event to the next)
//! against the realised lambda_2(t, theta) of `metrics.csv`, which lies above the band's
//! lower edge whenever the bound is sound.

use std::path::Path;

use plotters::style::{Color, BLUE, GREEN, RED};

use super::charts::{line_chart, Curve, LineChart};
use super::data::MetricsLog;
use super::PlotError;
use crate::margin::{MARGIN_FILE, MARGIN_HEADER};

/// The figure's file stem and caption in report.html.
pub const MARGIN_FIGURE: (&str, &str) = (
    "robust_margin",
    "certified robust margin of the current graph (min over Omega of lambda_2, between its certified lower and sampled upper bound, from each edge event to the next) against the realised lambda_2",
);

/// margin.csv: per row (t0, then each edge event) its time, the certified lower bound
/// (`None` where nothing was proven) and the sampled upper bound.
#[derive(Clone, Debug, PartialEq)]
pub struct MarginLog {
    pub times: Vec<f64>,
    pub lower: Vec<Option<f64>>,
    pub upper: Vec<f64>,
}

impl MarginLog {
    /// Reads `dir/margin.csv`; `None` when the run has none (no `--margin`).
    pub fn load(dir: &Path) -> Result<Option<MarginLog>, PlotError> {
        let path = dir.join(MARGIN_FILE);
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).map_err(|e| PlotError::file(&path, e))?;
        let mut lines = text.lines();
        if lines.next().map(|h| format!("{h}\n")).as_deref() != Some(MARGIN_HEADER) {
            return Err(PlotError::file(&path, "not a margin.csv (header)"));
        }
        let mut log = MarginLog {
            times: Vec::new(),
            lower: Vec::new(),
            upper: Vec::new(),
        };
        for (k, line) in lines.enumerate() {
            let bad = |why: &str| PlotError::file(&path, format!("row {}: {why}", k + 2));
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != 7 {
                return Err(bad("not 7 columns"));
            }
            let num = |s: &str| s.parse::<f64>().map_err(|_| bad("not a number"));
            log.times.push(num(f[0])?);
            log.lower.push(if f[2].is_empty() {
                None
            } else {
                Some(num(f[2])?)
            });
            log.upper.push(num(f[3])?);
        }
        if log.times.is_empty() {
            return Err(PlotError::file(&path, "no rows"));
        }
        Ok(Some(log))
    }

    /// A value per event held until the next event (or `t_end`), as a step curve.
    fn steps(&self, values: &[Option<f64>], t_end: f64) -> Vec<(f64, f64)> {
        let mut points = Vec::new();
        for (k, v) in values.iter().enumerate() {
            let end = self.times.get(k + 1).copied().unwrap_or(t_end);
            if let Some(v) = v {
                points.push((self.times[k], *v));
                points.push((end, *v));
            }
        }
        points
    }
}

/// The SVG of the figure.
pub fn margin_chart(
    name: &str,
    log: &MarginLog,
    metrics: &MetricsLog,
    t_end: f64,
) -> Result<String, String> {
    let upper: Vec<Option<f64>> = log.upper.iter().map(|&u| Some(u)).collect();
    let chart = LineChart {
        title: format!("{name}: robust margin of the current graph"),
        y_label: "lambda_2".into(),
        curves: vec![
            Curve {
                label: "realised lambda_2(t, theta)".into(),
                // Every row: each panel thins its curves to a min/max envelope itself.
                points: metrics
                    .times
                    .iter()
                    .copied()
                    .zip(metrics.connectivity.iter().copied())
                    .collect(),
                color: BLUE.to_rgba(),
            },
            Curve {
                label: "sampled upper bound over Omega".into(),
                points: log.steps(&upper, t_end),
                color: RED.to_rgba(),
            },
            Curve {
                label: "certified lower bound over Omega".into(),
                points: log.steps(&log.lower, t_end),
                color: GREEN.to_rgba(),
            },
        ],
        level: None,
        log_y: false,
        // Edge events come whenever the agents meet: no first seconds to zoom on.
        zoom: None,
    };
    line_chart(&chart, t_end)
}
