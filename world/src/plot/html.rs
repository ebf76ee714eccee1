//! `report.html`: what the launch knows of a launched run (certificate and margin, exit
//! codes, restarts and their causes, rejected commands: [`crate::report::LaunchFiles`]), the
//! run's summary table and every figure, one self-contained page that opens offline (no
//! script, no style sheet or font from elsewhere; the figures are the SVG files beside it,
//! referenced by relative name, each with a link to its PNG). Numbers are shown at
//! [`HTML_DIGITS`] significant digits; summary.json and the other JSON files keep full
//! precision.

use std::fmt::Write as _;

use crate::report::{significant, Table, HTML_DIGITS};
use crate::sim::Summary;

/// A figure as the report lists it.
pub struct FigureEntry<'a> {
    /// File name without extension (`NAME.svg`, `NAME.png`).
    pub stem: &'a str,
    pub caption: &'a str,
}

/// Escapes text for HTML.
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A number of the page.
fn num(x: f64) -> String {
    significant(x, HTML_DIGITS)
}

/// The key numbers of the run, as (name, value) rows, at [`HTML_DIGITS`] significant digits.
pub fn summary_rows(s: &Summary) -> Vec<(&'static str, String)> {
    let yes_no = |b: bool| if b { "yes" } else { "NO" }.to_string();
    let theta: Vec<String> = s.theta.iter().map(|&x| num(x)).collect();
    let mut rows = vec![
        ("scenario", s.scenario.clone()),
        (
            "agents, dimension",
            format!("{}, {}", s.n_agents, s.dimension),
        ),
        ("theta", format!("[{}]", theta.join(", "))),
        (
            "steps, dt, t_final",
            format!("{}, {} s, {} s", s.steps, num(s.dt), num(s.t_final)),
        ),
        ("completed", yes_no(s.completed)),
    ];
    if let Some(reason) = &s.stop_reason {
        rows.push(("stopped", reason.clone()));
    }
    rows.extend([
        ("no collision", yes_no(!s.collision)),
        (
            "min distance (d_s)",
            format!(
                "{} m at t = {} s ({} m)",
                num(s.min_distance),
                num(s.min_distance_time),
                num(s.d_s)
            ),
        ),
        ("connected throughout", yes_no(s.connected_throughout)),
        (
            "min algebraic connectivity",
            format!(
                "{} at t = {} s",
                num(s.min_algebraic_connectivity),
                num(s.min_algebraic_connectivity_time)
            ),
        ),
        ("formation edges kept", yes_no(s.formation_edges_kept)),
        (
            "final formation error",
            format!("{} m", num(s.final_formation_error)),
        ),
        (
            "final velocity disagreement",
            format!("{} m/s", num(s.final_velocity_disagreement)),
        ),
        ("max |u_i|", format!("{} m/s^2", num(s.max_input_norm))),
        (
            "edge events (added, removed), final edges",
            format!(
                "{} ({}, {}), {}",
                s.edge_events, s.edges_added, s.edges_removed, s.final_edge_count
            ),
        ),
        (
            "W of (17): initial, max",
            format!("{}, {}", num(s.lyapunov_initial), num(s.lyapunov_max)),
        ),
        (
            "mu1, mu2",
            format!("{}, {} ({})", num(s.mu1), num(s.mu2), s.mu_source),
        ),
    ]);
    rows
}

/// A table of the page: a caption, a header row when it has column names.
fn table_html(page: &mut String, t: &Table) {
    let _ = writeln!(page, "<h2>{}</h2>\n<table>", escape(&t.title));
    if !t.header.is_empty() {
        let cells: Vec<String> = t
            .header
            .iter()
            .map(|h| format!("<th>{}</th>", escape(h)))
            .collect();
        let _ = writeln!(page, "<tr>{}</tr>", cells.concat());
    }
    for row in &t.rows {
        let cells: Vec<String> = row
            .iter()
            .enumerate()
            .map(|(k, c)| {
                // A name-value table names its rows in the first column.
                let tag = if k == 0 && t.header.is_empty() {
                    "th"
                } else {
                    "td"
                };
                format!("<{tag}>{}</{tag}>", escape(c))
            })
            .collect();
        let _ = writeln!(page, "<tr>{}</tr>", cells.concat());
    }
    page.push_str("</table>\n");
}

