//! Skipping the quiet particles (`scheme.skip_quiet`) changes the results by round-off alone:
//! the fields at the end agree with a run that computes every particle, and the particles the
//! active set leaves out are exactly those whose rates vanish in the full computation.

use std::path::Path;

mod common;

use sphview::case::Case;
use sphview::sph::{AnySimulation, Snapshot};

fn load(file: &str, set: &[&str]) -> Case {
    let over: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    Case::load(Path::new(file), &over).unwrap()
}

/// The case run to its end, skipping the quiet particles or not; the mean active fraction.
fn run(case: &Case, skip: bool) -> (Snapshot, f64) {
    let mut sim = AnySimulation::new(case).unwrap();
    sim.set_skip_quiet(skip);
    let (mut sum, mut steps) = (0.0, 0.0);
    while !sim.finished() {
        sim.step().unwrap();
        sum += sim.active() as f64 / sim.fluid() as f64;
        steps += 1.0;
    }
    (sim.snapshot(), sum / steps)
}

/// Every field of `a` within `tol` of its range of `b`'s; the summed `n` (a diagnostic) of
/// the fluid alone: a boundary particle far from any fluid keeps the one of the last
/// evaluation that summed it, whether or not any is skipped, and which evaluation that was
/// depends on the grid's cells.
fn agree(a: &Snapshot, b: &Snapshot, tol: f64) {
    for ((name, x), (_, y)) in a.fields().into_iter().zip(b.fields()) {
        assert_eq!(x.len(), y.len(), "{name}");
        let (lo, hi) = y
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            });
        let range = hi - lo;
        for (i, (p, q)) in x.iter().zip(y).enumerate() {
            if name == "n_sum" && b.boundary[i] {
                continue;
            }
            assert!(
                (p - q).abs() <= tol * range,
                "{name}[{i}]: {p} (skipping) vs {q} (every particle), range {range}"
            );
        }
    }
}

fn skipping_agrees(file: &str, set: &[&str], most_active: f64) {
    let case = load(file, set);
    let (on, active_on) = run(&case, true);
    let (off, active_off) = run(&case, false);
    assert_eq!(active_off, 1.0);
    eprintln!("{file} {set:?}: mean active fraction {active_on:.3}");
    // Skipping took work away (else the comparison is of one computation with itself)...
    assert!(
        active_on < most_active,
        "{file}: active fraction {active_on}"
    );
    // ...and the flow moved.
    assert!(off.u.iter().any(|u| u.abs() > 1e-2));
    agree(&on, &off, 1e-10);
}

#[test]
fn chamber_at_25_agrees_with_every_particle_computed() {
    skipping_agrees(
        "cases/chamber-air-air.toml",
        &["resolution.per_unit_length=25", "time.t_end=0.2"],
        0.8,
    );
}

/// At 25 per unit the blast's pressure (62.5 against 1e-6 around it) reaches, through the
/// kernel's tails, 1e-12 of the ambient state two supports further every step for a dozen
/// steps, and two supports are a seventh of the box: the active set covers most of it soon
/// (0.90 of the fluid on average to t = 0.01, 0.97 to t = 0.05). The quiet part it leaves
/// in the first steps is what is compared.
#[test]
fn sedov_at_25_agrees_with_every_particle_computed() {
    skipping_agrees(
        "cases/hard/sedov-square.toml",
        &["resolution.per_unit_length=25", "time.t_end=0.05"],
        0.99,
    );
}

