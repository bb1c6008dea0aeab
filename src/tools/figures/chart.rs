//! The drawing layer of the figures: panels of lines, bands and reference lines, and
//! heatmaps, each drawn once for a PNG and once for an SVG (plotters), written under
//! temporary names and renamed into place.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};

/// The font every label is drawn with (DejaVu Sans, embedded: no system fonts needed).
const FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The font is a valid TrueType file checked at build time by the tests.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One colour per robot, the same in every figure (the "tab10" qualitative palette).
pub fn robot_colour(index: usize) -> RGBColor {
    const TAB10: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    TAB10[index % TAB10.len()]
}

/// A line of a panel.
#[derive(Debug, Clone)]
pub struct Line {
    /// Points `(x, y)` in the panel's units.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub colour: RGBColor,
    /// Stroke width, px.
    pub width: u32,
    /// Dashed (references: desired path, boundary layers, targets).
    pub dashed: bool,
    /// Legend entry.
    pub label: Option<String>,
}

impl Line {
    /// A solid line.
    pub fn solid(points: Vec<(f64, f64)>, colour: RGBColor, width: u32, label: Option<String>) -> Line {
        Line { points, colour, width, dashed: false, label }
    }

    /// A dashed line.
    pub fn dashed(points: Vec<(f64, f64)>, colour: RGBColor, label: Option<String>) -> Line {
        Line { points, colour, width: 2, dashed: true, label }
    }
}

/// A shaded band between `lo` and `hi` at each `x` (mean ± std).
#[derive(Debug, Clone)]
pub struct Band {
    /// `(x, lo, hi)`.
    pub points: Vec<(f64, f64, f64)>,
    /// Colour (drawn translucent).
    pub colour: RGBColor,
    /// Legend entry.
    pub label: Option<String>,
}

/// One chart of a figure.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    /// Title above the chart.
    pub title: String,
    /// x axis label, with its unit.
    pub x_label: String,
    /// y axis label, with its unit.
    pub y_label: String,
    /// Lines, drawn in order.
    pub lines: Vec<Line>,
    /// Bands, drawn below the lines.
    pub bands: Vec<Band>,
    /// Marker points `(x, y, colour)` (starts of paths, sweep points).
    pub markers: Vec<(f64, f64, RGBColor)>,
    /// Metres per pixel equal on both axes (paths in the plane).
    pub equal_aspect: bool,
    /// Vertical marker lines `(x, label)` across the whole chart (event times).
    pub vlines: Vec<(f64, String)>,
}

impl Panel {
    fn extent(&self) -> Option<((f64, f64), (f64, f64))> {
        let mut xs = (f64::INFINITY, f64::NEG_INFINITY);
        let mut ys = (f64::INFINITY, f64::NEG_INFINITY);
        let mut add = |x: f64, y: f64| {
            if x.is_finite() && y.is_finite() {
                xs = (xs.0.min(x), xs.1.max(x));
                ys = (ys.0.min(y), ys.1.max(y));
            }
        };
        for l in &self.lines {
            l.points.iter().for_each(|&(x, y)| add(x, y));
        }
        for b in &self.bands {
            b.points.iter().for_each(|&(x, lo, hi)| {
                add(x, lo);
                add(x, hi);
            });
        }
        self.markers.iter().for_each(|&(x, y, _)| add(x, y));
        (xs.0 <= xs.1).then_some((xs, ys))
    }
}

fn padded((lo, hi): (f64, f64)) -> (f64, f64) {
    let span = hi - lo;
    let pad = if span > 0.0 { 0.05 * span } else { (lo.abs() * 0.1).max(1e-9) };
    (lo - pad, hi + pad)
}

/// Value labels readable at any scale: scientific for tiny or huge spans.
fn tick(v: f64, span: f64) -> String {
    let decimals = (1.0 - span.log10().floor()).clamp(0.0, 6.0) as usize;
    tick_with(v, span, decimals)
}

