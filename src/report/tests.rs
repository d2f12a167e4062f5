//! Unit tests of the report's pieces, and the quick report end to end (`--ignored`).

use super::measure::*;
use super::plot::{self, Mark, Panel, Raster, RasterPanel, Series};
use super::table::{Csv, Table, num, signed};

fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| a + (b - a) * k as f64 / (n - 1) as f64)
        .collect()
}

fn step(x: f64, at: f64, width: f64) -> f64 {
    0.5 * (1.0 - ((x - at) / width).tanh())
}

#[test]
fn line_figure_is_svg_with_every_label() {
    let x = linspace(0.0, 1.0, 50);
    let y: Vec<f64> = x.iter().map(|v| v * v).collect();
    let panels = vec![
        Panel {
            title: "rho panel".into(),
            x_desc: "x".into(),
            y_desc: "rho".into(),
            x_range: None,
            series: vec![
                Series::new("exact line", Mark::Line, plot::INK, x.clone(), y.clone()),
                Series::new("grid dashes", Mark::Dashed, plot::RED, x.clone(), y.clone()),
                Series::new("SPH dots", Mark::Points, plot::BLUE, x.clone(), y.clone()),
            ],
        },
        Panel {
            title: "zoom panel".into(),
            x_desc: "x".into(),
            y_desc: "p".into(),
            x_range: Some((0.2, 0.4)),
            series: vec![Series::new(
                "SPH dots",
                Mark::Points,
                plot::BLUE,
                x.clone(),
                y,
            )],
        },
    ];
    let svg = plot::line_figure("A test figure", &panels, 2).unwrap();
    assert!(
        svg.trim_start().starts_with("<svg"),
        "{}",
        &svg[..80.min(svg.len())]
    );
    assert!(svg.trim_end().ends_with("</svg>"));
    for label in [
        "A test figure",
        "exact line",
        "grid dashes",
        "SPH dots",
        "rho panel",
        "zoom panel",
    ] {
        assert!(svg.contains(label), "the SVG lacks {label:?}");
    }
    // One legend entry per distinct label: "SPH dots" appears once, in the legend.
    assert_eq!(svg.matches("SPH dots").count(), 1);
    // 50 dots in the first panel, the 10 with x in [0.2, 0.4] in the zoom, 3 in the legend.
    let inside = x.iter().filter(|v| **v >= 0.2 && **v <= 0.4).count();
    assert_eq!(svg.matches("<circle").count(), 50 + inside + 3);
    assert!(
        svg.contains("<polyline") || svg.contains("<path"),
        "no line drawn"
    );
    // Balanced text elements: the labels are text the browser renders.
    assert_eq!(svg.matches("<text").count(), svg.matches("</text>").count());
}

#[test]
fn raster_figure_embeds_a_png_per_panel() {
    let r = Raster {
        nx: 4,
        ny: 3,
        x: (-1.0, 1.0),
        y: (-1.0, 1.0),
        values: vec![
            0.0,
            1.0,
            2.0,
            f64::NAN,
            4.0,
            5.0,
            6.0,
            7.0,
            8.0,
            9.0,
            10.0,
            11.0,
        ],
    };
    let panels = vec![
        RasterPanel {
            title: "SPH rho".into(),
            raster: r.clone(),
            range: (0.0, 11.0),
        },
        RasterPanel {
            title: "reference rho".into(),
            raster: r,
            range: (0.0, 11.0),
        },
    ];
    let svg = plot::raster_figure("planes", &panels, 2).unwrap();
    assert_eq!(svg.matches("<image").count(), 2);
    assert_eq!(svg.matches("data:image/png;base64,iVBORw0KGgo").count(), 2);
    assert!(svg.contains("SPH rho") && svg.contains("reference rho") && svg.contains("planes"));
    assert!(svg.trim_end().ends_with("</svg>"));
}

#[test]
fn colour_map_ends() {
    assert_eq!(plot::colour_at(0.0), [0x44, 0x01, 0x54]);
    assert_eq!(plot::colour_at(1.0), [0xFD, 0xE7, 0x25]);
    assert_eq!(plot::colour_at(-3.0), plot::colour_at(0.0));
}

#[test]
fn tick_labels_are_short() {
    assert_eq!(plot::tick(&0.5), "0.5");
    assert_eq!(plot::tick(&2.0), "2");
    assert_eq!(plot::tick(&-0.0), "0");
    assert_eq!(plot::tick(&1e9), "1.0e9");
    assert_eq!(plot::tick(&0.12345), "0.1235");
}

