//! The summed number density and the grad-h factor (`scheme.md`, eq. 1 and Kernel):
//! `n_i = sum_j W(r_ij, h_i)` (the particle itself included) and
//! `Omega_i = 1 + (h_i / (d n_i)) sum_j dW_ij(h_i)/dh_i`.
//! The summed `n` is a diagnostic beside the evolved one (and the start-up value); `Omega`
//! uses the evolved `n_i`, as `h_i` follows from it.

/// `Omega_i` from the summed `h_i dW_ij/dh_i`.
#[inline(always)]
pub fn omega(n_i: f64, dim: usize, sum_h_dwdh: f64) -> f64 {
    1.0 + sum_h_dwdh / (dim as f64 * n_i)
}
