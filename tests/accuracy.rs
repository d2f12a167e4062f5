//! Accuracy against the exact Riemann solution, conservation and determinism on the 1D tubes.
//! The thresholds are the acceptance figures; a failure means the scheme (or a change
//! to it) no longer reproduces the study's results, not that the threshold should move.

use std::path::Path;

use sphview::case::Case;
use sphview::headless::{self, NoObserver, RunOptions, RunResult, Status};

fn run(file: &str, overrides: &[&str]) -> RunResult {
    let over: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let case = Case::load(Path::new(file), &over).expect("valid case");
    headless::run(&case, &RunOptions::default(), &mut NoObserver).expect("runs")
}

#[test]
fn air_air_tube_matches_the_exact_solution() {
    let r = run("cases/air-air.toml", &[]);
    let s = &r.summary;
    assert_eq!(s.status, Status::Finished);
    assert_eq!(s.steps, 2000);
    let e = s.errors.as_ref().expect("exact reference");
    assert!(e.valid, "no wave may reach the tube ends by t = 0.2");
    let l1 = e.l1("rho", false).expect("rho");
    // The study's parameters at 400 particles: a direct transcription of scheme.md reached
    // 2.7e-3; above 4e-3 a term or the integrator is wrong.
    assert!(l1 <= 4e-3, "L1(rho) = {l1:e}");
    let (side, shock) = &e.shocks[0];
    assert_eq!(side, "right");
    // The shock is captured within 1.5 spacings of the exact position.
    assert!(shock.abs() <= 1.5, "shock {shock} spacings off");
    let c = e.contact.expect("contact found");
    assert!(c.abs() <= 3.0, "contact {c} spacings off");
    assert!(
        s.validation_failures.is_empty(),
        "{:?}",
        s.validation_failures
    );
    eprintln!("{}", headless::table(s));
}

#[test]
fn air_air_tube_conserves_mass_momentum_and_energy() {
    let r = run("cases/air-air.toml", &[]);
    let d = r.summary.conservation_drift;
    // Masses are fixed per particle: total mass is exact.
    assert_eq!(d.mass, 0.0);
    // Every pair term is antisymmetric: momentum moves only by round-off (and the walls, which
    // the waves do not reach by t = 0.2). 1e-12 of sum m c is far above round-off.
    assert!(d.momentum < 1e-12, "momentum drift {:e}", d.momentum);
    // Leap-frog with a velocity predictor is not exactly conservative with dissipation; the
    // drift must stay at the level the transcription showed (about 1e-5).
    assert!(d.energy.abs() < 1e-4, "energy drift {:e}", d.energy);
    let masses: f64 = r.snapshot.mass.iter().sum();
    let first = Case::load(Path::new("cases/air-air.toml"), &[]).unwrap();
    let sim = sphview::sph::AnySimulation::new(&first).unwrap();
    assert_eq!(masses, sim.initial_totals().mass);
}

#[test]
fn liquid_gas_tube_is_finite_and_accurate() {
    let r = run("cases/liquid-gas.toml", &[]);
    let s = &r.summary;
    assert_eq!(s.status, Status::Finished, "{:?}", s.blow_up);
    let snap = &r.snapshot;
    for i in 0..snap.len() {
        assert!(
            snap.rho[i].is_finite()
                && snap.p[i].is_finite()
                && snap.u[i].is_finite()
                && snap.e[i].is_finite()
        );
    }
    let e = s.errors.as_ref().expect("exact reference");
    assert!(e.valid, "at t = 1.5e-4 all four waves are inside [0, 1]");
    // Scaled by each field's maximum, as the study plots it. Above 2e-2 the liquid-gas
    // contact or shock is badly wrong (the transcription gave 1.0e-2 for rho).
    let rho = e.l1("rho", true).unwrap();
    let p = e.l1("p", true).unwrap();
    assert!(rho < 2e-2, "scaled L1(rho) = {rho:e}");
    assert!(p < 2e-2, "scaled L1(p) = {p:e}");
    eprintln!("{}", headless::table(s));
}

#[test]
fn rerun_gives_the_same_numbers_bit_for_bit() {
    let a = run("cases/air-air.toml", &["time.t_end=0.02"]);
    let b = run("cases/air-air.toml", &["time.t_end=0.02"]);
    for (name, x, y) in [
        ("x", &a.snapshot.x, &b.snapshot.x),
        ("rho", &a.snapshot.rho, &b.snapshot.rho),
        ("u", &a.snapshot.u, &b.snapshot.u),
        ("e", &a.snapshot.e, &b.snapshot.e),
    ] {
        for (i, (p, q)) in x.iter().zip(y.iter()).enumerate() {
            assert_eq!(p.to_bits(), q.to_bits(), "{name}[{i}]: {p} vs {q}");
        }
    }
}

#[test]
fn exact_comparison_is_reported_invalid_once_a_wave_leaves() {
    // The liquid's rarefaction reaches x = 0 at t = 1.88e-4: at 2.5e-4 the comparison is off.
    let r = run("cases/liquid-gas.toml", &["time.t_end=2.5e-4"]);
    let e = r.summary.errors.as_ref().unwrap();
    assert!(!e.valid);
    assert!(
        (e.valid_until - 0.5 / 2653.3).abs() < 1e-3 * e.valid_until,
        "{}",
        e.valid_until
    );
    assert!(
        r.summary
            .validation_failures
            .iter()
            .any(|f| f.contains("not valid"))
    );
}
