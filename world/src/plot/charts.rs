//! The line charts of a run (SVG text, drawn by plotters): the paths of the agents (the
//! paper's Figs. 4 and 7), and curves over time (minimum distance against d_s as Figs. 5
//! and 8, velocity disagreement, lambda_2, |u_i|, W of (17)); and the sweep's scatter.

use std::path::Path;

use plotters::prelude::*;

use super::data::Trajectory;
use crate::report::significant;
use crate::sweep::SweepReport;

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

/// One curve of a chart: its whole series (each panel thins what it shows, [`envelope`]).
pub struct Curve {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub color: RGBAColor,
}

/// A chart of curves over time.
pub struct LineChart {
    pub title: String,
    /// The quantity and its unit, e.g. `min |x_i - x_j| (m)`.
    pub y_label: String,
    pub curves: Vec<Curve>,
    /// A horizontal reference line (label, level), e.g. d_s.
    pub level: Option<(String, f64)>,
    pub log_y: bool,
    /// The first seconds of the run, drawn again in a panel of their own ([`action_horizon`]);
    /// `None`: the whole run alone.
    pub zoom: Option<f64>,
}

/// The colour of agent i of n ([`super::palette`]): the same in every figure.
pub fn agent_color(i: usize, n: usize) -> RGBAColor {
    super::palette::agent_rgb(i, n).to_rgba()
}

/// Width of the column right of the plots that holds the legend: never over a curve.
pub const LEGEND_WIDTH: u32 = 210;
/// Points per curve and panel at most ([`envelope`]).
pub const PANEL_POINTS: usize = 4000;
const AXIS_FONT: u32 = 15;
const TITLE_FONT: u32 = 22;
const PANEL_FONT: u32 = 17;
const LEGEND_FONT: u32 = 15;

/// The y range of the points and the level line, padded; on a log scale only positive values.
fn y_range(points: &[Vec<(f64, f64)>], level: Option<f64>, log_y: bool) -> (f64, f64) {
    let values = points
        .iter()
        .flat_map(|k| k.iter().map(|p| p.1))
        .chain(level)
        .filter(|v| v.is_finite() && (!log_y || *v > 0.0));
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !lo.is_finite() {
        return if log_y { (1e-16, 1.0) } else { (0.0, 1.0) };
    }
    if log_y {
        (lo * 0.5, hi * 2.0)
    } else {
        let spread = |a: f64, b: f64| 0.08 * (b - a).max(b.abs() * 1e-3).max(1e-12);
        let y0 = if lo >= 0.0 { 0.0 } else { lo - spread(lo, hi) };
        // 8% of the axis above the top: a constant curve is not drawn on the frame.
        (y0, hi + spread(y0, hi))
    }
}

/// At most about `budget` of `points`: each window of consecutive points keeps its lowest and
/// its highest, in time order, so neither a dip (a distance) nor a peak (an input) is thinned
/// away.
pub fn envelope(points: &[(f64, f64)], budget: usize) -> Vec<(f64, f64)> {
    let window = points.len().div_ceil((budget / 2).max(1)).max(1);
    if window == 1 {
        return points.to_vec();
    }
    let mut out = Vec::with_capacity(2 * points.len().div_ceil(window));
    for w in points.chunks(window) {
        let by_value = |a: &&(f64, f64), b: &&(f64, f64)| a.1.total_cmp(&b.1);
        let (Some(&lo), Some(&hi)) = (w.iter().min_by(by_value), w.iter().max_by(by_value)) else {
            continue;
        };
        let (first, second) = if lo.0 <= hi.0 { (lo, hi) } else { (hi, lo) };
        out.push(first);
        if second != first {
            out.push(second);
        }
    }
    out
}

/// Time steps of the zoomed panel's end: 1, 1.5, 2, 3, 4, 5, 6, 8 times a power of ten.
const NICE_STEPS: [f64; 9] = [1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0];

/// The smallest "nice" number (1, 1.5, 2, 3, 4, 5, 6, 8 times a power of ten) >= x > 0.
pub fn nice_ceil(x: f64) -> f64 {
    let decade = 10f64.powf(x.log10().floor());
    NICE_STEPS
        .iter()
        .map(|s| s * decade)
        .find(|v| *v >= x * (1.0 - 1e-12))
        .unwrap_or(10.0 * decade)
}

