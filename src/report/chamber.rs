//! Sections 2 and 3: the 2D air-air shock chamber (the study's figures 4 to 7) against the
//! grid reference, and the numbers that judge the study's 2D findings.

use std::fmt::Write as _;

use rayon::prelude::*;
use serde::Serialize;

use super::measure::{self, Shock, WindowStats};
use super::plot::{self, Mark, Panel, Raster, RasterPanel, Series};
use super::table::{Csv, Table, num, signed};
use super::{Ctx, Finding, Section, Verdict};
use crate::frames::axis_indices;
use crate::grid::{self, Grid2D};
use crate::sph::Snapshot;

const CASE_FILE: &str = "chamber-air-air.toml";
/// Half width of the window around the reference contact where kinks are measured.
const CONTACT_HALF: f64 = 0.1;
/// The window "just left of the contact": `[contact - LEFT.0, contact - LEFT.1]`.
const LEFT: (f64, f64) = (0.25, 0.05);
/// Gap kept from the contact and the shock in the shocked-shell window.
const SHELL_GAP: f64 = 0.05;
/// How far inside the shock front its post-shock pressure is looked for.
const SHOCK_BEHIND: f64 = 0.1;
/// The plane figure shows `[-PLANE_HALF, PLANE_HALF]^2` on `PLANE_PIXELS` pixels a side.
const PLANE_HALF: f64 = 2.0;
const PLANE_PIXELS: usize = 256;
/// Fields compared in 2D, as the study plots them.
const FIELDS: [&str; 3] = ["rho", "p", "e"];

/// Resolutions (particles per unit length) and end time.
struct Plan {
    res: [i64; 3],
    t_end: f64,
}

fn plan(quick: bool) -> Plan {
    if quick {
        // 16, 24 and 32 put region faces between particles with cells laid from -3.
        Plan {
            res: [16, 24, 32],
            t_end: 0.25,
        }
    } else {
        Plan {
            res: [25, 50, 100],
            t_end: 0.5,
        }
    }
}

/// The variants run at the middle resolution, beside the base case.
const VARIANTS: [(&str, &str, &[&str]); 5] = [
    ("arho0", "alpha_rho = 0", &["scheme.alpha_rho=0.0"]),
    ("arho1", "alpha_rho = 1.0", &["scheme.alpha_rho=1.0"]),
    (
        "cond",
        "conductivity alpha_e = 0.1, beta_e = 0.2",
        &["scheme.alpha_e=0.1", "scheme.beta_e=0.2"],
    ),
    (
        "noflux",
        "no mass flux (alpha_rho = beta_rho = 0)",
        &["scheme.alpha_rho=0.0", "scheme.beta_rho=0.0"],
    ),
    (
        "energy",
        "mass flux in the energy equation, alpha_rho = 1.0",
        &["scheme.mass_flux_in_energy=true", "scheme.alpha_rho=1.0"],
    ),
];

/// Progress jobs of this section: the grid reference and the runs.
pub const JOBS: usize = 1 + 3 + VARIANTS.len();

/// The grid reference and what is read off its x semi-axis.
struct Reference {
    grid: Grid2D,
    x: Vec<f64>,
    /// rho, u, p, e at `(x, 0)`.
    f: [Vec<f64>; 4],
    shock: Option<Shock>,
    contact: Option<f64>,
    how: String,
}

impl Reference {
    /// rho, p, e of the reference profile.
    fn field(&self, k: usize) -> &[f64] {
        &self.f[[0, 2, 3][k]]
    }
}

/// SPH along the x semi-axis (the lattice row on or just above it), and the reference at the
/// particles' positions.
struct Axis {
    x: Vec<f64>,
    y: Vec<f64>,
    /// rho, u, p, e.
    f: [Vec<f64>; 4],
    /// rho, p, e of the reference at `(x_i, y_i)`.
    at: Option<[Vec<f64>; 3]>,
}

impl Axis {
    fn field(&self, k: usize) -> &[f64] {
        &self.f[[0, 2, 3][k]]
    }
}

/// The numbers of one chamber run.
#[derive(Debug, Clone, Serialize)]
struct Measures {
    key: String,
    label: String,
    per_unit_length: i64,
    /// Mean |SPH - reference| of rho, p, e along the semi-axis.
    l1_axis: [f64; 3],
    /// The same over every fluid particle of the plane (`grid::compare_2d`).
    l1_plane: [f64; 3],
    shock_x: Option<f64>,
    /// SPH minus reference shock position, in SPH spacings.
    shock_offset: Option<f64>,
    contact_rho: WindowStats,
    contact_p: WindowStats,
    /// rho, p, e just left of the contact.
    left: [WindowStats; 3],
    /// p between the contact and the shock.
    shell_p: Option<WindowStats>,
}

struct Run {
    key: String,
    label: String,
    per_unit_length: i64,
    axis: Axis,
    measures: Option<Measures>,
}

