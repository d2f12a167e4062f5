//! A sweep's figures (SVG): heat maps of each error norm over each pair of varied keys, the
//! error against one varied key, and the front of error against cost when the resolution is
//! varied.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::plan::{Grid, Point};
use super::table::{Metric, Objective, Outcome, Row};
use crate::report::plot::{self as rplot, Mark, Panel, Series, colour_at};

const FONT: &str = "sans-serif";
const INK: RGBColor = RGBColor(0x11, 0x11, 0x11);
const BLANK: RGBColor = RGBColor(0xDD, 0xDD, 0xDD);
const MARK_BEST: RGBColor = RGBColor(0xE0, 0x10, 0x10);
const PANEL_W: u32 = 640;
const PANEL_H: u32 = 400;
const HEADER_H: u32 = 64;

/// One heat map: `values[j * nx + i]` at column `i` (x) and row `j` (y, upwards); NaN where no
/// run finished.
#[derive(Debug, Clone)]
pub struct Heat {
    pub title: String,
    pub x_name: String,
    pub x_labels: Vec<String>,
    pub y_name: String,
    pub y_labels: Vec<String>,
    pub values: Vec<f64>,
    /// The cell holding the least value, and the cell of the case's own values.
    pub best: Option<(usize, usize)>,
    pub case: Option<(usize, usize)>,
}

fn fail(what: &str) -> impl Fn(&dyn std::fmt::Display) -> anyhow::Error + '_ {
    move |e| anyhow::anyhow!("drawing {what}: {e}")
}

/// `v` in three significant digits.
pub fn short(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.2e}")
    }
}

/// The colour scale of a heat map: logarithmic when every value is positive.
fn scale(values: &[f64]) -> impl Fn(f64) -> f64 {
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let log = lo > 0.0;
    let f = move |v: f64| if log { v.ln() } else { v };
    let (a, b) = (f(lo), f(hi));
    move |v: f64| {
        if b > a {
            ((f(v) - a) / (b - a)).clamp(0.0, 1.0)
        } else {
            0.5
        }
    }
}

/// An SVG document of heat maps in two columns under a title and a line of notes.
pub fn heat_figure(title: &str, notes: &str, panels: &[Heat]) -> anyhow::Result<String> {
    let cols = panels.len().clamp(1, 2);
    let rows = panels.len().div_ceil(cols).max(1);
    let (w, h) = (cols as u32 * PANEL_W, HEADER_H + rows as u32 * PANEL_H);
    let fail = fail(title);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(&e))?;
        let (top, body) = root.split_vertically(HEADER_H);
        top.draw_text(title, &(FONT, 20).into_font().color(&INK), (14, 8))
            .map_err(|e| fail(&e))?;
        top.draw_text(notes, &(FONT, 14).into_font().color(&INK), (14, 38))
            .map_err(|e| fail(&e))?;
        for (p, area) in panels.iter().zip(body.split_evenly((rows, cols)).iter()) {
            draw_heat(p, area).map_err(|e| fail(&e))?;
        }
        root.present().map_err(|e| fail(&e))?;
    }
    Ok(svg)
}

