//! Section 1: the 1D shock tubes (the study's figures 2 and 3) against the exact Riemann
//! solution and the 1D grid reference.

use std::fmt::Write as _;

use serde::Serialize;

use super::measure::{self, WindowStats};
use super::plot::{self, Mark, Panel, Series};
use super::table::{Csv, Table, num, signed};
use super::{Ctx, Finding, Section, Verdict};
use crate::grid::{self, Grid1D};
use crate::validation::{Exact, FIELDS};

/// Half width of the contact zoom and of the window of the contact measures.
const CONTACT_HALF: f64 = 0.05;
/// Points of the exact solution drawn as a line.
const EXACT_POINTS: usize = 801;

/// One tube run.
struct Spec {
    key: &'static str,
    label: &'static str,
    file: &'static str,
    overrides: &'static [&'static str],
    /// Draw a figure of it (the others go to the table only).
    figure: bool,
    /// L1(rho) of the numpy transcription of `scheme.md` (benchmarks.md), to cross-check.
    numpy_l1_rho: Option<f64>,
}

const SPECS: [Spec; 6] = [
    Spec {
        key: "air-air",
        label: "air-air (mass flux on rho, conductivity 0.5/1.0)",
        file: "air-air.toml",
        overrides: &[],
        figure: true,
        numpy_l1_rho: Some(2.7e-3),
    },
    Spec {
        key: "air-air-noflux",
        label: "air-air, no mass flux (alpha_rho = beta_rho = 0)",
        file: "air-air.toml",
        overrides: &["scheme.alpha_rho=0.0", "scheme.beta_rho=0.0"],
        figure: true,
        numpy_l1_rho: Some(3.3e-3),
    },
    Spec {
        key: "air-air-n",
        label: "air-air, mass flux on n",
        file: "air-air.toml",
        overrides: &["scheme.mass_flux_field=\"n\""],
        figure: true,
        numpy_l1_rho: Some(1.4e-2),
    },
    Spec {
        key: "liquid-gas",
        label: "liquid-gas (mass flux on rho)",
        file: "liquid-gas.toml",
        overrides: &[],
        figure: true,
        numpy_l1_rho: Some(1.0e-2),
    },
    Spec {
        key: "liquid-gas-noflux",
        label: "liquid-gas, no mass flux",
        file: "liquid-gas.toml",
        overrides: &["scheme.alpha_rho=0.0", "scheme.beta_rho=0.0"],
        figure: false,
        numpy_l1_rho: Some(2.1e-3),
    },
    Spec {
        key: "liquid-gas-n",
        label: "liquid-gas, mass flux on n",
        file: "liquid-gas.toml",
        overrides: &["scheme.mass_flux_field=\"n\""],
        figure: false,
        numpy_l1_rho: Some(5.1e-3),
    },
];

/// Progress jobs of this section: the runs and the two grid references.
pub const JOBS: usize = SPECS.len() + 2;

/// The numbers of one tube run.
#[derive(Debug, Clone, Serialize)]
struct Measures {
    key: String,
    label: String,
    /// L1 scaled by each exact field's maximum (liquid-gas) or absolute (air-air).
    scaled: bool,
    l1: [f64; 4],
    numpy_l1_rho: Option<f64>,
    /// SPH minus exact, in spacings.
    right_shock: Option<f64>,
    contact: Option<f64>,
    /// `p - p_exact` over the contact window.
    p_contact: WindowStats,
    p_star: f64,
    /// Initial pressure of the left (high) state.
    p_left: f64,
    valid: bool,
    /// L1(rho) against the grid reference (same scaling).
    l1_rho_grid: Option<f64>,
}

/// Exact profile and the maximum of each |field| (the scale of the liquid-gas plots).
fn exact_profile(ex: &Exact, t: f64) -> (Vec<f64>, [Vec<f64>; 4], [f64; 4]) {
    let (x, f) = ex.profile(t, EXACT_POINTS);
    let (_, fine) = ex.profile(t, 4001);
    let max = [0, 1, 2, 3].map(|k| {
        fine[k]
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(f64::MIN_POSITIVE)
    });
    (x, f, max)
}

