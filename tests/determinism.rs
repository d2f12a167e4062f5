//! The same case gives the same numbers bit for bit whatever the thread count (every sum runs
//! in a fixed order: see `sph::bands`; reductions are sequential or order-independent) and
//! at every level of the vector loops (they repeat the scalar operations in order).

mod common;

use std::path::Path;

use sphview::case::Case;
use sphview::sph::simd::Level;
use sphview::sph::{AnySimulation, Snapshot};

fn run_on(threads: usize, steps: usize) -> Snapshot {
    run_with(threads, Level::best(), &[], steps)
}

fn run_with(threads: usize, simd: Level, set: &[&str], steps: usize) -> Snapshot {
    let mut over = vec!["resolution.per_unit_length=25".to_string()];
    over.extend(set.iter().map(|s| s.to_string()));
    let case = Case::load(Path::new(set_case(set)), &over).unwrap();
    common::on_threads(threads, || {
        let mut sim = AnySimulation::new(&case).unwrap();
        sim.set_simd(simd);
        for _ in 0..steps {
            sim.step().unwrap();
        }
        sim.snapshot()
    })
}

/// The case: the liquid-gas chamber when a phase switch is set, else the air chamber.
fn set_case(set: &[&str]) -> &'static str {
    if set.iter().any(|s| s.contains("between_phases")) {
        "cases/chamber-liquid-gas.toml"
    } else {
        "cases/chamber-air-air.toml"
    }
}

/// The fields compared, side by side.
fn fields<'a>(a: &'a Snapshot, b: &'a Snapshot) -> [(&'static str, &'a [f64], &'a [f64]); 8] {
    [
        ("x", &a.x, &b.x),
        ("y", &a.y, &b.y),
        ("u", &a.u, &b.u),
        ("v", &a.v, &b.v),
        ("rho", &a.rho, &b.rho),
        ("n_sum", &a.n_sum, &b.n_sum),
        ("p", &a.p, &b.p),
        ("e", &a.e, &b.e),
    ]
}

fn assert_same(a: &Snapshot, b: &Snapshot, what: &str) {
    for (name, x, y) in fields(a, b) {
        assert_eq!(x.len(), y.len());
        for (i, (p, q)) in x.iter().zip(y.iter()).enumerate() {
            assert_eq!(p.to_bits(), q.to_bits(), "{what}: {name}[{i}]: {p} vs {q}");
        }
    }
    // The chamber has moved: the comparison is not of an initial state.
    assert!(a.u.iter().any(|u| u.abs() > 1e-3));
}

#[test]
fn one_and_two_threads_agree_bit_for_bit() {
    let a = run_on(1, 30);
    let b = run_on(2, 30);
    assert_same(&a, &b, "1 thread vs 2 threads");
    // And without grad-h (every Omega 1).
    let set = ["scheme.grad_h=false"];
    let a = run_with(1, Level::best(), &set, 30);
    let b = run_with(2, Level::best(), &set, 30);
    assert_same(&a, &b, "1 thread vs 2 threads without grad-h");
    // At 25 per unit the passes run apart, band by band; at 50 there are chunks enough to
    // pipeline them.
    let set = ["resolution.per_unit_length=50"];
    let a = run_with(1, Level::best(), &set, 10);
    let b = run_with(2, Level::best(), &set, 10);
    assert_same(&a, &b, "1 thread vs 2 threads, pipelined sweep");
}

/// The pipelined sweep against the passes run apart (band by band): the same sums in
/// another order, so the same fields to roundoff.
#[test]
fn pipelined_and_apart_sweeps_agree_to_roundoff() {
    let case = Case::load(
        Path::new("cases/chamber-air-air.toml"),
        &["resolution.per_unit_length=50".to_string()],
    )
    .unwrap();
    let run = |piped: bool| {
        let mut sim = AnySimulation::new(&case).unwrap();
        sim.set_pipelined(piped);
        for _ in 0..8 {
            sim.step().unwrap();
        }
        sim.snapshot()
    };
    let (a, b) = (run(true), run(false));
    let mut differ = 0;
    for (name, x, y) in fields(&a, &b) {
        let range = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (i, (p, q)) in x.iter().zip(y.iter()).enumerate() {
            assert!(
                (p - q).abs() <= 1e-12 * range,
                "{name}[{i}]: {p} vs {q} (range {range})"
            );
            differ += usize::from(p != q);
        }
    }
    // Another order of the same sums: some last bits differ (else this compares one path).
    assert!(differ > 0);
    assert!(a.u.iter().any(|u| u.abs() > 1e-3));
}

/// The vector loops (AVX2, and the same source built with AVX-512's registers) against the
/// scalar ones, with every term on: viscosity, conductivity, the mass flux on `rho` and on
/// `n`, within phases only, and two phases of unequal masses.
#[test]
fn simd_and_scalar_loops_agree_bit_for_bit() {
    let levels: Vec<Level> = [Level::Avx2, Level::Avx512]
        .into_iter()
        .filter(|&l| l <= Level::best())
        .collect();
    if levels.is_empty() {
        eprintln!("no AVX2 on this CPU: only the scalar loops exist here");
        return;
    }
    if !levels.contains(&Level::Avx512) {
        eprintln!("no AVX-512 on this CPU: its loops are not checked here");
    }
    let variants: [&[&str]; 5] = [
        &["scheme.grad_h=true"],
        &["resolution.per_unit_length=50", "scheme.alpha_e=1.0"],
        &["scheme.alpha_e=1.0", "scheme.beta_e=1.0"],
        &["scheme.mass_flux_field=n", "scheme.alpha_e=0.5"],
        &[
            "scheme.mass_flux_between_phases=false",
            "scheme.alpha_e=1.0",
        ],
    ];
    for set in variants {
        let steps = if set[0].contains("=50") { 8 } else { 25 };
        let scalar = run_with(2, Level::Scalar, set, steps);
        for &level in &levels {
            let a = run_with(2, level, set, steps);
            assert_same(&a, &scalar, &format!("{level:?} vs scalar with {set:?}"));
        }
    }
}
