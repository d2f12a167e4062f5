//! The Sedov reference of a 2D case, and SPH particles against it as a function of the radius
//! from the blast's centre: mean absolute differences (L1) of `rho`, the speed `|v|` and `p`
//! over a disc a little larger than the blast, absolute and scaled by each exact field's
//! maximum, and the shock radius of the particles against the exact `R(t)`, in lattice
//! spacings.
//!
//! The particles' shock radius: their density is averaged in rings one spacing wide; from the
//! ring of the highest mean `rho_peak` outward, the radius where the ring means fall through
//! `(rho0 + rho_peak) / 2` (linear between the two rings around it, each at the mean radius
//! of its particles). A smeared but centred jump crosses its half height at the exact shock,
//! whatever its peak (the smoothed SPH peak stays well below the exact `6 rho0`).
//!
//! A second position, of the shell rather than of its front: the centroid radius of the density
//! excess `(rho - rho0)+` over the particles between `CORE_RADII` and `DISC_RADII` exact shock
//! radii, of the particles' `rho` against that of the exact density at the same particles (so
//! the lattice's sampling is the same on both sides). It does not see how the front is shaped:
//! a shell smeared about its place keeps its centroid, where the half-height crossing of a
//! lowered, widened front moves out.
//!
//! The front by direction: the same half-height crossing in each of `SECTORS` equal sectors
//! around the centre, and their spread (the largest minus the smallest offset). A round blast
//! has a spread of a few tenths of a spacing (its rings hold fewer particles per sector); a
//! deposit whose corners reach the shock shows there (a square's: faster along the diagonals).
//! Where the sectors differ, the ring means over the whole circle mix fronts at different
//! radii; the shell's centroid averages them.

use glam::DVec2;
use serde::Serialize;

use super::Sedov;
use crate::case::{Case, CaseError, ReferenceKind, box_energy};
use crate::sph::Snapshot;
use crate::sph::setup::lattice;
use crate::validation::{l1_failures, position_failure};

/// Radius of the compared disc, in exact shock radii: the whole blast and a ring of the
/// undisturbed gas ahead of it, where a smeared or misplaced shock shows.
pub const DISC_RADII: f64 = 1.25;
/// The core whose thermal energy is reported, in exact shock radii: where the exact solution
/// holds little mass at nearly uniform pressure, and SPH keeps the deposit's particles.
pub const CORE_RADII: f64 = 0.5;
/// Sectors of the front's measure by direction (module doc): 16, so that the lattice's axes
/// and its diagonals each fall within a sector of their own.
pub const SECTORS: usize = 16;
/// Points of the exact profile the field maxima and the core's energy are taken from.
const MAX_POINTS: usize = 4001;

/// The exact blast a case poses, with what it was derived from.
#[derive(Debug, Clone)]
pub struct SedovReference {
    /// The blast of the energy the fluid particles hold above the ambient state.
    pub solution: Sedov,
    /// Energy-weighted centre of the deposit.
    pub centre: [f64; 2],
    pub p_ambient: f64,
    /// The energy the region boxes hold by their exact areas; `solution.energy` counts the
    /// lattice cells instead. They agree when every box face lies between particles.
    pub energy_boxes: f64,
    /// Fluid particles holding the deposit.
    pub deposit_particles: usize,
    /// Past this time the exact shock has reached the domain edge nearest the centre.
    pub valid_until: f64,
}