/// L1 of a grid reference against the exact solution at its cell centres (scaled by `max`).
fn grid_l1(g: &Grid1D, ex: &Exact, max: Option<[f64; 4]>) -> [f64; 4] {
    let mut s = [0.0; 4];
    for i in 0..g.x.len() {
        let e = ex.at(g.x[i], g.t);
        let v = [g.rho[i], g.u[i], g.p[i], g.e[i]];
        for k in 0..4 {
            s[k] += (v[k] - e[k]).abs();
        }
    }
    let n = g.x.len().max(1) as f64;
    [0, 1, 2, 3].map(|k| s[k] / n / max.map_or(1.0, |m| m[k]))
}

pub fn run(ctx: &mut Ctx) -> anyhow::Result<Section> {
    let mut md = String::from("## 1. One-dimensional shock tubes\n\n");
    let mut grids: Vec<(&str, Result<Grid1D, String>)> = Vec::new();
    let cells = grid::DEFAULT_CELLS_1D;
    let mut measures: Vec<Measures> = Vec::new();
    let mut grid_rows: Vec<(String, [f64; 4], bool, f64, bool)> = Vec::new();
    let mut figures = String::new();
    let mut lg_valid_until = f64::NAN;
    let mut lg_c_left = f64::NAN;
    for spec in &SPECS {
        let overrides: Vec<String> = spec.overrides.iter().map(|s| s.to_string()).collect();
        let case = ctx.load(spec.file, &overrides)?;
        if !grids.iter().any(|(f, _)| *f == spec.file) {
            ctx.bar
                .set_message(format!("report: grid reference of {}", case.name));
            let g = grid::cached_1d(&case, cells).map_err(|e| format!("{e:#}"));
            match &g {
                Ok(g) => ctx.say(&format!(
                    "  grid reference {}: {} cells, {} steps ({:.1} s to compute)",
                    case.name,
                    g.x.len(),
                    g.info.steps,
                    g.info.wall_s
                )),
                Err(e) => ctx.say(&format!(
                    "  grid reference {}: not available: {e}",
                    case.name
                )),
            }
            ctx.bar.inc(1);
            grids.push((spec.file, g));
        }
        let res = ctx.run(spec.key, spec.label, &case, &overrides)?;
        let Some(ex) = res.exact.clone() else {
            anyhow::bail!(
                "{}: the report needs [reference] kind = \"exact\"",
                case.file()
            );
        };
        let s = &res.snapshot;
        let t = s.t;
        let scaled = case.validate.scaled;
        let (ex_x, ex_f, ex_max) = exact_profile(&ex, t);
        let grid = grids
            .iter()
            .find(|(f, _)| *f == spec.file)
            .and_then(|(_, g)| g.as_ref().ok());
        let mut idx: Vec<usize> = (0..s.len()).filter(|&i| !s.boundary[i]).collect();
        idx.sort_by(|&a, &b| s.x[a].total_cmp(&s.x[b]));
        let x: Vec<f64> = idx.iter().map(|&i| s.x[i]).collect();
        let sph: [Vec<f64>; 4] =
            [&s.rho, &s.u, &s.p, &s.e].map(|f| idx.iter().map(|&i| f[i]).collect());
        let sol = &ex.solution;
        let wp = sol.wave_positions(t);
        if spec.key == "liquid-gas" {
            lg_valid_until = ex.valid_until;
            lg_c_left = sol.left_sound_speed();
        }
        let (lo, hi) = measure::contact_window(
            wp.contact,
            CONTACT_HALF,
            0.5 * (wp.left_tail + wp.contact),
            0.5 * (wp.contact + wp.right_tail),
        );
        let p_exact_at: Vec<f64> = x.iter().map(|&xi| ex.at(xi, t)[2]).collect();
        let p_contact = measure::window_stats(&x, &sph[2], &p_exact_at, &ex_x, &ex_f[2], lo, hi);
        let errors = res.summary.errors.as_ref();
        let l1 = FIELDS.map(|f| errors.and_then(|e| e.l1(f, scaled)).unwrap_or(f64::NAN));
        let l1_rho_grid = grid.map(|g| {
            let at: Vec<f64> = x.iter().map(|&xi| g.sample(xi)[0]).collect();
            measure::l1(&sph[0], &at) / if scaled { ex_max[0] } else { 1.0 }
        });
        measures.push(Measures {
            key: spec.key.to_string(),
            label: super::labelled(spec.label, &res),
            scaled,
            l1,
            numpy_l1_rho: spec.numpy_l1_rho,
            right_shock: errors.and_then(|e| {
                e.shocks
                    .iter()
                    .find(|(side, _)| side == "right")
                    .map(|(_, d)| *d)
            }),
            contact: errors.and_then(|e| e.contact),
            p_contact,
            p_star: sol.p_star,
            p_left: sol.left.p,
            valid: errors.is_none_or(|e| e.valid),
            l1_rho_grid,
        });
        if let Some(g) = grid
            && !grid_rows.iter().any(|r| r.0 == case.name)
        {
            grid_rows.push((
                case.name.clone(),
                grid_l1(g, &ex, scaled.then_some(ex_max)),
                scaled,
                g.info.wall_s,
                t <= ex.valid_until,
            ));
        }
        if !spec.figure {
            continue;
        }
        // The figure: four fields over the tube, then the same around the contact.
        let scale = if scaled { ex_max } else { [1.0; 4] };
        let sc = |v: &[f64], k: usize| v.iter().map(|y| y / scale[k]).collect::<Vec<f64>>();
        let grid_label = format!("grid reference (ALE stand-in), {cells} cells/unit");
        let mut panels = Vec::new();
        for zoom in [false, true] {
            for (k, f) in FIELDS.iter().enumerate() {
                let mut series = vec![Series::new(
                    "exact Riemann solution",
                    Mark::Line,
                    plot::INK,
                    ex_x.clone(),
                    sc(&ex_f[k], k),
                )];
                if let Some(g) = grid {
                    let gf = [&g.rho, &g.u, &g.p, &g.e][k];
                    series.push(Series::new(
                        &grid_label,
                        Mark::Dashed,
                        plot::RED,
                        g.x.clone(),
                        sc(gf, k),
                    ));
                }
                series.push(Series::new(
                    &format!("SPH, {} particles", x.len()),
                    Mark::Points,
                    plot::BLUE,
                    x.clone(),
                    sc(&sph[k], k),
                ));
                let name = if scaled {
                    format!("{f} / {}", num(scale[k]))
                } else {
                    f.to_string()
                };
                panels.push(Panel {
                    title: if zoom {
                        format!("{name}, contact ± {CONTACT_HALF}")
                    } else {
                        name.clone()
                    },
                    x_desc: "x".into(),
                    y_desc: name,
                    x_range: Some(if zoom {
                        (wp.contact - CONTACT_HALF, wp.contact + CONTACT_HALF)
                    } else {
                        (case.domain.min[0], case.domain.max[0])
                    }),
                    series,
                });
            }
        }
        let title = format!("{} at t = {}", spec.label, num(t));
        let svg = plot::line_figure(&title, &panels, 4)?;
        let mut csv = Csv::new(&["series", "x", "rho", "u", "p", "e"]);
        for i in 0..ex_x.len() {
            csv.row(
                "exact",
                &[ex_x[i], ex_f[0][i], ex_f[1][i], ex_f[2][i], ex_f[3][i]],
            );
        }
        if let Some(g) = grid {
            for i in 0..g.x.len() {
                csv.row("grid", &[g.x[i], g.rho[i], g.u[i], g.p[i], g.e[i]]);
            }
        }
        for i in 0..x.len() {
            csv.row("sph", &[x[i], sph[0][i], sph[1][i], sph[2][i], sph[3][i]]);
        }
        let caption = format!(
            "{title}: SPH (points), exact (line){}; top row the tube, bottom row the contact at x = {:.4} ± {CONTACT_HALF}.{}",
            if grid.is_some() {
                ", grid reference (dashed)"
            } else {
                " (grid reference not available)"
            },
            wp.contact,
            if scaled {
                " Each field divided by the maximum of its exact |value| (as the study plots it); the CSV holds the unscaled values."
            } else {
                ""
            }
        );
        figures.push_str(&format!("### {}\n\n", spec.label));
        figures.push_str(&ctx.figure(
            &format!("tube_{}", spec.key.replace('-', "_")),
            &caption,
            &svg,
            csv.text(),
        )?);
    }

    md.push_str(
        "400 particles on [0, 1] (one at the middle of each of 400 intervals, `m_i = rho0_i dx`), \
         eta = 1.2, grad-h on, the cases `cases/air-air.toml` (constant dt = 1e-4, mass flux \
         alpha_rho = 0.5, beta_rho = 1, conductivity alpha_e = 0.5, beta_e = 1) and \
         `cases/liquid-gas.toml` (dt = 1e-7, conductivity off).\n\n",
    );
    let _ = writeln!(
        md,
        "**The liquid-gas tube is compared at t = 1.5e-4, not at the study's t = 0.0023.** The \
         liquid's sound speed is {:.0}, so the left rarefaction's head reaches x = 0 at \
         t = {:.3e}; by t = 0.0023 every wave has crossed [0, 1] and reflected from the ends \
         many times, and no unbounded Riemann solution describes the tube: the study's figure 3 \
         cannot be the exact solution it is compared with. At t = 1.5e-4 all four waves are \
         inside [0, 1]. (`cases/liquid-gas-walled.toml` runs the wall-bounded tube to 0.0023.)\n",
        lg_c_left, lg_valid_until
    );
    md.push_str(&figures);

    md.push_str("### Errors against the exact solution\n\n");
    let mut t = Table::new(&[
        "run",
        "L1 kind",
        "rho",
        "u",
        "p",
        "e",
        "numpy L1(rho)",
        "L1(rho) vs grid",
        "shock [spacings]",
        "contact [spacings]",
        "p - p* at contact: max / min",
    ]);
    t.right[1] = false;
    for m in &measures {
        t.row(vec![
            m.label.clone(),
            if m.scaled {
                "scaled by max"
            } else {
                "absolute"
            }
            .into(),
            num(m.l1[0]),
            num(m.l1[1]),
            num(m.l1[2]),
            num(m.l1[3]),
            m.numpy_l1_rho.map_or("".into(), num),
            m.l1_rho_grid.map_or("not available".into(), num),
            m.right_shock.map_or("n/a".into(), signed),
            m.contact.map_or("n/a".into(), signed),
            format!(
                "{} / {} ({} / {} of p*)",
                signed(m.p_contact.max_diff),
                signed(m.p_contact.min_diff),
                signed(m.p_contact.max_diff / m.p_star),
                signed(m.p_contact.min_diff / m.p_star)
            ),
        ]);
    }
    md.push_str(&t.markdown());
    md.push_str(&format!(
        "\nL1: mean |SPH - exact| over the 400 fluid particles (liquid-gas: divided by the maximum \
         of each exact |field|). *numpy L1(rho)*: the direct numpy transcription of `scheme.md` \
         reported in `benchmarks.md`, for a cross-check. Shock and contact: SPH minus exact \
         position in particle spacings (positive: ahead), where p crosses the mean of its two \
         sides and rho the mean of the two star densities. Contact window: the exact contact \
         ± {CONTACT_HALF}, cut to the midpoints towards the neighbouring waves.\n\n"
    ));
    md.push_str("### The grid reference against the exact solution\n\n");
    let mut g = Table::new(&[
        "case",
        "cells/unit",
        "L1 kind",
        "rho",
        "u",
        "p",
        "e",
        "wall s",
    ]);
    g.right[2] = false;
    if grid_rows.is_empty() {
        g.row(vec!["(grid reference not available)".into()]);
    }
    for (name, l1, scaled, wall, valid) in &grid_rows {
        g.row(vec![
            format!("{name}{}", if *valid { "" } else { " (exact not valid)" }),
            cells.to_string(),
            if *scaled { "scaled by max" } else { "absolute" }.into(),
            num(l1[0]),
            num(l1[1]),
            num(l1[2]),
            num(l1[3]),
            format!("{wall:.1}"),
        ]);
    }
    md.push_str(&g.markdown());
    for (file, g) in &grids {
        if let Err(e) = g {
            let _ = writeln!(md, "\nGrid reference of `{file}`: not available ({e}).");
        }
    }
    md.push('\n');

    let findings = findings(&measures);
    Ok(Section {
        markdown: md,
        findings,
        json: serde_json::json!({ "runs": measures, "grid_cells_per_unit": cells }),
    })
}

