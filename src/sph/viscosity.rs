//! Standard artificial viscosity and the heat it makes (`scheme.md`, eq. 6), approaching
//! pairs only, `vsig_v = alpha_v cbar_ij - beta_v w_ij`:
//! `A_i = sum_j m_i m_j vsig_v w_ij / rhobar_ij Fbar_ij xhat_ij`,
//! `H_i = - 1/2 sum_j m_j vsig_v w_ij^2 / rhobar_ij Fbar_ij` (never negative).
//! Together they conserve total energy: the work of `A` over a pair is the heat of both.

/// What both particles' shares of a pair have in common, taken once a pair (one division, not
/// two): `vsig_v w_ij / rhobar_ij Fbar_ij`.
#[inline(always)]
pub fn pair_factor(vsig: f64, w_ij: f64, rhobar: f64, fbar: f64) -> f64 {
    vsig * w_ij / rhobar * fbar
}

/// The pair's share of `A_i / m_i` (multiplies `xhat_ij`) and of `H_i`, from `pair_factor`.
#[inline(always)]
pub fn pair_terms(m_j: f64, factor: f64, w_ij: f64) -> (f64, f64) {
    let k = m_j * factor;
    (k, -0.5 * k * w_ij)
}