/// The Sedov reference of a case with `[reference] kind = "sedov"`: the blast energy is what
/// the fluid particles hold above the ambient state (lattice cells times the pressure excess
/// over `gamma - 1`), released at its energy-weighted centre.
pub fn reference(case: &Case) -> Result<Option<SedovReference>, CaseError> {
    if case.reference.kind != ReferenceKind::Sedov {
        return Ok(None);
    }
    let invalid = |allowed: String| CaseError::Invalid {
        file: case.file(),
        key: "reference.kind".into(),
        value: "\"sedov\"".into(),
        allowed,
    };
    let lat = lattice::<DVec2>(case)?;
    let gamma = case.phases[0].gamma;
    let (rho0, p0) = (case.regions[0].rho, case.regions[0].p);
    let cell = lat.dx * lat.dx;
    let (mut energy, mut moment, mut count) = (0.0, DVec2::ZERO, 0);
    for s in lat.sites.iter().filter(|s| !s.boundary) {
        let de = (case.regions[s.region].p - p0) / (gamma - 1.0) * cell;
        if de > 0.0 {
            energy += de;
            moment += s.x * de;
            count += 1;
        }
    }
    if count == 0 {
        return Err(invalid(
            "the regions above the ambient pressure hold no fluid particle at this resolution: widen them or raise resolution.per_unit_length".into(),
        ));
    }
    let centre = moment * (1.0 / energy);
    let solution = Sedov::new(gamma, 2, rho0, energy)
        .map_err(|e| invalid(format!("no Sedov solution: {e}")))?;
    let edge = (0..2)
        .map(|k| (centre[k] - case.domain.min[k]).min(case.domain.max[k] - centre[k]))
        .fold(f64::INFINITY, f64::min);
    Ok(Some(SedovReference {
        valid_until: solution.time_to_reach(edge.max(0.0)),
        solution,
        centre: [centre.x, centre.y],
        p_ambient: p0,
        energy_boxes: box_energy(case),
        deposit_particles: count,
    }))
}

/// One number per compared field.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct RadialFields {
    pub rho: f64,
    /// The speed `|v|` against the exact radial velocity.
    pub u: f64,
    pub p: f64,
}

/// SPH against the Sedov solution at the snapshot's time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SedovComparison {
    /// Over the fluid particles within `disc_radius` of the centre: mean |SPH - exact|.
    pub disc: RadialFields,
    /// `disc` divided by `disc_max`.
    pub disc_scaled: RadialFields,
    /// The maxima of the exact fields (their post-shock values).
    pub disc_max: RadialFields,
    pub disc_particles: usize,
    /// `DISC_RADII` exact shock radii.
    pub disc_radius: f64,
    pub shock_radius_exact: f64,
    /// Where the particles' ring-averaged density falls through half its peak (module doc).
    pub shock_radius: Option<f64>,
    /// `(shock_radius - shock_radius_exact) / dx`.
    pub shock_spacings: Option<f64>,
    /// The shell's centroid against the exact one's at the same particles, in spacings
    /// (module doc); `None` when either density has no excess there.
    pub shell_spacings: Option<f64>,
    /// The front's offset in each of `SECTORS` equal sectors around the centre, sector `k`
    /// centred on the angle `k * 360 / SECTORS` degrees from +x, in spacings (module doc);
    /// `None` where a sector's front is not found.
    pub sector_shock_spacings: Vec<Option<f64>>,
    /// The largest minus the smallest of the sectors' offsets: how far the front is from
    /// round, in spacings.
    pub shock_spread_spacings: Option<f64>,
    /// Highest ring mean of the particles' density, and the exact post-shock density.
    pub rho_peak: f64,
    pub rho_peak_exact: f64,
    /// Thermal energy `sum m e` of the fluid particles within `CORE_RADII` exact shock radii,
    /// and the exact `int p / (gamma - 1) dA` there: energy the blast has not carried out.
    pub core_thermal: f64,
    pub core_thermal_exact: f64,
    /// The blast: energy the particles hold, the same by the boxes' areas, `alpha`, `gamma`,
    /// centre, and the ambient pressure the exact solution takes as 0.
    pub energy: f64,
    pub energy_boxes: f64,
    pub alpha: f64,
    pub gamma: f64,
    pub centre: [f64; 2],
    pub p_ambient: f64,
    /// `p_ambient` over the exact post-shock pressure: the counter-pressure the solution
    /// neglects, relative to the blast's.
    pub ambient_pressure_ratio: f64,
    /// True while the exact shock is inside the domain.
    pub valid: bool,
    pub valid_until: f64,
    pub t: f64,
}

/// Fluid particles as `(r, rho, |v|, v . rhat, p, e, m, angle)`, sorted by radius (ties in lattice
/// order).
fn radial_particles(s: &Snapshot, centre: [f64; 2]) -> Vec<[f64; 8]> {
    let mut v: Vec<[f64; 8]> = (0..s.len())
        .filter(|&i| !s.boundary[i])
        .map(|i| {
            let (dx, dy) = (s.x[i] - centre[0], s.y[i] - centre[1]);
            let r = dx.hypot(dy);
            let u_r = if r > 0.0 {
                (s.u[i] * dx + s.v[i] * dy) / r
            } else {
                0.0
            };
            let m = s.mass.get(i).copied().unwrap_or(0.0);
            [
                r,
                s.rho[i],
                s.u[i].hypot(s.v[i]),
                u_r,
                s.p[i],
                s.e[i],
                m,
                dy.atan2(dx),
            ]
        })
        .collect();
    v.sort_by(|a, b| a[0].total_cmp(&b[0]));
    v
}