fn axis_of(s: &Snapshot, dx: f64, reference: Option<&Reference>) -> Axis {
    let idx = axis_indices(s, dx);
    let pick = |v: &[f64]| idx.iter().map(|&i| v[i]).collect::<Vec<f64>>();
    let (x, y) = (pick(&s.x), pick(&s.y));
    let at = reference.map(|r| {
        let smp: Vec<[f64; 5]> = x
            .iter()
            .zip(&y)
            .map(|(a, b)| r.grid.sample(*a, *b))
            .collect();
        [0, 3, 4].map(|k| smp.iter().map(|v| v[k]).collect::<Vec<f64>>())
    });
    Axis {
        x,
        y,
        f: [pick(&s.rho), pick(&s.u), pick(&s.p), pick(&s.e)],
        at,
    }
}

fn measures_of(
    key: &str,
    label: &str,
    res: i64,
    dx: f64,
    s: &Snapshot,
    a: &Axis,
    r: &Reference,
) -> Option<Measures> {
    let at = a.at.as_ref()?;
    let contact = r.contact?;
    let l1_axis = [0, 1, 2].map(|k| measure::l1(a.field(k), &at[k]));
    let fluid: Vec<bool> = s.boundary.iter().map(|b| !b).collect();
    let cmp = grid::compare_2d(&s.x, &s.y, &s.rho, &s.p, &s.e, &fluid, &r.grid, dx);
    let shock_x = r
        .shock
        .and_then(|sh| measure::outermost_crossing(&a.x, a.field(1), sh.level));
    let stats = |k: usize, lo: f64, hi: f64| {
        measure::window_stats(&a.x, a.field(k), &at[k], &r.x, r.field(k), lo, hi)
    };
    let (clo, chi) = (contact - CONTACT_HALF, contact + CONTACT_HALF);
    Some(Measures {
        key: key.to_string(),
        label: label.to_string(),
        per_unit_length: res,
        l1_axis,
        l1_plane: [cmp.plane.rho, cmp.plane.p, cmp.plane.e],
        shock_x,
        shock_offset: match (shock_x, r.shock) {
            (Some(x), Some(sh)) => Some((x - sh.x) / dx),
            _ => None,
        },
        contact_rho: stats(0, clo, chi),
        contact_p: stats(1, clo, chi),
        left: [0, 1, 2].map(|k| stats(k, contact - LEFT.0, contact - LEFT.1)),
        shell_p: r
            .shock
            .map(|sh| stats(1, contact + SHELL_GAP, sh.x - SHELL_GAP)),
    })
}

/// The grid reference of `case` on the quarter domain (the whole one if the case is not
/// symmetric), from the cache or computed.
fn reference(ctx: &mut Ctx, case: &crate::case::Case, cells: usize) -> Result<Reference, String> {
    let quarter = grid::quarter_problem(case).is_none();
    let t_end = case.time.t_end;
    let bar = ctx.bar.clone();
    let mut tick = |t: f64| {
        bar.set_message(format!(
            "report: grid reference, {cells} cells/unit, t = {t:.3} of {t_end}"
        ))
    };
    let c = grid::cached_2d_with(&grid::cache_dir(), case, cells, quarter, &mut tick)
        .map_err(|e| format!("{e:#}"))?;
    let g = c.grid;
    let how = format!(
        "{cells} cells per unit length, {} x {} cells on {}, {} steps, computed in {:.1} s{}",
        g.nx,
        g.ny,
        if g.quarter {
            "the quarter x, y >= 0 with mirror walls on the axes"
        } else {
            "the whole domain"
        },
        g.info.steps,
        g.info.wall_s,
        if c.hit {
            format!(" (read from the cache {})", c.path.display())
        } else {
            String::new()
        }
    );
    let (x, f) = g.axis_profile();
    let shock = measure::shock_of(&x, &f[2], SHOCK_BEHIND);
    let contact = measure::contact_of(
        &x,
        &f[0],
        &f[2],
        3,
        0.45,
        shock.map_or(f64::INFINITY, |s| s.x - 0.05),
    );
    Ok(Reference {
        grid: g,
        x,
        f,
        shock,
        contact,
        how,
    })
}