/// A label with `decimals` decimals, or scientific for spans outside `[1e-2, 1e5)`.
fn tick_with(v: f64, span: f64, decimals: usize) -> String {
    if v == 0.0 || v.abs() < 1e-9 * span {
        return "0".into();
    }
    if !(1e-2..1e5).contains(&span) {
        return format!("{v:.2e}");
    }
    format!("{v:.decimals$}")
}

/// Font size of tick labels, px.
const TICK_FONT_PX: u32 = 13;

/// Width of a y label area that holds tick labels `label_px` wide and the rotated axis name
/// beside them, px (at least the 86 px a panel's own ticks need).
fn y_label_area_px(label_px: u32) -> u32 {
    (label_px + 40).max(86)
}

/// A swept value as a label: at most 6 significant digits, no trailing zeros (`0.15`, not
/// `0.15000000000000002`).
pub fn value_label(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let scale = 10f64.powi(5 - v.abs().log10().floor() as i32);
    let rounded = (v * scale).round() / scale;
    if rounded.abs() >= 1e6 || rounded.abs() < 1e-4 { format!("{rounded:e}") } else { format!("{rounded}") }
}

/// A length axis in a unit that reads for its extent: metres, millimetres or micrometres,
/// so that the values' span is at least 0.1 of the unit. Returns the factor to multiply
/// metres by and the unit's name.
pub fn length_unit(span_m: f64) -> (f64, &'static str) {
    if span_m >= 0.1 || span_m == 0.0 || !span_m.is_finite() {
        (1.0, "m")
    } else if span_m >= 1e-4 {
        (1e3, "mm")
    } else {
        (1e6, "µm")
    }
}

/// At most `n` points of a line, evenly taken, the last one kept.
pub fn thin(points: Vec<(f64, f64)>, n: usize) -> Vec<(f64, f64)> {
    if points.len() <= n || n < 2 {
        return points;
    }
    let every = points.len().div_ceil(n);
    let last = *points.last().expect("not empty");
    let mut out: Vec<(f64, f64)> = points.into_iter().step_by(every).collect();
    if out.last() != Some(&last) {
        out.push(last);
    }
    out
}

/// Every point a panel draws, interpolated along segments so that a sparse line still
/// counts where it passes, in fractions of the axes (`(0, 0)` lower left).
fn panel_points(panel: &Panel, xs: (f64, f64), ys: (f64, f64)) -> Vec<(f64, f64)> {
    let norm = |x: f64, y: f64| ((x - xs.0) / (xs.1 - xs.0), (y - ys.0) / (ys.1 - ys.0));
    let mut out = Vec::new();
    let segment = |a: (f64, f64), b: (f64, f64), out: &mut Vec<(f64, f64)>| {
        let (a, b) = (norm(a.0, a.1), norm(b.0, b.1));
        let steps = ((b.0 - a.0).hypot(b.1 - a.1) / 0.01).ceil().clamp(1.0, 200.0) as usize;
        out.extend((0..steps).map(|k| {
            let f = k as f64 / steps as f64;
            (a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1))
        }));
    };
    for l in &panel.lines {
        for w in l.points.windows(2) {
            segment(w[0], w[1], &mut out);
        }
        out.extend(l.points.last().map(|&(x, y)| norm(x, y)));
    }
    for b in &panel.bands {
        for &(x, lo, hi) in &b.points {
            segment((x, lo), (x, hi), &mut out);
            out.push(norm(x, hi));
        }
    }
    out.extend(panel.markers.iter().map(|&(x, y, _)| norm(x, y)));
    out.retain(|p| p.0.is_finite() && p.1.is_finite());
    out
}

/// Font size of legend entries, px (drawn and measured with it).
const LEGEND_FONT_PX: u32 = 13;

