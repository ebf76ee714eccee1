//! Snapshots of the team with its communication graph at chosen times (the paper's Figs. 3
//! and 6): agents as discs of radius r_a with a ring at the collision region r_c, edges of
//! E^f thick blue, the other edges of G(t0, theta) grey, edges added after t0 (weight 1)
//! dashed orange. The graph of each time comes from `edges.csv` (initial set plus events).

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::charts::{agent_color, centred_ranges, equal_scale, svg_of, DrawResult};
use super::data::{Graph, GraphEdge, Trajectory};
use crate::report::significant;
use crate::sim::ModelRadii;

/// One panel: a recorded row, its step, and the graph then.
pub struct Snapshot {
    pub row: usize,
    pub step: u64,
    pub graph: Graph,
}

/// The default snapshot times for a run ending at `t_final`: t0, then t_final / 60, / 20,
/// / 6, / 2 (Example 2's 60 s gives the paper's t = 1 and 3) and t_final.
pub fn default_times(t_final: f64) -> Vec<f64> {
    [0.0, 1.0 / 60.0, 1.0 / 20.0, 1.0 / 6.0, 0.5, 1.0]
        .iter()
        .map(|f| f * t_final)
        .collect()
}

/// The recorded row shown for time t: the last row at or before t (rows are recorded
/// every few steps); `None` when t is before the first row.
pub fn row_at(times: &[f64], t: f64) -> Option<usize> {
    let slack = 1e-9 * t.abs().max(1.0);
    times.iter().rposition(|&r| r <= t + slack)
}

const PANEL: u32 = 460;
const MARGIN: u32 = 12;
const X_LABELS: u32 = 45;
const Y_LABELS: u32 = 60;
/// Height of a panel's caption (16 px text and its spacing, as plotters lays it out).
const CAPTION: u32 = 26;

/// The SVG of all panels, three to a row, at one scale (a disc has the same size in each).
pub fn snapshots_chart(
    t: &Trajectory,
    shots: &[Snapshot],
    radii: &ModelRadii,
    title: &str,
) -> Result<String, String> {
    let cols = shots.len().clamp(1, 3);
    let rows = shots.len().div_ceil(cols);
    let size = (PANEL * cols as u32, PANEL * rows as u32 + 50);
    let pad = 1.5 * radii.r_c.max(radii.r_a);
    svg_of(size, |root| {
        let legend = format!(
            "{title}: agents (discs r_a = {} m, rings r_c = {} m; colour by id) and edges: \
             thick blue E^f, grey other edges of G(t0), dashed orange added after t0",
            radii.r_a, radii.r_c
        );
        let body = root.titled(&legend, ("sans-serif", 15))?;
        let panels = body.split_evenly((rows, cols));
        let pixels = panels.first().map_or((1.0, 1.0), plot_pixels);
        let scale = shots
            .iter()
            .map(|s| equal_scale(&positions(t, s.row), pad, pixels))
            .fold(0.0, f64::max);
        for (shot, panel) in shots.iter().zip(panels.iter()) {
            draw_panel(panel, t, shot, radii, scale)?;
        }
        Ok(())
    })
}

/// Position of agent i in the plane of the figure (R^1: on the x axis).
fn plane(t: &Trajectory, row: usize, i: usize) -> (f64, f64) {
    let p = t.agent(&t.positions[row], i);
    (p[0], p.get(1).copied().unwrap_or(0.0))
}

fn positions(t: &Trajectory, row: usize) -> Vec<(f64, f64)> {
    (0..t.n).map(|i| plane(t, row, i)).collect()
}

/// The plotting area of a panel in pixels (inside its caption, margins and axis labels).
fn plot_pixels(panel: &DrawingArea<SVGBackend, plotters::coord::Shift>) -> (f64, f64) {
    let (w, h) = panel.dim_in_pixel();
    (
        f64::from(w.saturating_sub(2 * MARGIN + Y_LABELS).max(10)),
        f64::from(h.saturating_sub(2 * MARGIN + X_LABELS + CAPTION).max(10)),
    )
}

