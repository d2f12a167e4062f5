//! The report's SVG figures, drawn with plotters' SVG backend (text is left to the browser):
//! panels of line plots (points, lines, dashed lines) under a shared legend, and panels of
//! colour rasters with a colour bar each. A raster is a palette PNG embedded in the SVG
//! (`png.rs`): tens of thousands of SVG rectangles or circles would make a figure of many
//! megabytes that a browser draws slowly.

use plotters::prelude::*;

use super::png;

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// Small filled circles (SPH particles).
    Points,
    /// A solid line (the exact solution, or the reference in 2D).
    Line,
    /// A dashed line (the grid reference in 1D).
    Dashed,
}

/// One labelled series of a panel.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub mark: Mark,
    pub colour: RGBColor,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

impl Series {
    pub fn new(label: &str, mark: Mark, colour: RGBColor, x: Vec<f64>, y: Vec<f64>) -> Series {
        Series {
            label: label.to_string(),
            mark,
            colour,
            x,
            y,
        }
    }
}

/// One panel of a line figure.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    /// Shown range of x (default: the data's); the y range fits the data inside it.
    pub x_range: Option<(f64, f64)>,
    pub series: Vec<Series>,
}

/// SPH blue, the study's colour for its dots.
pub const BLUE: RGBColor = RGBColor(0x1F, 0x77, 0xB4);
pub const ORANGE: RGBColor = RGBColor(0xFF, 0x7F, 0x0E);
pub const GREEN: RGBColor = RGBColor(0x2C, 0xA0, 0x2C);
pub const PURPLE: RGBColor = RGBColor(0x94, 0x67, 0xBD);
/// The study's colour for the ALE reference.
pub const RED: RGBColor = RGBColor(0xD6, 0x27, 0x28);
pub const INK: RGBColor = RGBColor(0x11, 0x11, 0x11);
/// Colours of several SPH series, in order.
pub const SPH_COLOURS: [RGBColor; 4] = [BLUE, ORANGE, GREEN, PURPLE];

const PANEL_W: u32 = 400;
const PANEL_H: u32 = 310;
const TITLE_H: u32 = 34;
const LEGEND_ROW_H: u32 = 24;
const FONT: &str = "sans-serif";

fn fail(what: &str) -> impl Fn(&dyn std::fmt::Display) -> anyhow::Error + '_ {
    move |e| anyhow::anyhow!("drawing {what}: {e}")
}

/// A tick label: four decimals at most, trailing zeros dropped; exponent form for very small
/// or large values.
pub fn tick(v: &f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e4).contains(&a) {
        return format!("{v:.1e}");
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

/// `(lo, hi)` of the finite values, widened by `pad` of the span (or around a single value).
fn fit(values: impl Iterator<Item = f64>, pad: f64) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        return None;
    }
    let span = hi - lo;
    if span > 1e-12 * lo.abs().max(hi.abs()) {
        Some((lo - pad * span, hi + pad * span))
    } else {
        let d = (0.05 * lo.abs()).max(1e-9);
        Some((lo - d, hi + d))
    }
}

/// Legend entries, one per distinct label in order of first appearance.
fn legend_entries(panels: &[Panel]) -> Vec<(String, Mark, RGBColor)> {
    let mut out: Vec<(String, Mark, RGBColor)> = Vec::new();
    for s in panels.iter().flat_map(|p| &p.series) {
        if !out.iter().any(|(l, _, _)| *l == s.label) {
            out.push((s.label.clone(), s.mark, s.colour));
        }
    }
    out
}

/// Estimated width of a legend entry: a marker, a gap and the label at about 7.5 px a letter.
fn entry_width(label: &str) -> i32 {
    40 + (label.chars().count() as f64 * 7.5) as i32 + 24
}

