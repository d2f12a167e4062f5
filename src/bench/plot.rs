//! `speed_vs_error.svg`: L1(rho) against wall time, log-log, one line with markers per case.

use plotters::prelude::*;

/// One case's line: its legend label and `(wall s, L1(rho), per_unit_length)` points (each
/// marker is labelled with its `per_unit_length`).
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64, i64)>,
}

/// Line colours, one per case in order (the SVG names them `#RRGGBB`).
pub const COLOURS: [RGBColor; 6] = [
    RGBColor(0x1F, 0x77, 0xB4),
    RGBColor(0xD6, 0x27, 0x28),
    RGBColor(0x2C, 0xA0, 0x2C),
    RGBColor(0xFF, 0x7F, 0x0E),
    RGBColor(0x94, 0x67, 0xBD),
    RGBColor(0x8C, 0x56, 0x4B),
];

/// `#RRGGBB` of a colour, as the SVG backend writes it.
#[cfg(test)]
pub fn hex(c: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// A log axis range around `values` (positive and finite ones), widened to whole decades so
/// that the axis has a labelled tick at each end; `(0.1, 10)` when there are none.
pub fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !(lo.is_finite() && hi > 0.0) {
        return (0.1, 10.0);
    }
    let lo = 10f64.powi(lo.log10().floor() as i32);
    let mut hi = 10f64.powi(hi.log10().ceil() as i32);
    if hi <= lo {
        hi = lo * 10.0;
    }
    // A hair wider, so that rounding in plotters' ln(lo) / ln(10) keeps the end ticks.
    (lo * (1.0 - 1e-9), hi * (1.0 + 1e-9))
}

/// Tick label of a log axis: `1eN`, `2eN` and `5eN` are labelled, the other ticks (3, 4, 6..9
/// times a power of ten) are left as grid lines.
pub fn log_label(v: &f64) -> String {
    if !(v.is_finite() && *v > 0.0) {
        return String::new();
    }
    let m = v / 10f64.powf(v.log10().floor());
    let m = if m > 9.5 {
        m / 10.0
    } else if m < 0.95 {
        m * 10.0
    } else {
        m
    };
    if [1.0, 2.0, 5.0].iter().any(|k| (m - k).abs() < 1e-6) {
        format!("{v:.0e}")
    } else {
        String::new()
    }
}

/// The SVG document of the plot. Points with a non-positive or non-finite coordinate (which a
/// log axis cannot show) are left out.
pub fn speed_vs_error_svg(series: &[Series], title: &str) -> anyhow::Result<String> {
    log_log_svg(
        series,
        title,
        "wall time of the run [s]",
        "L1 error of rho [absolute: density units; scaled: fraction of max rho]",
        "speed_vs_error.svg",
    )
}

/// A log-log plot of labelled series (`file` names the figure in errors), as
/// [`speed_vs_error_svg`] draws it with other axis names.
pub fn log_log_svg(
    series: &[Series],
    title: &str,
    x_desc: &str,
    y_desc: &str,
    file: &str,
) -> anyhow::Result<String> {
    let clean: Vec<Series> = series
        .iter()
        .map(|s| Series {
            label: s.label.clone(),
            points: s
                .points
                .iter()
                .copied()
                .filter(|&(w, e, _)| w.is_finite() && w > 0.0 && e.is_finite() && e > 0.0)
                .collect(),
        })
        .collect();
    let (x0, x1) = log_range(clean.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    let (y0, y1) = log_range(clean.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
    let fail = |e: &dyn std::fmt::Display| anyhow::anyhow!("drawing {file}: {e}");

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 640)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(|e| fail(&e))?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            // Enough key points for plotters to put a tick at 1..9 times each power of ten.
            .x_labels(100)
            .y_labels(100)
            .x_label_formatter(&log_label)
            .y_label_formatter(&log_label)
            .bold_line_style(RGBColor(225, 225, 225))
            .light_line_style(RGBColor(245, 245, 245))
            .draw()
            .map_err(|e| fail(&e))?;
        for (k, s) in clean.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            let style = ShapeStyle::from(&colour).stroke_width(2);
            chart
                .draw_series(LineSeries::new(s.points.iter().map(|p| (p.0, p.1)), style))
                .map_err(|e| fail(&e))?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(2))
                });
            // A marker at each run, labelled with its particles per unit length.
            chart
                .draw_series(s.points.iter().map(|p| {
                    EmptyElement::at((p.0, p.1))
                        + Circle::new((0, 0), 4, colour.filled())
                        + Text::new(
                            format!("{}", p.2),
                            (6, -14),
                            ("sans-serif", 12).into_font().color(&colour),
                        )
                }))
                .map_err(|e| fail(&e))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(|e| fail(&e))?;
        root.present().map_err(|e| fail(&e))?;
    }
    Ok(svg)
}