/// SPH values on the plane's pixels: the mean of the fluid particles inside a pixel, else the
/// nearest fluid particle within its smoothing length, else blank. rho, p, e.
fn sph_rasters(s: &Snapshot, half: f64, n: usize) -> [Raster; 3] {
    let d = 2.0 * half / n as f64;
    let fluid: Vec<usize> = (0..s.len())
        .filter(|&i| !s.boundary[i] && s.x[i].abs() <= half + 0.5 && s.y[i].abs() <= half + 0.5)
        .collect();
    let fields = [&s.rho, &s.p, &s.e];
    let mut sum = vec![[0.0f64; 3]; n * n];
    let mut count = vec![0u32; n * n];
    for &i in &fluid {
        let (fx, fy) = ((s.x[i] + half) / d, (s.y[i] + half) / d);
        if fx >= 0.0 && fy >= 0.0 && fx < n as f64 && fy < n as f64 {
            let k = fy as usize * n + fx as usize;
            for f in 0..3 {
                sum[k][f] += fields[f][i];
            }
            count[k] += 1;
        }
    }
    // Buckets no smaller than the largest h, so that the particles within h of a point are
    // in its bucket or the eight around it.
    let hmax = fluid.iter().map(|&i| s.h[i]).fold(d, f64::max);
    let lo = -half - 0.5;
    let nb = ((2.0 * (half + 0.5)) / hmax).ceil().max(1.0) as usize;
    let bucket = |v: f64| (((v - lo) / hmax).floor().max(0.0) as usize).min(nb - 1);
    let mut buckets: Vec<Vec<usize>> = vec![Vec::new(); nb * nb];
    for &i in &fluid {
        buckets[bucket(s.y[i]) * nb + bucket(s.x[i])].push(i);
    }
    let values: Vec<[f64; 3]> = (0..n * n)
        .into_par_iter()
        .map(|k| {
            if count[k] > 0 {
                return sum[k].map(|v| v / count[k] as f64);
            }
            let (px, py) = (
                -half + ((k % n) as f64 + 0.5) * d,
                -half + ((k / n) as f64 + 0.5) * d,
            );
            let (bx, by) = (bucket(px), bucket(py));
            let mut best: Option<(f64, usize)> = None;
            for jy in by.saturating_sub(1)..=(by + 1).min(nb - 1) {
                for jx in bx.saturating_sub(1)..=(bx + 1).min(nb - 1) {
                    for &i in &buckets[jy * nb + jx] {
                        let r2 = (s.x[i] - px).powi(2) + (s.y[i] - py).powi(2);
                        if r2 < s.h[i] * s.h[i] && best.is_none_or(|(b, _)| r2 < b) {
                            best = Some((r2, i));
                        }
                    }
                }
            }
            match best {
                Some((_, i)) => [fields[0][i], fields[1][i], fields[2][i]],
                None => [f64::NAN; 3],
            }
        })
        .collect();
    [0, 1, 2].map(|f| Raster {
        nx: n,
        ny: n,
        x: (-half, half),
        y: (-half, half),
        values: values.iter().map(|v| v[f]).collect(),
    })
}

/// The reference sampled at the pixel centres: rho, p, e.
fn reference_rasters(g: &Grid2D, half: f64, n: usize) -> [Raster; 3] {
    let d = 2.0 * half / n as f64;
    let v: Vec<[f64; 5]> = (0..n * n)
        .into_par_iter()
        .map(|k| {
            g.sample(
                -half + ((k % n) as f64 + 0.5) * d,
                -half + ((k / n) as f64 + 0.5) * d,
            )
        })
        .collect();
    [0, 3, 4].map(|f| Raster {
        nx: n,
        ny: n,
        x: (-half, half),
        y: (-half, half),
        values: v.iter().map(|s| s[f]).collect(),
    })
}

fn finite_range<'a>(rs: impl Iterator<Item = &'a Raster>) -> (f64, f64) {
    let (a, b) = rs
        .flat_map(|r| r.values.iter().copied())
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if a <= b { (a, b) } else { (0.0, 1.0) }
}

/// Figure 4: SPH over the plane beside the reference, one colour scale a field.
fn plane_figure(
    ctx: &mut Ctx,
    s: &Snapshot,
    res: i64,
    r: Option<&Reference>,
) -> anyhow::Result<String> {
    let sph = sph_rasters(s, PLANE_HALF, PLANE_PIXELS);
    let refr = r.map(|r| reference_rasters(&r.grid, PLANE_HALF, PLANE_PIXELS));
    let mut panels = Vec::new();
    for (k, f) in FIELDS.iter().enumerate() {
        let range = finite_range(std::iter::once(&sph[k]).chain(refr.as_ref().map(|v| &v[k])));
        panels.push(RasterPanel {
            title: format!("SPH {f}, {res} per unit"),
            raster: sph[k].clone(),
            range,
        });
    }
    if let Some(rr) = &refr {
        for (k, f) in FIELDS.iter().enumerate() {
            panels.push(RasterPanel {
                title: format!("grid reference {f}"),
                raster: rr[k].clone(),
                range: panels[k].range,
            });
        }
    }
    let title = format!(
        "Air-air shock chamber at t = {}: SPH (top) and grid reference (bottom)",
        num(s.t)
    );
    let svg = plot::raster_figure(&title, &panels, 3)?;
    let mut csv = Csv::new(&[
        "x", "y", "rho_sph", "p_sph", "e_sph", "rho_ref", "p_ref", "e_ref",
    ]);
    let r0 = &sph[0];
    for j in 0..r0.ny {
        for i in 0..r0.nx {
            let k = j * r0.nx + i;
            let g = |f: usize| refr.as_ref().map_or(f64::NAN, |v| v[f].values[k]);
            csv.numbers(&[
                r0.xc(i),
                r0.yc(j),
                sph[0].values[k],
                sph[1].values[k],
                sph[2].values[k],
                g(0),
                g(1),
                g(2),
            ]);
        }
    }
    let caption = format!(
        "Figure 4 rerun: rho, p, e over [-{PLANE_HALF}, {PLANE_HALF}]^2 at {res} particles per unit length \
         (top){}. SPH is shown on a {PLANE_PIXELS} x {PLANE_PIXELS} raster (each pixel the mean of \
         the particles inside it, else the nearest particle within its smoothing length, else \
         grey), not as {} separate dots; each column shares one colour scale.",
        if refr.is_some() {
            " and the grid reference sampled at the pixel centres (bottom)"
        } else {
            " (grid reference not available)"
        },
        s.boundary.iter().filter(|b| !**b).count()
    );
    ctx.figure("chamber_plane", &caption, &svg, csv.text())
}

