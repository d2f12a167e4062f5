//! Signal velocities: one per dissipation term, `vsig_X = alpha_X cbar_ij - beta_X w_ij`
//! (`docs/scheme.md`, Dissipation), and the time-step signal `c_i + c_j - 3 min(w_ij, 0)`
//! (Time stepping).

use super::lane::Lane;

/// `vsig = alpha cbar - beta w`.
#[inline(always)]
pub fn vsig<L: Lane>(alpha: L, beta: L, cbar: L, w_ij: L) -> L {
    alpha * cbar - beta * w_ij
}

/// The pair mean `(a + b) / 2` (`cbar`, `nbar`, `rhobar`, `Fbar`).
#[inline(always)]
pub fn mean<L: Lane>(a: L, b: L) -> L {
    L::splat(0.5) * (a + b)
}

/// The pressure-jump signal of the conductivity, `sqrt(|P_i - P_j| / rhobar)` (Price 2008).
#[inline(always)]
pub fn pressure_signal<L: Lane>(p_i: L, p_j: L, rhobar: L) -> L {
    let dp = p_i - p_j;
    // |dp| = -min(dp, -dp).
    let zero = L::splat(0.0);
    ((zero - dp.min(zero - dp)) / rhobar).sqrt()
}

/// The relative pressure jump of a pair, `f = |P_i - P_j| / (|P_i| + |P_j|)` in `[0, 1]` (0
/// where both pressures are 0): 1 across a jump into near vacuum (a blast's front), about 0.1
/// at a contact's pressure blip; a pressure ratio `r` gives `(r - 1) / (r + 1)`.
#[inline(always)]
pub fn jump_fraction<L: Lane>(p_i: L, p_j: L) -> L {
    let zero = L::splat(0.0);
    // |x| = -min(x, -x).
    let abs = |x: L| zero - x.min(zero - x);
    let sum = abs(p_i) + abs(p_j);
    (abs(p_i - p_j) / sum).masked(zero.lt(sum))
}

/// The weight of `conduction_by_jump`: `max(0, (f - f_0) / (1 - f_0))` of the pair's
/// `jump_fraction` `f`, with `scale = 1 / (1 - f_0)` (0 for `f_0 >= 1`): 0 below the
/// threshold, 1 at `f = 1`, linear between.
#[inline(always)]
pub fn jump_weight<L: Lane>(p_i: L, p_j: L, f_0: L, scale: L) -> L {
    let zero = L::splat(0.0);
    let w = (jump_fraction(p_i, p_j) - f_0) * scale;
    // max(w, 0) = -min(-w, 0).
    zero - (zero - w).min(zero)
}

/// The sound speed of the impedance mean, for a pair of two phases (`impedance_mean`):
/// `c* = c_i c_j (rho_i + rho_j) / (rho_i c_i + rho_j c_j)`, so that `rho_h c* = 2 Z_i Z_j /
/// (Z_i + Z_j)` with `Z = rho c` and `rho_h = 2 rho_i rho_j / (rho_i + rho_j)` the density the
/// viscosity's `m_i m_j / rhobar` carries. Symmetric in `i, j` to the bit; `c` for equal states.
#[inline(always)]
pub fn impedance_speed<L: Lane>(c_i: L, c_j: L, rho_i: L, rho_j: L) -> L {
    c_i * c_j * (rho_i + rho_j) / (rho_i * c_i + rho_j * c_j)
}