/// The legend's size, as fractions `(width, height)` of a plot area `plot_px` pixels wide and
/// high (at least 1) (plotters draws it 5 px from the corner, with a 10 px margin and a 30 px sample).
fn legend_footprint<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    plot_px: (f64, f64),
) -> Option<(f64, f64)> {
    let labels: Vec<&String> = panel
        .bands
        .iter()
        .filter_map(|b| b.label.as_ref())
        .chain(panel.lines.iter().filter_map(|l| l.label.as_ref()))
        .collect();
    if labels.is_empty() {
        return None;
    }
    let font: TextStyle = ("sans-serif", LEGEND_FONT_PX).into_font().into();
    let text_w =
        labels.iter().map(|l| area.estimate_text_size(l, &font).map_or(8 * l.len() as u32, |d| d.0)).max().unwrap_or(0);
    let w = f64::from(text_w) + 30.0 + 20.0 + 10.0;
    let h = labels.len() as f64 * 17.0 + 20.0 + 10.0;
    Some((w / plot_px.0, h / plot_px.1))
}

/// Where the legend goes: the corner whose legend-sized box covers the fewest drawn points
/// (upper right first on ties). When every corner covers data and `grow` allows, the y axis
/// is extended upwards by the legend's height so that it sits above the data. Returns the
/// corner and the (possibly extended) y range.
fn place_legend(
    points: &[(f64, f64)],
    footprint: (f64, f64),
    ys: (f64, f64),
    grow: bool,
) -> (SeriesLabelPosition, (f64, f64)) {
    let (fw, fh) = footprint;
    let corners = [
        (SeriesLabelPosition::UpperRight, true, false),
        (SeriesLabelPosition::UpperLeft, true, true),
        (SeriesLabelPosition::LowerRight, false, false),
        (SeriesLabelPosition::LowerLeft, false, true),
    ];
    let covered = |upper: bool, left: bool| {
        points
            .iter()
            .filter(|&&(x, y)| {
                (if left { x <= fw } else { x >= 1.0 - fw }) && (if upper { y >= 1.0 - fh } else { y <= fh })
            })
            .count()
    };
    let counts: Vec<usize> = corners.iter().map(|&(_, upper, left)| covered(upper, left)).collect();
    let best = (0..corners.len()).min_by_key(|&k| counts[k]).unwrap_or(0);
    if counts[best] > 0 && grow && fh < 0.6 {
        let span = ys.1 - ys.0;
        return (SeriesLabelPosition::UpperRight, (ys.0, ys.1 + span * fh / (1.0 - fh)));
    }
    (corners[best].0.clone(), ys)
}

