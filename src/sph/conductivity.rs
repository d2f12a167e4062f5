//! Artificial conductivity (`docs/scheme.md`, eq. 7), approaching pairs only,
//! `vsig_e = alpha_e cbar_ij - beta_e w_ij`:
//! `K_i = sum_j m_j vsig_e (e_i - e_j) / rhobar_ij Fbar_ij`; conserves `sum_i m_i e_i`.

use super::lane::Lane;

/// What both particles' shares of a pair have in common, taken once a pair:
/// `vsig_e (e_i - e_j) / rhobar_ij Fbar_ij`. `i`'s share of `K_i` is `m_j` times it, `j`'s
/// share of `K_j` minus `m_i` times it (`pair_shares`).
#[inline(always)]
pub fn pair_factor<L: Lane>(vsig: L, e_i: L, e_j: L, rhobar: L, fbar: L) -> L {
    vsig * (e_i - e_j) / rhobar * fbar
}

/// `i`'s and `j`'s shares of the pair's conduction, from `pair_factor`.
#[inline(always)]
pub fn pair_shares<L: Lane>(m_i: L, m_j: L, factor: L) -> (L, L) {
    (m_j * factor, -(m_i * factor))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::lane::check_lanes;

    /// Energies and masses of two phases (a liquid's small `e`, a gas's large one).
    #[test]
    fn pair_factor_and_shares_in_every_lane() {
        let draw = |r: &mut crate::sph::lane::check::Rng| {
            [
                r.range(0.0, 500.0),
                r.scale(1e2, 1e7),
                r.scale(1e2, 1e7),
                r.scale(1e-3, 1e3),
                -r.scale(1e-2, 1e6),
                r.scale(1e-8, 1e-2),
                r.scale(1e-8, 1e-2),
            ]
        };
        check_lanes!(
            "conductivity::pair_factor, pair_shares",
            draw,
            |vsig, e_i, e_j, rhobar, fbar, m_i, m_j| {
                let factor = pair_factor(vsig, e_i, e_j, rhobar, fbar);
                let (k_i, k_j) = pair_shares(m_i, m_j, factor);
                [factor, k_i, k_j]
            },
            reference: |[v, ei, ej, rb, fb, mi, mj]: [f64; 7]| {
                let f = v * fb * (ei - ej) / rb;
                [f, mj * f, -mi * f]
            },
            tol: 1e-12
        );
    }
}