/// The pair signal speed the varying time step is limited by.
#[inline(always)]
pub fn timestep_signal<L: Lane>(c_i: L, c_j: L, w_ij: L) -> L {
    c_i + c_j - L::splat(3.0) * w_ij.min(L::splat(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::lane::check_lanes;

    /// Approaching pairs (where the dissipation takes `vsig`), sound speeds over many scales;
    /// the time-step signal of approaching and receding pairs.
    #[test]
    fn signal_speeds_in_every_lane() {
        let draw = |r: &mut crate::sph::lane::check::Rng| {
            [
                r.range(0.0, 3.0),
                r.range(0.0, 3.0),
                r.scale(1e-3, 1e4),
                r.scale(1e-3, 1e4),
                -r.range(0.0, 50.0),
            ]
        };
        check_lanes!(
            "signal::vsig, mean",
            draw,
            |alpha, beta, c_i, c_j, w| [vsig(alpha, beta, mean(c_i, c_j), w), mean(c_i, c_j)],
            reference: |[a, b, ci, cj, w]: [f64; 5]| [a * (ci + cj) / 2.0 - b * w, (ci + cj) / 2.0],
            tol: 1e-12
        );
        // Two phases up to a density ratio of 1e4 (water beside air): `rho_h c*` is the
        // harmonic mean of the impedances.
        let draw = |r: &mut crate::sph::lane::check::Rng| {
            [
                r.scale(1.0, 1e4),
                r.scale(1.0, 1e4),
                r.scale(1e-3, 1e4),
                r.scale(1e-3, 1e4),
            ]
        };
        check_lanes!(
            "signal::impedance_speed",
            draw,
            |c_i, c_j, rho_i, rho_j| [impedance_speed(c_i, c_j, rho_i, rho_j)],
            reference: |[ci, cj, ri, rj]: [f64; 4]| {
                let (zi, zj) = (ri * ci, rj * cj);
                let rho_h = 2.0 * ri * rj / (ri + rj);
                [2.0 * zi * zj / (zi + zj) / rho_h]
            },
            tol: 1e-12
        );
        let draw = |r: &mut crate::sph::lane::check::Rng| {
            [r.scale(1e-3, 1e4), r.scale(1e-3, 1e4), r.range(-50.0, 50.0)]
        };
        check_lanes!(
            "signal::timestep_signal",
            draw,
            |c_i, c_j, w| [timestep_signal(c_i, c_j, w)],
            reference: |[ci, cj, w]: [f64; 3]| [ci + cj + 3.0 * (-w).max(0.0)],
            tol: 0.0
        );
        // Pressures of either sign (a stiffened liquid's may be negative), jumps of any size.
        let draw = |r: &mut crate::sph::lane::check::Rng| {
            [r.range(-1e5, 1e9), r.range(-1e5, 1e9), r.scale(1e-3, 1e3)]
        };
        check_lanes!(
            "signal::pressure_signal",
            draw,
            |p_i, p_j, rhobar| [pressure_signal(p_i, p_j, rhobar)],
            reference: |[pi, pj, rb]: [f64; 3]| [((pi - pj).abs() / rb).sqrt()],
            tol: 1e-12
        );
        check_lanes!(
            "signal::jump_fraction",
            draw,
            |p_i, p_j, _rhobar| [jump_fraction(p_i, p_j)],
            reference: |[pi, pj, _]: [f64; 3]| [(pi - pj).abs() / (pi.abs() + pj.abs())],
            tol: 1e-12
        );
        // Both pressures zero: no jump (not 0 / 0).
        assert_eq!(jump_fraction(0.0, 0.0), 0.0);
        assert_eq!(jump_fraction(1e-6, 62.5), (62.5 - 1e-6) / (62.5 + 1e-6));
        let draw = |r: &mut crate::sph::lane::check::Rng| {
            let f_0 = r.range(0.0, 0.9);
            [
                r.range(-1e5, 1e9),
                r.range(-1e5, 1e9),
                f_0,
                1.0 / (1.0 - f_0),
            ]
        };
        check_lanes!(
            "signal::jump_weight",
            draw,
            |p_i, p_j, f_0, scale| [jump_weight(p_i, p_j, f_0, scale)],
            reference: |[pi, pj, f0, _]: [f64; 4]| {
                let f = (pi - pj).abs() / (pi.abs() + pj.abs());
                [((f - f0) / (1.0 - f0)).max(0.0)]
            },
            tol: 1e-12
        );
        // A pressure ratio of 2 is the threshold 1/3; a ratio of 1.3 (a contact's blip) is
        // under it; a blast's front (ratio 6e7) takes the full weight to 1e-7.
        let third = 1.0 / 3.0;
        assert_eq!(jump_weight(1.0, 1.3, third, 1.5), 0.0);
        assert!(jump_weight(1.0, 2.0, third, 1.5).abs() < 1e-15);
        assert!((jump_weight(1e-6, 62.5, third, 1.5) - 1.0).abs() < 1e-7);
    }
}