/// Decimals for an axis's tick labels: as many as plotters' tick step (1, 2 or 5 times a
/// power of ten, at most 11 labels) needs, so that `3, 4, 5` and `0.1, 0.2` read as such.
fn axis_decimals((lo, hi): (f64, f64)) -> usize {
    let ticks = plotters::coord::types::RangedCoordf64::from(lo..hi).key_points(11usize);
    match ticks.as_slice() {
        [a, b, ..] if b > a => (-(b - a).log10() - 1e-9).ceil().clamp(0.0, 9.0) as usize,
        _ => 2,
    }
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, panel: &Panel) -> DrawResult<DB> {
    let Some((xs, ys)) = panel.extent() else {
        area.titled(&format!("{}: no data", panel.title), ("sans-serif", 18))?;
        return Ok(());
    };
    let (mut xs, mut ys) = (padded(xs), padded(ys));
    let (label_x, label_y, margin, caption) = (48u32, y_label_area_px(0), 12u32, 28u32);
    // The plot area's size in pixels: the panel less its label areas, margins and caption.
    let (w, h) = area.dim_in_pixel();
    let (pw, ph) = (
        f64::from(w.saturating_sub(label_y + 2 * margin).max(1)),
        f64::from(h.saturating_sub(label_x + caption + 2 * margin).max(1)),
    );
    if panel.equal_aspect {
        let scale = ((xs.1 - xs.0) / pw).max((ys.1 - ys.0) / ph);
        let (cx, cy) = (0.5 * (xs.0 + xs.1), 0.5 * (ys.0 + ys.1));
        xs = (cx - 0.5 * scale * pw, cx + 0.5 * scale * pw);
        ys = (cy - 0.5 * scale * ph, cy + 0.5 * scale * ph);
    }
    let legend = legend_footprint(area, panel, (pw, ph)).map(|footprint| {
        let (corner, grown) = place_legend(&panel_points(panel, xs, ys), footprint, ys, !panel.equal_aspect);
        ys = grown;
        corner
    });
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 18))
        .margin(margin)
        .x_label_area_size(label_x)
        .y_label_area_size(label_y)
        .build_cartesian_2d(xs.0..xs.1, ys.0..ys.1)?;
    let (xspan, yspan) = (xs.1 - xs.0, ys.1 - ys.0);
    let (xd, yd) = (axis_decimals(xs), axis_decimals(ys));
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .x_label_formatter(&|v| tick_with(*v, xspan, xd))
        .y_label_formatter(&|v| tick_with(*v, yspan, yd))
        .label_style(("sans-serif", TICK_FONT_PX))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()?;
    for band in &panel.bands {
        let mut outline: Vec<(f64, f64)> = band.points.iter().map(|&(x, _, hi)| (x, hi)).collect();
        outline.extend(band.points.iter().rev().map(|&(x, lo, _)| (x, lo)));
        let colour = band.colour;
        let drawn = chart.draw_series(std::iter::once(Polygon::new(outline, colour.mix(0.25).filled())))?;
        if let Some(label) = &band.label {
            drawn
                .label(label)
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], colour.mix(0.25).filled()));
        }
    }
    for line in &panel.lines {
        let style = ShapeStyle::from(line.colour).stroke_width(line.width);
        let colour = line.colour;
        let drawn = if line.dashed {
            chart.draw_series(DashedLineSeries::new(line.points.iter().copied(), 8, 5, style))?
        } else {
            // Thick polylines are joined with mitres, which shoot far out of the chart where
            // the line doubles back (a step up then across): such lines are drawn in pieces
            // cut at every turn sharper than a right angle on the page.
            let pieces = split_at_sharp_turns(&line.points, (xspan / pw, yspan / ph));
            let (last, rest) = pieces.split_last().expect("at least one piece");
            for piece in rest {
                chart.draw_series(LineSeries::new(piece.iter().copied(), style))?;
            }
            chart.draw_series(LineSeries::new(last.iter().copied(), style))?
        };
        if let Some(label) = &line.label {
            drawn
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3)));
        }
    }
    chart.draw_series(panel.markers.iter().map(|&(x, y, c)| Circle::new((x, y), 4, c.filled())))?;
    // Event times: a grey dashed line across the chart, labelled at its top.
    let grey = RGBColor(110, 110, 110);
    for (x, label) in panel.vlines.iter().filter(|(x, _)| *x >= xs.0 && *x <= xs.1) {
        let style = ShapeStyle::from(grey).stroke_width(1);
        chart.draw_series(DashedLineSeries::new([(*x, ys.0), (*x, ys.1)], 4, 4, style))?;
        let top = ys.1 - 0.02 * (ys.1 - ys.0);
        chart.draw_series(std::iter::once(Text::new(
            label.clone(),
            (*x + 0.006 * (xs.1 - xs.0), top),
            ("sans-serif", 12).into_font().color(&grey).pos(Pos::new(HPos::Left, VPos::Top)),
        )))?;
    }
    if let Some(corner) = legend {
        chart
            .configure_series_labels()
            .position(corner)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", LEGEND_FONT_PX))
            .draw()?;
    }
    Ok(())
}