/// Rows of legend entries that fit in `width`.
fn legend_rows(entries: &[(String, Mark, RGBColor)], width: i32) -> Vec<Vec<usize>> {
    let mut rows: Vec<Vec<usize>> = vec![Vec::new()];
    let mut used = 16;
    for (k, (label, _, _)) in entries.iter().enumerate() {
        let w = entry_width(label);
        if used + w > width && !rows.last().is_some_and(Vec::is_empty) {
            rows.push(Vec::new());
            used = 16;
        }
        used += w;
        if let Some(r) = rows.last_mut() {
            r.push(k);
        }
    }
    rows
}

fn draw_marker<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    mark: Mark,
    colour: RGBColor,
    (x, y): (i32, i32),
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let style = ShapeStyle::from(&colour).stroke_width(2);
    match mark {
        Mark::Points => {
            for dx in [6, 16, 26] {
                area.draw(&Circle::new((x + dx, y), 3, colour.filled()))?;
            }
        }
        Mark::Line => area.draw(&PathElement::new(vec![(x, y), (x + 32, y)], style))?,
        Mark::Dashed => {
            for k in 0..3 {
                let a = x + 12 * k;
                area.draw(&PathElement::new(vec![(a, y), (a + 7, y)], style))?;
            }
        }
    }
    Ok(())
}

/// Points of a series inside `[x0, x1]`, finite ones only.
fn inside(s: &Series, x0: f64, x1: f64) -> Vec<(f64, f64)> {
    s.x.iter()
        .zip(&s.y)
        .filter(|(x, y)| x.is_finite() && y.is_finite() && **x >= x0 && **x <= x1)
        .map(|(x, y)| (*x, *y))
        .collect()
}

/// An SVG document: `panels` in a grid of `cols` columns under a title and a legend of every
/// series label.
pub fn line_figure(title: &str, panels: &[Panel], cols: usize) -> anyhow::Result<String> {
    let cols = cols.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(cols).max(1);
    let width = cols as u32 * PANEL_W;
    let entries = legend_entries(panels);
    let lrows = legend_rows(&entries, width as i32);
    let header = TITLE_H + LEGEND_ROW_H * lrows.len() as u32 + 6;
    let height = header + rows as u32 * PANEL_H;
    let fail = fail(title);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(&e))?;
        let (top, body) = root.split_vertically(header);
        top.draw(&Text::new(
            title.to_string(),
            (14, 8),
            (FONT, 20).into_font().color(&INK),
        ))
        .map_err(|e| fail(&e))?;
        for (r, row) in lrows.iter().enumerate() {
            let y = (TITLE_H + LEGEND_ROW_H * r as u32) as i32 + 10;
            let mut x = 16;
            for &k in row {
                let (label, mark, colour) = &entries[k];
                draw_marker(&top, *mark, *colour, (x, y)).map_err(|e| fail(&e))?;
                top.draw(&Text::new(
                    label.clone(),
                    (x + 40, y - 8),
                    (FONT, 14).into_font().color(&INK),
                ))
                .map_err(|e| fail(&e))?;
                x += entry_width(label);
            }
        }
        let areas = body.split_evenly((rows, cols));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            draw_panel(panel, area).map_err(|e| fail(&e))?;
        }
        root.present().map_err(|e| fail(&e))?;
    }
    Ok(svg)
}