#[test]
fn contact_window_is_cut_by_the_neighbouring_waves() {
    let (lo, hi) = contact_window(0.685, 0.05, 0.0, 1.0);
    assert!(
        (lo - 0.635).abs() < 1e-12 && (hi - 0.735).abs() < 1e-12,
        "{lo} {hi}"
    );
    let (lo, hi) = contact_window(0.545, 0.05, 0.52, 0.56);
    assert_eq!((lo, hi), (0.52, 0.56));
    let (lo, hi) = contact_window(0.545, 0.05, 0.4, 0.56);
    assert!((lo - 0.495).abs() < 1e-12 && hi == 0.56);
}

#[test]
fn outermost_crossing_picks_the_last_one() {
    let x = [0.0, 1.0, 2.0, 3.0, 4.0];
    let f = [0.0, 1.0, 0.0, 1.0, 0.0];
    assert_eq!(outermost_crossing(&x, &f, 0.5), Some(3.5));
    assert_eq!(outermost_crossing(&x, &f, 2.0), None);
}

/// A chamber-like profile along +x: a rarefied core, a contact at 0.95 (rho jumps, p does
/// not), a shocked shell whose p falls towards the contact, a shock at 1.45 into p = 0.1.
fn synthetic() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let x = linspace(0.0, 2.5, 1001);
    let (xc, xs) = (0.95, 1.45);
    let p: Vec<f64> = x
        .iter()
        .map(|&v| {
            let core = 0.2 + 0.1 * v; // continuous through the contact
            0.1 + (core - 0.1 + 0.15 * (v - xc).max(0.0)) * step(v, xs, 0.004)
        })
        .collect();
    let rho: Vec<f64> = x
        .iter()
        .zip(&p)
        .map(|(&v, &pp)| {
            // Isentropic in the core and the shell, a jump of 3 at the contact.
            let s = 1.0 + 2.0 * (1.0 - step(v, xc, 0.004));
            let shell = 1.0 - step(v, xs, 0.004);
            (pp.powf(0.6) / s) * (1.0 - shell) + 0.125 * shell
        })
        .collect();
    (x, rho, p)
}

#[test]
fn shock_is_found_at_the_mean_level() {
    let (x, _, p) = synthetic();
    let s = shock_of(&x, &p, 0.1).unwrap();
    assert!((s.pre - 0.1).abs() < 1e-9, "{s:?}");
    // Just behind the front p = 0.2 + 0.145 + 0.075 = 0.42.
    assert!((s.post - 0.42).abs() < 0.01, "{s:?}");
    assert!((s.level - 0.5 * (s.pre + s.post)).abs() < 1e-12);
    assert!((s.x - 1.45).abs() < 2e-3, "{s:?}");
    let flat = vec![0.1; x.len()];
    assert!(shock_of(&x, &flat, 0.1).is_none());
}

#[test]
fn contact_is_the_density_jump_without_a_pressure_jump() {
    let (x, rho, p) = synthetic();
    let c = contact_of(&x, &rho, &p, 3, 0.45, 1.4).unwrap();
    assert!((c - 0.95).abs() < 5e-3, "contact at {c}");
    // Searched past the shock it must still not take the shock for the contact.
    let c = contact_of(&x, &rho, &p, 3, 0.45, 2.5).unwrap();
    assert!((c - 0.95).abs() < 5e-3, "contact at {c}");
}

#[test]
fn window_stats_measure_what_sph_adds() {
    let x = linspace(0.0, 1.0, 101);
    let reference: Vec<f64> = x.iter().map(|v| 1.0 + 0.1 * v).collect();
    let sph: Vec<f64> = x
        .iter()
        .zip(&reference)
        .map(|(v, r)| r + if (v - 0.5).abs() < 0.005 { 0.3 } else { 0.0 })
        .collect();
    let w = window_stats(&x, &sph, &reference, &x, &reference, 0.4, 0.6);
    assert_eq!(w.count, 21);
    assert!((w.range_ref - 0.02).abs() < 1e-9, "{w:?}");
    assert!((w.max_abs_diff - 0.3).abs() < 1e-12 && (w.max_diff - 0.3).abs() < 1e-12);
    assert!(w.min_diff.abs() < 1e-12);
    assert!((w.mean_diff - 0.3 / 21.0).abs() < 1e-12);
    // The spike sits on 1.05: the SPH range is 1.35 - 1.04.
    assert!((w.excess - (1.35 - 1.04 - 0.02)).abs() < 1e-9, "{w:?}");
    let empty = window_stats(&x, &sph, &reference, &x, &reference, 2.0, 3.0);
    assert_eq!(empty.count, 0);
    assert!(empty.mean_diff.is_nan() && empty.max_abs_diff.is_nan());
}