/// A figure of semi-axis profiles: rho, p, e over the semi-axis, then around the contact.
fn axis_figure(
    ctx: &mut Ctx,
    name: &str,
    title: &str,
    caption: &str,
    runs: &[&Run],
    r: Option<&Reference>,
) -> anyhow::Result<String> {
    let x_max = 2.5;
    let mut panels = Vec::new();
    let zooms: Vec<Option<(f64, f64)>> = match r.and_then(|r| r.contact) {
        Some(c) => vec![None, Some((c - 0.35, c + 0.15))],
        None => vec![None],
    };
    for zoom in &zooms {
        for (k, f) in FIELDS.iter().enumerate() {
            let mut series = Vec::new();
            if let Some(r) = r {
                series.push(Series::new(
                    &format!("grid reference, {} cells/unit", r.grid.info.cells_per_unit),
                    Mark::Line,
                    plot::INK,
                    r.x.clone(),
                    r.field(k).to_vec(),
                ));
            }
            for (n, run) in runs.iter().enumerate() {
                series.push(Series::new(
                    &run.label,
                    Mark::Points,
                    plot::SPH_COLOURS[n % plot::SPH_COLOURS.len()],
                    run.axis.x.clone(),
                    run.axis.field(k).to_vec(),
                ));
            }
            panels.push(Panel {
                title: match zoom {
                    Some((a, b)) => format!("{f} around the contact, x in [{a:.2}, {b:.2}]"),
                    None => format!("{f} along the +x semi-axis"),
                },
                x_desc: "x".into(),
                y_desc: f.to_string(),
                x_range: Some(zoom.unwrap_or((0.0, x_max))),
                series,
            });
        }
    }
    let svg = plot::line_figure(title, &panels, 3)?;
    let mut csv = Csv::new(&["series", "x", "y", "rho", "u", "p", "e"]);
    if let Some(r) = r {
        for i in 0..r.x.len() {
            csv.row(
                "reference",
                &[r.x[i], 0.0, r.f[0][i], r.f[1][i], r.f[2][i], r.f[3][i]],
            );
        }
    }
    for run in runs {
        let a = &run.axis;
        for i in 0..a.x.len() {
            csv.row(
                &run.key,
                &[a.x[i], a.y[i], a.f[0][i], a.f[1][i], a.f[2][i], a.f[3][i]],
            );
        }
    }
    ctx.figure(name, caption, &svg, csv.text())
}

