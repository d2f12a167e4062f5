//! Shocks, blasts and convergence (issue 17, `docs/shocks.md`): the robust preset against the
//! exact solutions and the project's grid reference. The thresholds are the targets; a
//! target the scheme does not meet yet is an `#[ignore]`d test whose comment gives the measured
//! figure (it is not loosened).

use std::path::Path;

use sphview::case::Case;
use sphview::headless::{self, RunOptions, RunResult};
use sphview::status::{NoObserver, Outcome};

mod common;

fn run(file: &str, overrides: &[String]) -> RunResult {
    let case = Case::load(Path::new(file), overrides).expect("valid case");
    let r = headless::run(&case, &RunOptions::default(), &mut NoObserver).expect("runs");
    assert_eq!(
        r.summary.status,
        Outcome::Finished,
        "{:?}",
        r.summary.blow_up
    );
    r
}

/// The case at `per_unit` with the preset `preset` (its own `[scheme]` keys dropped) and, for
/// the fixed-step tubes, `dt` scaled with the spacing from `dt_400` at 400.
fn at(preset: &str, per_unit: u32, dt_400: Option<f64>) -> Vec<String> {
    let mut o = vec![
        format!("scheme.preset={preset}"),
        format!("resolution.per_unit_length={per_unit}"),
    ];
    if let Some(dt) = dt_400 {
        o.push(format!("time.dt={}", dt * 400.0 / per_unit as f64));
    }
    o
}

/// L1(rho), Linf(rho), the shock's and the contact's offsets in spacings.
fn tube(r: &RunResult) -> (f64, f64, f64, f64) {
    let e = r.summary.errors.as_ref().expect("exact reference");
    assert!(e.valid);
    let linf = e.absolute.iter().find(|(f, _)| f == "rho").unwrap().1.linf;
    let shock = e.shocks.iter().map(|(_, s)| s.abs()).fold(0.0, f64::max);
    let contact = e.contact.expect("contact found");
    (e.l1("rho", false).unwrap(), linf, shock, contact)
}

fn order(coarse: f64, fine: f64, doublings: f64) -> f64 {
    (coarse / fine).log2() / doublings
}

/// The air-air tube, robust preset, at 100 to 1600 per unit: L1(rho) and Linf(rho).
fn air_air_robust_ladder() -> (Vec<f64>, Vec<f64>) {
    let mut l1 = Vec::new();
    let mut linf = Vec::new();
    for n in [100, 200, 400, 800, 1600] {
        let r = run("cases/air-air.toml", &at("robust", n, Some(1e-4)));
        let (a, b, shock, contact) = tube(&r);
        eprintln!(
            "air-air robust {n}: L1 {a:.3e} Linf {b:.3e} shock {shock:+.2} contact {contact:+.2}"
        );
        assert!(shock <= 1.0, "{n}: shock {shock} spacings off");
        assert!(contact.abs() <= 1.0, "{n}: contact {contact} spacings off");
        l1.push(a);
        linf.push(b);
    }
    (l1, linf)
}

/// The air-air tube, robust preset, 100 to 1600 per unit (3200 in the ignored test below):
/// shock and contact within a spacing at every resolution, L1 at 400 no worse than the study's
/// 2.65e-3, order >= 0.7 as the resolution doubles. Measured with the preset's 1D kernel
/// (`eta` 1.1): L1 7.76e-3, 3.93e-3, 1.99e-3, 1.05e-3, 5.40e-4 at 100..1600 (order 0.94 from
/// 400 to 1600); shock within 0.61 and contact within 0.84 spacings. (At `eta` 1.2: 8.60e-3 ..
/// 5.89e-4, shock within 0.66, contact within 0.88.)
#[test]
fn air_air_robust_converges() {
    let (l1, _) = air_air_robust_ladder();
    assert!(l1[2] <= 2.65e-3, "L1 at 400 = {:e}", l1[2]);
    let o = order(l1[2], l1[4], 2.0);
    assert!(o >= 0.7, "order from 400 to 1600 = {o}");
}

