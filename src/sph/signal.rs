//! Signal velocities: one per dissipation term, `vsig_X = alpha_X cbar_ij - beta_X w_ij`
//! (`scheme.md`, Dissipation), and the time-step signal `c_i + c_j - 3 min(w_ij, 0)`.

#[inline(always)]
pub fn vsig(alpha: f64, beta: f64, cbar: f64, w_ij: f64) -> f64 {
    alpha * cbar - beta * w_ij
}

/// The pair signal speed the varying time step is limited by.
#[inline(always)]
pub fn timestep_signal(c_i: f64, c_j: f64, w_ij: f64) -> f64 {
    c_i + c_j - 3.0 * w_ij.min(0.0)
}