fn draw_panel(
    panel: &DrawingArea<SVGBackend, plotters::coord::Shift>,
    t: &Trajectory,
    shot: &Snapshot,
    radii: &ModelRadii,
    scale: f64,
) -> DrawResult {
    let caption = format!(
        "t = {} s (step {}), |E| = {}",
        significant(t.times[shot.row], 4),
        shot.step,
        shot.graph.len()
    );
    let area = panel.titled(&caption, ("sans-serif", 16))?;
    let points = positions(t, shot.row);
    let frame = |x: std::ops::Range<f64>, y: std::ops::Range<f64>| {
        ChartBuilder::on(&area)
            .margin(MARGIN)
            .x_label_area_size(X_LABELS)
            .y_label_area_size(Y_LABELS)
            .build_cartesian_2d(x, y)
    };
    // The plotting area as plotters lays it out, so that the scale is exact.
    let (w, h) = frame(0.0..1.0, 0.0..1.0)?.plotting_area().dim_in_pixel();
    let ((x0, x1), (y0, y1)) = centred_ranges(&points, scale, (f64::from(w), f64::from(h)));
    let mut chart = frame(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_labels(5)
        .y_labels(5)
        .x_desc("x (m)")
        .y_desc("y (m)")
        .draw()?;
    for (&(i, j), edge) in &shot.graph {
        let ends = [points[i], points[j]];
        let (color, width) = edge_style(edge);
        if edge.added {
            chart.draw_series(DashedLineSeries::new(ends, 7, 5, color.stroke_width(width)))?;
        } else {
            chart.draw_series(LineSeries::new(ends, color.stroke_width(width)))?;
        }
    }
    let px = |r: f64| ((r / scale).round() as i32).max(1);
    let label_style = TextStyle::from(("sans-serif", 13).into_font())
        .color(&WHITE)
        .pos(Pos::new(HPos::Center, VPos::Center));
    for (i, &p) in points.iter().enumerate() {
        let color = agent_color(i, t.n);
        chart.draw_series(std::iter::once(Circle::new(
            p,
            px(radii.r_c),
            color.mix(0.6).stroke_width(1),
        )))?;
        chart.draw_series(std::iter::once(Circle::new(
            p,
            px(radii.r_a),
            color.filled(),
        )))?;
        // An id fits in the disc when the disc is at least about two digits wide.
        if px(radii.r_a) >= 9 {
            let label = Text::new(format!("{}", i + 1), p, label_style.clone());
            chart.draw_series(std::iter::once(label))?;
        }
    }
    Ok(())
}

/// Color and width of an edge (module docs).
fn edge_style(edge: &GraphEdge) -> (RGBAColor, u32) {
    match (edge.formation, edge.added) {
        (true, _) => (RGBColor(25, 70, 170).to_rgba(), 3),
        (false, false) => (RGBColor(130, 130, 130).to_rgba(), 2),
        (false, true) => (RGBColor(230, 120, 0).to_rgba(), 2),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_snapshot_time_shows_the_last_row_at_or_before_it() {
        let times = [0.0, 0.1, 0.2, 0.30000000000000004];
        assert_eq!(row_at(&times, 0.0), Some(0));
        assert_eq!(row_at(&times, 0.15), Some(1));
        assert_eq!(
            row_at(&times, 0.3),
            Some(3),
            "within rounding of the row's time"
        );
        assert_eq!(row_at(&times, 7.0), Some(3));
        assert_eq!(row_at(&times, -1.0), None);
        assert_eq!(default_times(60.0), vec![0.0, 1.0, 3.0, 10.0, 30.0, 60.0]);
    }

    /// A spread-out and a tight team: the discs have one size in both panels, r_a at the
    /// panels' common scale.
    #[test]
    fn every_panel_has_the_same_scale() {
        let t = Trajectory {
            n: 2,
            dim: 2,
            times: vec![0.0, 1.0],
            positions: vec![vec![0.0, 0.0, 40.0, 0.0], vec![0.0, 0.0, 3.0, 0.0]],
            velocities: vec![vec![0.0; 4]; 2],
            inputs: vec![vec![0.0; 4]; 2],
        };
        let radii = ModelRadii {
            r_a: 0.75,
            r_c: 0.9375,
            r_z: 1.0,
            r_s: 10.0,
            epsilon: 0.1,
        };
        let shot = |row| Snapshot {
            row,
            step: row as u64,
            graph: Graph::new(),
        };
        let svg = snapshots_chart(&t, &[shot(0), shot(1)], &radii, "x").unwrap();
        let discs: Vec<(f64, f64)> = svg
            .split("<circle")
            .skip(1)
            .filter(|e| e.contains("stroke=\"none\""))
            .map(|e| {
                let attr = |name: &str| -> f64 {
                    let v = e.split(&format!(" {name}=\"")).nth(1).unwrap();
                    v.split('"').next().unwrap().parse().unwrap()
                };
                (attr("cx"), attr("r"))
            })
            .collect();
        assert_eq!(discs.len(), 4);
        assert!(discs.iter().all(|d| d.1 == discs[0].1), "{discs:?}");
        // 40 m apart in the first panel, 3 m in the second, at the same scale.
        let (gap0, gap1) = (discs[1].0 - discs[0].0, discs[3].0 - discs[2].0);
        assert!((gap0 / gap1 - 40.0 / 3.0).abs() < 0.2, "{gap0} {gap1}");
        assert!(
            (gap0 / 40.0 * radii.r_a - discs[0].1).abs() <= 1.0,
            "r_a at scale"
        );
    }
}