#[test]
fn l1_and_order() {
    assert_eq!(l1(&[1.0, 2.0], &[0.0, 4.0]), 1.5);
    assert!(l1(&[], &[]).is_nan());
    assert!((observed_order(4e-2, 1e-2, 25.0, 50.0) - 2.0).abs() < 1e-12);
}

#[test]
fn markdown_table() {
    let mut t = Table::new(&["run", "L1 rho", "note"]);
    t.right[2] = false;
    t.row(vec!["air-air".into(), num(2.648e-3), "a|b".into()]);
    t.row(vec!["short".into()]);
    let md = t.markdown();
    let lines: Vec<&str> = md.lines().collect();
    assert_eq!(lines.len(), 4);
    assert_eq!(lines[0], "| run | L1 rho | note |");
    assert_eq!(lines[1], "|---|---:|---|");
    assert_eq!(lines[2], "| air-air | 2.65e-3 | a\\|b |");
    assert_eq!(lines[3], "| short |  |  |");
    // Every line has the same number of unescaped cell separators.
    let bars = |l: &str| l.replace("\\|", "").matches('|').count();
    assert!(lines.iter().all(|l| bars(l) == 4));
}

#[test]
fn numbers_for_tables() {
    assert_eq!(num(2.648e-3), "2.65e-3");
    assert_eq!(num(0.5), "0.500");
    assert_eq!(num(12.345), "12.3");
    assert_eq!(num(1234.0), "1234");
    assert_eq!(num(0.0), "0");
    assert_eq!(num(f64::NAN), "n/a");
    assert_eq!(signed(0.25), "+0.250");
    assert_eq!(signed(-1.5), "-1.50");
}

#[test]
fn csv_is_long_form_with_empty_nan() {
    let mut c = Csv::new(&["series", "x", "rho"]);
    c.row("sph, 400", &[0.5, f64::NAN]);
    c.row("exact", &[1.0, 1.0 / 3.0]);
    assert_eq!(
        c.text(),
        "series,x,rho\n\"sph, 400\",5e-1,\nexact,1e0,3.333333e-1\n"
    );
}

/// The whole quick report into a temporary directory; run with
/// `cargo test --release --lib report -- --ignored quick_report`.
#[test]
#[ignore = "runs the quick report (about a minute)"]
fn quick_report() {
    let out = std::env::temp_dir().join("sphview-report-quick");
    let args = super::ReportArgs {
        quick: true,
        out: out.clone(),
        ..Default::default()
    };
    super::run(&args).unwrap();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for name in [
        "tube_air_air",
        "tube_air_air_noflux",
        "tube_air_air_n",
        "tube_liquid_gas",
        "chamber_plane",
        "chamber_convergence",
        "chamber_alpha_rho",
        "chamber_conductivity",
        "chamber_mass_flux_variants",
    ] {
        assert!(
            md.contains(&format!("]({name}.svg)")),
            "report.md lacks {name}.svg"
        );
        let svg = std::fs::read_to_string(out.join(format!("{name}.svg"))).unwrap();
        assert!(
            svg.trim_end().ends_with("</svg>"),
            "{name}.svg is cut short"
        );
        let csv = std::fs::read_to_string(out.join(format!("{name}.csv"))).unwrap();
        assert!(csv.lines().count() > 10, "{name}.csv is nearly empty");
    }
    assert!(md.contains("## Findings at a glance") && md.contains("## 4. Runs"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert!(json["runs"].as_array().is_some_and(|r| r.len() == 6 + 8));
}

/// The full report (about 20 minutes on two threads) into `$SPHVIEW_REPORT_OUT`, else a
/// temporary directory; run with `cargo test --release --lib report -- --ignored full_report`.
#[test]
#[ignore = "runs the full report (about 20 minutes on two threads)"]
fn full_report() {
    let out = std::env::var_os("SPHVIEW_REPORT_OUT")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("sphview-report-full"));
    let args = super::ReportArgs {
        out: out.clone(),
        ..Default::default()
    };
    super::run(&args).unwrap();
    assert!(out.join("report.md").exists());
}