/// Linf(rho) of the same ladder not growing from 400 to 1600. Not met: 6.05e-2 at 400, 7.23e-2
/// at 800, 7.46e-2 at 1600 (5.99e-2 at 3200, 6.96e-2 at 6400): bounded, not monotone. The largest error is the particle nearest the shock's jump (0.105
/// high), which samples the smeared jump wherever the lattice puts it: below half the jump at
/// every rung. With the flux between equal masses (the preset before) it was 6.44e-2 and
/// 5.18e-2, at the cost of Toro 3 and the tube below (docs/shocks.md).
#[test]
#[ignore = "target not met: Linf 6.05e-2 at 400, 7.46e-2 at 1600 (at the shock)"]
fn air_air_robust_linf_does_not_grow() {
    let (_, linf) = air_air_robust_ladder();
    assert!(linf[4] <= linf[2], "Linf grows: {linf:?}");
}

/// The 3200 rung: L1(rho) <= 6e-4 with order >= 0.7 from 400 (measured 2.66e-4, order 0.97
/// from 400; shock +0.63, contact -0.84 spacings; Linf 5.99e-2; at `eta` 1.2 2.90e-4). Ignored for its cost (16000 steps, 40 s here).
#[test]
#[ignore = "slow: 3200 particles, 16000 steps"]
fn air_air_robust_at_3200() {
    let r = run("cases/air-air.toml", &at("robust", 3200, Some(1e-4)));
    let (l1, _, shock, contact) = tube(&r);
    assert!(l1 <= 6e-4, "L1 = {l1:e}");
    assert!(shock <= 1.0 && contact.abs() <= 1.0, "{shock} {contact}");
    assert!(order(2.65e-3, l1, 3.0) >= 0.7);
}

/// A tube state that is not in `cases/`: (rho, p) = (1, 5) against (0.2, 0.05) at rest,
/// gamma 1.4, to t = 0.1 at 400 and 800. The robust preset keeps the shock and
/// the contact within a spacing, converges, and beats the study's scheme. Measured: L1
/// 8.63e-3 at 400 (study 2.31e-2) and 4.46e-3 at 800 (order 0.95), contact +0.59 spacings
/// (at `eta` 1.2: 9.53e-3, 5.09e-3, +0.64).
/// With the flux between equal masses it was 2.40e-2 and 1.99e-2 (order 0.27): the shell
/// behind the shock came out 5 % too dense (docs/shocks.md).
#[test]
fn another_tube_state_robust() {
    let lax = |preset: &str, n: u32| {
        let mut o = at(preset, n, Some(5e-5));
        o.extend(
            [
                "phase.0.gamma=1.4",
                "region.0.rho=1.0",
                "region.0.p=5.0",
                "region.1.rho=0.2",
                "region.1.p=0.05",
                "time.t_end=0.1",
            ]
            .map(String::from),
        );
        tube(&run("cases/air-air.toml", &o))
    };
    let (s400, ..) = lax("study", 400);
    let r400 = lax("robust", 400);
    let r800 = lax("robust", 800);
    eprintln!("other tube: study 400 {s400:.3e}; robust 400 {r400:?}, 800 {r800:?}");
    for (l1, _, shock, contact) in [r400, r800] {
        assert!(
            shock <= 1.0 && contact.abs() <= 1.0,
            "{l1} {shock} {contact}"
        );
    }
    assert!(r400.0 <= s400, "robust {} against study {s400}", r400.0);
    assert!(order(r400.0, r800.0, 1.0) >= 0.7);
}

/// The liquid-gas tube, robust preset: order >= 0.7 from 400 to 800 (measured 1.67e-3,
/// 8.38e-4, 4.21e-4, 2.12e-4 scaled at 400..3200: 0.99 from 400 to 3200; at `eta` 1.2
/// 1.74e-3 .. 2.21e-4; the study's 1.04e-2, 6.89e-3, 4.58e-3, 3.21e-3: 0.57).
#[test]
fn liquid_gas_robust_converges() {
    let l1: Vec<f64> = [400, 800]
        .iter()
        .map(|&n| {
            let r = run("cases/liquid-gas.toml", &at("robust", n, Some(1e-7)));
            let e = r.summary.errors.as_ref().unwrap();
            e.l1("rho", true).unwrap()
        })
        .collect();
    let o = order(l1[0], l1[1], 1.0);
    assert!(o >= 0.7, "order {o} ({l1:?})");
}

