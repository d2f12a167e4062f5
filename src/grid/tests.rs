//! Tests of the grid reference: accuracy against the exact Riemann solution, a uniform
//! interface, conservation, 2D self-convergence and symmetry, thread-count independence, the
//! cache.

use std::path::PathBuf;

use super::mixture::Mixture;
use super::solve::{Cons, run_1d, run_2d};
use super::*;
use crate::case::Case;
use crate::validation::exact_reference;

fn case_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("cases")
        .join(name)
}

fn load(name: &str, overrides: &[&str]) -> Case {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Case::load(&case_path(name), &o).expect("case loads")
}

/// L1 of rho against the exact solution at the cell centres (scaled by the exact maximum
/// when `scaled`).
fn l1_rho_exact(case: &Case, cells: usize, scaled: bool) -> f64 {
    let ex = exact_reference(case).unwrap().unwrap();
    let g = solve_1d(case, cells, &mut |_| {}).unwrap();
    assert!(g.t <= ex.valid_until, "the exact comparison must be valid");
    let mut s = 0.0;
    let mut max = 0.0f64;
    for (i, x) in g.x.iter().enumerate() {
        let e = ex.at(*x, g.t)[0];
        s += (g.rho[i] - e).abs();
        max = max.max(e.abs());
    }
    let l1 = s / g.x.len() as f64;
    if scaled { l1 / max } else { l1 }
}

/// Checks measured L1 errors against committed ceilings, and the observed orders.
///
/// Orders: a second-order scheme smears a contact over `~dx^(2/3) t^(1/3)` and a shock over a
/// few cells, so L1 over a Riemann problem converges at an order between 2/3 and 1; a
/// first-order remap or Lagrangian step would leave the contact at order 1/2. Pairwise orders
/// are noisy (a discontinuity's position within its cell), so the floor is 0.6 pairwise and
/// 0.7 over the whole range.
fn check_convergence(name: &str, scaled: bool, ceilings: &[(usize, f64)]) {
    let case = load(name, &[]);
    let errs: Vec<f64> = ceilings
        .iter()
        .map(|&(n, _)| l1_rho_exact(&case, n, scaled))
        .collect();
    let mut report = String::new();
    for (k, &(n, ceiling)) in ceilings.iter().enumerate() {
        let order = (k > 0).then(|| (errs[k - 1] / errs[k]).log2());
        report += &format!(
            "  {n:5} cells: L1(rho) {:.4e} (ceiling {ceiling:.2e}), order {order:.3?}\n",
            errs[k]
        );
    }
    eprintln!("{name}:\n{report}");
    for (k, &(n, ceiling)) in ceilings.iter().enumerate() {
        assert!(
            errs[k] <= ceiling,
            "{name} at {n} cells: L1(rho) {:.4e} above its ceiling {ceiling:.2e}: the reference has lost accuracy\n{report}",
            errs[k]
        );
        if k > 0 {
            let order = (errs[k - 1] / errs[k]).log2();
            assert!(
                order >= 0.6,
                "{name}: order {order:.3} below 0.6 at {n} cells\n{report}"
            );
        }
    }
    let (n0, n1) = (ceilings[0].0 as f64, ceilings[ceilings.len() - 1].0 as f64);
    let overall = (errs[0] / errs[errs.len() - 1]).ln() / (n1 / n0).ln();
    assert!(
        overall >= 0.7,
        "{name}: overall order {overall:.3} below 0.7\n{report}"
    );
}

// Ceilings: the measured L1 (at the time of writing) plus 20 %. A failure means the grid
// reference has become less accurate (a limiter, the predictor or the remap's second order
// lost), not that SPH has: look at the change to `src/grid/`.
#[test]
fn air_air_converges_to_the_exact_solution() {
    check_convergence(
        "air-air.toml",
        false,
        &[
            (100, 7.1e-3),
            (200, 3.95e-3),
            (400, 2.15e-3),
            (800, 1.23e-3),
            (1600, 6.9e-4),
            (3200, 4.0e-4),
        ],
    );
}

/// Liquid-gas at t = 1.5e-4 (all four waves inside [0, 1]), L1(rho) scaled by its maximum.
#[test]
fn liquid_gas_converges_to_the_exact_solution() {
    check_convergence(
        "liquid-gas.toml",
        true,
        &[
            (100, 1.0e-2),
            (200, 6.0e-3),
            (400, 3.5e-3),
            (800, 2.05e-3),
            (1600, 1.22e-3),
            (3200, 7.3e-4),
        ],
    );
}

/// Liquid and gas at one pressure and one velocity.
const LIQUID: (f64, f64) = (4.4, 6e8);
const GAS: (f64, f64) = (1.4, 0.0);
const P_UNIFORM: f64 = 1e9;

fn liquid_gas_mixture() -> Mixture {
    Mixture::new(&[LIQUID, GAS])
}