pub fn run(ctx: &mut Ctx, cells: usize) -> anyhow::Result<Section> {
    let plan = plan(ctx.quick);
    let mid = plan.res[1];
    let base_overrides = |res: i64| -> Vec<String> {
        vec![
            // The report computes its own reference, once for every run.
            "reference.kind=\"none\"".into(),
            format!("resolution.per_unit_length={res}"),
            format!("time.t_end={:?}", plan.t_end),
        ]
    };
    let case0 = ctx.load(CASE_FILE, &base_overrides(mid))?;
    ctx.bar.set_message("report: grid reference of the chamber");
    let reference = reference(ctx, &case0, cells);
    ctx.bar.inc(1);
    match &reference {
        Ok(r) => ctx.say(&format!("  grid reference: {}", r.how)),
        Err(e) => ctx.say(&format!("  grid reference: not available: {e}")),
    }
    let rf = reference.as_ref().ok();

    // Cheap runs first: the coarse and middle resolutions, the variants, then the finest.
    let mut jobs: Vec<(String, String, i64, Vec<String>)> = Vec::new();
    for &res in &plan.res[..2] {
        jobs.push((format!("res{res}"), base_label(res), res, Vec::new()));
    }
    for (key, label, o) in VARIANTS {
        jobs.push((
            key.to_string(),
            format!("{label} ({mid} per unit)"),
            mid,
            o.iter().map(|s| s.to_string()).collect(),
        ));
    }
    let fine = plan.res[2];
    jobs.push((format!("res{fine}"), base_label(fine), fine, Vec::new()));
    let mut runs: Vec<Run> = Vec::new();
    let mut plane_md = String::new();
    for (key, label, res, extra) in jobs {
        let mut o = base_overrides(res);
        o.extend(extra);
        let case = ctx.load(CASE_FILE, &o)?;
        let dx = case.dx();
        let out = ctx.run(
            &format!("chamber-{key}"),
            &format!("chamber: {label}"),
            &case,
            &o,
        )?;
        let s = &out.snapshot;
        let label = super::labelled(&label, &out);
        let axis = axis_of(s, dx, rf);
        let measures = rf.and_then(|r| measures_of(&key, &label, res, dx, s, &axis, r));
        if res == fine {
            plane_md = plane_figure(ctx, s, res, rf)?;
        }
        runs.push(Run {
            key,
            label,
            per_unit_length: res,
            axis,
            measures,
        });
    }
    let find = |k: &str| runs.iter().find(|r| r.key == k);
    let res_runs: Vec<&Run> = plan
        .res
        .iter()
        .filter_map(|r| find(&format!("res{r}")))
        .collect();
    let base = find(&format!("res{mid}"));

    let mut md = String::from("## 2. Two-dimensional shock chamber, air-air\n\n");
    let _ = writeln!(
        md,
        "`cases/{CASE_FILE}`: the high state (rho 1, p 1) in |x|, |y| < 0.5, the low state \
         (rho 0.125, p 0.1) around it, fluid in |x|, |y| < 2.5, boundary particles (held at \
         rest) out to 3; mass flux alpha_rho = 0.5, beta_rho = 1, conductivity off, eta = 1.2, \
         varying dt (Courant 0.3); to t = {}. Resolutions {}, {} and {} particles per unit \
         length (lattice anchor `auto`: cells from -3 where that puts the square's faces between \
         particles, else centred on the origin); the variants at {mid}.\n",
        num(plan.t_end),
        plan.res[0],
        plan.res[1],
        plan.res[2]
    );
    match &reference {
        Ok(r) => {
            let _ = writeln!(
                md,
                "**Reference**: the grid (ALE-type) solver of `src/grid/`, {}. On its x \
                 semi-axis the shock is at x = {} (where p crosses {} = ({} + {})/2) and the \
                 contact at x = {} (largest jump of ln rho not matched by ln p).\n",
                r.how,
                r.shock.map_or("n/a".into(), |s| num(s.x)),
                r.shock.map_or("n/a".into(), |s| num(s.level)),
                r.shock.map_or("n/a".into(), |s| num(s.pre)),
                r.shock.map_or("n/a".into(), |s| num(s.post)),
                r.contact.map_or("n/a".into(), num)
            );
        }
        Err(e) => {
            let _ = writeln!(
                md,
                "**Reference: not available** ({e}). The figures show SPH alone and the tables have no reference columns.\n"
            );
        }
    }
    md.push_str("### Fields over the plane (figure 4)\n\n");
    md.push_str(&plane_md);
    md.push_str("### Convergence along the x semi-axis (figure 5)\n\n");
    md.push_str(&axis_figure(
        ctx,
        "chamber_convergence",
        &format!("Chamber at t = {}: SPH at three resolutions along +x", num(plan.t_end)),
        "Figure 5 rerun: SPH particles of the lattice row on or just above the +x semi-axis at each resolution, and the grid reference along y = 0; bottom row: around the reference contact.",
        &res_runs,
        rf,
    )?);
    let sweep: Vec<&Run> = ["arho0", &format!("res{mid}"), "arho1"]
        .iter()
        .filter_map(|k| find(k))
        .collect();
    md.push_str("### The mass-flux coefficient alpha_rho (figure 6)\n\n");
    md.push_str(&axis_figure(
        ctx,
        "chamber_alpha_rho",
        &format!("Chamber at t = {}, {mid} per unit: alpha_rho = 0, 0.5, 1.0", num(plan.t_end)),
        &format!("Figure 6 rerun: alpha_rho in {{0, 0.5, 1.0}} with beta_rho = 1 at {mid} particles per unit length (the {mid}-per-unit base run is alpha_rho = 0.5)."),
        &sweep,
        rf,
    )?);
    let cond: Vec<&Run> = [&format!("res{mid}") as &str, "cond"]
        .iter()
        .filter_map(|k| find(k))
        .collect();
    md.push_str("### Artificial conductivity (figure 7)\n\n");
    md.push_str(&axis_figure(
        ctx,
        "chamber_conductivity",
        &format!("Chamber at t = {}, {mid} per unit: conductivity off and alpha_e = 0.1, beta_e = 0.2", num(plan.t_end)),
        "Figure 7 rerun: the base case (mass flux alpha_rho = 0.5, beta_rho = 1, no conductivity) and the same with conductivity alpha_e = 0.1, beta_e = 0.2.",
        &cond,
        rf,
    )?);
    let more: Vec<&Run> = [&format!("res{mid}") as &str, "noflux", "energy"]
        .iter()
        .filter_map(|k| find(k))
        .collect();
    md.push_str("### Two more variants the study describes\n\n");
    md.push_str(&axis_figure(
        ctx,
        "chamber_mass_flux_variants",
        &format!("Chamber at t = {}, {mid} per unit: no mass flux; mass flux in the energy equation", num(plan.t_end)),
        "Without the mass flux (alpha_rho = beta_rho = 0), and with the mass-flux term carried into the energy equation at alpha_rho = 1.0 (the study: 'captures the correct magnitude at the expense of mispredicting the location of the shock').",
        &more,
        rf,
    )?);

    let ms: Vec<&Measures> = runs.iter().filter_map(|r| r.measures.as_ref()).collect();
    md.push_str(&tables(&runs, &plan));
    let findings = findings(&runs, &plan, rf.is_some());
    Ok(Section {
        markdown: md,
        findings,
        json: serde_json::json!({
            "t_end": plan.t_end,
            "resolutions": plan.res,
            "reference": rf.map(|r| serde_json::json!({
                "how": r.how,
                "cells_per_unit": r.grid.info.cells_per_unit,
                "quarter": r.grid.quarter,
                "shock": r.shock,
                "contact": r.contact,
                "drift": r.grid.info.conservation.drift(),
            })),
            "runs": ms,
            "base": base.map(|b| b.key.clone()),
        }),
    })
}