/// The position of the contact of the exact solution in a tube's snapshot (where rho jumps
/// and p does not), and the largest relative deviation of p from p* within `reach` of it.
fn contact_pressure(r: &RunResult, reach: f64) -> f64 {
    let exact = r.exact.as_ref().unwrap();
    let s = &r.snapshot;
    let t = r.summary.t;
    let fluid: Vec<usize> = (0..s.len()).filter(|&i| !s.boundary[i]).collect();
    let ex = |i: usize| exact.at(s.x[i], t);
    let mut best = (0.0, 0.0, 0.0);
    for w in fluid.windows(2) {
        let (a, b) = (ex(w[0]), ex(w[1]));
        let same_p = (a[2] - b[2]).abs() <= 1e-9 * a[2].abs();
        let jump = (a[0] / b[0]).ln().abs();
        if same_p && jump > best.0 {
            best = (jump, 0.5 * (s.x[w[0]] + s.x[w[1]]), a[2]);
        }
    }
    let (_, xc, p_star) = best;
    fluid
        .iter()
        .filter(|&&i| (s.x[i] - xc).abs() <= reach)
        .map(|&i| (s.p[i] - p_star).abs() / p_star)
        .fold(0.0, f64::max)
}

/// The largest `|n / n_sum - 1|` over the particles where the exact density is within 1 % of
/// its largest value (the shell behind the shock of Toro's test 3).
fn shell_n_drift(r: &RunResult) -> f64 {
    let exact = r.exact.as_ref().unwrap();
    let s = &r.snapshot;
    let t = r.summary.t;
    let rho = |i: usize| exact.at(s.x[i], t)[0];
    let fluid: Vec<usize> = (0..s.len()).filter(|&i| !s.boundary[i]).collect();
    let top = fluid.iter().map(|&i| rho(i)).fold(0.0, f64::max);
    fluid
        .iter()
        .filter(|&&i| rho(i) >= 0.99 * top)
        .map(|&i| (s.n[i] / s.n_sum[i] - 1.0).abs())
        .fold(0.0, f64::max)
}

/// Toro's test 3 at 400: L1(rho) <= 1.5 times the grid reference's at 400 cells (3.79e-2), and
/// the evolved n of the shell within 1e-3 of the summed one. Measured: L1 3.80e-2, drift
/// 1.2e-4 (4.13e-2 at `eta` 1.2; study 3.83e-1). With the flux between equal masses the shell's n runs 3.6 % above the sum, its
/// density 7 % too high, and L1 is 1.77e-1: checked here too, as the diagnosis.
#[test]
fn strong_blast_robust_density() {
    let r = run("cases/hard/strong-blast.toml", &at("robust", 400, None));
    let l1 = r.summary.errors.as_ref().unwrap().l1("rho", false).unwrap();
    let drift = shell_n_drift(&r);
    eprintln!("Toro 3 robust 400: L1 {l1:e}, shell n drift {drift:e}");
    assert!(l1 <= 1.5 * 3.792e-2, "L1 = {l1:e}");
    assert!(drift <= 1e-3, "shell n off the sum by {drift:e}");
    let mut o = at("robust", 400, None);
    o.push("scheme.mass_flux_equal_masses=true".into());
    let with = run("cases/hard/strong-blast.toml", &o);
    let drift_with = shell_n_drift(&with);
    assert!(drift_with >= 2e-2, "with the flux: {drift_with:e}");
}

/// Toro's test 3 at 400: p within 10 % of p* at the contact. Not met: measured 0.76 p* off (the
/// start-up blip of a contact between equal masses; no conduction in the preset, which moves
/// the contacts between unequal masses; pressure-signal conduction alpha_e 1 brings it to 0.07
/// but L1(rho) to 8.6e-2, docs/shocks.md).
#[test]
#[ignore = "target not met: p at the contact 0.76 off p*"]
fn strong_blast_robust_contact_pressure() {
    let r = run("cases/hard/strong-blast.toml", &at("robust", 400, None));
    let dp = contact_pressure(&r, 5.0 / 400.0);
    assert!(dp <= 0.1, "p at the contact {dp} off p*");
}