/// Ring means of `rho` (rings `dx` wide out to `r_max`): `(mean radius, mean rho)` of each
/// ring that holds a particle, from the centre out. `prof` is sorted by radius.
fn rings<'a>(prof: impl IntoIterator<Item = &'a [f64; 8]>, dx: f64, r_max: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let (mut ring, mut n, mut sr, mut srho) = (0usize, 0usize, 0.0, 0.0);
    for q in prof.into_iter().take_while(|q| q[0] <= r_max) {
        let k = (q[0] / dx) as usize;
        if k != ring && n > 0 {
            out.push((sr / n as f64, srho / n as f64));
            (n, sr, srho) = (0, 0.0, 0.0);
        }
        ring = k;
        n += 1;
        sr += q[0];
        srho += q[1];
    }
    if n > 0 {
        out.push((sr / n as f64, srho / n as f64));
    }
    out
}

/// The shock radius of a ring profile (module doc), and its peak.
fn shock_of_rings(rings: &[(f64, f64)], rho0: f64) -> (Option<f64>, f64) {
    let Some(peak) = (0..rings.len()).max_by(|&a, &b| rings[a].1.total_cmp(&rings[b].1)) else {
        return (None, f64::NAN);
    };
    let rho_peak = rings[peak].1;
    let level = 0.5 * (rho0 + rho_peak);
    let r = rings[peak..].windows(2).find_map(|w| {
        let ((ra, a), (rb, b)) = (w[0], w[1]);
        (a >= level && b < level).then(|| ra + (level - a) / (b - a) * (rb - ra))
    });
    (r, rho_peak)
}