/// The label of a base run (mass flux alpha_rho = 0.5, beta_rho = 1, no conductivity).
fn base_label(res: i64) -> String {
    format!("SPH {res} per unit (base, alpha_rho = 0.5)")
}

fn na() -> String {
    "not available".into()
}

fn tables(runs: &[Run], plan: &Plan) -> String {
    let mut md = String::from("## 3. The study's 2D findings, measured\n\n");
    let find = |k: &str| runs.iter().find(|r| r.key == k);
    let mid = plan.res[1];
    md.push_str("### Convergence toward the reference along the x semi-axis\n\n");
    let mut t = Table::new(&[
        "per unit",
        "axis particles",
        "L1 rho",
        "L1 p",
        "L1 e",
        "order rho",
        "order p",
        "order e",
        "plane L1 rho",
        "plane L1 p",
        "plane L1 e",
    ]);
    let mut prev: Option<(&Run, &Measures)> = None;
    for res in plan.res {
        let Some(run) = find(&format!("res{res}")) else {
            continue;
        };
        let mut row = vec![res.to_string(), run.axis.x.len().to_string()];
        match &run.measures {
            Some(m) => {
                row.extend(m.l1_axis.iter().map(|v| num(*v)));
                for k in 0..3 {
                    row.push(match prev {
                        Some((pr, pm)) => num(measure::observed_order(
                            pm.l1_axis[k],
                            m.l1_axis[k],
                            pr.per_unit_length as f64,
                            res as f64,
                        )),
                        None => String::new(),
                    });
                }
                row.extend(m.l1_plane.iter().map(|v| num(*v)));
                prev = Some((run, m));
            }
            None => row.extend((0..9).map(|_| na())),
        }
        t.row(row);
    }
    md.push_str(&t.markdown());
    md.push_str(
        "\nL1: mean |SPH - reference| of the semi-axis row's particles, the reference sampled at \
         each particle's (x, y); *order*: log(L1 coarser / L1 finer) / log(resolution ratio) \
         against the row above; *plane*: over every fluid particle (`grid::compare_2d`).\n\n",
    );

    md.push_str("### Shock position, contact kinks and the fields left of the contact\n\n");
    let mut t = Table::new(&[
        "run",
        "shock x",
        "shock - ref [spacings]",
        "p: max abs(SPH - ref) at contact",
        "p: excess range",
        "rho: max abs(SPH - ref) at contact",
        "rho: excess range",
        "left of contact: mean SPH - ref rho / p / e",
        "relative",
        "shell: mean SPH - ref p",
    ]);
    for run in runs {
        let mut row = vec![run.label.clone()];
        match &run.measures {
            Some(m) => {
                row.push(m.shock_x.map_or("n/a".into(), num));
                row.push(m.shock_offset.map_or("n/a".into(), signed));
                row.push(num(m.contact_p.max_abs_diff));
                row.push(signed(m.contact_p.excess));
                row.push(num(m.contact_rho.max_abs_diff));
                row.push(signed(m.contact_rho.excess));
                row.push(
                    m.left
                        .iter()
                        .map(|w| signed(w.mean_diff))
                        .collect::<Vec<_>>()
                        .join(" / "),
                );
                row.push(
                    m.left
                        .iter()
                        .map(|w| format!("{:+.1} %", 100.0 * w.relative_mean_diff()))
                        .collect::<Vec<_>>()
                        .join(" / "),
                );
                row.push(m.shell_p.map_or("n/a".into(), |w| signed(w.mean_diff)));
            }
            None => row.extend((0..9).map(|_| na())),
        }
        t.row(row);
    }
    md.push_str(&t.markdown());
    let _ = write!(
        md,
        "\nShock: the outermost point where SPH p crosses the level (p_pre + p_post) / 2 read off \
         the reference (p_pre ahead of the shock, p_post the largest p within {SHOCK_BEHIND} \
         inside its front); the offset is in spacings of that run (positive: SPH ahead). \
         Contact window: the reference contact ± {CONTACT_HALF}; *max abs* is the largest \
         |SPH - reference| at the particles there, *excess range* is (max - min of SPH) minus \
         (max - min of the reference) over the window (positive: SPH adds a kink or an \
         oscillation). *Left of contact*: the window [contact - {}, contact - {}], mean SPH minus \
         reference of rho, p, e (positive: SPH overestimates), and relative to the reference's \
         mean. *Shell*: between contact + {SHELL_GAP} and shock - {SHELL_GAP}. The variants are \
         at {mid} per unit.\n\n",
        LEFT.0, LEFT.1
    );
    md
}

