//! The Lagrangian phase of a sweep: cell-centred Godunov-type hydrodynamics in mass
//! coordinates (the cell faces move with the fluid), second order by MUSCL-Hancock.
//!
//! 1. Limited slopes of `rho, u, p` in each cell; the primitive Lagrangian equations
//!    `Drho/Dt = -rho du/dx`, `Du/Dt = -(1/rho) dp/dx`, `Dp/Dt = -rho c^2 du/dx` move the
//!    cell's two face states half a step (a face state with no real sound speed falls back to
//!    the cell's own, first-order, state).
//! 2. At each face an approximate Riemann solver gives the face velocity `u*` and pressure
//!    `p*`: the linearised (acoustic) solver with two-shock impedances,
//!    `Z_k = rho_k (A_k s_k + sqrt(A_k^2 s_k^2 + c_k^2))`, `A = (gamma + 1)/4`, `s_k` the
//!    compression of side `k` (`max(0, u_L - u*)` on the left), the Rankine-Hugoniot mass flux
//!    of a shock of that strength; iterated a fixed number of times from the acoustic
//!    `Z = rho c` (converged, this is the exact two-shock solution).
//! 3. Each cell's contents change by face fluxes (`m` per unit cross-section):
//!    `m u += -dt (p*_R - p*_L)`, `m E += -dt (p* u*_R - p* u*_L)`, width `+= dt (u*_R - u*_L)`,
//!    and the volume fraction of each cell is carried with it unchanged (`D alpha/Dt = 0`,
//!    the interface-advection closure of the five-equation model).
//!
//! Every formula is written so that a mirrored line gives the mirrored result to the bit, and a
//! state with uniform `u` and `p` gives `u* = u`, `p* = p` exactly.

use super::mixture::CellMix;
use super::sweep::{Edge, GHOSTS, LineMut, SweepError, Work, limit};

/// Impedance iterations of the two-shock face solver after the acoustic start.
const IMPEDANCE_ITERATIONS: usize = 3;

/// One side of a face: state, acoustic impedance `rho c`, and `rho A`.
#[derive(Debug, Clone, Copy)]
struct Side {
    u: f64,
    p: f64,
    z0: f64,
    a: f64,
}

impl Side {
    fn new(rho: f64, u: f64, p: f64, cm: &CellMix) -> Side {
        Side {
            u,
            p,
            z0: (rho * cm.rho_c2(p)).sqrt(),
            a: rho * cm.shock_slope(),
        }
    }

    /// The mass flux of a shock compressing this side by `s` (`rho c` for `s = 0`).
    #[inline]
    fn impedance(&self, s: f64) -> f64 {
        let b = self.a * s;
        b + (b * b + self.z0 * self.z0).sqrt()
    }

    /// The same state seen through a wall.
    fn mirror(self) -> Side {
        Side { u: -self.u, ..self }
    }
}

/// `(u*, p*)` of the linearised Riemann problem with impedances `zl`, `zr`, written around the
/// mean states so that equal sides give their own `u` and `p` exactly:
/// `u* = (zl ul + zr ur + pl - pr) / (zl + zr)`,
/// `p* = (zr pl + zl pr - zl zr (ur - ul)) / (zl + zr)`.
#[inline]
fn linear_star(l: &Side, r: &Side, zl: f64, zr: f64) -> (f64, f64) {
    let sum = zl + zr;
    let us = 0.5 * (l.u + r.u) + (0.5 * (zl - zr) * (l.u - r.u) + (l.p - r.p)) / sum;
    let ps = 0.5 * (l.p + r.p) + (0.5 * (zr - zl) * (l.p - r.p) - zl * zr * (r.u - l.u)) / sum;
    (us, ps)
}

/// The face solution with two-shock impedances.
fn star(l: &Side, r: &Side) -> (f64, f64) {
    let (mut zl, mut zr) = (l.z0, r.z0);
    let mut star = linear_star(l, r, zl, zr);
    for _ in 0..IMPEDANCE_ITERATIONS {
        let (sl, sr) = ((l.u - star.0).max(0.0), (star.0 - r.u).max(0.0));
        if sl == 0.0 && sr == 0.0 {
            // Neither side is compressed: the acoustic impedances stand (and the answer with
            // them); most faces of a smooth flow stop here.
            break;
        }
        (zl, zr) = (l.impedance(sl), r.impedance(sr));
        star = linear_star(l, r, zl, zr);
    }
    star
}

/// Step 1: the half-step face states of every cell that borders a face of the line (the
/// real cells and one ghost each side).
pub(super) fn face_states(w: &mut Work, dx: f64, dt: f64) {
    let n = w.n;
    let half = 0.5 * dt / dx;
    for k in 1..n + 2 * GHOSTS - 1 {
        let (rho, u, p, cm) = (w.rho[k], w.u[k], w.p[k], w.mix[k]);
        let d_rho = limit(rho - w.rho[k - 1], w.rho[k + 1] - rho);
        let du = limit(u - w.u[k - 1], w.u[k + 1] - u);
        let dp = limit(p - w.p[k - 1], w.p[k + 1] - p);
        let rho_h = rho - half * rho * du;
        let u_h = u - half * dp / rho;
        let p_h = p - half * cm.rho_c2(p) * du;
        let (lr, lu, lp) = (rho_h - 0.5 * d_rho, u_h - 0.5 * du, p_h - 0.5 * dp);
        let (rr, ru, rp) = (rho_h + 0.5 * d_rho, u_h + 0.5 * du, p_h + 0.5 * dp);
        let ok = lr > 0.0 && rr > 0.0 && cm.rho_c2(lp) > 0.0 && cm.rho_c2(rp) > 0.0;
        if ok {
            (w.lrho[k], w.lu[k], w.lp[k]) = (lr, lu, lp);
            (w.rrho[k], w.ru[k], w.rp[k]) = (rr, ru, rp);
        } else {
            (w.lrho[k], w.lu[k], w.lp[k]) = (rho, u, p);
            (w.rrho[k], w.ru[k], w.rp[k]) = (rho, u, p);
        }
    }
}