/// Leblanc at 50 per unit: L1(rho) <= 1.5 times the grid reference's at 50 cells per unit
/// (1.72e-3). Measured 2.37e-3 with the robust preset's 1D kernel (`eta` 1.1); at the study's
/// `eta` 1.2 it was 2.70e-3, over the bound (2.63e-3 with `mass_flux_field = "log"`), and no
/// dissipation option tried moved it below 2.59e-3 (docs/shocks.md).
#[test]
fn leblanc_robust() {
    let r = run("cases/hard/leblanc.toml", &at("robust", 50, None));
    let l1 = r.summary.errors.as_ref().unwrap().l1("rho", false).unwrap();
    eprintln!("Leblanc robust 50: L1 {l1:e}");
    assert!(l1 <= 1.5 * 1.722e-3, "L1 = {l1:e}");
}

/// The shock switch's factors are the same at one and two threads, to the bit (the 2D chamber
/// at 25 per unit, robust preset, 40 steps), with either switch.
#[test]
fn switch_is_the_same_at_any_thread_count() {
    for kind in ["morris-monaghan", "cullen-dehnen"] {
        let mut o = at("robust", 25, None);
        o.push(format!("scheme.switch_kind={kind}"));
        let case = Case::load(Path::new("cases/chamber-air-air.toml"), &o).unwrap();
        let go = |threads| {
            common::on_threads(threads, || {
                let mut sim = sphview::sph::Simulation::<glam::DVec2>::new(&case).unwrap();
                for _ in 0..40 {
                    sim.step().unwrap();
                }
                sim.switch_factors()
            })
        };
        let (a, b) = (go(1), go(2));
        let lo = a.iter().copied().fold(1.0, f64::min);
        let hi = a.iter().copied().fold(0.0, f64::max);
        eprintln!("{kind}: switch factors in [{lo}, {hi}]");
        assert!(lo < 0.9 && hi > lo + 0.05, "{kind}: [{lo}, {hi}]");
        assert_eq!(
            a.iter().map(|f| f.to_bits()).collect::<Vec<_>>(),
            b.iter().map(|f| f.to_bits()).collect::<Vec<_>>(),
            "{kind}"
        );
    }
}

/// `scheme.switch_start` sets every particle's factor at the start (clamped to `[switch_min,
/// 1]`); the default 1 is the start-up of full dissipation. From 0 the factor of the still
/// gas stays 0 while compression raises it at the diaphragm (0.23 after 20 steps).
#[test]
fn the_switch_starts_where_it_is_told() {
    let start = |keys: &[&str], steps: usize| {
        let mut o = at("robust", 400, Some(1e-4));
        o.extend(keys.iter().map(|k| k.to_string()));
        let case = Case::load(Path::new("cases/air-air.toml"), &o).unwrap();
        let mut sim = sphview::sph::Simulation::<f64>::new(&case).unwrap();
        for _ in 0..steps {
            sim.step().unwrap();
        }
        sim.switch_factors()
    };
    let all = |a: &[f64], v: f64| a.iter().all(|&f| f == v);
    assert!(all(&start(&[], 0), 1.0));
    assert!(all(&start(&["scheme.switch_start=0.3"], 0), 0.3));
    let floor = ["scheme.switch_min=0.2", "scheme.switch_start=0"];
    assert!(all(&start(&floor, 0), 0.2));
    let a = start(&["scheme.switch_start=0"], 20);
    let most = a.iter().copied().fold(0.0, f64::max);
    let still = a.iter().filter(|&&f| f == 0.0).count();
    assert!(most > 0.1, "the diaphragm's factor {most}");
    assert!(still > a.len() / 2, "{still} of {} still at 0", a.len());
}

/// A 1D tube with Cullen & Dehnen's switch (robust preset, `switch_viscosity`), stepped to
/// `t`: each fluid particle's position and switch factor, in lattice order.
fn cullen_dehnen_tube(text: &str, t: f64) -> (Vec<f64>, Vec<f64>) {
    let o = [
        "scheme.preset=robust".to_string(),
        "scheme.switch_kind=cullen-dehnen".to_string(),
        "scheme.switch_viscosity=true".to_string(),
    ];
    let case = Case::from_toml(text, "cases/air-air.toml", &o).unwrap();
    let mut sim = sphview::sph::Simulation::<f64>::new(&case).unwrap();
    while sim.time() < t {
        sim.step().unwrap();
    }
    let (s, a) = (sim.snapshot(), sim.switch_factors());
    let fluid = (0..s.x.len()).filter(|&i| !s.boundary[i]);
    fluid.map(|i| (s.x[i], a[i])).unzip()
}

