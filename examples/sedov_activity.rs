//! How much of the Sedov blast any skipping of quiet particles must still compute (issue 18):
//! the case run twice side by side, every particle computed and with `skip_quiet`; after each
//! step, the fraction of the fluid whose state differs from the ambient one by more than `TOL`
//! (relative in `n` and `e`; `|v| > TOL c`), the fraction within one and within two supports
//! (`cutoff max(h_i, h_j)`) of a disturbed particle, the fraction inside the exact shock radius
//! R(t), and the active fraction of the skipping run. The means over the steps bound the
//! speed-up of skipping: a run must compute at least the disturbed particles and those with a
//! pair with one (their sums differ), and an exact one also those with a pair with the latter
//! (their rates take the partners' `Omega`): the particle-granular margin of two supports.
//!
//! `cargo run --release --example sedov_activity -- 100 1e-12` (per unit length, TOL). On the
//! square deposit (`cases/hard/sedov-square.toml`), where docs/speed-log.md measured it.

use std::path::Path;

use sphview::case::Case;
use sphview::sph::AnySimulation;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(per_unit), Some(tol)) =
        (args.get(1), args.get(2).and_then(|t| t.parse::<f64>().ok()))
    else {
        eprintln!("usage: sedov_activity PER_UNIT_LENGTH TOL   (e.g. 100 1e-12)");
        std::process::exit(2);
    };
    let over = vec![format!("resolution.per_unit_length={per_unit}")];
    let case = match Case::load(Path::new("cases/hard/sedov-square.toml"), &over) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let mut sims = [false, true].map(|skip| {
        let mut s = AnySimulation::new(&case).expect("the shipped case builds");
        s.set_skip_quiet(skip);
        s
    });
    let s0 = sims[0].snapshot();
    let fluid: Vec<usize> = (0..s0.x.len()).filter(|&i| !s0.boundary[i]).collect();
    let ambient = *fluid.last().expect("fluid particles");
    let (n0, e0, c0) = (s0.n[ambient], s0.e[ambient], s0.c[ambient]);
    // The case's blast: gamma 1.4, cylindrical (j = 2), rho0 = 1, E = 1.
    let blast = sphview::sedov::Sedov::new(1.4, 2, 1.0, 1.0).expect("the case's blast");
    let nf = fluid.len() as f64;
    let cutoff = case.kernel.cutoff;
    let (mut disturbed, mut inside, mut active, mut steps) = (0.0, 0.0, 0.0, 0.0);
    let (mut near1, mut near2) = (0.0, 0.0);
    println!("step,t,disturbed,within_one_support,within_two_supports,inside_r,active");
    while !sims[0].finished() {
        for s in &mut sims {
            if let Err(b) = s.step() {
                eprintln!("{b}");
                std::process::exit(3);
            }
        }
        let s = sims[0].snapshot();
        let r = blast.shock_radius(s.t);
        let (mut d, mut k) = (0usize, 0usize);
        let mut hit = vec![false; s.x.len()];
        for &i in &fluid {
            let speed = (s.u[i].powi(2) + s.v[i].powi(2)).sqrt();
            if speed > tol * c0
                || (s.n[i] / n0 - 1.0).abs() > tol
                || (s.e[i] / e0 - 1.0).abs() > tol
            {
                d += 1;
                hit[i] = true;
            }
            if (s.x[i].powi(2) + s.y[i].powi(2)).sqrt() < r {
                k += 1;
            }
        }
        let one = dilate(&s, &hit, cutoff);
        let two = dilate(&s, &one, cutoff);
        let count = |m: &[bool]| fluid.iter().filter(|&&i| m[i]).count() as f64 / nf;
        let (f1, f2) = (count(&one), count(&two));
        let a = sims[1].active() as f64 / sims[1].fluid() as f64;
        println!(
            "{},{},{},{f1},{f2},{},{}",
            s.step,
            s.t,
            d as f64 / nf,
            k as f64 / nf,
            a
        );
        (near1, near2) = (near1 + f1, near2 + f2);
        (disturbed, inside, active, steps) = (
            disturbed + d as f64 / nf,
            inside + k as f64 / nf,
            active + a,
            steps + 1.0,
        );
    }
    eprintln!(
        "Sedov at {per_unit} per unit, TOL {tol:e}, {steps} steps; mean fractions of the fluid: \
         disturbed {:.3}, within one support of them {:.3}, within two {:.3}, inside R(t) {:.3}, \
         active with skipping {:.3}",
        disturbed / steps,
        near1 / steps,
        near2 / steps,
        inside / steps,
        active / steps
    );
}

/// The marks spread to every particle with a pair with a marked one: `|x_i - x_j| <
/// cutoff max(h_i, h_j)`, the pairs found by the solver's own cell grid (`CellGrid`), with the
/// particles put into its cell order as the solver does (`moved_span`, `sorted`).
fn dilate(s: &sphview::sph::Snapshot, marked: &[bool], cutoff: f64) -> Vec<bool> {
    use sphview::sph::neighbours::{CellGrid, Extent};
    let x: Vec<glam::DVec2> = (0..s.x.len())
        .map(|i| glam::DVec2::new(s.x[i], s.y[i]))
        .collect();
    let mut grid = CellGrid::default();
    grid.build(&x, &s.h, cutoff, Extent::of(&x, &s.h));
    let order: Vec<usize> = grid.order().iter().map(|&j| j as usize).collect();
    let (xs, hs): (Vec<_>, Vec<_>) = order.iter().map(|&j| (x[j], s.h[j])).unzip();
    if let Some(span) = grid.moved_span() {
        grid.sorted(span);
    }
    assert!(grid.is_sorted());
    let mut out: Vec<bool> = order.iter().map(|&j| marked[j]).collect();
    let sorted_marks = out.clone();
    for i in 0..xs.len() {
        grid.for_each_later_run(i, |a, b| {
            for j in a..b {
                let reach = cutoff * hs[i].max(hs[j]);
                if (xs[i] - xs[j]).length_squared() < reach * reach {
                    out[j] |= sorted_marks[i];
                    out[i] |= sorted_marks[j];
                }
            }
        });
    }
    // Back to the snapshot's order.
    let mut back = vec![false; out.len()];
    for (k, &j) in order.iter().enumerate() {
        back[j] = out[k];
    }
    back
}
