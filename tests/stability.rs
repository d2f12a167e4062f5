//! Hard cases for a bounded number of steps: fields finite, density positive, `P + p_ref > 0`,
//! mass exact, momentum (walls included) and energy conserved. Where the scheme as written
//! fails (water-air), the failure is asserted to be a clean stop that names the particle, and
//! the offered fix is asserted to hold.

use std::path::Path;

use sphview::case::Case;
use sphview::sph::AnySimulation;

/// Steps `case` up to `steps` times (or to its end) and checks every particle.
fn check(file: &str, overrides: &[&str], steps: usize) {
    let over: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let case = Case::load(Path::new(file), &over).unwrap_or_else(|e| panic!("{e}"));
    let mut sim = AnySimulation::new(&case).unwrap();
    for _ in 0..steps {
        if sim.finished() {
            break;
        }
        if let Err(b) = sim.step() {
            panic!("{file} {overrides:?}: {b}");
        }
    }
    let s = sim.snapshot();
    let phases: Vec<f64> = case.phases.iter().map(|p| p.p_ref).collect();
    for i in 0..s.len() {
        let p_ref = phases[s.phase[i] as usize];
        assert!(
            s.rho[i].is_finite()
                && s.rho[i] > 0.0
                && s.p[i].is_finite()
                && s.p[i] + p_ref > 0.0
                && s.u[i].is_finite()
                && s.e[i].is_finite(),
            "{file}: particle {i}: rho {} p {} u {}",
            s.rho[i],
            s.p[i],
            s.u[i]
        );
    }
    let d = sim.drift();
    assert_eq!(d.mass, 0.0, "{file}");
    assert!(
        d.momentum < 1e-10,
        "{file}: momentum drift {:e}",
        d.momentum
    );
    assert!(d.energy.abs() < 1e-3, "{file}: energy drift {:e}", d.energy);
}

#[test]
fn leblanc_is_stable() {
    check("cases/hard/leblanc.toml", &[], 1500);
}

/// Without the grad-h terms a particle by Leblanc's contact falls to `n` = 0.034 at the end,
/// so its `h` (36) is four tube lengths: the cell grid's reach is then longer than the grid
/// (which panicked in the reach's dilation before the fix).
#[test]
fn leblanc_without_grad_h_runs_to_its_end() {
    check(
        "cases/hard/leblanc.toml",
        &["scheme.grad_h=false"],
        usize::MAX,
    );
}

#[test]
fn liquid_gas_at_pressure_ratio_1e4_is_stable() {
    check("cases/hard/liquid-gas-1e4.toml", &[], 1500);
}

#[test]
fn one_two_three_is_stable() {
    check("cases/hard/one-two-three.toml", &[], 1500);
}

#[test]
fn strong_blast_is_stable() {
    check("cases/hard/strong-blast.toml", &[], 1500);
}

#[test]
fn sedov_blast_is_stable() {
    // The first 250 of 635 steps at 50 per unit, the deposit in a square: its pressure ratio
    // of 6e7 against the ambient gas, the violent start, and the core emptying.
    check("cases/hard/sedov-square.toml", &[], 250);
    // The deposit in a disc: 12.7 against 1e-6, over five spacings of radius.
    check("cases/hard/sedov.toml", &[], 250);
}

#[test]
fn water_air_blows_up_cleanly_with_the_default_and_holds_with_the_fix() {
    // The study's scheme (the robust preset runs it: tests/phases.rs): the rho-form mass flux
    // drives an air particle's n negative within
    // about 100 steps (benchmarks.md saw the same). The run must stop with a named particle.
    let study = ["scheme.preset=study".to_string()];
    let case = Case::load(Path::new("cases/hard/water-air.toml"), &study).unwrap();
    let mut sim = AnySimulation::new(&case).unwrap();
    let err = (0..400)
        .find_map(|_| sim.step().err())
        .expect("the default blows up");
    assert_eq!(err.phase, "air");
    assert!(err.step > 10 && err.step < 400, "{err}");
    assert!(err.to_string().contains("particle"), "{err}");
    // The offered fix: a five times smaller step keeps it finite (at five times the cost).
    check(
        "cases/hard/water-air.toml",
        &["scheme.preset=study", "time.dt=2e-8"],
        1500,
    );
}