fn draw_heat<DB: DrawingBackend>(
    p: &Heat,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (nx, ny) = (p.x_labels.len().max(1), p.y_labels.len().max(1));
    let (left, right, top, bottom) = (84i32, PANEL_W as i32 - 110, 34i32, PANEL_H as i32 - 62);
    let cw = (right - left) as f64 / nx as f64;
    let ch = (bottom - top) as f64 / ny as f64;
    let cell = |i: usize, j: usize| {
        let x0 = left + (i as f64 * cw).round() as i32;
        let x1 = left + ((i + 1) as f64 * cw).round() as i32;
        let y1 = bottom - (j as f64 * ch).round() as i32;
        let y0 = bottom - ((j + 1) as f64 * ch).round() as i32;
        (x0, y0, x1, y1)
    };
    let centre = |s: TextStyle<'static>| s.pos(Pos::new(HPos::Center, VPos::Center));
    area.draw_text(&p.title, &(FONT, 16).into_font().color(&INK), (left, 8))?;
    let t_of = scale(&p.values);
    let size = (cw / 5.0).clamp(7.0, 13.0);
    for j in 0..ny {
        for i in 0..nx {
            let v = p.values.get(j * nx + i).copied().unwrap_or(f64::NAN);
            let (x0, y0, x1, y1) = cell(i, j);
            let (fill, text, dark) = if v.is_finite() {
                let t = t_of(v);
                let [r, g, b] = colour_at(t);
                (RGBColor(r, g, b), short(v), t < 0.55)
            } else {
                (BLANK, "none".to_string(), false)
            };
            area.draw(&Rectangle::new([(x0, y0), (x1, y1)], fill.filled()))?;
            let ink = if dark { WHITE } else { INK };
            area.draw_text(
                &text,
                &centre((FONT, size).into_font().color(&ink)),
                ((x0 + x1) / 2, (y0 + y1) / 2),
            )?;
        }
    }
    if let Some((i, j)) = p.case {
        let (x0, y0, x1, y1) = cell(i, j);
        area.draw(&Rectangle::new(
            [(x0 + 3, y0 + 3), (x1 - 3, y1 - 3)],
            ShapeStyle::from(&WHITE).stroke_width(2),
        ))?;
        area.draw(&Rectangle::new(
            [(x0 + 5, y0 + 5), (x1 - 5, y1 - 5)],
            ShapeStyle::from(&INK).stroke_width(1),
        ))?;
    }
    if let Some((i, j)) = p.best {
        let (x0, y0, x1, y1) = cell(i, j);
        area.draw(&Rectangle::new(
            [(x0, y0), (x1, y1)],
            ShapeStyle::from(&MARK_BEST).stroke_width(3),
        ))?;
    }
    // Axis labels: a value under each column, beside each row (thinned when crowded).
    let label = (FONT, 12).into_font().color(&INK);
    let every_x = (nx as f64 * 34.0 / (right - left) as f64).ceil().max(1.0) as usize;
    for (i, l) in p.x_labels.iter().enumerate() {
        if i % every_x == 0 {
            let (x0, _, x1, _) = cell(i, 0);
            area.draw_text(
                l,
                &label.clone().pos(Pos::new(HPos::Center, VPos::Top)),
                ((x0 + x1) / 2, bottom + 6),
            )?;
        }
    }
    for (j, l) in p.y_labels.iter().enumerate() {
        let (_, y0, _, y1) = cell(0, j);
        area.draw_text(
            l,
            &label.clone().pos(Pos::new(HPos::Right, VPos::Center)),
            (left - 6, (y0 + y1) / 2),
        )?;
    }
    area.draw_text(
        &p.x_name,
        &centre((FONT, 14).into_font().color(&INK)),
        ((left + right) / 2, bottom + 36),
    )?;
    area.draw_text(
        &p.y_name,
        &centre(
            (FONT, 14)
                .into_font()
                .transform(FontTransform::Rotate270)
                .color(&INK),
        ),
        (18, (top + bottom) / 2),
    )?;
    // The colour bar.
    let finite: Vec<f64> = p.values.iter().copied().filter(|v| v.is_finite()).collect();
    if let (Some(lo), Some(hi)) = (
        finite.iter().copied().reduce(f64::min),
        finite.iter().copied().reduce(f64::max),
    ) {
        let (bx0, bx1) = (right + 16, right + 30);
        let bands = 64;
        for k in 0..bands {
            let y1 = bottom - ((bottom - top) * k) / bands;
            let y0 = bottom - ((bottom - top) * (k + 1)) / bands;
            let [r, g, b] = colour_at((k as f64 + 0.5) / bands as f64);
            area.draw(&Rectangle::new(
                [(bx0, y0), (bx1, y1)],
                RGBColor(r, g, b).filled(),
            ))?;
        }
        let side = label.clone().pos(Pos::new(HPos::Left, VPos::Center));
        area.draw_text(&short(hi), &side, (bx1 + 4, top))?;
        area.draw_text(&short(lo), &side, (bx1 + 4, bottom))?;
        if lo > 0.0 && hi > lo {
            let mid = (lo * hi).sqrt();
            area.draw_text(&short(mid), &side, (bx1 + 4, (top + bottom) / 2))?;
        }
    }
    Ok(())
}