/// A cell holding the volume `a` of liquid (rho 1000) and `1 - a` of gas (rho 50), all at
/// `P_UNIFORM` and velocity `vel`.
fn mixed_cell(mix: &Mixture, a: f64, vel: [f64; 2]) -> [f64; 5] {
    let rho = a * 1000.0 + (1.0 - a) * 50.0;
    let rho_e = a * mix.rho_e(P_UNIFORM, 1.0) + (1.0 - a) * mix.rho_e(P_UNIFORM, 0.0);
    let ke = 0.5 * rho * (vel[0] * vel[0] + vel[1] * vel[1]);
    [rho, rho * vel[0], rho * vel[1], rho_e + ke, a]
}

/// Overlap of `[lo, hi]` with `[a, b]`, as a fraction of the cell.
fn overlap(lo: f64, hi: f64, a: f64, b: f64) -> f64 {
    ((hi.min(b) - lo.max(a)).max(0.0)) / (hi - lo)
}

fn max_rel_dev(v: &[f64], target: f64) -> f64 {
    v.iter()
        .fold(0.0f64, |m, x| m.max((x - target).abs() / target.abs()))
}

/// The interface condition: a liquid slab in gas, one pressure and one velocity, advected
/// twice around a periodic tube (about 200 cell crossings each way). Pressure and velocity
/// must stay uniform to round-off: the mixture rule and the remap's volume-based internal
/// energy make them so. A failure means spurious pressure at a material interface, the
/// classic defect of a conservative multi-material scheme.
#[test]
fn uniform_interface_stays_uniform_1d() {
    let mix = liquid_gas_mixture();
    for u0 in [1000.0, -370.0] {
        let n = 100;
        let dx = 1.0 / n as f64;
        let mut c = Cons::zeros(n);
        for i in 0..n {
            let (lo, hi) = (i as f64 * dx, (i + 1) as f64 * dx);
            c.set(i, mixed_cell(&mix, overlap(lo, hi, 0.305, 0.6), [u0, 0.0]));
        }
        let volume0: f64 = c.alpha.iter().sum();
        let t_end = 2.0 / u0.abs();
        let stats = run_1d(
            &mut c,
            dx,
            &mix,
            [Edge::Periodic; 2],
            t_end,
            DEFAULT_CFL,
            &mut |_| {},
        )
        .unwrap();
        let [_, u, _, p, _, alpha] = c.primitives(&mix);
        let (dp, du) = (max_rel_dev(&p, P_UNIFORM), max_rel_dev(&u, u0));
        eprintln!(
            "u0 {u0}: {} steps, max |dp|/p {dp:.2e}, max |du|/u {du:.2e}",
            stats.steps
        );
        assert!(
            dp < 1e-10,
            "u0 {u0}: pressure deviates by {dp:.3e} (relative)"
        );
        assert!(
            du < 1e-10,
            "u0 {u0}: velocity deviates by {du:.3e} (relative)"
        );
        let (amin, amax) = alpha
            .iter()
            .fold((1.0f64, 0.0f64), |(a, b), x| (a.min(*x), b.max(*x)));
        assert!(
            amin > -1e-12 && amax < 1.0 + 1e-12,
            "alpha left [0, 1]: {amin} {amax}"
        );
        // The slab has smeared but is still there: some cell is still nearly pure liquid.
        assert!(amax > 0.9, "the slab has diffused away: max alpha {amax}");
        let volume: f64 = alpha.iter().sum();
        assert!(
            (volume - volume0).abs() < 1e-12 * volume0,
            "liquid volume {volume0} -> {volume}"
        );
    }
}

/// The same in 2D: a liquid square moving diagonally across a periodic box, through the
/// split row and column sweeps.
#[test]
fn uniform_interface_stays_uniform_2d() {
    let mix = liquid_gas_mixture();
    let n = 40;
    let dx = 1.0 / n as f64;
    let vel = [800.0, -300.0];
    let mut c = Cons::zeros(n * n);
    for j in 0..n {
        for i in 0..n {
            let (x0, y0) = (i as f64 * dx, j as f64 * dx);
            let a = overlap(x0, x0 + dx, 0.31, 0.62) * overlap(y0, y0 + dx, 0.2, 0.57);
            c.set(j * n + i, mixed_cell(&mix, a, vel));
        }
    }
    let t_end = 1.0 / vel[0];
    run_2d(
        &mut c,
        n,
        n,
        dx,
        &mix,
        [[Edge::Periodic; 2]; 2],
        t_end,
        DEFAULT_CFL,
        true,
        &mut |_| {},
    )
    .unwrap();
    let [_, u, v, p, _, _] = c.primitives(&mix);
    let (dp, du, dv) = (
        max_rel_dev(&p, P_UNIFORM),
        max_rel_dev(&u, vel[0]),
        max_rel_dev(&v, vel[1]),
    );
    eprintln!("2D: max |dp|/p {dp:.2e}, |du|/u {du:.2e}, |dv|/v {dv:.2e}");
    assert!(
        dp < 1e-10 && du < 1e-10 && dv < 1e-10,
        "{dp:.3e} {du:.3e} {dv:.3e}"
    );
}

