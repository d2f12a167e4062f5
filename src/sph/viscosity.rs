//! Standard artificial viscosity and the heat it makes (`scheme.md`, eq. 6), approaching
//! pairs only, `vsig_v = alpha_v cbar_ij - beta_v w_ij`:
//! `A_i = sum_j m_i m_j vsig_v w_ij / rhobar_ij Fbar_ij xhat_ij`,
//! `H_i = - 1/2 sum_j m_j vsig_v w_ij^2 / rhobar_ij Fbar_ij` (never negative).
//! Together they conserve total energy: the work of `A` over a pair is the heat of both.

/// The pair's share of `A_i / m_i` (multiplies `xhat_ij`) and of `H_i`.
#[inline(always)]
pub fn pair_terms(m_j: f64, vsig: f64, w_ij: f64, rhobar: f64, fbar: f64) -> (f64, f64) {
    let k = m_j * vsig * w_ij / rhobar * fbar;
    (k, -0.5 * k * w_ij)
}