/// The heat maps of one pair of varied keys (`a` on x, `b` on y): per metric, each cell the
/// least value over the runs at that pair of values (one run when only two keys vary).
pub fn heat_maps(
    grid: &Grid,
    rows: &[Row],
    metrics: &[(String, Box<dyn Fn(&Row) -> Option<f64> + '_>)],
    a: usize,
    b: usize,
    case: Option<&Point>,
) -> Vec<Heat> {
    let (va, vb) = (&grid.vary[a], &grid.vary[b]);
    let (nx, ny) = (va.values.len(), vb.values.len());
    let case_cell = case
        .and_then(|p| grid.indices(p))
        .map(|idx| (idx[a], idx[b]));
    metrics
        .iter()
        .map(|(title, value)| {
            let mut values = vec![f64::NAN; nx * ny];
            for r in rows.iter().filter(|r| r.outcome == Outcome::Finished) {
                let (Some(idx), Some(v)) = (grid.indices(&r.point), value(r)) else {
                    continue;
                };
                let c = &mut values[idx[b] * nx + idx[a]];
                if !(c.is_finite() && *c <= v) {
                    *c = v;
                }
            }
            let best = values
                .iter()
                .enumerate()
                .filter(|(_, v)| v.is_finite())
                .min_by(|x, y| x.1.total_cmp(y.1))
                .map(|(k, _)| (k % nx, k / nx));
            Heat {
                title: title.clone(),
                x_name: va.key.clone(),
                x_labels: va.values.clone(),
                y_name: vb.key.clone(),
                y_labels: vb.values.clone(),
                values,
                best,
                case: case_cell,
            }
        })
        .collect()
}

/// What a norm group's figure is titled.
pub fn norm_title(group: &str) -> String {
    match group {
        "l1" => "L1 (mean |SPH - reference| over the particles)".into(),
        "l2" => "L2 (root mean square of SPH - reference)".into(),
        "linf" => "Linf (largest |SPH - reference|)".into(),
        "axis_l1" => "L1 along the +x semi-axis".into(),
        other => other.to_string(),
    }
}

/// Metric columns grouped by norm (`l1`, `l2`, `linf`, `axis_l1`): each group's name and its
/// metrics' indices, in column order.
pub fn norm_groups(metrics: &[Metric]) -> Vec<(String, Vec<usize>)> {
    let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
    for (k, m) in metrics.iter().enumerate().filter(|(_, m)| m.norm) {
        let prefix = m.name.rsplit_once('_').map_or(m.name.as_str(), |p| p.0);
        match groups.iter_mut().find(|g| g.0 == prefix) {
            Some(g) => g.1.push(k),
            None => groups.push((prefix.to_string(), vec![k])),
        }
    }
    groups
}

/// The error against one varied key: a panel per metric, x the key's value (its index when
/// a value is not a number).
pub fn line_figure(
    grid: &Grid,
    rows: &[Row],
    metrics: &[(String, Box<dyn Fn(&Row) -> Option<f64> + '_>)],
    title: &str,
) -> anyhow::Result<String> {
    let v = &grid.vary[0];
    let numeric: Option<Vec<f64>> = v.values.iter().map(|s| s.parse().ok()).collect();
    let x_of = |r: &Row| -> Option<f64> {
        let i = grid.indices(&r.point)?[0];
        Some(numeric.as_ref().map_or(i as f64, |n| n[i]))
    };
    let panels: Vec<Panel> = metrics
        .iter()
        .map(|(name, value)| {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.outcome == Outcome::Finished)
                .filter_map(|r| Some((x_of(r)?, value(r)?)))
                .collect();
            let (x, y): (Vec<f64>, Vec<f64>) = pts.into_iter().unzip();
            Panel {
                title: name.clone(),
                x_desc: v.key.clone(),
                y_desc: name.clone(),
                x_range: None,
                series: vec![
                    Series::new(
                        "finished runs",
                        Mark::Line,
                        rplot::BLUE,
                        x.clone(),
                        y.clone(),
                    ),
                    Series::new("finished runs", Mark::Points, rplot::BLUE, x, y),
                ],
            }
        })
        .collect();
    rplot::line_figure(title, &panels, 2)
}

/// The front of error against cost: for each resolution, the run with the least objective
/// there, at its CPU time (wall time where CPU time is missing), labelled by resolution.
pub fn front_svg(
    grid: &Grid,
    rows: &[Row],
    objective: &Objective,
    resolution: usize,
) -> anyhow::Result<String> {
    let v = &grid.vary[resolution];
    let mut points = Vec::new();
    for (k, value) in v.values.iter().enumerate() {
        let best = rows
            .iter()
            .filter(|r| {
                r.outcome == Outcome::Finished
                    && grid
                        .indices(&r.point)
                        .is_some_and(|idx| idx[resolution] == k)
            })
            .filter_map(|r| Some((r.objective?, r)))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((o, r)) = best
            && let Some(cost) = r.cpu_s.or(r.wall_s)
            && let Ok(res) = value.parse::<i64>()
        {
            points.push((cost, o, res));
        }
    }
    let series = vec![crate::bench::plot::Series {
        label: format!("least {} at each resolution (labelled)", objective.text),
        points,
    }];
    crate::bench::plot::log_log_svg(
        &series,
        &format!("{}: error against cost", grid.source),
        "CPU time of the run [s]",
        &objective.text,
        "front.svg",
    )
}
