//! Accuracy against the exact Riemann solution, conservation and determinism on the 1D tubes.
//! The thresholds are the issue's acceptance figures; a failure means the scheme (or a change
//! to it) no longer reproduces the study's results, not that the threshold should move.

use std::path::Path;

use sphview::case::Case;
use sphview::headless::{self, RunOptions, RunResult};
use sphview::status::{NoObserver, Outcome};

fn run(file: &str, overrides: &[&str]) -> RunResult {
    let over: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let case = Case::load(Path::new(file), &over).expect("valid case");
    headless::run(&case, &RunOptions::default(), &mut NoObserver).expect("runs")
}

#[test]
fn air_air_tube_matches_the_exact_solution() {
    let r = run("cases/air-air.toml", &[]);
    let s = &r.summary;
    assert_eq!(s.status, Outcome::Finished);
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
    assert_eq!(s.status, Outcome::Finished, "{:?}", s.blow_up);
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

#[test]
fn sedov_blast_matches_the_self_similar_solution() {
    // 25 particles per unit (2500 fluid particles, 344 steps, about 2 s), run to t = 0.6, the
    // deposit in the square its figures were measured on.
    let case = Case::load(
        Path::new("cases/hard/sedov-square.toml"),
        &[
            "scheme.preset=study".to_string(),
            "resolution.per_unit_length=25".to_string(),
        ],
    )
    .expect("valid case");
    let dir = std::env::temp_dir().join(format!("sphview-sedov-{}", std::process::id()));
    let opts = RunOptions {
        out_dir: Some(dir.clone()),
        ..Default::default()
    };
    let r = headless::run(&case, &opts, &mut NoObserver).expect("runs");
    let s = &r.summary;
    assert_eq!(s.status, Outcome::Finished, "{:?}", s.blow_up);
    let c = s.sedov_errors.as_ref().expect("Sedov comparison");
    assert!(c.valid, "the exact shock stays inside the domain");
    // The particles hold the energy the boxes' areas give: E = 1 exactly.
    assert!((c.energy - 1.0).abs() < 1e-12, "E = {}", c.energy);
    assert_eq!(c.centre, [0.0, 0.0]);
    assert!((c.shock_radius_exact - 0.7777).abs() < 1e-4);
    // Measured here: +0.74 spacings. Beyond 2 spacings the blast has the wrong energy (the
    // deposit, the time step or the energy equation) or the shock speed is off.
    let d = c.shock_spacings.expect("a shock found");
    assert!(d.abs() <= 2.0, "shock {d:+.2} spacings off");
    // Measured: scaled L1 rho 8.29e-2, p 2.10e-1 over r < 1.25 R. The smoothed shell (its
    // ring-mean peak about 3.2 against the exact 6) and a core that keeps the deposit's
    // energy make most of it; above these bounds the shell or the core got worse.
    let (rho, p) = (c.disc_scaled.rho, c.disc_scaled.p);
    assert!(rho <= 0.10, "scaled L1(rho) = {rho:e}");
    assert!(p <= 0.25, "scaled L1(p) = {p:e}");
    // The failure docs/hard-cases.md records: the deposit's particles expand without being shocked,
    // their evolved number density stays about 4 times the summed one, and they keep their
    // energy. Measured: 0.476 within R/2 against the exact 0.155. Should this pass, the
    // hard-case table is out of date.
    assert!(
        c.core_thermal > 2.5 * c.core_thermal_exact,
        "core thermal energy {} (exact {})",
        c.core_thermal,
        c.core_thermal_exact
    );
    let drift = s.conservation_drift;
    assert_eq!(drift.mass, 0.0);
    assert!(drift.energy.abs() < 1e-3, "energy drift {:e}", drift.energy);
    // summary.json carries the comparison; radial.csv one row per fluid particle.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let sj = &json["sedov_errors"];
    assert_eq!(sj["disc_scaled"]["rho"].as_f64(), Some(rho));
    assert_eq!(sj["shock_spacings"].as_f64(), Some(d));
    let csv = std::fs::read_to_string(dir.join("radial.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("r,rho,u,u_r,p,e,rho_exact,u_exact,p_exact,e_exact")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), s.fluid_particles);
    assert!(
        rows.iter()
            .all(|v| v.len() == 10 && v.iter().all(|x| x.is_finite()))
    );
    assert!(rows.windows(2).all(|w| w[0][0] <= w[1][0]), "sorted by r");
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("{}", headless::table(s));
}

#[test]
fn sedov_blast_with_conductivity_carries_the_core_energy_out() {
    // The fix docs/hard-cases.md offers: conductivity at the 1D figure's alpha_e = 0.5, beta_e = 1.0,
    // on the square deposit its figures were measured on.
    // At 25 per unit it moves a quarter of the core's excess out (measured 0.358 within R/2,
    // 0.476 without, exact 0.155) and the shock stays within 2 spacings (measured +1.08); at
    // 50 and 100 per unit it halves the L1 errors (docs/hard-cases.md).
    let r = run(
        "cases/hard/sedov-square.toml",
        &[
            "resolution.per_unit_length=25",
            "scheme.alpha_e=0.5",
            "scheme.beta_e=1.0",
        ],
    );
    let s = &r.summary;
    assert_eq!(s.status, Outcome::Finished, "{:?}", s.blow_up);
    let c = s.sedov_errors.as_ref().expect("Sedov comparison");
    let d = c.shock_spacings.expect("a shock found");
    assert!(d.abs() <= 2.0, "shock {d:+.2} spacings off");
    assert!(
        c.core_thermal <= 0.40,
        "core thermal energy {}",
        c.core_thermal
    );
    assert!(
        c.disc_scaled.rho <= 0.13,
        "scaled L1(rho) = {:e}",
        c.disc_scaled.rho
    );
    assert!(s.conservation_drift.energy.abs() < 1e-3);
}