/// Relative drifts of a run must be round-off: every update is in flux form.
fn assert_conserved(c: &Conservation, what: &str) {
    let d = c.drift();
    eprintln!("{what}: drift {d:?}");
    assert!(d.mass.abs() < 1e-14, "{what}: mass drift {:.3e}", d.mass);
    assert!(
        d.energy.abs() < 1e-14,
        "{what}: energy drift {:.3e}",
        d.energy
    );
    for k in 0..2 {
        assert!(
            d.momentum[k].abs() < 1e-14,
            "{what}: momentum {k} drift net of the walls' impulse {:.3e}",
            d.momentum[k]
        );
    }
}

#[test]
fn conservation_1d_closed_tube() {
    // The liquid-gas tube to the study's t = 0.0023: every wave has reflected off both walls.
    let case = load("liquid-gas-walled.toml", &[]);
    let g = solve_1d(&case, 200, &mut |_| {}).unwrap();
    assert_conserved(&g.info.conservation, "liquid-gas between walls");
    // The walls pushed: momentum is not conserved by itself, only with their impulse.
    assert!(g.info.conservation.wall_impulse[0].abs() > 0.0);
}

#[test]
fn conservation_1d_periodic() {
    // A smooth wave train of both fluids in a periodic tube: no walls, momentum itself kept.
    let mix = liquid_gas_mixture();
    let n = 128;
    let dx = 1.0 / n as f64;
    let mut c = Cons::zeros(n);
    for i in 0..n {
        let x = (i as f64 + 0.5) * dx;
        let a = 0.5 + 0.5 * (2.0 * std::f64::consts::PI * x).sin();
        let u = 300.0 * (6.0 * std::f64::consts::PI * x).cos() + 50.0;
        let mut s = mixed_cell(&mix, a, [u, 0.0]);
        // A pressure bump on top: waves.
        let dp = 2e8 * (-((x - 0.3) / 0.05).powi(2)).exp();
        s[3] += dp * mix.big_g(a);
        c.set(i, s);
    }
    let stats = run_1d(
        &mut c,
        dx,
        &mix,
        [Edge::Periodic; 2],
        2e-4,
        DEFAULT_CFL,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(stats.conservation.wall_impulse, [0.0, 0.0]);
    assert_conserved(&stats.conservation, "periodic liquid-gas waves");
}

#[test]
fn conservation_2d_closed_box() {
    // The chamber, and an off-centre moving square that pushes on the walls unevenly.
    for extra in [
        vec![],
        vec![
            "region.1.box={min=[1.0,-0.8],max=[2.2,0.2]}",
            "region.1.velocity=[0.6,-0.25]",
        ],
    ] {
        let mut o = vec!["time.t_end=0.4"];
        o.extend(extra.iter().copied());
        let case = load("chamber-air-air.toml", &o);
        let g = solve_2d(&case, 10, false, &mut |_| {}).unwrap();
        assert_conserved(&g.info.conservation, &format!("chamber {extra:?}"));
        if !extra.is_empty() {
            // The square's waves reached the right wall, which pushed back.
            let imp = g.info.conservation.wall_impulse;
            assert!(imp[0] < -1e-2, "{imp:?}");
        } else {
            // Symmetric: the total momentum stays zero (to round-off) by itself.
            let m = g.info.conservation.last.momentum;
            let scale = g.info.conservation.initial.mass;
            assert!(
                m[0].abs() < 1e-14 * scale && m[1].abs() < 1e-14 * scale,
                "{m:?}"
            );
        }
    }
}

#[test]
fn a_disc_region_enters_the_grid_with_its_area() {
    // The chamber with a disc of radius 0.55 in place of its square: the grid's initial mass
    // is the regions' densities times their areas, the cells the disc's edge crosses
    // halved down to 2^-10 of a cell.
    let text = std::fs::read_to_string(case_path("chamber-air-air.toml")).unwrap();
    let square = "box = { min = [-0.5, -0.5], max = [0.5, 0.5] }";
    let text = text.replace(square, "disc = { centre = [0.0, 0.0], radius = 0.55 }");
    let case = Case::from_toml(&text, "disc.toml", &["time.t_end=0.01".into()]).unwrap();
    let g = solve_2d(&case, 10, false, &mut |_| {}).unwrap();
    let disc = std::f64::consts::PI * 0.55 * 0.55;
    let want = 0.125 * (25.0 - disc) + 1.0 * disc;
    let got = g.info.conservation.initial.mass;
    // (3.3e-7 measured at 10 cells per unit, the edge's cells 1e-4 across.)
    assert!(((got - want) / want).abs() < 1e-6, "{got} against {want}");
    // A box's sub-cells stay exact: the square's mass to round-off.
    let square_case = load("chamber-air-air.toml", &["time.t_end=0.01"]);
    let g = solve_2d(&square_case, 10, false, &mut |_| {}).unwrap();
    let want = 0.125 * 24.0 + 1.0;
    let got = g.info.conservation.initial.mass;
    assert!(((got - want) / want).abs() < 1e-12, "{got} against {want}");
}

/// The grid's cells as the particles of a snapshot (their centres, fields and masses).
fn cells_as_snapshot(g: &Grid2D) -> crate::sph::Snapshot {
    let mut s = crate::sph::Snapshot {
        dim: 2,
        t: g.t,
        ..Default::default()
    };
    for j in 0..g.ny {
        for i in 0..g.nx {
            let k = j * g.nx + i;
            s.x.push(g.xc(i));
            s.y.push(g.yc(j));
            s.u.push(g.u[k]);
            s.v.push(g.v[k]);
            s.rho.push(g.rho[k]);
            s.p.push(g.p[k]);
            s.e.push(g.e[k]);
            s.mass.push(g.rho[k] * g.dx * g.dx);
            s.boundary.push(false);
        }
    }
    s
}

#[test]
fn the_grid_puts_a_square_deposits_axes_ahead_of_its_diagonals() {
    // Sedov released in a square (cases/hard/sedov-square.toml), on the quarter grid at 200
    // cells per unit, measured as the SPH blast is (sedov::compare, its 16 sectors): the
    // converged square blast has its front ahead along the axes, not the diagonals (axis minus
    // diagonal 0.0085, 0.0081, 0.0089 and 0.0093 at 100, 200, 400 and 800 cells per unit), and
    // over the circle on the point blast's radius (+0.0037 at 200, -0.0003 at 800). The SPH
    // blast of the same square has its diagonals ahead by 0.013 to 0.015 (docs/shocks.md,
    // "Sedov's deposit").
    let case = load("hard/sedov-square.toml", &[]);
    let g = solve_2d(&case, 200, true, &mut |_| {}).unwrap();
    let reference = crate::sedov::compare::reference(&case).unwrap().unwrap();
    let c = crate::sedov::compare::compare(&cells_as_snapshot(&g), &reference, g.dx);
    let f = &c.sector_shock_spacings;
    let q = crate::sedov::compare::SECTORS / 8;
    let lead = (f[0].expect("an axis front") - f[q].expect("a diagonal front")) * g.dx;
    let ring = c.shock_spacings.expect("a front") * g.dx;
    eprintln!(
        "grid square: the axis ahead of the diagonal by {lead:.4}, the ring front {ring:+.4}"
    );
    assert!((0.006..=0.012).contains(&lead), "{lead}");
    assert!(ring.abs() <= 0.01, "{ring}");
}

/// Mean |rho_a - rho_b| along the positive x semi-axis, on 1000 fixed points.
fn axis_difference(a: &Grid2D, b: &Grid2D) -> f64 {
    let k = 1000;
    let len = 2.5;
    (0..k)
        .map(|i| {
            let x = (i as f64 + 0.5) * len / k as f64;
            (a.sample(x, 0.0)[0] - b.sample(x, 0.0)[0]).abs()
        })
        .sum::<f64>()
        / k as f64
}

/// The chamber to t = 0.2 on the quarter at 20, 40, 80 and 160 cells per unit: the differences
/// between successive resolutions along the x semi-axis must shrink (the reference converges),
/// by a factor of at most 0.6 each time (order >= 0.74; first order at the shock and contact
/// would give 0.5 to 0.6 at best, smooth second order 0.25).
#[test]
fn chamber_converges_with_resolution() {
    let case = load("chamber-air-air.toml", &["time.t_end=0.2"]);
    let grids: Vec<Grid2D> = [20, 40, 80, 160]
        .iter()
        .map(|&n| solve_2d(&case, n, true, &mut |_| {}).unwrap())
        .collect();
    let d: Vec<f64> = grids
        .windows(2)
        .map(|w| axis_difference(&w[0], &w[1]))
        .collect();
    let ratios: Vec<f64> = d.windows(2).map(|w| w[1] / w[0]).collect();
    eprintln!("chamber axis L1(rho) differences 20-40, 40-80, 80-160: {d:?}, ratios {ratios:.3?}");
    for r in &ratios {
        assert!(
            *r <= 0.6,
            "the chamber reference is not converging fast enough: {d:?}"
        );
    }
}

/// The mean of the two sweep orders keeps x <-> y symmetry to the bit (checked with the
/// symmetric shortcut off, so that both orders are computed).
#[test]
fn chamber_is_symmetric_under_x_y_swap() {
    let case = load("chamber-air-air.toml", &["time.t_end=0.2"]);
    let g = solve_2d_with(&case, 20, false, false, &mut |_| {}).unwrap();
    let fast = solve_2d_with(&case, 20, false, true, &mut |_| {}).unwrap();
    assert!(
        same_fields(&g, &fast),
        "the symmetric shortcut changed the result"
    );
    assert_eq!(g.info.conservation, fast.info.conservation);
    assert_eq!(g.nx, g.ny);
    let n = g.nx;
    let mut worst = 0.0f64;
    for j in 0..n {
        for i in 0..n {
            let (a, b) = (j * n + i, i * n + j);
            for (f, h) in [(&g.rho, &g.rho), (&g.p, &g.p), (&g.e, &g.e), (&g.u, &g.v)] {
                worst = worst
                    .max((f[a] - h[b]).abs() / f[a].abs().max(1e-300).max(h[b].abs()).max(1e-3));
            }
        }
    }
    eprintln!("x <-> y asymmetry: {worst:.2e}");
    assert!(worst <= 1e-14, "x <-> y asymmetry {worst:.3e}");
}

#[test]
fn quarter_agrees_with_the_whole_domain() {
    let case = load("chamber-air-air.toml", &["time.t_end=0.2"]);
    let full = solve_2d(&case, 20, false, &mut |_| {}).unwrap();
    let q = solve_2d(&case, 20, true, &mut |_| {}).unwrap();
    assert!(q.quarter && q.nx * 2 == full.nx && q.ny * 2 == full.ny);
    assert_eq!(q.info.steps, full.info.steps);
    let mut worst = 0.0f64;
    for j in 0..q.ny {
        for i in 0..q.nx {
            let a = j * q.nx + i;
            let b = (j + q.ny) * full.nx + i + q.nx;
            for (f, h) in [
                (&q.rho, &full.rho),
                (&q.p, &full.p),
                (&q.u, &full.u),
                (&q.v, &full.v),
            ] {
                worst = worst.max((f[a] - h[b]).abs() / h[b].abs().max(1e-3));
            }
        }
    }
    eprintln!("quarter vs whole: {worst:.2e}");
    assert!(
        worst <= 1e-12,
        "quarter and whole domain differ by {worst:.3e}"
    );
    // Sampling the quarter mirrors it.
    for (x, y) in [(-0.7, 0.3), (0.45, -1.2), (-1.3, -0.2)] {
        let (a, b) = (q.sample(x, y), full.sample(x, y));
        for k in 0..5 {
            assert!(
                (a[k] - b[k]).abs() <= 1e-12 * b[k].abs().max(1e-3),
                "{x} {y}: {a:?} {b:?}"
            );
        }
    }
}

#[test]
fn quarter_refuses_an_asymmetric_case() {
    let case = load(
        "chamber-air-air.toml",
        &["region.1.box={min=[-0.5,-0.5],max=[0.6,0.5]}"],
    );
    let err = solve_2d(&case, 10, true, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("reference.quarter = true") && err.contains("region[1].box"),
        "{err}"
    );
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let case = load("chamber-air-air.toml", &["time.t_end=0.1"]);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| solve_2d(&case, 12, false, &mut |_| {}).unwrap())
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a.rho, b.rho);
    assert_eq!(a.u, b.u);
    assert_eq!(a.v, b.v);
    assert_eq!(a.p, b.p);
    assert_eq!(a.e, b.e);
    assert_eq!(a.info.conservation, b.info.conservation);
}