fn draw_panel<DB: DrawingBackend>(
    panel: &Panel,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (x0, x1) = panel
        .x_range
        .or_else(|| fit(panel.series.iter().flat_map(|s| s.x.iter().copied()), 0.0))
        .unwrap_or((0.0, 1.0));
    let pts: Vec<Vec<(f64, f64)>> = panel.series.iter().map(|s| inside(s, x0, x1)).collect();
    let (y0, y1) = fit(pts.iter().flatten().map(|p| p.1), 0.06).unwrap_or((0.0, 1.0));
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FONT, 16).into_font().color(&INK))
        .margin(10)
        .x_label_area_size(42)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(panel.x_desc.as_str())
        .y_desc(panel.y_desc.as_str())
        .x_labels(6)
        .y_labels(6)
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style((FONT, 12))
        .axis_desc_style((FONT, 13))
        .bold_line_style(RGBColor(228, 228, 228))
        .light_line_style(RGBColor(246, 246, 246))
        .draw()?;
    // Lines under points, each group in the given order.
    for pass in [false, true] {
        for (s, p) in panel.series.iter().zip(&pts) {
            if (s.mark == Mark::Points) != pass || p.is_empty() {
                continue;
            }
            let style = ShapeStyle::from(&s.colour).stroke_width(2);
            match s.mark {
                Mark::Points => {
                    chart.draw_series(p.iter().map(|&q| Circle::new(q, 2, s.colour.filled())))?;
                }
                Mark::Line => {
                    chart.draw_series(LineSeries::new(p.iter().copied(), style))?;
                }
                Mark::Dashed => {
                    chart.draw_series(DashedLineSeries::new(p.iter().copied(), 7, 5, style))?;
                }
            }
        }
    }
    Ok(())
}

/// Values on a regular grid of pixels: `nx x ny`, row-major with row 0 at `y.0`; NaN is a
/// pixel with no value (drawn light grey).
#[derive(Debug, Clone)]
pub struct Raster {
    pub nx: usize,
    pub ny: usize,
    pub x: (f64, f64),
    pub y: (f64, f64),
    pub values: Vec<f64>,
}

impl Raster {
    /// Centre of pixel column `i`.
    pub fn xc(&self, i: usize) -> f64 {
        self.x.0 + (i as f64 + 0.5) * (self.x.1 - self.x.0) / self.nx as f64
    }
    /// Centre of pixel row `j`.
    pub fn yc(&self, j: usize) -> f64 {
        self.y.0 + (j as f64 + 0.5) * (self.y.1 - self.y.0) / self.ny as f64
    }
}

/// One raster panel and its colour scale.
#[derive(Debug, Clone)]
pub struct RasterPanel {
    pub title: String,
    pub raster: Raster,
    pub range: (f64, f64),
}

/// Viridis, sampled at ten evenly spaced points.
const VIRIDIS: [[u8; 3]; 10] = [
    [0x44, 0x01, 0x54],
    [0x48, 0x28, 0x78],
    [0x3E, 0x4A, 0x89],
    [0x31, 0x68, 0x8E],
    [0x26, 0x82, 0x8E],
    [0x1F, 0x9E, 0x89],
    [0x35, 0xB7, 0x79],
    [0x6D, 0xCD, 0x59],
    [0xB4, 0xDE, 0x2C],
    [0xFD, 0xE7, 0x25],
];
const BLANK: [u8; 3] = [0xEE, 0xEE, 0xEE];

/// The colour map at `t` in `[0, 1]`.
pub fn colour_at(t: f64) -> [u8; 3] {
    let s = t.clamp(0.0, 1.0) * (VIRIDIS.len() - 1) as f64;
    let k = (s.floor() as usize).min(VIRIDIS.len() - 2);
    let w = s - k as f64;
    let (a, b) = (VIRIDIS[k], VIRIDIS[k + 1]);
    [0, 1, 2].map(|c| (a[c] as f64 + w * (b[c] as f64 - a[c] as f64)).round() as u8)
}

/// Index 0 is the blank colour; 1..=255 run through the colour map.
fn palette() -> Vec<[u8; 3]> {
    std::iter::once(BLANK)
        .chain((0..255).map(|k| colour_at(k as f64 / 254.0)))
        .collect()
}

/// The PNG of a raster on the colour scale `range`, top row first.
pub fn raster_png(r: &Raster, range: (f64, f64)) -> Vec<u8> {
    let span = range.1 - range.0;
    let mut index = Vec::with_capacity(r.nx * r.ny);
    for j in (0..r.ny).rev() {
        for i in 0..r.nx {
            let v = r.values[j * r.nx + i];
            index.push(if v.is_finite() {
                let t = if span > 0.0 {
                    (v - range.0) / span
                } else {
                    0.5
                };
                1 + (t.clamp(0.0, 1.0) * 254.0).round() as u8
            } else {
                0
            });
        }
    }
    png::palette_png(r.nx, r.ny, &palette(), &index)
}