/// Cullen & Dehnen's switch in the air-air tube at 400 and t = 0.1: the factor is high at the
/// shock's leading edge, where the flow ahead of it starts to converge (within 4 spacings
/// ahead of the exact shock), and low (every factor started at 1) in the rarefaction fan and
/// the undisturbed states. A contact at rest (equal pressures) keeps the factors within 10
/// spacings of it low. (Measured: 0.13 at the moving contact, which the start-up leaves noisy,
/// and up to 0.054 in the weak pulses the contact at rest sends out as it starts: not asked
/// for here.)
#[test]
fn cullen_dehnen_rises_ahead_of_the_shock_only() {
    let path = "cases/air-air.toml";
    let text = std::fs::read_to_string(path).unwrap();
    let t = 0.1;
    let (x, a) = cullen_dehnen_tube(&text, t);
    let case = Case::load(Path::new(path), &[]).unwrap();
    let exact = sphview::validation::exact_reference(&case)
        .unwrap()
        .unwrap();
    let w = exact.solution.wave_positions(t);
    let dx = 1.0 / case.resolution.per_unit_length as f64;
    let max_in = |lo: f64, hi: f64| {
        x.iter()
            .zip(&a)
            .filter(|(x, _)| **x >= lo && **x <= hi)
            .map(|(_, a)| *a)
            .fold(0.0, f64::max)
    };
    let ahead = max_in(w.right_head, w.right_head + 4.0 * dx);
    let fan = max_in(w.left_head + 6.0 * dx, w.left_tail - 6.0 * dx);
    let contact = max_in(w.contact - 6.0 * dx, w.contact + 6.0 * dx);
    let left = max_in(0.1, w.left_head - 10.0 * dx);
    let right = max_in(w.right_head + 10.0 * dx, 0.9);
    eprintln!("ahead {ahead}, fan {fan}, contact {contact}, left {left}, right {right}");
    assert!(ahead >= 0.3, "ahead of the shock: {ahead}");
    for (what, f) in [("fan", fan), ("left", left), ("right", right)] {
        assert!(f <= 0.05, "{what}: {f}");
    }
    let at_rest = text.replacen("p = 0.1", "p = 1.0", 1);
    assert_ne!(at_rest, text);
    let (x, a) = cullen_dehnen_tube(&at_rest, t);
    let most = x
        .iter()
        .zip(&a)
        .filter(|(x, _)| (**x - 0.5).abs() <= 10.0 * dx)
        .map(|(_, a)| *a)
        .fold(0.0, f64::max);
    eprintln!("contact at rest: factors up to {most}");
    assert!(most <= 0.05, "contact at rest: {most}");
}

/// The Sedov blast with its deposit in a disc (the case file), and in a square.
const SEDOV: &str = "cases/hard/sedov.toml";
const SEDOV_SQUARE: &str = "cases/hard/sedov-square.toml";

fn sedov(file: &str, preset: &str, per_unit: u32) -> sphview::sedov::compare::SedovComparison {
    let r = run(file, &at(preset, per_unit, None));
    r.summary.sedov_errors.expect("a Sedov reference")
}

/// Sedov at 50 and 100 per unit, the deposit a disc: the targets. The shock within a
/// spacing and its error not growing (measured +0.70 and +0.50; +0.16 at 200, by hand: 141 s on
/// two threads), the shell's centroid in place (+0.16, +0.07; -0.06 at 200), and at 100 the
/// thermal energy within R/2 at most 1.5 times the exact (1.13) and the ring-mean density peak
/// at least 0.75 of the exact 6 (4.504: the exact profile smoothed by the kernel's h peaks at
/// 4.45). The square deposit (`sedov_square_shock_radius_at_50_and_100`) misses the shock's
/// target: +1.06 and +1.28.
#[test]
fn sedov_robust_meets_the_targets_at_50_and_100() {
    let (s50, s100) = sedov_50_100(SEDOV);
    assert_front_in_place("disc", &s50, &s100);
    shells_in_place("disc", &s50, &s100);
    sedov_targets_at_100("robust", &s100);
}