fn findings(runs: &[Run], plan: &Plan, have_reference: bool) -> Vec<Finding> {
    let sec = "2D";
    let m = |k: &str| {
        runs.iter()
            .find(|r| r.key == k)
            .and_then(|r| r.measures.as_ref())
    };
    let mid = plan.res[1];
    let fine = plan.res[2];
    let mut out = Vec::new();
    let not = |claim: &str| Finding {
        section: sec.into(),
        claim: claim.into(),
        measured: if have_reference {
            "the run or its measure is missing".into()
        } else {
            "grid reference not available".into()
        },
        verdict: Verdict::NotMeasured,
    };

    let claim = "SPH does not diverge as the resolution increases (25, 50, 100 per unit).";
    let ls: Vec<&Measures> = plan
        .res
        .iter()
        .filter_map(|r| m(&format!("res{r}")))
        .collect();
    if ls.len() == 3 {
        let mono: Vec<bool> = (0..3)
            .map(|k| ls[0].l1_axis[k] > ls[1].l1_axis[k] && ls[1].l1_axis[k] > ls[2].l1_axis[k])
            .collect();
        let down: Vec<bool> = (0..3)
            .map(|k| ls[2].l1_axis[k] < ls[0].l1_axis[k])
            .collect();
        let order = |k: usize| {
            measure::observed_order(
                ls[0].l1_axis[k],
                ls[2].l1_axis[k],
                plan.res[0] as f64,
                fine as f64,
            )
        };
        out.push(Finding {
            section: sec.into(),
            claim: claim.into(),
            measured: format!(
                "axis L1 rho {} → {} → {}, p {} → {} → {}, e {} → {} → {} (orders {} / {} / {} over {}..{})",
                num(ls[0].l1_axis[0]), num(ls[1].l1_axis[0]), num(ls[2].l1_axis[0]),
                num(ls[0].l1_axis[1]), num(ls[1].l1_axis[1]), num(ls[2].l1_axis[1]),
                num(ls[0].l1_axis[2]), num(ls[1].l1_axis[2]), num(ls[2].l1_axis[2]),
                num(order(0)), num(order(1)), num(order(2)), plan.res[0], fine
            ),
            verdict: if mono.iter().all(|b| *b) {
                Verdict::Reproduced
            } else if down.iter().all(|b| *b) {
                Verdict::Partly
            } else {
                Verdict::Refuted
            },
        });
    } else {
        out.push(not(claim));
    }

    let claim = "The shock position does not depend on alpha_rho (0, 0.5, 1.0).";
    let sw: Vec<(f64, &str)> = [
        ("arho0", "0"),
        (&format!("res{mid}") as &str, "0.5"),
        ("arho1", "1"),
    ]
    .iter()
    .filter_map(|(k, l)| m(k).and_then(|x| x.shock_offset).map(|s| (s, *l)))
    .collect();
    if sw.len() == 3 {
        let spread = sw.iter().map(|s| s.0).fold(f64::NEG_INFINITY, f64::max)
            - sw.iter().map(|s| s.0).fold(f64::INFINITY, f64::min);
        out.push(Finding {
            section: sec.into(),
            claim: claim.into(),
            measured: format!(
                "shock - reference: {} spacings at {mid} per unit; spread {} spacings",
                sw.iter()
                    .map(|(s, l)| format!("{} (alpha_rho {l})", signed(*s)))
                    .collect::<Vec<_>>()
                    .join(", "),
                num(spread)
            ),
            verdict: if spread <= 1.0 {
                Verdict::Reproduced
            } else if spread <= 2.0 {
                Verdict::Partly
            } else {
                Verdict::Refuted
            },
        });
    } else {
        out.push(not(claim));
    }

    // A kink is what SPH adds to the variation over the contact window (the excess range),
    // counted from zero: a window SPH smooths more than the reference has no kink.
    let kink = |w: &WindowStats| w.excess.max(0.0);
    let claim = "With alpha_rho = 0 density and pressure show strong kinks at the contact.";
    match (m("arho0"), m(&format!("res{mid}")), m("noflux")) {
        (Some(z), Some(b), nf) => {
            // Strong: present, and at least twice what alpha_rho = 0.5 leaves.
            let strong =
                |a: &WindowStats, c: &WindowStats| kink(a) > 0.0 && kink(a) >= 2.0 * kink(c);
            let (sp, sr) = (
                strong(&z.contact_p, &b.contact_p),
                strong(&z.contact_rho, &b.contact_rho),
            );
            out.push(Finding {
                section: sec.into(),
                claim: claim.into(),
                measured: format!(
                    "excess range at the contact, alpha_rho 0 vs 0.5: p {} vs {}, rho {} vs {} \
                     (largest |SPH - ref|: p {} vs {}, rho {} vs {}){}",
                    signed(z.contact_p.excess),
                    signed(b.contact_p.excess),
                    signed(z.contact_rho.excess),
                    signed(b.contact_rho.excess),
                    num(z.contact_p.max_abs_diff),
                    num(b.contact_p.max_abs_diff),
                    num(z.contact_rho.max_abs_diff),
                    num(b.contact_rho.max_abs_diff),
                    nf.map_or(String::new(), |n| format!(
                        "; with no mass flux at all (beta_rho = 0 too): p {}, rho {}",
                        signed(n.contact_p.excess),
                        signed(n.contact_rho.excess)
                    ))
                ),
                verdict: match (sp, sr) {
                    (true, true) => Verdict::Reproduced,
                    (false, false) => Verdict::Refuted,
                    _ => Verdict::Partly,
                },
            });
        }
        _ => out.push(not(claim)),
    }

    let claim =
        "Conductivity alpha_e = 0.1, beta_e = 0.2 removes the small pressure kink at the contact.";
    match (m("cond"), m(&format!("res{mid}"))) {
        (Some(c), Some(b)) => {
            let (kc, kb) = (kink(&c.contact_p), kink(&b.contact_p));
            let r = if kb > 0.0 { kc / kb } else { f64::NAN };
            out.push(Finding {
                section: sec.into(),
                claim: claim.into(),
                measured: format!(
                    "excess range of p at the contact {} with, {} without (x{}); largest |p - p_ref| {} vs {}",
                    signed(c.contact_p.excess),
                    signed(b.contact_p.excess),
                    num(r),
                    num(c.contact_p.max_abs_diff),
                    num(b.contact_p.max_abs_diff)
                ),
                verdict: if kb == 0.0 {
                    // No kink without the conductivity: nothing to remove.
                    Verdict::Refuted
                } else if r <= 0.5 {
                    Verdict::Reproduced
                } else if r < 0.9 {
                    Verdict::Partly
                } else {
                    Verdict::Refuted
                },
            });
        }
        _ => out.push(not(claim)),
    }

    let claim = "SPH overestimates all fields left of the contact (near x = 1.0).";
    match m(&format!("res{fine}")) {
        Some(f) => {
            let pos = f.left.iter().filter(|w| w.mean_diff > 0.0).count();
            let all: Vec<String> = plan
                .res
                .iter()
                .filter_map(|r| m(&format!("res{r}")).map(|x| (r, x)))
                .map(|(r, x)| {
                    format!(
                        "{r}: {}",
                        x.left
                            .iter()
                            .map(|w| format!("{:+.1} %", 100.0 * w.relative_mean_diff()))
                            .collect::<Vec<_>>()
                            .join(" / ")
                    )
                })
                .collect();
            out.push(Finding {
                section: sec.into(),
                claim: claim.into(),
                measured: format!(
                    "mean (SPH - ref) / ref of rho / p / e over [contact - {}, contact - {}]: {}",
                    LEFT.0,
                    LEFT.1,
                    all.join("; ")
                ),
                verdict: match pos {
                    3 => Verdict::Reproduced,
                    0 => Verdict::Refuted,
                    _ => Verdict::Partly,
                },
            });
        }
        None => out.push(not(claim)),
    }

    let claim = "SPH overestimates the high pressure downstream of the contact (figure 4).";
    match m(&format!("res{fine}")).and_then(|f| f.shell_p) {
        Some(w) => out.push(Finding {
            section: sec.into(),
            claim: claim.into(),
            measured: format!(
                "mean p - p_ref between the contact and the shock on the semi-axis at {fine}: {} ({:+.1} %)",
                signed(w.mean_diff),
                100.0 * w.relative_mean_diff()
            ),
            verdict: if w.mean_diff > 0.0 {
                Verdict::Reproduced
            } else {
                Verdict::Refuted
            },
        }),
        None => out.push(not(claim)),
    }

    let claim = "Mass flux in the energy equation with alpha_rho = 1.0 gets the magnitudes right but misplaces the shock.";
    match (m("energy"), m(&format!("res{mid}"))) {
        (Some(en), Some(b)) => {
            let mag = |x: &Measures| {
                x.left
                    .iter()
                    .map(|w| w.relative_mean_diff().abs())
                    .sum::<f64>()
                    / 3.0
            };
            let better = mag(en) < mag(b);
            let shift = match (en.shock_offset, b.shock_offset) {
                (Some(a), Some(c)) => a.abs() - c.abs(),
                _ => f64::NAN,
            };
            out.push(Finding {
                section: sec.into(),
                claim: claim.into(),
                measured: format!(
                    "mean |relative error| left of the contact {:.1} % (base {:.1} %); shock {} spacings (base {})",
                    100.0 * mag(en),
                    100.0 * mag(b),
                    en.shock_offset.map_or("n/a".into(), signed),
                    b.shock_offset.map_or("n/a".into(), signed)
                ),
                verdict: match (better, shift > 1.0) {
                    (true, true) => Verdict::Reproduced,
                    (false, false) => Verdict::Refuted,
                    _ => Verdict::Partly,
                },
            });
        }
        _ => out.push(not(claim)),
    }
    out
}