fn findings(m: &[Measures]) -> Vec<Finding> {
    let get = |k: &str| m.iter().find(|x| x.key == k);
    let mut out = Vec::new();
    let section = "1D";
    let hump = |w: &WindowStats, p_star: f64| {
        let (up, down) = (w.max_diff / p_star, -w.min_diff / p_star);
        (up, down, up >= down)
    };
    if let Some(a) = get("air-air") {
        let ok = a.l1[0] < 4e-3 && a.right_shock.is_some_and(|s| s.abs() <= 1.5);
        out.push(Finding {
            section: section.into(),
            claim: "Air-air: SPH matches the exact solution.".into(),
            measured: format!(
                "L1(rho) = {} (numpy transcription 2.7e-3), shock {} spacings, contact {} spacings",
                num(a.l1[0]),
                a.right_shock.map_or("n/a".into(), signed),
                a.contact.map_or("n/a".into(), signed)
            ),
            verdict: if ok {
                Verdict::Reproduced
            } else {
                Verdict::Partly
            },
        });
        let (up, down, is_hump) = hump(&a.p_contact, a.p_star);
        out.push(Finding {
            section: section.into(),
            claim: "Air-air: the pressure shows a small continuous hump at the contact instead of a spike.".into(),
            measured: format!(
                "p - p* within ± {CONTACT_HALF} of the contact: up to {} and down to {} of p*: a {}",
                signed(up),
                signed(-down),
                if is_hump { "hump" } else { "dip" }
            ),
            verdict: if is_hump { Verdict::Reproduced } else { Verdict::Partly },
        });
        if let Some(nf) = get("air-air-noflux") {
            let ratio = nf.p_contact.max_abs_diff / a.p_contact.max_abs_diff;
            out.push(Finding {
                section: section.into(),
                claim: "Air-air without the mass flux: singular spikes at the contact.".into(),
                measured: format!(
                    "largest |p - p*| at the contact {} without, {} with the mass flux (x{})",
                    num(nf.p_contact.max_abs_diff),
                    num(a.p_contact.max_abs_diff),
                    num(ratio)
                ),
                verdict: if ratio >= 2.0 {
                    Verdict::Reproduced
                } else if ratio > 1.0 {
                    Verdict::Partly
                } else {
                    Verdict::Refuted
                },
            });
        }
    }
    if let Some(l) = get("liquid-gas") {
        let ahead = l.right_shock;
        out.push(Finding {
            section: section.into(),
            claim: "Liquid-gas: rarefaction and shock captured; the SPH shock tends to run ahead of the exact one.".into(),
            measured: format!(
                "scaled L1(rho) = {} (numpy 1.0e-2), L1(p) = {}; shock {} spacings",
                num(l.l1[0]),
                num(l.l1[2]),
                ahead.map_or("n/a".into(), signed)
            ),
            verdict: match ahead {
                Some(s) if s > 0.0 => Verdict::Reproduced,
                Some(_) => Verdict::Refuted,
                None => Verdict::NotMeasured,
            },
        });
        let (up, down, is_hump) = hump(&l.p_contact, l.p_star);
        out.push(Finding {
            section: section.into(),
            claim: "Liquid-gas: a pressure hump at the contact, as in air-air.".into(),
            measured: format!(
                "p - p* within ± {CONTACT_HALF} of the contact: up to {} and down to {} of p* \
                 (p - p* peaks at {} of the liquid's initial pressure): a {}",
                signed(up),
                signed(-down),
                num(l.p_contact.max_diff / l.p_left),
                if !is_hump {
                    "dip"
                } else if up > 1.0 {
                    "spike, not a small hump"
                } else {
                    "hump"
                }
            ),
            // A peak many times p* is there, but it is a spike more than a hump.
            verdict: if is_hump && up <= 1.0 {
                Verdict::Reproduced
            } else {
                Verdict::Partly
            },
        });
    }
    out
}