/// The particles of a 2D snapshot against the Sedov reference at the snapshot's time.
pub fn compare(s: &Snapshot, reference: &SedovReference, dx: f64) -> SedovComparison {
    let (sol, t) = (&reference.solution, s.t);
    let big_r = sol.shock_radius(t);
    let disc_radius = DISC_RADII * big_r;
    let core = CORE_RADII * big_r;
    let prof = radial_particles(s, reference.centre);
    let mut sum = [0.0; 3];
    let mut count = 0usize;
    // Excess-weighted sums of the radius, and the weights: SPH, then exact.
    let mut shell = [[0.0; 2]; 2];
    for q in prof.iter().take_while(|q| q[0] <= disc_radius) {
        let ex = sol.at(q[0], t);
        sum[0] += (q[1] - ex.rho).abs();
        sum[1] += (q[2] - ex.u).abs();
        sum[2] += (q[4] - ex.p).abs();
        count += 1;
        if q[0] >= core {
            for (acc, rho) in shell.iter_mut().zip([q[1], ex.rho]) {
                let w = (rho - sol.rho0).max(0.0);
                acc[0] += w * q[0];
                acc[1] += w;
            }
        }
    }
    let centroid = |acc: [f64; 2]| (acc[1] > 0.0).then(|| acc[0] / acc[1]);
    let shell_spacings = match (centroid(shell[0]), centroid(shell[1])) {
        (Some(a), Some(b)) => Some((a - b) / dx),
        _ => None,
    };
    let n = count.max(1) as f64;
    let disc = RadialFields {
        rho: sum[0] / n,
        u: sum[1] / n,
        p: sum[2] / n,
    };
    let (_, f) = sol.profile(t, disc_radius, MAX_POINTS);
    let max = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let disc_max = RadialFields {
        rho: max(&f[0]),
        u: max(&f[1]),
        p: max(&f[2]),
    };
    let by = |a: f64, m: f64| if m > 0.0 { a / m } else { f64::NAN };
    let (shock_radius, rho_peak) = shock_of_rings(&rings(&prof, dx, disc_radius), sol.rho0);
    // The particles of each sector in one pass (sorted by radius still); sector k is centred
    // on the angle k * width.
    let width = std::f64::consts::TAU / SECTORS as f64;
    let mut sectors: Vec<Vec<&[f64; 8]>> = vec![Vec::new(); SECTORS];
    for q in &prof {
        let a = (q[7] + 0.5 * width).rem_euclid(std::f64::consts::TAU);
        sectors[((a / width) as usize).min(SECTORS - 1)].push(q);
    }
    let offset = |r: f64| (r - big_r) / dx;
    let sector_shock_spacings: Vec<Option<f64>> = sectors
        .into_iter()
        .map(|sector| {
            shock_of_rings(&rings(sector, dx, disc_radius), sol.rho0)
                .0
                .map(offset)
        })
        .collect();
    let found: Vec<f64> = sector_shock_spacings.iter().flatten().copied().collect();
    let shock_spread_spacings = (found.len() == SECTORS).then(|| {
        found.iter().fold(f64::MIN, |a, &b| a.max(b))
            - found.iter().fold(f64::MAX, |a, &b| a.min(b))
    });
    let core_thermal = prof
        .iter()
        .take_while(|q| q[0] <= core)
        .map(|q| q[6] * q[5])
        .sum();
    // Trapezoids on the exact profile, whose pressure is smooth there.
    let (rs, f) = sol.profile(t, core, MAX_POINTS);
    let ring = |k: usize| 2.0 * std::f64::consts::PI * rs[k] * f[2][k] / (sol.gamma - 1.0);
    let core_thermal_exact = (1..rs.len())
        .map(|k| 0.5 * (ring(k - 1) + ring(k)) * (rs[k] - rs[k - 1]))
        .sum();
    let post = sol.post_shock(t);
    SedovComparison {
        disc,
        disc_scaled: RadialFields {
            rho: by(disc.rho, disc_max.rho),
            u: by(disc.u, disc_max.u),
            p: by(disc.p, disc_max.p),
        },
        disc_max,
        disc_particles: count,
        disc_radius,
        shock_radius_exact: big_r,
        shock_radius,
        shock_spacings: shock_radius.map(offset),
        shell_spacings,
        sector_shock_spacings,
        shock_spread_spacings,
        rho_peak,
        rho_peak_exact: post.rho,
        core_thermal,
        core_thermal_exact,
        energy: sol.energy,
        energy_boxes: reference.energy_boxes,
        alpha: sol.alpha,
        gamma: sol.gamma,
        centre: reference.centre,
        p_ambient: reference.p_ambient,
        ambient_pressure_ratio: by(reference.p_ambient, post.p),
        valid: t <= reference.valid_until,
        valid_until: reference.valid_until,
        t,
    }
}

/// `radial.csv`: every fluid particle by radius from the blast's centre, `u` its speed and
/// `u_r` its radial velocity, beside the exact fields at its radius.
pub fn radial_csv(s: &Snapshot, reference: &SedovReference) -> String {
    use std::fmt::Write as _;
    let prof = radial_particles(s, reference.centre);
    let mut out = String::with_capacity(prof.len() * 140 + 80);
    out.push_str("r,rho,u,u_r,p,e,rho_exact,u_exact,p_exact,e_exact\n");
    for q in &prof {
        let ex = reference.solution.at(q[0], s.t);
        let _ = writeln!(
            out,
            "{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
            q[0], q[1], q[2], q[3], q[4], q[5], ex.rho, ex.u, ex.p, ex.e
        );
    }
    out
}