/// A polyline cut into pieces at the points where it turns by more than a right angle between
/// segments longer than two pixels, with `scale` the data units per pixel on each axis
/// (consecutive pieces share the point).
fn split_at_sharp_turns(points: &[(f64, f64)], scale: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let mut pieces = vec![Vec::new()];
    for (k, &p) in points.iter().enumerate() {
        let piece = pieces.last_mut().expect("one piece at least");
        piece.push(p);
        if k == 0 || k + 1 == points.len() {
            continue;
        }
        let (a, b) = (points[k - 1], points[k + 1]);
        let d1 = ((p.0 - a.0) / scale.0, (p.1 - a.1) / scale.1);
        let d2 = ((b.0 - p.0) / scale.0, (b.1 - p.1) / scale.1);
        let (l1, l2) = (d1.0.hypot(d1.1), d2.0.hypot(d2.1));
        // A jitter of a pixel or two draws no visible mitre; a long doubling back does.
        if l1.min(l2) > 2.0 && d1.0 * d2.0 + d1.1 * d2.1 < 0.0 {
            pieces.push(vec![p]);
        }
    }
    pieces
}

/// A figure: a caption over panels laid out in `rows` x `columns`.
#[derive(Debug, Clone)]
pub struct Figure {
    /// File stem (`trajectories` gives `trajectories.png` and `trajectories.svg`).
    pub name: String,
    /// Caption over the whole figure.
    pub caption: String,
    /// Size, px.
    pub size: (u32, u32),
    /// Rows and columns of panels.
    pub grid: (usize, usize),
    /// Panels, row by row.
    pub panels: Vec<Panel>,
    /// Or a heatmap instead of panels.
    pub heatmap: Option<Vec<Heatmap>>,
}

/// A heatmap of one metric over a two-parameter grid.
#[derive(Debug, Clone)]
pub struct Heatmap {
    /// Title.
    pub title: String,
    /// x parameter name and its values (columns).
    pub x: (String, Vec<f64>),
    /// y parameter name and its values (rows).
    pub y: (String, Vec<f64>),
    /// `values[row][column]`; `None` where the metric is undefined (drawn grey).
    pub values: Vec<Vec<Option<f64>>>,
}