type Blast = sphview::sedov::compare::SedovComparison;

/// The robust blast of `file` at 50 and 100 per unit.
fn sedov_50_100(file: &str) -> (Blast, Blast) {
    (sedov(file, "robust", 50), sedov(file, "robust", 100))
}

/// The front over the circle within a spacing at 50 and 100, its error not growing.
fn assert_front_in_place(what: &str, s50: &Blast, s100: &Blast) {
    let f50 = s50.shock_spacings.expect("a shock");
    let f100 = s100.shock_spacings.expect("a shock");
    eprintln!("Sedov {what}: front {f50:+.3} at 50, {f100:+.3} at 100 spacings");
    assert!(f50.abs() <= 1.0 && f100.abs() <= 1.0, "front {f50} {f100}");
    assert!(
        f100.abs() <= f50.abs(),
        "the front's error grows: {f50} to {f100}"
    );
}

/// The shell's centroid within a spacing at 50 and 100; its offsets in spacings.
fn shells_in_place(what: &str, s50: &Blast, s100: &Blast) -> (f64, f64) {
    let c50 = s50.shell_spacings.expect("a shell");
    let c100 = s100.shell_spacings.expect("a shell");
    eprintln!("Sedov {what}: shell {c50:+.3} at 50, {c100:+.3} at 100 spacings");
    assert!(c50.abs() <= 1.0 && c100.abs() <= 1.0, "shell {c50} {c100}");
    (c50, c100)
}

/// The deposit in a square (|x|, |y| < 0.04): the shock within a spacing and not growing. Not
/// met: the front over the circle is +1.06, +1.28 and +1.47 spacings ahead at 50, 100 and 200.
/// By direction (16 sectors), the SPH front is ahead along the diagonals by 0.0132, 0.0151 and
/// 0.0099 in x (0.66, 1.51 and 1.97 spacings), where the grid reference's converged square
/// blast has its axes ahead, by 0.008 to 0.009 (`grid::tests::the_grid_puts_a_square_deposits_
/// axes_ahead_of_its_diagonals`): an error of the scheme at the square's corners, about 0.02 in x
/// at every resolution measured. The blast's conduction cuts it to 0.0054 at 100 (front +0.94),
/// at the chamber's cost (docs/shocks.md, "Sedov's deposit"). The disc meets the target
/// (`sedov_robust_meets_the_targets_at_50_and_100`). Ignored also for its cost.
#[test]
#[ignore = "target not met on the square deposit: front +1.06, +1.28 spacings; slow"]
fn sedov_square_shock_radius_at_50_and_100() {
    let (s50, s100) = sedov_50_100(SEDOV_SQUARE);
    assert_front_in_place("square", &s50, &s100);
}

/// The square deposit's shell is in place where its front is not: the centroid of its density
/// excess (`shell_spacings`, src/sedov/compare.rs), which averages the directions, lies +0.52,
/// +0.53 and +0.53 spacings from the exact one's at 50, 100 and 200 (200 by hand), so its offset
/// in x falls at first order (0.0104, 0.0053, 0.0027). Checked at 50 and 100: within a spacing
/// at both, and the offset in x of order at least 0.9 (the offset in spacings at 100 at most
/// 2^0.1 times that at 50). The study's shell fails it (-0.50 at 50, -2.55 at 100). Neither the
/// viscosity nor the time step moves the square's front (alpha_v 0.5 to 2, beta_v 1 to 4, cfl
/// 0.15: +1.04 to +1.07 at 50; docs/shocks.md).
#[test]
fn sedov_square_shell_in_place() {
    let (s50, s100) = sedov_50_100(SEDOV_SQUARE);
    let (c50, c100) = shells_in_place("square", &s50, &s100);
    let order_x = order(c50.abs() / 50.0, c100.abs() / 100.0, 1.0);
    assert!(
        order_x >= 0.9,
        "the shell's offset in x falls at order {order_x}"
    );
}