/// The `[validate]` thresholds a Sedov comparison is judged by (L1 over the disc, absolute or
/// scaled as the case says, and the shock radius), as lines for the user.
pub fn thresholds(case: &Case, c: &SedovComparison) -> Vec<String> {
    let v = &case.validate;
    let (l, kind) = if v.scaled {
        (c.disc_scaled, "scaled L1 over the disc")
    } else {
        (c.disc, "L1 over the disc")
    };
    let mut fails = l1_failures(
        kind,
        &[
            ("rho", v.l1_rho, l.rho),
            ("u", v.l1_u, l.u),
            ("p", v.l1_p, l.p),
        ],
    );
    if let Some(limit) = v.shock_spacings {
        fails.extend(position_failure(
            "shock",
            c.shock_spacings,
            limit,
            "shock_spacings",
        ));
    }
    // (l1_e and contact_spacings are refused in a Sedov case.)
    if v.any() && !c.valid {
        fails.push(format!(
            "the Sedov comparison is not valid past t = {:.4e} (the exact shock reached the domain edge)",
            c.valid_until
        ));
    }
    fails
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A snapshot of particles on a lattice of spacing `dx` over `[-1, 1]^2` holding the exact
    /// solution at time `t`, with the radius of each scaled by `stretch` before sampling.
    fn exact_snapshot(r: &SedovReference, dx: f64, t: f64, stretch: f64) -> Snapshot {
        exact_snapshot_by(r, dx, t, |_| stretch)
    }

    /// The same with the stretch a function of the angle from +x.
    fn exact_snapshot_by(
        r: &SedovReference,
        dx: f64,
        t: f64,
        stretch: impl Fn(f64) -> f64,
    ) -> Snapshot {
        let n = (2.0 / dx).round() as usize;
        let mut s = Snapshot {
            dim: 2,
            t,
            ..Default::default()
        };
        for i in 0..n {
            for k in 0..n {
                let (x, y) = (-1.0 + (i as f64 + 0.5) * dx, -1.0 + (k as f64 + 0.5) * dx);
                let rad = x.hypot(y);
                let q = r.solution.at(rad / stretch(y.atan2(x)), t);
                s.x.push(x);
                s.y.push(y);
                s.u.push(q.u * x / rad);
                s.v.push(q.u * y / rad);
                s.rho.push(q.rho);
                s.p.push(q.p);
                s.e.push(q.e);
                s.mass.push(dx * dx * r.solution.rho0);
                s.boundary.push(false);
            }
        }
        s
    }

    fn reference_of(energy: f64) -> SedovReference {
        SedovReference {
            solution: Sedov::new(1.4, 2, 1.0, energy).unwrap(),
            centre: [0.0, 0.0],
            p_ambient: 0.0,
            energy_boxes: energy,
            deposit_particles: 1,
            valid_until: 1.0,
        }
    }

    #[test]
    fn the_exact_solution_on_particles_compares_to_zero_and_finds_its_shock() {
        let r = reference_of(1.0);
        let dx = 0.01;
        let c = compare(&exact_snapshot(&r, dx, 0.6, 1.0), &r, dx);
        assert_eq!((c.disc.rho, c.disc.p), (0.0, 0.0));
        assert!(c.disc.u < 1e-12);
        assert!((c.disc_max.rho - 6.0).abs() < 1e-12);
        // Rings a spacing wide average the jump: the estimate lies within a spacing.
        let d = c.shock_spacings.expect("a shock");
        assert!(d.abs() < 1.0, "{d} spacings");
        // The same densities on both sides of the shell's comparison.
        assert_eq!(c.shell_spacings, Some(0.0));
        assert!(c.valid);
        assert!(c.disc_particles > 0);
        // Particles of equal mass on a lattice under-sample the core's thermal energy (their
        // e is the exact one, their mass is not the exact density's): only the exact value is
        // checked, against the core's uniform pressure P(0) = 0.3729 P(1) (Sedov's table).
        let core_area = std::f64::consts::PI * (CORE_RADII * c.shock_radius_exact).powi(2);
        let p_core = 0.3729 * r.solution.post_shock(0.6).p;
        let want = p_core / 0.4 * core_area;
        assert!(
            ((c.core_thermal_exact - want) / want).abs() < 0.01,
            "{} vs {want}",
            c.core_thermal_exact
        );
    }

    #[test]
    fn a_displaced_shock_is_measured_in_spacings() {
        let r = reference_of(1.0);
        let dx = 0.01;
        let t = 0.6;
        // The blast stretched by 4 %: its shock 4 % (about 3 spacings) further out.
        let c = compare(&exact_snapshot(&r, dx, t, 1.04), &r, dx);
        let want = 0.04 * r.solution.shock_radius(t) / dx;
        let d = c.shock_spacings.expect("a shock");
        assert!((d - want).abs() < 1.0, "{d} spacings, want {want}");
        assert!(c.disc.rho > 0.0 && c.disc_scaled.rho > 0.0);
        // The shell's centroid moves by 4 % of its radius, which lies inside the shock (the
        // excess starts where the exact density passes rho0, at about 0.8 R).
        let shell = c.shell_spacings.expect("a shell");
        eprintln!("stretched: shock {d:+.2}, shell {shell:+.2}, want {want:.2}");
        assert!(
            (0.75 * want..=1.02 * want).contains(&shell),
            "{shell} spacings, want 0.8 to 1 times {want}"
        );
    }

    #[test]
    fn a_smeared_shell_keeps_its_centroid_where_its_front_moves_out() {
        let r = reference_of(1.0);
        let (dx, t) = (0.01, 0.6);
        let exact = compare(&exact_snapshot(&r, dx, t, 1.0), &r, dx);
        // Each particle's density averaged over the annulus within 3 spacings of its radius
        // (area-weighted, so the shell's mass stays where it was): a front lowered and widened
        // more than the SPH one (a ring-mean peak of 3.7 against the robust preset's 4.45 at
        // 100 per unit), moved by smearing alone.
        let mut s = exact_snapshot(&r, dx, t, 1.0);
        let w = 3.0 * dx;
        for i in 0..s.len() {
            let rad = s.x[i].hypot(s.y[i]);
            let (mut m, mut a) = (0.0, 0.0);
            for k in 0..=60 {
                let q = (rad - w + 2.0 * w * k as f64 / 60.0).max(0.0);
                m += r.solution.at(q, t).rho * q;
                a += q;
            }
            s.rho[i] = if a > 0.0 { m / a } else { s.rho[i] };
        }
        let c = compare(&s, &r, dx);
        let front = c.shock_spacings.unwrap() - exact.shock_spacings.unwrap();
        let shell = c.shell_spacings.unwrap();
        eprintln!(
            "smeared: peak {:.2}, front {front:+.2}, shell {shell:+.2} spacings",
            c.rho_peak
        );
        assert!(c.rho_peak < 5.0, "peak {}", c.rho_peak);
        assert!(front > 0.5, "the front moved {front} spacings");
        assert!(shell.abs() < 0.25, "the shell moved {shell} spacings");
    }

    #[test]
    fn the_front_by_sector_sees_a_blast_out_of_round() {
        let r = reference_of(1.0);
        let (dx, t) = (0.01, 0.6);
        let round = compare(&exact_snapshot(&r, dx, t, 1.0), &r, dx);
        assert_eq!(round.sector_shock_spacings.len(), SECTORS);
        let spread = round.shock_spread_spacings.expect("every sector's front");
        assert!(spread < 0.5, "a round blast spreads {spread} spacings");
        // Its shock 1 % further out along the axes and 1 % nearer along the diagonals: the
        // sectors centred on them (0 and 2) differ by about 2 % of R (1.56 spacings), less the
        // sectors' own averaging of the cosine (a factor 0.9).
        let eps = 0.01;
        let square = compare(
            &exact_snapshot_by(&r, dx, t, |a| 1.0 + eps * (4.0 * a).cos()),
            &r,
            dx,
        );
        let want = 2.0 * eps * r.solution.shock_radius(t) / dx;
        let spread = square.shock_spread_spacings.expect("every sector's front");
        let s = &square.sector_shock_spacings;
        let (axis, diagonal) = (s[0].unwrap(), s[2].unwrap());
        eprintln!(
            "out of round: spread {spread:.2}, axis {axis:+.2}, diagonal {diagonal:+.2}, want {want:.2}"
        );
        assert!(
            (0.7 * want..=1.1 * want).contains(&spread),
            "{spread}, want {want}"
        );
        assert!(axis - diagonal > 0.7 * want, "{axis} {diagonal}");
        // The shell's centroid averages the directions: it stays.
        assert!(square.shell_spacings.unwrap().abs() < 0.25);
    }

    #[test]
    fn radial_csv_has_one_row_per_fluid_particle() {
        let r = reference_of(1.0);
        let s = exact_snapshot(&r, 0.1, 0.6, 1.0);
        let csv = radial_csv(&s, &r);
        let mut lines = csv.lines();
        assert_eq!(
            lines.next(),
            Some("r,rho,u,u_r,p,e,rho_exact,u_exact,p_exact,e_exact")
        );
        assert_eq!(lines.count(), s.len());
        for line in csv.lines().skip(1) {
            let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
            assert_eq!(v.len(), 10);
            assert!(v.iter().all(|x| x.is_finite()), "{line}");
            // The particles hold the exact state: the columns agree.
            assert_eq!(v[1], v[6]);
            assert!((v[3] - v[7]).abs() < 1e-12);
        }
    }
}
