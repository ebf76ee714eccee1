//! Snapshots of the team with its communication graph at chosen times (the paper's Figs. 3
//! and 6): agents as discs of radius r_a with a ring at the collision region r_c, edges of
//! E^f thick blue, the other edges of G(t0, theta) grey, edges added after t0 (weight 1)
//! dashed orange. The graph of each time comes from `edges.csv` (initial set plus events).

use plotters::prelude::*;

use super::charts::{agent_color, bounds, svg_of, DrawResult};
use super::data::{Graph, GraphEdge, Trajectory};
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
const X_LABELS: u32 = 30;
const Y_LABELS: u32 = 45;

/// The SVG of all panels, three to a row.
pub fn snapshots_chart(
    t: &Trajectory,
    shots: &[Snapshot],
    radii: &ModelRadii,
    title: &str,
) -> Result<String, String> {
    let cols = shots.len().clamp(1, 3);
    let rows = shots.len().div_ceil(cols);
    let size = (PANEL * cols as u32, PANEL * rows as u32 + 50);
    svg_of(size, |root| {
        let legend = format!(
            "{title}: agents (discs r_a = {}, rings r_c = {}) and edges: thick blue E^f, \
             grey other edges of G(t0), dashed orange added after t0",
            radii.r_a, radii.r_c
        );
        let body = root.titled(&legend, ("sans-serif", 15))?;
        let panels = body.split_evenly((rows, cols));
        for (shot, panel) in shots.iter().zip(panels.iter()) {
            draw_panel(panel, t, shot, radii)?;
        }
        Ok(())
    })
}

/// Position of agent i in the plane of the figure (R^1: on the x axis).
fn plane(t: &Trajectory, row: usize, i: usize) -> (f64, f64) {
    let p = t.agent(&t.positions[row], i);
    (p[0], p.get(1).copied().unwrap_or(0.0))
}

/// Data ranges with one scale on both axes for a plotting area of `pixels`, covering the
/// agents and their rings; the data length of one pixel.
fn equal_ranges(
    points: &[(f64, f64)],
    ring: f64,
    pixels: (f64, f64),
) -> ((f64, f64), (f64, f64), f64) {
    let (x0, x1, y0, y1) = bounds(points.iter().copied());
    let pad = 1.5 * ring;
    let scale = ((x1 - x0 + 2.0 * pad) / pixels.0)
        .max((y1 - y0 + 2.0 * pad) / pixels.1)
        .max(1e-9);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (hx, hy) = (scale * pixels.0 / 2.0, scale * pixels.1 / 2.0);
    ((cx - hx, cx + hx), (cy - hy, cy + hy), scale)
}

fn draw_panel(
    panel: &DrawingArea<SVGBackend, plotters::coord::Shift>,
    t: &Trajectory,
    shot: &Snapshot,
    radii: &ModelRadii,
) -> DrawResult {
    let caption = format!(
        "t = {:.3} (step {}), |E| = {}",
        t.times[shot.row],
        shot.step,
        shot.graph.len()
    );
    let area = panel.titled(&caption, ("sans-serif", 16))?;
    let (w, h) = area.dim_in_pixel();
    let pixels = (
        f64::from(w.saturating_sub(2 * MARGIN + Y_LABELS).max(10)),
        f64::from(h.saturating_sub(2 * MARGIN + X_LABELS).max(10)),
    );
    let points: Vec<(f64, f64)> = (0..t.n).map(|i| plane(t, shot.row, i)).collect();
    let ((x0, x1), (y0, y1), scale) = equal_ranges(&points, radii.r_c.max(radii.r_a), pixels);
    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart.configure_mesh().x_labels(5).y_labels(5).draw()?;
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
    for (i, &p) in points.iter().enumerate() {
        let color = agent_color(i);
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
        if t.n <= 20 {
            let label = Text::new(format!("{}", i + 1), p, ("sans-serif", 13).into_font());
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

    #[test]
    fn equal_ranges_keep_one_scale_on_both_axes() {
        let ((x0, x1), (y0, y1), s) = equal_ranges(&[(0.0, 0.0), (10.0, 2.0)], 1.0, (400.0, 200.0));
        assert!(((x1 - x0) / 400.0 - s).abs() < 1e-12);
        assert!(((y1 - y0) / 200.0 - s).abs() < 1e-12);
        assert!(x0 <= -1.5 && x1 >= 11.5 && y0 <= -1.5 && y1 >= 3.5);
    }
}
