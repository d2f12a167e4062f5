//! Artificial conductivity (`scheme.md`, eq. 7), approaching pairs only,
//! `vsig_e = alpha_e cbar_ij - beta_e w_ij`:
//! `K_i = sum_j m_j vsig_e (e_i - e_j) / rhobar_ij Fbar_ij`; conserves `sum_i m_i e_i`.

/// What both particles' shares of a pair have in common, taken once a pair:
/// `vsig_e (e_i - e_j) / rhobar_ij Fbar_ij`. `i`'s share of `K_i` is `m_j` times it, `j`'s
/// share of `K_j` minus `m_i` times it.
#[inline(always)]
pub fn pair_factor(vsig: f64, e_i: f64, e_j: f64, rhobar: f64, fbar: f64) -> f64 {
    vsig * (e_i - e_j) / rhobar * fbar
}