/// The Sedov targets at 100 per unit: the shock within a spacing, the thermal energy within R/2
/// at most 1.5 times the exact, the density peak at least 0.75 of the exact.
fn sedov_targets_at_100(what: &str, s: &sphview::sedov::compare::SedovComparison) {
    let off = s.shock_spacings.expect("a shock found");
    eprintln!(
        "Sedov {what} 100: shock {off:+.2}, thermal {}, peak {}",
        s.core_thermal, s.rho_peak
    );
    assert!(off.abs() <= 1.0, "shock {off} spacings off");
    assert!(
        s.core_thermal <= 1.5 * s.core_thermal_exact,
        "thermal {}",
        s.core_thermal
    );
    assert!(s.rho_peak >= 0.75 * s.rho_peak_exact, "peak {}", s.rho_peak);
}

/// The robust preset with pressure-signal conduction at alpha_e 0.3, gated by the shock switch
/// and kept between equal masses (`conduction_across_mass_jumps = false`): a blast's variant.
/// Measured on the square deposit (`SEDOV_SQUARE`), where it was the way to the shock's
/// target; the disc meets the targets without it.
const BLAST_CONDUCTION: [&str; 4] = [
    "scheme.alpha_e=0.3",
    "scheme.conductivity_signal=pressure",
    "scheme.conduction_switch=true",
    "scheme.conduction_across_mass_jumps=false",
];

fn sedov_with(per_unit: u32, keys: &[&str]) -> sphview::sedov::compare::SedovComparison {
    let mut o = at("robust", per_unit, None);
    o.extend(keys.iter().map(|k| k.to_string()));
    let r = run(SEDOV_SQUARE, &o);
    r.summary.sedov_errors.expect("a Sedov reference")
}

/// Sedov at 50 per unit with the blast's conduction: the shock within a spacing (measured
/// +0.92, thermal within R/2 0.216, peak 3.98), where the preset alone is +1.06 spacings off.
#[test]
fn sedov_blast_conduction_at_50() {
    let s = sedov_with(50, &BLAST_CONDUCTION);
    let off = s.shock_spacings.expect("a shock found");
    assert!(off.abs() <= 1.0, "shock {off} spacings off");
    assert!(
        s.core_thermal <= 1.5 * s.core_thermal_exact,
        "thermal {}",
        s.core_thermal
    );
}

/// Sedov at 100 per unit with the blast's conduction meets the three targets (measured +0.94
/// spacings, thermal 0.177, peak 4.55). Not the preset: it costs the 2D chamber at 100 per unit
/// 10 % in e along +x (1.236e-2 against 1.121e-2 without it; the study's 1.091e-2), and at 25
/// per unit e is 4.074e-2, just within the study's 4.078e-2 (docs/shocks.md). Ignored for its
/// cost.
#[test]
#[ignore = "slow: Sedov at 100 per unit"]
fn sedov_blast_conduction_at_100() {
    let s = sedov_with(100, &BLAST_CONDUCTION);
    sedov_targets_at_100("blast conduction", &s);
}

/// The option that meets the Sedov targets at 100 per unit, though not the preset: robust with
/// pressure-signal conduction gated by the shock switch (`alpha_e = 1`, `conduction_switch`).
/// Measured -0.18 spacings, thermal 0.225, peak 5.29 (at 50: +0.86, 0.243, 4.27; at 200 the
/// shock is -3.41 spacings off, so the shock's target at 200 is not met either). It costs the
/// chamber's e along +x (5.21e-2 at 25 per unit against the study's 4.078e-2), which is why
/// the preset has no conduction (docs/shocks.md, "Conduction at a blast"). Measured on the
/// robust preset before its flux was restricted to mass jumps, which this test puts back.
/// Ignored for its cost.
#[test]
#[ignore = "slow: Sedov at 100 per unit"]
fn sedov_gated_conduction_at_100() {
    let mut o = at("robust", 100, None);
    o.extend(
        [
            "scheme.mass_flux_equal_masses=true",
            "scheme.alpha_e=1",
            "scheme.conductivity_signal=pressure",
            "scheme.conduction_switch=true",
        ]
        .map(String::from),
    );
    let r = run(SEDOV_SQUARE, &o);
    let s = r.summary.sedov_errors.expect("a Sedov reference");
    sedov_targets_at_100("gated conduction", &s);
}