/// The page: the tables (the launch's, none for `world_node simulate`; the critical links of
/// a run with margins), the summary, the figures.
pub fn report_html(s: &Summary, figures: &[FigureEntry], tables: &[Table]) -> String {
    let title = escape(&format!("{}: run report", s.scenario));
    let mut page = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{title}</title>\n<style>\nbody {{ font-family: sans-serif; margin: 2em; }}\n\
         table {{ border-collapse: collapse; }}\ntd, th {{ border: 1px solid #bbb; \
         padding: 0.2em 0.6em; text-align: left; }}\nfigure {{ margin: 2em 0; }}\n\
         img {{ max-width: 100%; border: 1px solid #ddd; }}\n</style>\n</head>\n<body>\n\
         <h1>{title}</h1>\n"
    );
    for t in tables {
        table_html(&mut page, t);
    }
    let summary = Table {
        title: "Run".into(),
        header: Vec::new(),
        rows: summary_rows(s)
            .into_iter()
            .map(|(k, v)| vec![k.to_string(), v])
            .collect(),
    };
    table_html(&mut page, &summary);
    page.push_str("<p>Full precision: summary.json and the other JSON files of the run.</p>\n");
    for w in &s.warnings {
        let _ = writeln!(page, "<p>warning: {}</p>", escape(w));
    }
    for f in figures {
        let (stem, caption) = (escape(f.stem), escape(f.caption));
        let _ = writeln!(
            page,
            "<figure id=\"{stem}\">\n<img src=\"{stem}.svg\" alt=\"{caption}\">\n\
             <figcaption>{caption} (<a href=\"{stem}.svg\">SVG</a>, \
             <a href=\"{stem}.png\">PNG</a>)</figcaption>\n</figure>"
        );
    }
    page.push_str("</body>\n</html>\n");
    page
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::LaunchFiles;

    const FIXTURE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/launched_run");

    /// The page of a launched run (fixture files: a real-time Example 2 whose agents crashed,
    /// froze and were rejected): what the launch knows, at 5 significant digits.
    #[test]
    fn a_launched_runs_page_shows_certificate_processes_restarts_and_rejections() {
        let dir = std::path::Path::new(FIXTURE);
        let summary = Summary::load(&dir.join("summary.json")).unwrap();
        let launch = LaunchFiles::read(dir).expect("processes.json").tables();
        let figures = [FigureEntry {
            stem: "snapshots",
            caption: "agents",
        }];
        let page = report_html(&summary, &figures, &launch);
        let row = |name: &str, value: &str| format!("<tr><th>{name}</th><td>{value}</td></tr>");
        for want in [
            row("verdict", "CERTIFIED"),
            row(
                "method",
                "Theorem 1 (eq. 12): verified c* &gt; tol (paper formulation)",
            ),
            row("bound", "c* = 0.2439 (verified 0.2439)"),
            row("options", "isolated; impair loss 5%"),
            row("world restarts", "incarnation 1 resumed at step 3300"),
            row(
                "smallest lambda_2 of the run",
                "1.3603 at t = 0 s, theta = [0.5, 0.3]",
            ),
            row("final formation error", "4.5689e-14 m"),
            row("min distance (d_s)", "3.444 m at t = 1.34 s (1.875 m)"),
            "&gt;= 0.45309 (upper bound 0.45309, gap 1.5689e-9)".into(),
            "<tr><td>agent_1 to agent_2 (2)</td><td>0</td><td>ok</td><td>0</td></tr>".into(),
            "<tr><td>agent_3</td><td>0</td><td>ok</td><td>1</td></tr>".into(),
            "<tr><td>agent_6</td><td>143</td><td>stopped by SIGTERM</td><td>0</td></tr>".into(),
            "<h2>Restarts (3)</h2>".into(),
            "<tr><td>2</td><td>agent_4</td><td>137 (killed by signal 9)</td><td>20.5</td>\
             <td>frozen</td></tr>"
                .into(),
            "<td>world</td><td>1 (any other failure".into(),
            "<tr><td>agent_2</td><td>rejected: non_finite</td><td>3</td></tr>".into(),
            "<tr><td>agent_5</td><td>rejected: wrong_id</td><td>2</td></tr>".into(),
            "<tr><td>agent_4</td><td>steps braked (command overdue)</td><td>12</td></tr>".into(),
            "<tr><td>all</td><td>seconds skipped</td><td>0.12346</td></tr>".into(),
            "<tr><th>world</th><td>45.031 steps/s over 60.041 s of stepping</td></tr>".into(),
        ] {
            assert!(page.contains(&want), "missing {want}\n{page}");
        }
        // Full precision stays in the JSON files.
        for long in [
            "0.24389952024542874",
            "4.568942077156486e-14",
            "3.44401292407205",
        ] {
            assert!(!page.contains(long), "{long} shown at full precision");
        }
        // Certificate first, the run's summary after the launch's tables.
        let at = |s: &str| page.find(s).unwrap_or_else(|| panic!("{s}"));
        assert!(at("<h2>Certificate") < at("<h2>Processes") && at("<h2>Commands") < at("<h2>Run"));
    }

    /// A `world_node simulate` folder (no processes.json): the summary and the figures only.
    #[test]
    fn a_simulated_runs_page_has_no_launch_tables() {
        let dir = std::env::temp_dir().join(format!("html_sim_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(
            std::path::Path::new(FIXTURE).join("summary.json"),
            dir.join("summary.json"),
        )
        .unwrap();
        assert!(LaunchFiles::read(&dir).is_none());
        let summary = Summary::load(&dir.join("summary.json")).unwrap();
        let page = report_html(&summary, &[], &[]);
        assert!(page.contains("<h2>Run</h2>") && !page.contains("<h2>Processes"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