const RASTER_W: u32 = 340;
const BAR_W: u32 = 96;
const RASTER_H: u32 = 360;

/// An SVG document: raster panels in a grid of `cols` columns under a title, each with its
/// colour bar on the right.
pub fn raster_figure(title: &str, panels: &[RasterPanel], cols: usize) -> anyhow::Result<String> {
    let cols = cols.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(cols).max(1);
    let width = cols as u32 * (RASTER_W + BAR_W);
    let height = TITLE_H + rows as u32 * RASTER_H;
    let fail = fail(title);
    let mut svg = String::new();
    let mut images = Vec::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(&e))?;
        let (top, body) = root.split_vertically(TITLE_H);
        top.draw(&Text::new(
            title.to_string(),
            (14, 8),
            (FONT, 20).into_font().color(&INK),
        ))
        .map_err(|e| fail(&e))?;
        for (panel, area) in panels.iter().zip(body.split_evenly((rows, cols)).iter()) {
            let (left, right) = area.split_horizontally(RASTER_W);
            let r = &panel.raster;
            let mut chart = ChartBuilder::on(&left)
                .caption(&panel.title, (FONT, 16).into_font().color(&INK))
                .margin(10)
                .x_label_area_size(34)
                .y_label_area_size(44)
                .build_cartesian_2d(r.x.0..r.x.1, r.y.0..r.y.1)
                .map_err(|e| fail(&e))?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_labels(5)
                .y_labels(5)
                .x_label_formatter(&tick)
                .y_label_formatter(&tick)
                .label_style((FONT, 12))
                .draw()
                .map_err(|e| fail(&e))?;
            let (xr, yr) = chart.plotting_area().get_pixel_range();
            images.push((xr, yr, png::base64(&raster_png(r, panel.range))));
            // The colour bar: a column of bands over the scale, labelled on its right.
            let (v0, v1) = panel.range;
            let v1 = if v1 > v0 { v1 } else { v0 + 1e-9 };
            let mut bar = ChartBuilder::on(&right)
                .caption(" ", (FONT, 16))
                .margin_top(10)
                .margin_bottom(10)
                .margin_left(4)
                .margin_right(4)
                .x_label_area_size(34)
                .right_y_label_area_size(58)
                .build_cartesian_2d(0.0..1.0, v0..v1)
                .map_err(|e| fail(&e))?;
            bar.configure_mesh()
                .disable_mesh()
                .disable_x_axis()
                .y_labels(10)
                .y_label_formatter(&tick)
                .label_style((FONT, 12))
                .draw()
                .map_err(|e| fail(&e))?;
            let bands = 96;
            bar.draw_series((0..bands).map(|k| {
                let a = v0 + (v1 - v0) * k as f64 / bands as f64;
                let b = v0 + (v1 - v0) * (k + 1) as f64 / bands as f64;
                let [cr, cg, cb] = colour_at((k as f64 + 0.5) / bands as f64);
                Rectangle::new([(0.0, a), (1.0, b)], RGBColor(cr, cg, cb).filled())
            }))
            .map_err(|e| fail(&e))?;
        }
        root.present().map_err(|e| fail(&e))?;
    }
    let mut tags = String::new();
    for (xr, yr, b64) in images {
        tags.push_str(&format!(
            r#"<image x="{}" y="{}" width="{}" height="{}" preserveAspectRatio="none" style="image-rendering:pixelated" href="data:image/png;base64,{b64}"/>
"#,
            xr.start,
            yr.start,
            xr.end - xr.start,
            yr.end - yr.start
        ));
    }
    let at = svg
        .rfind("</svg>")
        .ok_or_else(|| anyhow::anyhow!("drawing {title}: the SVG backend wrote no </svg>"))?;
    svg.insert_str(at, &tags);
    Ok(svg)
}
