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
use crate::margin::{CRITICAL_FILE, CRITICAL_HEADER, MARGIN_FILE, MARGIN_HEADER};
use crate::report::{significant, Table, HTML_DIGITS};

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
    pub steps: Vec<u64>,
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
            steps: Vec::new(),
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
            log.steps
                .push(f[1].parse().map_err(|_| bad("step: not a count"))?);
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

/// `report.html`'s table of the team's critical links (`critical_links.csv`): those of the
/// graph of the smallest certified margin and of the final graph (the latest row of
/// margin.csv), bridges first; `None` for a run without the file.
pub fn critical_table(dir: &Path, log: &MarginLog) -> Result<Option<Table>, PlotError> {
    let path = dir.join(CRITICAL_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).map_err(|e| PlotError::file(&path, e))?;
    let mut lines = text.lines();
    if lines.next().map(|h| format!("{h}\n")).as_deref() != Some(CRITICAL_HEADER) {
        return Err(PlotError::file(&path, "not a critical_links.csv (header)"));
    }
    let mut links: Vec<(u64, Vec<String>)> = Vec::new();
    for (k, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let step = match (f.len(), f.get(1).map(|s| s.parse::<u64>())) {
            (9, Some(Ok(step))) => step,
            _ => return Err(PlotError::file(&path, format!("row {}: malformed", k + 2))),
        };
        let rank = if f[2] == "bridge" { "bridge" } else { f[3] };
        let lower = f[6]
            .parse::<f64>()
            .map_or("not proven".into(), |l| significant(l, HTML_DIGITS));
        let bridge = if f[8].is_empty() { "no" } else { f[8] };
        let link = format!("{}-{}", f[4], f[5]);
        links.push((step, vec![link, rank.into(), lower, bridge.into()]));
    }
    let last = log.steps.len() - 1;
    let smallest = (0..log.steps.len())
        .filter_map(|k| log.lower[k].map(|l| (k, l)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| k)
        .filter(|&k| k != last);
    let graphs = smallest
        .map(|k| (k, "smallest margin"))
        .into_iter()
        .chain([(last, "final graph")]);
    let mut rows = Vec::new();
    for (k, name) in graphs {
        let graph = format!(
            "{name}, t = {} s (step {})",
            significant(log.times[k], HTML_DIGITS),
            log.steps[k]
        );
        let of_graph: Vec<&Vec<String>> = links
            .iter()
            .filter(|(step, _)| *step == log.steps[k])
            .map(|(_, row)| row)
            .collect();
        if of_graph.is_empty() {
            rows.push(vec![
                graph.clone(),
                "none".into(),
                String::new(),
                String::new(),
                String::new(),
            ]);
        }
        for row in of_graph {
            rows.push([vec![graph.clone()], row.clone()].concat());
        }
    }
    Ok(Some(Table {
        title: "Critical links (robust margin)".into(),
        header: [
            "graph",
            "link",
            "rank",
            "margin without it",
            "bridge under uncertainty",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table lists the links of the smallest margin's graph and of the final graph,
    /// from the files `world_node simulate --margin` writes.
    #[test]
    fn the_critical_links_of_the_smallest_margin_and_the_final_graph() {
        let dir = std::env::temp_dir().join(format!("critical_table_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join(MARGIN_FILE),
            format!(
                "{MARGIN_HEADER}0,0,0.45,0.5,cells,5,0.001\n0.3,30,0.4,0.6,cells,6,0.001\n\
                 1.6,160,5.8,5.9,cells,15,0.001\n"
            ),
        )
        .unwrap();
        std::fs::write(
            dir.join(CRITICAL_FILE),
            format!(
                "{CRITICAL_HEADER}0,0,bridge,0,1,2,0,0,certain\n\
                 0.3,30,bridge,0,2,3,0,0,certain\n0.3,30,top,1,2,3,,0,certain\n\
                 0.3,30,top,2,1,4,0.21,0.3,\n1.6,160,top,1,4,5,4.547,4.6,\n"
            ),
        )
        .unwrap();
        let log = MarginLog::load(&dir).unwrap().unwrap();
        assert_eq!(log.steps, vec![0, 30, 160]);
        let table = critical_table(&dir, &log).unwrap().unwrap();
        let cells: Vec<Vec<&str>> = table
            .rows
            .iter()
            .map(|r| r.iter().map(String::as_str).collect())
            .collect();
        let smallest = "smallest margin, t = 0.3 s (step 30)";
        let last = "final graph, t = 1.6 s (step 160)";
        assert_eq!(
            cells,
            vec![
                vec![smallest, "2-3", "bridge", "0", "certain"],
                vec![smallest, "2-3", "1", "not proven", "certain"],
                vec![smallest, "1-4", "2", "0.21", "no"],
                vec![last, "4-5", "1", "4.547", "no"],
            ]
        );
        std::fs::write(dir.join(CRITICAL_FILE), "t,step\n").unwrap();
        assert!(critical_table(&dir, &log).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