/// A fresh cache directory for one test.
fn temp_cache(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sphview-grid-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn same_fields(a: &Grid2D, b: &Grid2D) -> bool {
    (a.nx, a.ny, a.x0, a.y0, a.dx, a.t, a.quarter) == (b.nx, b.ny, b.x0, b.y0, b.dx, b.t, b.quarter)
        && a.rho == b.rho
        && a.u == b.u
        && a.v == b.v
        && a.p == b.p
        && a.e == b.e
        && a.alpha == b.alpha
}

#[test]
fn the_cache_returns_the_same_solution_and_misses_on_a_physical_change() {
    let dir = temp_cache("cache2d");
    let case = load("chamber-air-air.toml", &["time.t_end=0.15"]);
    let mut calls = 0;
    let t0 = std::time::Instant::now();
    let first = cached_2d_with(&dir, &case, 20, true, &mut |_| calls += 1).unwrap();
    let computed_s = t0.elapsed().as_secs_f64();
    assert!(
        !first.hit && calls > 0 && first.warning.is_none(),
        "{:?}",
        first.warning
    );
    assert!(first.path.exists());

    let mut calls_again = 0;
    let t1 = std::time::Instant::now();
    let second = cached_2d_with(&dir, &case, 20, true, &mut |_| calls_again += 1).unwrap();
    let loaded_s = t1.elapsed().as_secs_f64();
    assert!(second.hit, "second call missed the cache");
    assert_eq!(calls_again, 0, "the second call stepped the solver");
    assert!(
        same_fields(&first.grid, &second.grid),
        "the cached solution differs"
    );
    assert_eq!(first.grid.info, second.grid.info);
    eprintln!("computed in {computed_s:.3} s, loaded in {loaded_s:.4} s");

    // Names and SPH settings are not physics: still a hit.
    let renamed = load(
        "chamber-air-air.toml",
        &[
            "time.t_end=0.15",
            "name=\"other\"",
            "scheme.alpha_rho=0.0",
            "resolution.per_unit_length=25",
        ],
    );
    assert!(
        cached_2d_with(&dir, &renamed, 20, true, &mut |_| {})
            .unwrap()
            .hit
    );
    // A physical change, another resolution, the whole domain: misses.
    let hotter = load(
        "chamber-air-air.toml",
        &["time.t_end=0.15", "region.1.p=0.9"],
    );
    assert!(
        !cached_2d_with(&dir, &hotter, 20, true, &mut |_| {})
            .unwrap()
            .hit
    );
    assert!(
        !cached_2d_with(&dir, &case, 10, true, &mut |_| {})
            .unwrap()
            .hit
    );
    assert!(
        !cached_2d_with(&dir, &case, 10, false, &mut |_| {})
            .unwrap()
            .hit
    );

    // A damaged file is a miss, recomputed and rewritten.
    let bytes = std::fs::read(&first.path).unwrap();
    std::fs::write(&first.path, &bytes[..bytes.len() / 2]).unwrap();
    let again = cached_2d_with(&dir, &case, 20, true, &mut |_| {}).unwrap();
    assert!(!again.hit && same_fields(&again.grid, &first.grid));
    assert!(
        cached_2d_with(&dir, &case, 20, true, &mut |_| {})
            .unwrap()
            .hit
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_1d_cache_round_trips() {
    let dir = temp_cache("cache1d");
    let case = load("air-air.toml", &[]);
    let a = cached_1d_with(&dir, &case, 200, &mut |_| {}).unwrap();
    let b = cached_1d_with(&dir, &case, 200, &mut |_| {}).unwrap();
    assert!(!a.hit && b.hit);
    assert_eq!(a.grid, b.grid);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sampling_interpolates_between_cell_centres() {
    let case = load("air-air.toml", &[]);
    let g = solve_1d(&case, 100, &mut |_| {}).unwrap();
    let mid = 0.5 * (g.x[10] + g.x[11]);
    let s = g.sample(mid);
    assert!((s[0] - 0.5 * (g.rho[10] + g.rho[11])).abs() < 1e-15);
    assert_eq!(g.sample(g.x[3])[2], g.p[3]);
    assert_eq!(g.sample(-1.0)[0], g.rho[0]);
    let case = load("chamber-air-air.toml", &["time.t_end=0.1"]);
    let q = solve_2d(&case, 10, true, &mut |_| {}).unwrap();
    let (x, f) = q.axis_profile();
    assert_eq!(x.len(), q.nx);
    // On the axis of a quarter the row next to it is mirrored onto itself: v = 0 there.
    assert_eq!(q.sample(x[3], 0.0)[2], 0.0);
    assert_eq!(f[0][3], q.rho[3]);
}

#[test]
fn compare_2d_of_the_reference_with_itself_is_zero() {
    let case = load("chamber-air-air.toml", &["time.t_end=0.1"]);
    let g = solve_2d(&case, 10, true, &mut |_| {}).unwrap();
    // Points at the quarter's cell centres, mirrored to the whole plane.
    let (mut x, mut y, mut rho, mut p, mut e) = (vec![], vec![], vec![], vec![], vec![]);
    for j in 0..g.ny {
        for i in 0..g.nx {
            for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
                let k = j * g.nx + i;
                x.push(sx * g.xc(i));
                y.push(sy * g.yc(j));
                rho.push(g.rho[k]);
                p.push(g.p[k]);
                e.push(g.e[k]);
            }
        }
    }
    let fluid = vec![true; x.len()];
    let c = compare_2d(&x, &y, &rho, &p, &e, &fluid, &g, g.dx * 2.0 + 1e-12);
    assert!(
        c.plane.rho < 1e-15 && c.plane.p < 1e-15 && c.plane.e < 1e-15,
        "{c:?}"
    );
    assert_eq!(c.plane_particles, x.len());
    assert_eq!(c.axis_particles, 2 * g.nx);
    // The axis samples the grid at y = 0, halfway to the mirrored row: equal here.
    assert!(c.axis.rho < 1e-15, "{c:?}");
    // A uniform offset of 0.01 in rho shows as 0.01.
    let shifted: Vec<f64> = rho.iter().map(|r| r + 0.01).collect();
    let c = compare_2d(&x, &y, &shifted, &p, &e, &fluid, &g, g.dx);
    assert!(
        (c.plane.rho - 0.01).abs() < 1e-12
            && (c.plane_scaled.rho - 0.01 / c.plane_max.rho).abs() < 1e-12
    );
}

/// A particle laid on the centre (`x = y = 0`) is in the axis row whichever side round-off
/// puts it (its coordinates drift by 1e-17 between runs that differ by round-off alone, as
/// skipping the quiet particles on and off do): the row's count and its L1 do not change.
#[test]
fn compare_2d_counts_a_particle_on_the_centre_either_side_of_it() {
    let case = load("chamber-air-air.toml", &["time.t_end=0.1"]);
    let g = solve_2d(&case, 10, true, &mut |_| {}).unwrap();
    let dx = 0.05;
    let row = |x0: f64, y0: f64| {
        let x: Vec<f64> = (0..20)
            .map(|k| if k == 0 { x0 } else { k as f64 * dx })
            .collect();
        let y: Vec<f64> = (0..20).map(|k| if k == 0 { y0 } else { 0.0 }).collect();
        let f = vec![1.0; x.len()];
        compare_2d(&x, &y, &f, &f, &f, &vec![true; x.len()], &g, dx)
    };
    let counts: Vec<usize> = [
        (1e-18, 1e-17),
        (-1e-18, 1e-17),
        (-1e-18, -1e-17),
        (0.0, 0.0),
    ]
    .iter()
    .map(|&(x0, y0)| row(x0, y0).axis_particles)
    .collect();
    assert_eq!(counts, vec![20; 4]);
    // One spacing off the row is out of it.
    assert_eq!(row(-dx, 0.0).axis_particles, 19);
}

/// The hard tubes of `cases/hard/` (Leblanc's 1e9 pressure ratio, water-air, the 123 problem's
/// near vacuum, a strong blast, liquid-gas at 1e4) run to their end at 400 cells, conserving.
/// A failure means the reference lost robustness (a face state, the impedances or the remap).
#[test]
fn the_hard_tubes_run() {
    for name in [
        "leblanc",
        "liquid-gas-1e4",
        "one-two-three",
        "strong-blast",
        "water-air",
    ] {
        let path = case_path(&format!("hard/{name}.toml"));
        if !path.exists() {
            eprintln!("{} is missing: skipped", path.display());
            continue;
        }
        let case = Case::load(&path, &[]).unwrap_or_else(|e| panic!("{e}"));
        let g = solve_1d(&case, 400, &mut |_| {}).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        let d = g.info.conservation.drift();
        assert!(
            d.mass.abs() < 1e-12 && d.energy.abs() < 1e-12 && d.momentum[0].abs() < 1e-12,
            "{name}: {d:?}"
        );
        assert!(g.rho.iter().all(|r| *r > 0.0) && g.p.iter().all(|p| p.is_finite()));
    }
}

/// A small-amplitude smooth wave on a moving periodic background: an acoustic wave running at
/// `u0 + c` plus an entropy (density) wave riding at `u0`, both exact to O(eps^2) by linear
/// theory. Returns the L1 error of rho divided by the amplitude, in 1D (`diag = false`, along
/// x) or 2D (along the diagonal of a periodic square, through both sweeps).
fn smooth_wave_error(n: usize, diag: bool) -> f64 {
    let gamma = 1.4;
    let mix = Mixture::new(&[(gamma, 0.0)]);
    let (rho0, p0, u0, eps) = (1.0, 1.0, 0.5, 1e-6);
    let c = (gamma * p0 / rho0).sqrt();
    let k = 2.0 * std::f64::consts::PI;
    let dx = 1.0 / n as f64;
    // Along the diagonal the phase is k (x + y): the wave's direction is (1, 1)/sqrt(2) and
    // its wavelength 1/sqrt(2); the background moves along it too.
    let (dirs, speed_factor): (Vec<f64>, f64) = if diag {
        (vec![1.0 / 2f64.sqrt(); 2], 2f64.sqrt())
    } else {
        (vec![1.0, 0.0], 1.0)
    };
    let state = |x: f64, y: f64, t: f64| {
        let phase = |s: f64| k * (x + if diag { y } else { 0.0 } - speed_factor * s * t);
        let a = eps * phase(u0 + c).sin();
        let en = eps * phase(u0).sin();
        let rho = rho0 * (1.0 + a) + rho0 * en;
        let un = u0 + c * a;
        let p = p0 + rho0 * c * c * a;
        (rho, [un * dirs[0], un * dirs[1]], p)
    };
    let cell = |x: f64, y: f64| {
        let (rho, v, p) = state(x, y, 0.0);
        [
            rho,
            rho * v[0],
            rho * v[1],
            mix.rho_e(p, 1.0) + 0.5 * rho * (v[0] * v[0] + v[1] * v[1]),
            1.0,
        ]
    };
    let t_end = 0.25;
    if diag {
        let mut st = Cons::zeros(n * n);
        for j in 0..n {
            for i in 0..n {
                st.set(
                    j * n + i,
                    cell((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx),
                );
            }
        }
        run_2d(
            &mut st,
            n,
            n,
            dx,
            &mix,
            [[Edge::Periodic; 2]; 2],
            t_end,
            DEFAULT_CFL,
            true,
            &mut |_| {},
        )
        .unwrap();
        let mut s = 0.0;
        for j in 0..n {
            for i in 0..n {
                let (rho, _, _) = state((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx, t_end);
                s += (st.rho[j * n + i] - rho).abs();
            }
        }
        s / (n * n) as f64 / eps
    } else {
        let mut st = Cons::zeros(n);
        for i in 0..n {
            st.set(i, cell((i as f64 + 0.5) * dx, 0.0));
        }
        run_1d(
            &mut st,
            dx,
            &mix,
            [Edge::Periodic; 2],
            t_end,
            DEFAULT_CFL,
            &mut |_| {},
        )
        .unwrap();
        let s: f64 = (0..n)
            .map(|i| (st.rho[i] - state((i as f64 + 0.5) * dx, 0.0, t_end).0).abs())
            .sum();
        s / n as f64 / eps
    }
}

/// Second order in smooth flow, in 1D and through the 2D splitting. A limiter clips the
/// extrema of the sine (to first order over a few cells), so L1 converges a little below 2:
/// the floor 1.8 fails for any first-order piece (the predictor, the remap's swept-region
/// average, or a splitting that is first order in time).
#[test]
fn smooth_flow_converges_at_second_order() {
    for diag in [false, true] {
        let ns: &[usize] = if diag {
            &[32, 64, 128]
        } else {
            &[64, 128, 256, 512]
        };
        let errs: Vec<f64> = ns.iter().map(|&n| smooth_wave_error(n, diag)).collect();
        let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        eprintln!(
            "smooth wave ({}): errors {errs:?}, orders {orders:?}",
            if diag { "2D diagonal" } else { "1D" }
        );
        for o in &orders {
            assert!(*o >= 1.8, "smooth-flow order {o:.3} < 1.8: {errs:?}");
        }
    }
}

#[test]
fn reference_keys_are_validated_in_the_house_style() {
    let text = std::fs::read_to_string(case_path("chamber-air-air.toml")).unwrap();
    let err = Case::from_toml(&text, "c.toml", &["reference.cells_per_unit=1".into()])
        .unwrap_err()
        .to_string();
    assert_eq!(
        err,
        "c.toml: reference.cells_per_unit = 1: must be a whole number from 2 to 100000"
    );
    let text = std::fs::read_to_string(case_path("air-air.toml")).unwrap();
    let err = Case::from_toml(&text, "a.toml", &["reference.quarter=true".into()])
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with("a.toml: reference.quarter = true: needs a 2D case"),
        "{err}"
    );
    let ok = load(
        "chamber-air-air.toml",
        &["reference.cells_per_unit=200", "reference.quarter=true"],
    );
    assert_eq!(settings(&ok), (200, true));
    let whole = load("chamber-air-air.toml", &["reference.quarter=false"]);
    assert!(!settings(&whole).1);
    assert_eq!(
        settings(&load("air-air.toml", &[])),
        (DEFAULT_CELLS_1D, false)
    );
    // A resolution that does not divide the domain into whole cells is refused.
    let err = solve_2d(&ok, 3, true, &mut |_| {}).unwrap_err().to_string();
    assert!(
        err.contains("reference.cells_per_unit = 3") && err.contains("whole number"),
        "{err}"
    );
}

#[test]
fn the_reference_command_writes_its_files() {
    let out = temp_cache("cli");
    let args = |case: &str, set: &[&str], cells: usize, quarter: bool| ReferenceArgs {
        case: case_path(case),
        set: set.iter().map(|s| s.to_string()).collect(),
        cells: Some(cells),
        quarter,
        out: Some(out.clone()),
        no_cache: true,
        quiet: true,
    };
    run_reference(&args("air-air.toml", &[], 200, false)).unwrap();
    let csv = std::fs::read_to_string(out.join("reference.csv")).unwrap();
    assert!(csv.starts_with("x,rho,u,p,e,alpha\n"));
    assert_eq!(csv.lines().count(), 201);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("reference.json")).unwrap())
            .unwrap();
    assert_eq!(json["cells_per_unit"], 200);
    assert!(json["exact_l1"][0][0].as_f64().unwrap() < 5e-3);

    run_reference(&args("chamber-air-air.toml", &["time.t_end=0.1"], 10, true)).unwrap();
    let csv = std::fs::read_to_string(out.join("reference.csv")).unwrap();
    assert!(csv.starts_with("x,y,rho,u,v,p,e,alpha\n"));
    assert_eq!(csv.lines().count(), 1 + 25 * 25);
    let axis = std::fs::read_to_string(out.join("axis.csv")).unwrap();
    assert!(axis.starts_with("x,rho,u,p,e\n"));
    assert_eq!(axis.lines().count(), 1 + 25);
    // --quarter on a 1D case is refused.
    assert!(run_reference(&args("air-air.toml", &[], 200, true)).is_err());
    let _ = std::fs::remove_dir_all(&out);
}

/// The 2D liquid-gas chamber (the study's next step: density ratio 20, pressure ratio 100,
/// stiffened liquid) runs to its end on the quarter, conserving, with the volume fraction in
/// [0, 1].
#[test]
fn the_liquid_gas_chamber_runs() {
    let path = case_path("chamber-liquid-gas.toml");
    if !path.exists() {
        return;
    }
    let case = Case::load(&path, &[]).unwrap();
    let g = solve_2d(&case, 40, true, &mut |_| {}).unwrap();
    assert_conserved(&g.info.conservation, "liquid-gas chamber");
    let (amin, amax) = g
        .alpha
        .iter()
        .fold((1.0f64, 0.0f64), |(a, b), x| (a.min(*x), b.max(*x)));
    assert!(amin > -1e-12 && amax < 1.0 + 1e-12, "alpha {amin} {amax}");
    // Phase 0 is the gas. The liquid (a quarter square of 0.25) expands as its pressure
    // drops from 1e9 towards the gas's: by about (1.6e9 / 6.3e8)^(1/4.4) = 1.24 if it fell all
    // the way; mixed cells expand both phases alike (`D alpha/Dt = 0`), which adds some.
    let liquid: f64 = g.alpha.iter().map(|a| 1.0 - a).sum::<f64>() * g.dx * g.dx;
    assert!(liquid > 0.25 && liquid < 0.45, "liquid volume {liquid}");
    assert!(g.p.iter().all(|p| p.is_finite()) && g.rho.iter().all(|r| *r > 0.0));
}