/// A small generator, so the test needs no crate.
fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// A pressure pulse at a random place in a uniform box at rest: after a few steps (the
/// pulse spreading), every particle the active set leaves out has rates of zero to round-off
/// in the full computation, and the active set is a small part of the box. With the
/// dilation of the active set by a reach removed, the particles just outside the disturbed
/// cells have the pulse's pairs, and this fails.
#[test]
fn particles_left_out_have_no_rates_in_the_full_computation() {
    let mut seed = 0x5eed_2026_u64;
    for _ in 0..3 {
        let (cx, cy) = (-0.5 + lcg(&mut seed), -0.5 + lcg(&mut seed));
        let (x0, y0, x1, y1) = (cx - 0.06, cy - 0.06, cx + 0.06, cy + 0.06);
        let text = format!(
            r#"
name = "pulse in a box"
dim = 2
[domain]
min = [-1.0, -1.0]
max = [1.0, 1.0]
[resolution]
per_unit_length = 40
[[phase]]
name = "gas"
gamma = 1.4
[[region]]
phase = "gas"
rho = 1.0
p = 1.0
box = {{ min = [-2.0, -2.0], max = [2.0, 2.0] }}
[[region]]
phase = "gas"
rho = 1.0
p = 3.0
box = {{ min = [{x0}, {y0}], max = [{x1}, {y1}] }}
[time]
t_end = 1.0
cfl = 0.3
"#
        );
        let case = Case::from_toml(&text, "pulse.toml", &[]).unwrap();
        let mut sim = AnySimulation::new(&case).unwrap();
        for _ in 0..6 {
            sim.step().unwrap();
        }
        let snap = sim.snapshot();
        let active = &snap.active;
        let fluid = sim.fluid();
        eprintln!(
            "pulse at ({cx:.3}, {cy:.3}): {} of {fluid} active",
            sim.active()
        );
        let left_out: Vec<usize> = (0..active.len())
            .filter(|&k| !active[k] && !snap.boundary[k])
            .collect();
        assert!(
            left_out.len() > fluid / 3,
            "the active set should be small: {} of {fluid} left out",
            left_out.len()
        );
        // The same state with every particle computed: the rates there.
        let rates = sim.rates_of_every_particle().unwrap();
        let fluid_rates = || {
            (0..rates.len())
                .filter(|&k| !snap.boundary[k])
                .map(|k| rates[k])
        };
        let scale = fluid_rates().fold((0.0f64, 0.0f64, 0.0f64), |m, r| {
            (m.0.max(r.0), m.1.max(r.1.abs()), m.2.max(r.2.abs()))
        });
        assert!(scale.0 > 0.0 && scale.1 > 0.0 && scale.2 > 0.0);
        for &k in &left_out {
            let (a, nd, ed) = rates[k];
            assert!(
                a <= 1e-10 * scale.0 && nd.abs() <= 1e-10 * scale.1 && ed.abs() <= 1e-10 * scale.2,
                "particle {k} at ({}, {}) was left out, but its rates are |a| = {a:e}, ndot = {nd:e}, edot = {ed:e} (largest {scale:?})",
                snap.x[k],
                snap.y[k]
            );
        }
    }
}

/// With skipping on (the default), one and two threads give the same bits, on the chamber at
/// 50 per unit (a pipelined sweep) with a part of the fluid quiet.
#[test]
fn skipping_is_the_same_at_one_and_two_threads() {
    let case = load(
        "cases/chamber-air-air.toml",
        &["resolution.per_unit_length=50", "scheme.skip_quiet=true"],
    );
    let on = |threads: usize| {
        common::on_threads(threads, || {
            let mut sim = AnySimulation::new(&case).unwrap();
            for _ in 0..10 {
                sim.step().unwrap();
            }
            assert!(sim.active() < sim.fluid() / 2, "{} active", sim.active());
            sim.snapshot()
        })
    };
    let (a, b) = (on(1), on(2));
    assert_eq!(a.active, b.active);
    for ((name, x), (_, y)) in a.fields().into_iter().zip(b.fields()) {
        for (i, (p, q)) in x.iter().zip(y.iter()).enumerate() {
            assert_eq!(p.to_bits(), q.to_bits(), "{name}[{i}]: {p} vs {q}");
        }
    }
    assert!(a.u.iter().any(|u| u.abs() > 1e-3));
}
