//! The variational pressure terms, from the Lagrangian `L = sum_i m_i (|v_i|^2 / 2 - e_i)`
//! with `rho = m n` (`scheme.md`, eqs. 3 and 4):
//! `m_i dv_i/dt = - sum_j [ P_i / (Omega_i n_i^2) grad_i W_ij(h_i) + P_j / (Omega_j n_j^2) grad_i W_ij(h_j) ]`
//! `de_i/dt = P_i / (Omega_i m_i n_i^2) sum_j v_ij . grad_i W_ij(h_i)`.
//! Antisymmetric in `i, j`: total momentum is conserved to round-off, and the work of the
//! force is exactly the energy-equation term summed over particles.

/// `P / (Omega n^2)`, computed once per particle.
#[inline(always)]
pub fn p_term(p: f64, omega: f64, n: f64) -> f64 {
    p / (omega * n * n)
}

/// The scalar that multiplies `xhat_ij` in `m_i dv_i/dt` (given `F`), or `x_ij` (given
/// `G = F / r`, as the pair loop passes it).
#[inline(always)]
pub fn force_term(p_term_i: f64, f_i: f64, p_term_j: f64, f_j: f64) -> f64 {
    -(p_term_i * f_i + p_term_j * f_j)
}

/// `de_i/dt` (pressure part) from the summed divergence.
#[inline(always)]
pub fn energy_rate(p_term_i: f64, m_i: f64, divergence: f64) -> f64 {
    p_term_i / m_i * divergence
}
