//! The remap phase of a sweep: the cells moved by the Lagrangian phase are mapped back onto
//! the fixed cells. Through each fixed face passes the volume `delta = u* dt` swept by the
//! moving face, carrying the state of the Lagrangian cell it was cut from (the upwind one),
//! averaged over the swept part of that cell's limited linear reconstruction (second order
//! in space and, the swept region being that of the step's displacement, in time: van Leer's
//! scheme for advection).
//!
//! Reconstructed: `rho, u, u_t, p, alpha`. Through a face pass
//! `mass = delta rho_f`, `momentum = mass (u_f, ut_f)`, volume fraction `delta alpha_f` and
//! total energy `delta (p_f G(alpha_f) + P(alpha_f)) + mass |u_f|^2 / 2`: the internal energy
//! is carried per unit *volume* from `p` and `alpha`, the mixture rule's condition for a
//! uniform-pressure interface to stay uniform (see `mixture.rs`). Every quantity moves by
//! fluxes, so mass, momentum, total energy and phase volume are conserved to round-off.

use super::mixture::Mixture;
use super::sweep::{Edge, GHOSTS, LineMut, Work, fill_ghosts, limit};

/// Remaps the Lagrangian cells in `w` onto the fixed cells of width `dx`, writing the new
/// conservative state into `line`.
pub(super) fn remap(
    w: &mut Work,
    line: LineMut<'_>,
    edges: [Edge; 2],
    mix: &Mixture,
    dx: f64,
    dt: f64,
) {
    let n = w.n;
    let g = GHOSTS;
    fill_ghosts(&mut w.rho, n, edges, 1.0);
    fill_ghosts(&mut w.u, n, edges, -1.0);
    fill_ghosts(&mut w.ut, n, edges, 1.0);
    fill_ghosts(&mut w.p, n, edges, 1.0);
    fill_ghosts(&mut w.alpha, n, edges, 1.0);
    fill_ghosts(&mut w.vol, n, edges, 1.0);

    for k in 1..n + 2 * g - 1 {
        // Reciprocal distances between centres.
        let hl = 2.0 / (w.vol[k - 1] + w.vol[k]);
        let hr = 2.0 / (w.vol[k] + w.vol[k + 1]);
        let slope = |q: &[f64]| limit((q[k] - q[k - 1]) * hl, (q[k + 1] - q[k]) * hr);
        w.s_rho[k] = slope(&w.rho);
        w.s_u[k] = slope(&w.u);
        w.s_ut[k] = slope(&w.ut);
        w.s_p[k] = slope(&w.p);
        w.s_alpha[k] = slope(&w.alpha);
    }

    for f in 0..=n {
        let delta = dt * w.ustar[f];
        // The donor cell and the offset of the swept part's centre from the donor's centre.
        let (k, off) = if delta > 0.0 {
            let k = f + g - 1;
            (k, 0.5 * (w.vol[k] - delta))
        } else if delta < 0.0 {
            let k = f + g;
            (k, -0.5 * (w.vol[k] + delta))
        } else {
            w.f_m[f] = 0.0;
            w.f_mn[f] = 0.0;
            w.f_mt[f] = 0.0;
            w.f_e[f] = 0.0;
            w.f_a[f] = 0.0;
            continue;
        };
        let rho = w.rho[k] + w.s_rho[k] * off;
        let u = w.u[k] + w.s_u[k] * off;
        let ut = w.ut[k] + w.s_ut[k] * off;
        let p = w.p[k] + w.s_p[k] * off;
        let alpha = w.alpha[k] + w.s_alpha[k] * off;
        let m = delta * rho;
        w.f_m[f] = m;
        w.f_mn[f] = m * u;
        w.f_mt[f] = m * ut;
        w.f_e[f] = delta * mix.rho_e(p, alpha) + 0.5 * m * (u * u + ut * ut);
        w.f_a[f] = delta * alpha;
    }

    // Divided by dx, not multiplied by 1/dx: the contents are `rho dx` again next sweep, and
    // `(c / dx) dx` rounds without bias where `(c (1/dx)) dx` drifts by the same factor
    // every step (a mass drift of 1e-14 over a few thousand steps).
    for i in 0..n {
        let k = i + g;
        line.rho[i] = (w.mass[i] + w.f_m[i] - w.f_m[i + 1]) / dx;
        line.mn[i] = (w.mom_n[i] + w.f_mn[i] - w.f_mn[i + 1]) / dx;
        line.mt[i] = (w.mom_t[i] + w.f_mt[i] - w.f_mt[i + 1]) / dx;
        line.en[i] = (w.energy[i] + w.f_e[i] - w.f_e[i + 1]) / dx;
        line.alpha[i] = (w.alpha[k] * w.vol[k] + w.f_a[i] - w.f_a[i + 1]) / dx;
    }
}
