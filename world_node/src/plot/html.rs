//! `report.html`: the run's summary table and every figure, one self-contained page that
//! opens offline (no script, no style sheet or font from elsewhere; the figures are the SVG
//! files beside it, referenced by relative name, each with a link to its PNG).

use std::fmt::Write as _;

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

/// The key numbers of the run, as (name, value) rows: full precision, so the page keeps
/// what summary.json says.
pub fn summary_rows(s: &Summary) -> Vec<(&'static str, String)> {
    let yes_no = |b: bool| if b { "yes" } else { "NO" }.to_string();
    vec![
        ("scenario", s.scenario.clone()),
        (
            "agents, dimension",
            format!("{}, {}", s.n_agents, s.dimension),
        ),
        ("theta", format!("{:?}", s.theta)),
        (
            "steps, dt, t_final",
            format!("{}, {}, {}", s.steps, s.dt, s.t_final),
        ),
        ("completed", yes_no(s.completed)),
        ("no collision", yes_no(!s.collision)),
        (
            "min distance (d_s)",
            format!(
                "{} at t = {} ({})",
                s.min_distance, s.min_distance_time, s.d_s
            ),
        ),
        ("connected throughout", yes_no(s.connected_throughout)),
        (
            "min algebraic connectivity",
            format!(
                "{} at t = {}",
                s.min_algebraic_connectivity, s.min_algebraic_connectivity_time
            ),
        ),
        ("formation edges kept", yes_no(s.formation_edges_kept)),
        ("final formation error", s.final_formation_error.to_string()),
        (
            "final velocity disagreement",
            s.final_velocity_disagreement.to_string(),
        ),
        ("max |u_i|", s.max_input_norm.to_string()),
        (
            "edge events (added, removed), final edges",
            format!(
                "{} ({}, {}), {}",
                s.edge_events, s.edges_added, s.edges_removed, s.final_edge_count
            ),
        ),
        (
            "W of (17): initial, max",
            format!("{}, {}", s.lyapunov_initial, s.lyapunov_max),
        ),
        (
            "mu1, mu2",
            format!("{}, {} ({})", s.mu1, s.mu2, s.mu_source),
        ),
    ]
}

/// The page.
pub fn report_html(s: &Summary, figures: &[FigureEntry]) -> String {
    let title = escape(&format!("{}: run report", s.scenario));
    let mut page = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{title}</title>\n<style>\nbody {{ font-family: sans-serif; margin: 2em; }}\n\
         table {{ border-collapse: collapse; }}\ntd, th {{ border: 1px solid #bbb; \
         padding: 0.2em 0.6em; text-align: left; }}\nfigure {{ margin: 2em 0; }}\n\
         img {{ max-width: 100%; border: 1px solid #ddd; }}\n</style>\n</head>\n<body>\n\
         <h1>{title}</h1>\n<table>\n"
    );
    for (name, value) in summary_rows(s) {
        let _ = writeln!(
            page,
            "<tr><th>{}</th><td>{}</td></tr>",
            escape(name),
            escape(&value)
        );
    }
    page.push_str("</table>\n");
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