/// Where the run acts: 1.5 times the time from which the largest |u_i| stays below 1% of its
/// peak, rounded up ([`nice_ceil`]): Example 2's 3 s of 60, Example 3's 8 s of 800. `None`
/// when no input was non-zero, or when that is more than a quarter of the run (the whole run
/// shows it then).
pub fn action_horizon(times: &[f64], u_max: &[f64], t_end: f64) -> Option<f64> {
    let peak = u_max
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    if peak <= 0.0 {
        return None;
    }
    // A NaN counts as action: it is no sign of calm.
    let last_above = u_max.iter().rposition(|&u| u > 0.01 * peak || u.is_nan())?;
    let calm = times.get(last_above + 1).copied().unwrap_or(t_end);
    let horizon = nice_ceil(1.5 * calm.max(times[0]).max(1e-9));
    (horizon < 0.25 * t_end).then_some(horizon)
}

/// The SVG of a chart over t in [0, t_end]: with a zoom, the first seconds on the left and
/// the whole run on the right (the zoomed span shaded); the legend in a column of its own.
pub fn line_chart(c: &LineChart, t_end: f64) -> Result<String, String> {
    let t1 = t_end.max(1e-9);
    let panels = if c.zoom.is_some() { 2 } else { 1 };
    let width = 640 * panels + LEGEND_WIDTH;
    svg_of((width, 520), |root| {
        let body = root.titled(&c.title, ("sans-serif", TITLE_FONT))?;
        let (plots, legend_area) = body.split_horizontally(width - LEGEND_WIDTH);
        match c.zoom {
            Some(z) => {
                let halves = plots.split_evenly((1, 2));
                time_panel(&halves[0], c, (0.0, z), &format!("first {z} s"), None)?;
                let whole = format!("whole run, {} s", significant(t1, 4));
                time_panel(&halves[1], c, (0.0, t1), &whole, Some(z))?;
            }
            None => time_panel(&plots, c, (0.0, t1), "", None)?,
        }
        let mut entries: Vec<(String, RGBAColor)> = c
            .curves
            .iter()
            .map(|k| (k.label.clone(), k.color))
            .collect();
        if let Some((label, _)) = &c.level {
            entries.push((label.clone(), RED.to_rgba()));
        }
        line_legend(&legend_area, &entries)
    })
}

/// One panel of a time chart over [t0, t1]; `shade` marks the zoomed span [0, shade].
fn time_panel(
    area: &DrawingArea<SVGBackend, plotters::coord::Shift>,
    c: &LineChart,
    (t0, t1): (f64, f64),
    caption: &str,
    shade: Option<f64>,
) -> DrawResult {
    let usable =
        |p: &&(f64, f64)| p.0 >= t0 && p.0 <= t1 && p.1.is_finite() && (!c.log_y || p.1 > 0.0);
    let shown: Vec<Vec<(f64, f64)>> = c
        .curves
        .iter()
        .map(|k| {
            let inside: Vec<(f64, f64)> = k.points.iter().filter(usable).copied().collect();
            envelope(&inside, PANEL_POINTS)
        })
        .collect();
    let (y0, y1) = y_range(&shown, c.level.as_ref().map(|l| l.1), c.log_y);
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(12)
        .margin_right(24)
        .x_label_area_size(50)
        .y_label_area_size(85);
    if !caption.is_empty() {
        builder.caption(caption, ("sans-serif", PANEL_FONT));
    }
    let ink = PanelInk {
        c,
        shown: &shown,
        t: (t0, t1),
        y: (y0, y1),
        shade,
    };
    if c.log_y {
        let mut chart = builder.build_cartesian_2d(t0..t1, (y0..y1).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(c.y_label.as_str())
            .label_style(("sans-serif", AXIS_FONT))
            .light_line_style(TRANSPARENT)
            .y_label_formatter(&log_label)
            .draw()?;
        ink.draw(&mut chart)
    } else {
        let mut chart = builder.build_cartesian_2d(t0..t1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(c.y_label.as_str())
            .label_style(("sans-serif", AXIS_FONT))
            .draw()?;
        ink.draw(&mut chart)
    }
}

/// A log axis' label: 1, 2 and 5 times a power of ten (`2e-3`), the other ticks unlabelled.
fn log_label(v: &f64) -> String {
    let text = format!("{v:.0e}");
    if text.starts_with(['1', '2', '5']) {
        text
    } else {
        String::new()
    }
}

/// What a time panel draws inside its axes.
struct PanelInk<'c> {
    c: &'c LineChart,
    shown: &'c [Vec<(f64, f64)>],
    t: (f64, f64),
    y: (f64, f64),
    shade: Option<f64>,
}

impl PanelInk<'_> {
    fn draw<'a, X, Y>(
        &self,
        chart: &mut ChartContext<'a, SVGBackend<'a>, Cartesian2d<X, Y>>,
    ) -> DrawResult
    where
        X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
        Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    {
        if let Some(z) = self.shade {
            let band = Rectangle::new(
                [(self.t.0, self.y.0), (z, self.y.1)],
                BLACK.mix(0.07).filled(),
            );
            chart.draw_series(std::iter::once(band))?;
        }
        for (k, points) in self.c.curves.iter().zip(self.shown) {
            let series = LineSeries::new(points.iter().copied(), k.color.stroke_width(2));
            chart.draw_series(series)?;
        }
        if let Some((_, level)) = &self.c.level {
            let line = [(self.t.0, *level), (self.t.1, *level)];
            chart.draw_series(LineSeries::new(line, RED.stroke_width(2)))?;
        }
        Ok(())
    }
}