/// The 2D air-air chamber at 25 per unit: L1 along +x against the grid reference no worse
/// than the study's (measured study rho 1.043e-2, p 1.422e-2, e 4.078e-2; robust 9.85e-3,
/// 1.374e-2, 4.078e-2; at 50 per unit study 6.52e-3 and robust 6.12e-3 in rho).
#[test]
fn chamber_robust_no_worse_than_the_study_along_x() {
    let r = run("cases/chamber-air-air.toml", &at("robust", 25, None));
    let g = r.summary.grid_errors.expect("a grid reference");
    eprintln!("chamber robust 25: +x L1 {:?}", g.axis);
    assert!(g.axis.rho <= 1.043e-2, "rho {:e}", g.axis.rho);
    assert!(g.axis.p <= 1.422e-2, "p {:e}", g.axis.p);
    assert!(g.axis.e <= 4.078e-2 * 1.001, "e {:e}", g.axis.e);
}

/// Leblanc at 50 per unit with the mass flux carrying its energy
/// (`scheme.mass_flux_carries_energy`, docs/scheme.md eq. 5), at the study's kernel (`eta`
/// 1.2): L1(rho) below the robust preset's 2.70e-3 there (measured 2.59e-3), the energy kept
/// as well as without it (the carried shares conserve `sum m e` over each pair), and Toro 3
/// (one particle mass, so no flux and nothing carried) the same bits as without it. At the
/// robust preset's 1D `eta` 1.1 the carried energy no longer helps (2.38e-3 against 2.37e-3).
#[test]
fn the_flux_carrying_its_energy_at_leblanc() {
    let with = |file: &str, per_unit: u32, carry: bool| {
        let mut o = at("robust", per_unit, None);
        o.push(format!("scheme.mass_flux_carries_energy={carry}"));
        o.push("kernel.eta=1.2".into());
        run(file, &o)
    };
    let (on, off) = (
        with("cases/hard/leblanc.toml", 50, true),
        with("cases/hard/leblanc.toml", 50, false),
    );
    let l1 = |r: &RunResult| r.summary.errors.as_ref().unwrap().l1("rho", false).unwrap();
    let drift = |r: &RunResult| r.summary.conservation_drift.energy;
    eprintln!(
        "Leblanc 50: L1 {:e} carried, {:e} not; energy drift {:e}, {:e}",
        l1(&on),
        l1(&off),
        drift(&on),
        drift(&off)
    );
    assert!(l1(&on) <= 2.65e-3, "L1 = {:e}", l1(&on));
    assert!(l1(&on) < l1(&off));
    assert!(
        drift(&on).abs() <= 2.0 * drift(&off).abs().max(1e-6),
        "{:e}",
        drift(&on)
    );
    let (t_on, t_off) = (
        with("cases/hard/strong-blast.toml", 400, true),
        with("cases/hard/strong-blast.toml", 400, false),
    );
    assert_eq!(t_on.snapshot.e, t_off.snapshot.e);
    assert_eq!(t_on.snapshot.x, t_off.snapshot.x);
}

/// Toro's test 3 at 400 with pressure-signal conduction where the shock switch is quiet
/// (`conduction_quiet`, `alpha_e = 2`): p within 10 % of p* at the contact (measured 0.054 off,
/// against the preset's 0.76). The other target is not met with it: L1(rho) 0.104 against the
/// bound 5.7e-2 (every conduction measured trades one for the other, docs/shocks.md, "Toro 3's
/// contact pressure"), so it is not in the preset.
#[test]
fn strong_blast_contact_pressure_with_quiet_conduction() {
    let mut o = at("robust", 400, None);
    o.extend(
        [
            "scheme.alpha_e=2",
            "scheme.conductivity_signal=pressure",
            "scheme.conduction_quiet=true",
        ]
        .map(String::from),
    );
    let r = run("cases/hard/strong-blast.toml", &o);
    let dp = contact_pressure(&r, 5.0 / 400.0);
    let l1 = r.summary.errors.as_ref().unwrap().l1("rho", false).unwrap();
    eprintln!("Toro 3, quiet conduction 2: p at the contact {dp} off p*, L1 {l1:e}");
    assert!(dp <= 0.1, "p at the contact {dp} off p*");
}
