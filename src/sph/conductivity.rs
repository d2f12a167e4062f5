//! Artificial conductivity (`scheme.md`, eq. 7), approaching pairs only,
//! `vsig_e = alpha_e cbar_ij - beta_e w_ij`:
//! `K_i = sum_j m_j vsig_e (e_i - e_j) / rhobar_ij Fbar_ij`; conserves `sum_i m_i e_i`.

/// The pair's share of `K_i`.
#[inline(always)]
pub fn pair_term(m_j: f64, vsig: f64, e_i: f64, e_j: f64, rhobar: f64, fbar: f64) -> f64 {
    m_j * vsig * (e_i - e_j) / rhobar * fbar
}