/// A perceptual colour map (viridis, a few anchors interpolated), `t` in [0, 1].
fn viridis(t: f64) -> RGBColor {
    const ANCHORS: [(f64, f64, f64); 5] =
        [(68.0, 1.0, 84.0), (59.0, 82.0, 139.0), (33.0, 145.0, 140.0), (94.0, 201.0, 98.0), (253.0, 231.0, 37.0)];
    let t = t.clamp(0.0, 1.0) * (ANCHORS.len() - 1) as f64;
    let i = (t.floor() as usize).min(ANCHORS.len() - 2);
    let f = t - i as f64;
    let (a, b) = (ANCHORS[i], ANCHORS[i + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn draw_heatmap<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, map: &Heatmap) -> DrawResult<DB> {
    let (nx, ny) = (map.x.1.len(), map.y.1.len());
    let finite: Vec<f64> = map.values.iter().flatten().flatten().copied().filter(|v| v.is_finite()).collect();
    let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let xs: Vec<String> = map.x.1.iter().map(|&v| value_label(v)).collect();
    let ys: Vec<String> = map.y.1.iter().map(|&v| value_label(v)).collect();
    let font: TextStyle = ("sans-serif", TICK_FONT_PX).into_font().into();
    let width = |t: &String| area.estimate_text_size(t, &font).map_or(8 * t.len() as u32, |d| d.0);
    // The y label area holds the widest value label and the axis name: no label runs off
    // the figure. Along x, labels that would overlap are thinned to every k-th column.
    let y_area = y_label_area_px(ys.iter().map(width).max().unwrap_or(0));
    let plot_w = f64::from(area.dim_in_pixel().0.saturating_sub(y_area + 24).max(1));
    let widest_x = f64::from(xs.iter().map(width).max().unwrap_or(0) + 8);
    let every = ((widest_x * nx as f64 / plot_w).ceil() as usize).max(1);
    let mut chart = ChartBuilder::on(area)
        .caption(format!("{} (colour: {} to {})", map.title, tick(lo, hi - lo), tick(hi, hi - lo)), ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(y_area)
        .build_cartesian_2d((0..nx as i32 - 1).into_segmented(), (0..ny as i32 - 1).into_segmented())?;
    let label = |values: &[String], v: &SegmentValue<i32>, every: usize| match v {
        SegmentValue::CenterOf(i) if (*i as usize).is_multiple_of(every) => {
            values.get(*i as usize).cloned().unwrap_or_default()
        }
        _ => String::new(),
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(nx + 1)
        .y_labels(ny + 1)
        .x_desc(map.x.0.as_str())
        .y_desc(map.y.0.as_str())
        .x_label_formatter(&|v| label(&xs, v, every))
        .y_label_formatter(&|v| label(&ys, v, 1))
        .label_style(("sans-serif", TICK_FONT_PX))
        .axis_desc_style(("sans-serif", 15))
        .draw()?;
    let cells: Vec<(i32, i32)> = (0..ny as i32).flat_map(|r| (0..nx as i32).map(move |c| (r, c))).collect();
    let value = |r: i32, c: i32| map.values[r as usize][c as usize].filter(|v| v.is_finite());
    chart.draw_series(cells.iter().map(|&(r, c)| {
        let colour = match value(r, c) {
            Some(v) => viridis(if hi > lo { (v - lo) / (hi - lo) } else { 0.5 }),
            None => RGBColor(200, 200, 200),
        };
        Rectangle::new(
            [
                (SegmentValue::Exact(c), SegmentValue::Exact(r)),
                (SegmentValue::Exact(c + 1), SegmentValue::Exact(r + 1)),
            ],
            colour.filled(),
        )
    }))?;
    // The value in each cell, when there is room.
    if nx * ny <= 144 {
        chart.draw_series(cells.iter().map(|&(r, c)| {
            let text = value(r, c).map(|v| tick(v, hi - lo)).unwrap_or_else(|| "none".into());
            let t = value(r, c).map(|v| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 }).unwrap_or(1.0);
            let ink = if t > 0.6 { BLACK } else { WHITE };
            Text::new(
                text,
                (SegmentValue::CenterOf(c), SegmentValue::CenterOf(r)),
                ("sans-serif", 14).into_font().color(&ink).pos(Pos::new(HPos::Center, VPos::Center)),
            )
        }))?;
    }
    Ok(())
}

fn draw_figure<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, fig: &Figure) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let body = root.titled(&fig.caption, ("sans-serif", 20))?;
    let areas = body.split_evenly(fig.grid);
    match &fig.heatmap {
        Some(maps) => {
            for (area, map) in areas.iter().zip(maps) {
                draw_heatmap(area, map)?;
            }
        }
        None => {
            for (area, panel) in areas.iter().zip(&fig.panels) {
                draw_panel(area, panel)?;
            }
        }
    }
    root.present()?;
    Ok(())
}

/// Which files a figure is written as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Formats {
    /// PNG (raster).
    pub png: bool,
    /// SVG (vector).
    pub svg: bool,
}

impl Default for Formats {
    fn default() -> Self {
        Formats { png: true, svg: true }
    }
}