/// Step 2: `u*`, `p*` at every face; a wall face sees the mirror of its inner side, so
/// `u* = 0` there (set exactly: walls do no work).
pub(super) fn face_solutions(w: &mut Work, edges: [Edge; 2]) {
    let n = w.n;
    for f in 0..=n {
        let (kl, kr) = (f + GHOSTS - 1, f + GHOSTS);
        let mut l = Side::new(w.rrho[kl], w.ru[kl], w.rp[kl], &w.mix[kl]);
        let mut r = Side::new(w.lrho[kr], w.lu[kr], w.lp[kr], &w.mix[kr]);
        let wall = (f == 0 && edges[0] == Edge::Wall) || (f == n && edges[1] == Edge::Wall);
        if f == 0 && edges[0] == Edge::Wall {
            l = r.mirror();
        }
        if f == n && edges[1] == Edge::Wall {
            r = l.mirror();
        }
        let (us, ps) = star(&l, &r);
        w.ustar[f] = if wall { 0.0 } else { us };
        w.pstar[f] = ps;
    }
}

/// Step 3: the cells' contents after the Lagrangian phase, and their new primitive state (in
/// the `Work` cell arrays, for the remap). Returns the walls' impulse `dt (p*_0 - p*_n)`.
pub(super) fn update(
    w: &mut Work,
    line: &LineMut<'_>,
    dx: f64,
    dt: f64,
) -> Result<f64, SweepError> {
    let n = w.n;
    for i in 0..n {
        let k = i + GHOSTS;
        let (ul, ur) = (w.ustar[i], w.ustar[i + 1]);
        let (pl, pr) = (w.pstar[i], w.pstar[i + 1]);
        let m = line.rho[i] * dx;
        let mom = line.mn[i] * dx - dt * (pr - pl);
        let mt = line.mt[i] * dx;
        let energy = line.en[i] * dx - dt * (pr * ur - pl * ul);
        let vol = dx + dt * (ur - ul);
        if vol.is_nan() || vol <= 0.0 {
            return Err(SweepError {
                cell: i,
                what: format!(
                    "the Lagrangian cell inverted (width {:.3e} of dx): the time step is too long",
                    vol / dx
                ),
            });
        }
        let u = mom / m;
        let inv_vol = 1.0 / vol;
        let rho = m * inv_vol;
        let rho_e = (energy - 0.5 * (mom * u + mt * w.ut[k])) * inv_vol;
        let alpha = w.alpha[k];
        let cm = &w.mix[k];
        let p = cm.pressure(rho_e);
        let rc2 = cm.rho_c2(p);
        if !(rc2 > 0.0 && rc2.is_finite()) {
            return Err(SweepError {
                cell: i,
                what: format!(
                    "no real sound speed after the Lagrangian phase: rho {rho:e}, p {p:e}, alpha {alpha:.4}"
                ),
            });
        }
        w.rho[k] = rho;
        w.u[k] = u;
        w.p[k] = p;
        w.vol[k] = vol;
        w.mass[i] = m;
        w.mom_n[i] = mom;
        w.mom_t[i] = mt;
        w.energy[i] = energy;
    }
    Ok(dt * (w.pstar[0] - w.pstar[n]))
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::grid::mixture::Mixture;

    fn side(rho: f64, u: f64, p: f64) -> Side {
        Side::new(rho, u, p, &CellMix::new(&Mixture::new(&[(1.4, 0.0)]), 1.0))
    }

    #[test]
    fn equal_sides_give_their_own_state_exactly() {
        let m = Mixture::new(&[(4.4, 6e8), (1.4, 0.0)]);
        let l = Side::new(1000.0, 123.456, 1e9, &CellMix::new(&m, 1.0));
        let r = Side::new(50.0, 123.456, 1e9, &CellMix::new(&m, 0.0));
        assert_eq!(star(&l, &r), (123.456, 1e9));
    }

    #[test]
    fn mirrored_faces_are_mirrored_to_the_bit() {
        let l = side(1.0, 0.3, 1.0);
        let r = side(0.125, -0.1, 0.1);
        let (us, ps) = star(&l, &r);
        let (um, pm) = star(&r.mirror(), &l.mirror());
        assert_eq!((us, ps), (-um, pm));
        let (uw, _) = star(&l, &l.mirror());
        assert_eq!(uw, 0.0);
    }

    #[test]
    fn strong_shock_impedance_is_close_to_exact() {
        // Two colliding streams: the exact star pressure from crate::riemann.
        let (rho, u, p, gamma) = (1.0, 2.0, 1.0, 1.4);
        let exact = crate::riemann::solve(
            crate::riemann::Primitive::new(rho, u, p),
            crate::riemann::Gas::ideal(gamma),
            crate::riemann::Primitive::new(rho, -u, p),
            crate::riemann::Gas::ideal(gamma),
            0.0,
        )
        .unwrap();
        let (us, ps) = star(&side(rho, u, p), &side(rho, -u, p));
        assert!(us.abs() < 1e-15);
        // The acoustic solver alone is 30 % low here; the iterated two-shock impedances are exact
        // when both waves are shocks.
        let rel = (ps - exact.p_star) / exact.p_star;
        assert!(
            rel.abs() < 1e-3,
            "p* {ps} exact {} ({rel:+.3})",
            exact.p_star
        );
    }
}
