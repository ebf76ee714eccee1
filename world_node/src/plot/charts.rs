//! The line charts of a run (SVG text, drawn by plotters): the paths of the agents (the
//! paper's Figs. 4 and 7), and curves over time (minimum distance against d_s as Figs. 5
//! and 8, velocity disagreement, lambda_2, |u_i|, W of (17)); and the sweep's scatter.

use std::path::Path;

use plotters::prelude::*;

use super::data::Trajectory;

/// A figure's pixel size.
pub type Size = (u32, u32);

/// plotters' drawing errors, as text.
pub type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// Draws with `draw` on an SVG canvas of `size`, white background; the SVG text.
pub fn svg_of(
    size: Size,
    draw: impl FnOnce(&DrawingArea<SVGBackend, plotters::coord::Shift>) -> DrawResult,
) -> Result<String, String> {
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        draw(&root).map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(text)
}

/// One curve of a chart.
pub struct Curve {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub color: RGBAColor,
}

/// A chart of curves over time.
pub struct LineChart {
    pub title: String,
    pub y_label: &'static str,
    pub curves: Vec<Curve>,
    /// A horizontal reference line (label, level), e.g. d_s.
    pub level: Option<(String, f64)>,
    pub log_y: bool,
}

/// The color of agent i (plotters' 99-color palette, as the paths).
pub fn agent_color(i: usize) -> RGBAColor {
    Palette99::pick(i).to_rgba()
}

/// The y range of the curves and the level line, padded; on a log scale only positive values.
fn y_range(c: &LineChart) -> (f64, f64) {
    let values = c
        .curves
        .iter()
        .flat_map(|k| k.points.iter().map(|p| p.1))
        .chain(c.level.iter().map(|l| l.1))
        .filter(|v| v.is_finite() && (!c.log_y || *v > 0.0));
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !lo.is_finite() {
        return if c.log_y { (1e-16, 1.0) } else { (0.0, 1.0) };
    }
    if c.log_y {
        (lo * 0.5, hi * 2.0)
    } else {
        let pad = 0.08 * (hi - lo).max(hi.abs() * 1e-3).max(1e-12);
        (if lo >= 0.0 { 0.0 } else { lo - pad }, hi + pad)
    }
}

/// The SVG of a chart over t in [0, t_end].
pub fn line_chart(c: &LineChart, t_end: f64) -> Result<String, String> {
    svg_of((900, 500), |root| {
        let t1 = t_end.max(1e-9);
        let (y0, y1) = y_range(c);
        let mut builder = ChartBuilder::on(root);
        builder
            .caption(&c.title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(75);
        if c.log_y {
            let mut chart = builder.build_cartesian_2d(0.0..t1, (y0..y1).log_scale())?;
            chart
                .configure_mesh()
                .x_desc("t")
                .y_desc(c.y_label)
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .draw()?;
            draw_curves(&mut chart, c, t1)
        } else {
            let mut chart = builder.build_cartesian_2d(0.0..t1, y0..y1)?;
            chart
                .configure_mesh()
                .x_desc("t")
                .y_desc(c.y_label)
                .draw()?;
            draw_curves(&mut chart, c, t1)
        }
    })
}

fn draw_curves<'a, X, Y>(
    chart: &mut ChartContext<'a, SVGBackend<'a>, Cartesian2d<X, Y>>,
    c: &LineChart,
    t1: f64,
) -> DrawResult
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
{
    let positive = |p: &&(f64, f64)| p.1.is_finite() && (!c.log_y || p.1 > 0.0);
    for k in &c.curves {
        let color = k.color;
        chart
            .draw_series(LineSeries::new(
                k.points.iter().filter(positive).copied(),
                color.stroke_width(2),
            ))?
            .label(k.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    if let Some((label, level)) = &c.level {
        chart
            .draw_series(LineSeries::new(
                [(0.0, *level), (t1, *level)],
                RED.stroke_width(2),
            ))?
            .label(label.as_str())
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    }
    if c.curves.len() + usize::from(c.level.is_some()) > 1 && c.curves.len() <= 12 {
        legend_box(chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}

/// The bounding box (x0, x1, y0, y1) of points.
pub fn bounds(points: impl Iterator<Item = (f64, f64)>) -> (f64, f64, f64, f64) {
    let empty = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    points.fold(empty, |(x0, x1, y0, y1), (x, y)| {
        (x0.min(x), x1.max(x), y0.min(y), y1.max(y))
    })
}

/// The series' labels in a framed box at `position`.
fn legend_box<'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, SVGBackend<'a>, CT>,
    position: SeriesLabelPosition,
) -> DrawResult {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Every `stride`-th of `n` row indices and the last: at most about `budget` of them.
pub fn thinned_rows(n: usize, budget: usize) -> Vec<usize> {
    let stride = n.div_ceil(budget.max(1)).max(1);
    let mut rows: Vec<usize> = (0..n).step_by(stride).collect();
    if n > 0 && rows.last() != Some(&(n - 1)) {
        rows.push(n - 1);
    }
    rows
}

/// The paths of the agents (first two coordinates; x against t in R^1): o at the start,
/// x at the end.
pub fn paths_chart(t: &Trajectory, rows: &[usize], title: &str) -> Result<String, String> {
    let point = |row: usize, i: usize| -> (f64, f64) {
        let p = t.agent(&t.positions[row], i);
        if t.dim == 1 {
            (t.times[row], p[0])
        } else {
            (p[0], p[1])
        }
    };
    let (x0, x1, y0, y1) = bounds(
        rows.iter()
            .flat_map(|&r| (0..t.n).map(move |i| point(r, i))),
    );
    let pad = 0.05 * (x1 - x0).max(y1 - y0).max(1.0);
    let (first, last) = (rows[0], rows[rows.len() - 1]);
    svg_of((900, 800), |root| {
        let mut chart = ChartBuilder::on(root)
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
        for i in 0..t.n {
            let color = agent_color(i);
            chart
                .draw_series(LineSeries::new(
                    rows.iter().map(|&r| point(r, i)),
                    color.stroke_width(2),
                ))?
                .label(format!("agent {}", i + 1))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            chart.draw_series(std::iter::once(Circle::new(
                point(first, i),
                5,
                color.filled(),
            )))?;
            chart.draw_series(std::iter::once(Cross::new(
                point(last, i),
                6,
                color.stroke_width(2),
            )))?;
        }
        if t.n <= 12 {
            legend_box(&mut chart, SeriesLabelPosition::UpperLeft)?;
        }
        Ok(())
    })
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
    let (x0, x1, y0, y1) = bounds(r.points.iter().map(|p| (p.theta[0], p.theta[1])));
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