/// Writes `fig` under `dir` in the asked formats; returns the files written.
pub fn save(fig: &Figure, dir: &Path, formats: Formats) -> Result<Vec<PathBuf>, String> {
    register_font();
    let mut written = Vec::new();
    let fail = |path: &Path, e: &dyn std::fmt::Display| format!("{}: cannot draw figure: {e}", path.display());
    if formats.png {
        let path = dir.join(format!("{}.png", fig.name));
        let temp = dir.join(format!(".{}.png.partial.png", fig.name));
        crate::lifecycle::write_through(&temp, &path, |t| {
            draw_figure(BitMapBackend::new(t, fig.size).into_drawing_area(), fig).map_err(std::io::Error::other)
        })
        .map_err(|(_, _, e)| fail(&path, &e))?;
        written.push(path);
    }
    if formats.svg {
        let path = dir.join(format!("{}.svg", fig.name));
        let temp = dir.join(format!(".{}.svg.partial", fig.name));
        crate::lifecycle::write_through(&temp, &path, |t| {
            draw_figure(SVGBackend::new(t, fig.size).into_drawing_area(), fig).map_err(std::io::Error::other)
        })
        .map_err(|(_, _, e)| fail(&path, &e))?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_that_doubles_back_is_drawn_in_pieces() {
        // Up to a spike and back down (a turn of more than a right angle on the page): cut
        // there; a step (a right angle) and a straight run are not.
        let spike = [(0.0, 0.0), (10.0, 100.0), (20.0, 0.0)];
        assert_eq!(split_at_sharp_turns(&spike, (1.0, 1.0)), vec![vec![spike[0], spike[1]], vec![spike[1], spike[2]]]);
        let step = [(0.0, 0.0), (0.0, 10.0), (10.0, 10.0)];
        assert_eq!(split_at_sharp_turns(&step, (1.0, 1.0)).len(), 1);
        // The page's scale decides: with y squeezed a thousandfold the same spike is flat, and
        // at a tenth of a pixel a step it is jitter.
        assert_eq!(split_at_sharp_turns(&spike, (1.0, 1000.0)).len(), 1);
        assert_eq!(split_at_sharp_turns(&spike, (100.0, 100.0)).len(), 1);
    }

    #[test]
    fn value_labels_and_length_units_read() {
        assert_eq!(value_label(0.15000000000000002), "0.15");
        assert_eq!(value_label(12.0), "12");
        assert_eq!(value_label(1e-7), "1e-7");
        assert_eq!(value_label(0.1234567), "0.123457");
        assert_eq!(length_unit(0.012), (1e3, "mm"));
        assert_eq!(length_unit(3.0), (1.0, "m"));
        assert_eq!(length_unit(2e-6), (1e6, "µm"));
    }

    #[test]
    fn tick_decimals_follow_the_tick_step() {
        assert_eq!(axis_decimals((2.5, 12.5)), 0, "robot counts 3, 4, ..., 12");
        assert_eq!(axis_decimals((0.05, 0.82)), 1, "0.1, 0.2, ...");
        assert_eq!(axis_decimals((-0.0105, 0.0105)), 3, "0.002 steps");
        assert_eq!(tick_with(3.0, 10.0, axis_decimals((2.5, 12.5))), "3");
    }

    #[test]
    fn the_legend_avoids_data_or_makes_room_above_it() {
        let footprint = (0.2, 0.3);
        // Data only in the upper half: the lower right corner is free, nothing grows.
        let upper: Vec<(f64, f64)> = (0..=100).map(|k| (k as f64 / 100.0, 0.8)).collect();
        let (corner, ys) = place_legend(&upper, footprint, (-1.0, 1.0), true);
        assert!(matches!(corner, SeriesLabelPosition::LowerRight));
        assert_eq!(ys, (-1.0, 1.0));
        // Lines along both edges (boundary layers): every corner is covered, the axis grows
        // so that the legend's 30 % of the height lies above the old top.
        let both: Vec<(f64, f64)> = upper.iter().flat_map(|&(x, _)| [(x, 0.05), (x, 0.95)]).collect();
        let (corner, ys) = place_legend(&both, footprint, (-1.0, 1.0), true);
        assert!(matches!(corner, SeriesLabelPosition::UpperRight));
        assert!((ys.1 - (1.0 + 2.0 * 0.3 / 0.7)).abs() < 1e-12, "{ys:?}");
        assert!(((ys.1 - 1.0) / (ys.1 - ys.0) - 0.3).abs() < 1e-12);
        // Equal-aspect panels (paths) cannot grow one axis: the least covered corner is used.
        let (_, ys) = place_legend(&both, footprint, (-1.0, 1.0), false);
        assert_eq!(ys, (-1.0, 1.0));
    }
}