/// The legend column: a line of each colour and its label, from the top.
fn line_legend(
    area: &DrawingArea<SVGBackend, plotters::coord::Shift>,
    entries: &[(String, RGBAColor)],
) -> DrawResult {
    let font = ("sans-serif", LEGEND_FONT).into_font();
    for (k, (label, color)) in entries.iter().enumerate() {
        let y = 60 + 24 * k as i32;
        area.draw(&PathElement::new(
            vec![(8, y), (38, y)],
            color.stroke_width(3),
        ))?;
        area.draw(&Text::new(label.clone(), (46, y - 8), font.clone()))?;
    }
    Ok(())
}

/// The colour key of a large team: one swatch per agent id, top to bottom, every few ids
/// numbered.
fn id_colorbar(area: &DrawingArea<SVGBackend, plotters::coord::Shift>, n: usize) -> DrawResult {
    let font = ("sans-serif", LEGEND_FONT).into_font();
    area.draw(&Text::new("agent id", (8, 30), font.clone()))?;
    let height = (520 / n.max(1)).clamp(2, 14) as i32;
    let step = nice_ceil(n as f64 / 6.0) as usize;
    for i in 0..n {
        let y = 56 + height * i as i32;
        let swatch = Rectangle::new([(8, y), (36, y + height)], agent_color(i, n).filled());
        area.draw(&swatch)?;
        let id = i + 1;
        if id == 1 || id == n || id % step.max(1) == 0 {
            area.draw(&Text::new(
                id.to_string(),
                (44, y + height / 2 - 8),
                font.clone(),
            ))?;
        }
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

/// The data length of one pixel that shows `points` with `pad` around them in `pixels`
/// (width, height), one scale on both axes.
pub fn equal_scale(points: &[(f64, f64)], pad: f64, pixels: (f64, f64)) -> f64 {
    let (x0, x1, y0, y1) = bounds(points.iter().copied());
    ((x1 - x0 + 2.0 * pad) / pixels.0)
        .max((y1 - y0 + 2.0 * pad) / pixels.1)
        .max(1e-9)
}

/// The x and y ranges of `pixels` at `scale` (data per pixel), centred on `points`' box.
pub fn centred_ranges(
    points: &[(f64, f64)],
    scale: f64,
    pixels: (f64, f64),
) -> ((f64, f64), (f64, f64)) {
    let (x0, x1, y0, y1) = bounds(points.iter().copied());
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (hx, hy) = (scale * pixels.0 / 2.0, scale * pixels.1 / 2.0);
    ((cx - hx, cx + hx), (cy - hy, cy + hy))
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

/// Pixel size of the paths' plotting area (inside the axes' labels).
const PATHS_SIZE: Size = (900, 800);
const PATHS_LABELS: (u32, u32) = (50, 70);

/// The paths of the agents (first two coordinates, one scale on both axes; x against t in
/// R^1): o at the start, x at the end; coloured by id, the key in a column of its own.
pub fn paths_chart(t: &Trajectory, rows: &[usize], title: &str) -> Result<String, String> {
    let point = |row: usize, i: usize| -> (f64, f64) {
        let p = t.agent(&t.positions[row], i);
        if t.dim == 1 {
            (t.times[row], p[0])
        } else {
            (p[0], p[1])
        }
    };
    let all: Vec<(f64, f64)> = rows
        .iter()
        .flat_map(|&r| (0..t.n).map(move |i| point(r, i)))
        .collect();
    let (first, last) = (rows[0], rows[rows.len() - 1]);
    let (w, h) = PATHS_SIZE;
    svg_of((w + LEGEND_WIDTH, h), |root| {
        let body = root.titled(
            &format!("{title}: agent paths (o start, x end)"),
            ("sans-serif", TITLE_FONT),
        )?;
        let (plot, key) = body.split_horizontally(w);
        let ((x0, x1), (y0, y1)) = paths_ranges(t, &all, plot.dim_in_pixel());
        let mut chart = ChartBuilder::on(&plot)
            .margin(15)
            .x_label_area_size(PATHS_LABELS.0)
            .y_label_area_size(PATHS_LABELS.1)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        let (x_desc, y_desc) = if t.dim == 1 {
            ("t (s)", "x (m)")
        } else {
            ("x (m)", "y (m)")
        };
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .label_style(("sans-serif", AXIS_FONT))
            .draw()?;
        for i in 0..t.n {
            let color = agent_color(i, t.n);
            chart.draw_series(LineSeries::new(
                rows.iter().map(|&r| point(r, i)),
                color.stroke_width(2),
            ))?;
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
            let entries: Vec<(String, RGBAColor)> = (0..t.n)
                .map(|i| (format!("agent {}", i + 1), agent_color(i, t.n)))
                .collect();
            line_legend(&key, &entries)
        } else {
            id_colorbar(&key, t.n)
        }
    })
}

/// The paths' axes: in R^1 (t, x) padded; else one scale on both axes (distances true).
fn paths_ranges(t: &Trajectory, all: &[(f64, f64)], area: (u32, u32)) -> ((f64, f64), (f64, f64)) {
    let (x0, x1, y0, y1) = bounds(all.iter().copied());
    if t.dim == 1 {
        let pad = 0.05 * (y1 - y0).max(1.0);
        return ((x0, x1.max(x0 + 1e-9)), (y0 - pad, y1 + pad));
    }
    let pixels = (
        f64::from(area.0.saturating_sub(PATHS_LABELS.1 + 30).max(10)),
        f64::from(area.1.saturating_sub(PATHS_LABELS.0 + 30).max(10)),
    );
    let pad = 0.04 * (x1 - x0).max(y1 - y0).max(1.0);
    let scale = equal_scale(all, pad, pixels);
    centred_ranges(all, scale, pixels)
}

/// The sweep's points over Omega (2 parameters): green where every objective of Problem 1
/// was met, red where one was not; a filled disc where G(t0, theta) is connected, a ring
/// where it is not (the certificate's concern); a cross at each objective's worst case.
pub fn sweep_scatter(path: &Path, r: &SweepReport) -> Result<(), Box<dyn std::error::Error>> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_envelope_keeps_every_dip_and_peak_in_time_order() {
        let points: Vec<(f64, f64)> = (0..10_000)
            .map(|k| (k as f64, if k == 4321 { -5.0 } else { (k % 7) as f64 }))
            .collect();
        let e = envelope(&points, 400);
        assert!(e.len() <= 400, "{}", e.len());
        assert!(e.contains(&(4321.0, -5.0)), "the dip");
        assert!(e.iter().any(|p| p.1 == 6.0), "the peak");
        assert!(e.windows(2).all(|w| w[0].0 < w[1].0), "in time order");
        assert_eq!(envelope(&points[..100], 400), points[..100].to_vec());
    }

    #[test]
    fn nice_numbers_round_up() {
        assert_eq!(nice_ceil(2.745), 3.0);
        assert_eq!(nice_ceil(7.5), 8.0);
        assert_eq!(nice_ceil(3.0), 3.0);
        assert_eq!(nice_ceil(0.011), 0.015);
        assert_eq!(nice_ceil(81.0), 100.0);
    }

    /// The zoom ends at 1.5 times the first row from which |u| stays under 1% of its peak.
    #[test]
    fn the_action_horizon_follows_the_inputs() {
        let times: Vec<f64> = (0..=6000).map(|k| k as f64 * 0.01).collect();
        let decaying: Vec<f64> = times.iter().map(|t| 100.0 * (-2.5 * t).exp()).collect();
        // 100 e^(-2.5 t) < 1 from t = 1.85: 1.5 * 1.85 = 2.76, rounded up to 3.
        assert_eq!(action_horizon(&times, &decaying, 60.0), Some(3.0));
        let slow: Vec<f64> = times.iter().map(|t| 100.0 * (-0.1 * t).exp()).collect();
        assert_eq!(
            action_horizon(&times, &slow, 60.0),
            None,
            "acts all run long"
        );
        assert_eq!(action_horizon(&times, &vec![0.0; times.len()], 60.0), None);
        let mut nan = decaying.clone();
        nan[5000] = f64::NAN;
        assert_eq!(
            action_horizon(&times, &nan, 60.0),
            None,
            "a NaN late is action"
        );
    }

    /// Every x of a `points="x,y ..."` list of the SVG elements that `select` picks.
    fn xs(svg: &str, select: impl Fn(&str) -> bool) -> Vec<f64> {
        svg.split('<')
            .filter(|e| e.starts_with("polyline") && select(e))
            .flat_map(|e| {
                let list = e.split("points=\"").nth(1).unwrap_or("").split('"').next();
                let pairs = list.unwrap_or("").split_whitespace().map(str::to_string);
                pairs
                    .map(|p| p.split(',').next().unwrap().parse::<f64>().unwrap())
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    /// The legend is in its own column: right of every curve, with or without the zoom.
    #[test]
    fn the_legend_is_never_over_a_curve() {
        let curve = |label: &str, color: RGBColor, f: fn(f64) -> f64| Curve {
            label: label.into(),
            points: (0..=600)
                .map(|k| (k as f64 * 0.1, f(k as f64 * 0.1)))
                .collect(),
            color: color.to_rgba(),
        };
        for zoom in [None, Some(5.0)] {
            let c = LineChart {
                title: "t".into(),
                y_label: "y (m)".into(),
                curves: vec![
                    curve("high", RGBColor(10, 20, 200), |t| 10.0 - t / 10.0),
                    curve("low", RGBColor(200, 20, 10), |t| t / 10.0),
                ],
                level: Some(("level".into(), 5.0)),
                log_y: false,
                zoom,
            };
            let svg = line_chart(&c, 60.0).unwrap();
            let width = 640.0 * if zoom.is_some() { 2.0 } else { 1.0 } + f64::from(LEGEND_WIDTH);
            let legend_x = width - f64::from(LEGEND_WIDTH);
            let curves = xs(&svg, |e| e.contains("stroke-width=\"2\""));
            assert!(curves.len() > 100, "{} curve points", curves.len());
            assert!(
                curves.iter().all(|&x| x < legend_x),
                "a curve in the legend column"
            );
            let keys = xs(&svg, |e| e.contains("stroke-width=\"3\""));
            assert_eq!(keys.len(), 2 * 3, "three legend lines");
            assert!(keys.iter().all(|&x| x >= legend_x), "{keys:?}");
            for label in ["high", "low", "level"] {
                let at = svg.find(&format!("\n{label}\n")).expect(label);
                let tag = &svg[svg[..at].rfind("<text").unwrap()..at];
                let x: f64 = tag
                    .split("x=\"")
                    .nth(1)
                    .unwrap()
                    .split('"')
                    .next()
                    .unwrap()
                    .parse()
                    .unwrap();
                assert!(x >= legend_x, "{label} at x = {x}");
            }
        }
    }
}
