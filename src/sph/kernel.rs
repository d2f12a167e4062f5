//! The Gaussian kernel in `d` dimensions, cut at `r = R h` (`docs/scheme.md`, Kernel):
//! `W(r, h) = (1 / (sqrt(pi) h))^d exp(-(r/h)^2)`, `F = dW/dr = -2 r / h^2 W`,
//! `dW/dh = (W / h) (2 (r/h)^2 - d)`. Beyond the cut all three are exactly zero, so a pair
//! term is the same whichever side's support decides that the pair interacts.

use super::lane::Lane;

/// `2^(j / 64)` for `j = 0..64`, computed at compile time by a Taylor series of
/// `exp(j ln2 / 64)` (30 terms: exact to the last bit or one off).
pub(super) const EXP2_TABLE: [f64; 64] = {
    let mut t = [0.0; 64];
    let mut j = 0;
    while j < 64 {
        let x = j as f64 * std::f64::consts::LN_2 / 64.0;
        let (mut sum, mut term, mut n) = (1.0, 1.0, 1);
        while n < 30 {
            term = term * x / n as f64;
            sum += term;
            n += 1;
        }
        t[j] = sum;
        j += 1;
    }
    t
};

/// `exp(x)` for `x <= 0` (0 below -708), within 1e-15 relative of the exact value:
/// `x = (64 k + j) ln2 / 64 + r` with `|r| <= ln2 / 128`, a table for `2^(j/64)` and a
/// degree-5 polynomial for `exp(r)`. Written out (not libm) so the pair loop inlines it with a
/// short dependency chain, in any `Lane`; a pure function of `x`, so results stay
/// deterministic.
#[inline(always)]
pub fn exp_neg<L: Lane>(x: L) -> L {
    const LN2_64_HI: f64 = 6.931_471_803_691_238_2e-1 / 64.0;
    const LN2_64_LO: f64 = 1.908_214_929_270_587_7e-10 / 64.0;
    const INV: f64 = 64.0 * std::f64::consts::LOG2_E;
    // Round to nearest without a libm call: adding 1.5 * 2^52 pushes the fraction out, and
    // leaves `2^51 + k` in the low bits (`Lane::exp2_parts`).
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let c = L::splat;
    let t = x * c(INV) + c(SHIFT);
    let kf = t - c(SHIFT);
    let r = (x - kf * c(LN2_64_HI)) - kf * c(LN2_64_LO);
    let (scale, tab) = L::exp2_parts(t, &EXP2_TABLE);
    let r2 = r * r;
    // Estrin's scheme: three short chains instead of one long one.
    let p = (c(1.0) + r)
        + r2 * ((c(0.5) + r * c(1.0 / 6.0)) + r2 * (c(1.0 / 24.0) + r * c(1.0 / 120.0)));
    L::zero_below(x, -708.0, scale * (tab * p))
}

/// `W` and `h dW/dh` at `r^2` from the constants of `h` (`AtH`'s `sigma`, `inv_h2`) and the
/// dimension, inside the cut (the caller decides that): `q^2 = r^2 / h^2`,
/// `W = sigma exp(-q^2)`, `h dW/dh = W (2 q^2 - d)`.
#[inline(always)]
pub fn w_h_dwdh<L: Lane>(sigma: L, inv_h2: L, dim: L, r2: L) -> (L, L) {
    let q2 = r2 * inv_h2;
    let w = sigma * exp_neg(-q2);
    (w, w * (L::splat(2.0) * q2 - dim))
}

/// Quantities of one smoothing length that every pair at that `h` reuses (`repr(C)`: the
/// AVX2 neighbour loop loads four at once, in this field order).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C)]
pub struct AtH {
    pub h: f64,
    /// `1 / h^2`.
    pub inv_h2: f64,
    /// `(1/(sqrt(pi) h))^d`.
    pub sigma: f64,
    /// `(R h)^2`: pairs at or beyond it do not interact.
    pub r2_cut: f64,
}

// The AVX2 neighbour loop gathers `inv_h2`, `sigma` and `r2_cut` as words 1, 2 and 3 of
// 4-word records.
const _: () = {
    use std::mem::{offset_of, size_of};
    assert!(offset_of!(AtH, inv_h2) == 8 && offset_of!(AtH, sigma) == 16);
    assert!(offset_of!(AtH, r2_cut) == 24 && size_of::<AtH>() == 32);
};

/// The Gaussian kernel with its cut-off radius in units of `h`.
#[derive(Debug, Clone, Copy)]
pub struct Gaussian {
    /// Support radius in units of `h`.
    pub cutoff: f64,
    dim: usize,
    norm: f64,
}

/// `W`, `F = dW/dr` and `dW/dh` of one pair at one smoothing length.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct KernelValues {
    pub w: f64,
    pub f: f64,
    pub dwdh: f64,
}

impl Gaussian {
    pub fn new(dim: usize, cutoff: f64) -> Gaussian {
        Gaussian {
            cutoff,
            dim,
            norm: std::f64::consts::PI.sqrt().recip().powi(dim as i32),
        }
    }

    /// `(1/(sqrt(pi) h))^d`.
    #[inline(always)]
    fn sigma(&self, h: f64) -> f64 {
        let hinv = 1.0 / h;
        if self.dim == 1 {
            self.norm * hinv
        } else {
            self.norm * hinv * hinv
        }
    }

    /// `W(r, h)`.
    #[inline(always)]
    pub fn w(&self, r: f64, h: f64) -> f64 {
        let q = r / h;
        if q >= self.cutoff {
            return 0.0;
        }
        self.sigma(h) * exp_neg(-q * q)
    }

    /// `F(r, h) = dW/dr`, never positive.
    #[inline(always)]
    pub fn f(&self, r: f64, h: f64) -> f64 {
        let q = r / h;
        if q >= self.cutoff {
            return 0.0;
        }
        -2.0 * q / h * self.sigma(h) * exp_neg(-q * q)
    }

    /// `W`, `F` and `dW/dh` from one exponential.
    #[inline(always)]
    pub fn all(&self, r: f64, h: f64) -> KernelValues {
        let q = r / h;
        if q >= self.cutoff {
            return KernelValues::default();
        }
        let w = self.sigma(h) * exp_neg(-q * q);
        KernelValues {
            w,
            f: -2.0 * q / h * w,
            dwdh: w / h * (2.0 * q * q - self.dim as f64),
        }
    }

    /// Dimension the kernel is normalised in.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The per-`h` constants for the `*_at` evaluations.
    #[inline(always)]
    pub fn at(&self, h: f64) -> AtH {
        AtH {
            h,
            inv_h2: 1.0 / (h * h),
            sigma: self.sigma(h),
            r2_cut: (self.cutoff * h) * (self.cutoff * h),
        }
    }

    /// `F(r, h)` from `r` and `r^2`, with the constants of `h`.
    #[inline(always)]
    pub fn f_at(&self, k: &AtH, r: f64, r2: f64) -> f64 {
        if r2 >= k.r2_cut {
            return 0.0;
        }
        -2.0 * r * k.inv_h2 * k.sigma * exp_neg(-r2 * k.inv_h2)
    }

    /// `W` and `h dW/dh` from `r^2`, with the constants of `h` (`h dW/dh` so that a sum over
    /// pairs needs no division per pair).
    #[inline(always)]
    pub fn w_h_dwdh_at(&self, k: &AtH, r2: f64) -> (f64, f64) {
        if r2 >= k.r2_cut {
            return (0.0, 0.0);
        }
        w_h_dwdh(k.sigma, k.inv_h2, self.dim as f64, r2)
    }

    /// `w_h_dwdh_at(k, 0)`, a particle's own term, to the bit without the exponential:
    /// `exp(-0) = 1` exactly, so `W(0) = sigma` and `h dW/dh(0) = -d sigma` (the full path
    /// where `0 / h^2` is not 0, an `h` no state reaches).
    #[inline(always)]
    pub fn w_h_dwdh_self(&self, k: &AtH) -> (f64, f64) {
        let q2 = 0.0 * k.inv_h2;
        if q2 == 0.0 && 0.0 < k.r2_cut {
            (k.sigma, k.sigma * (2.0 * q2 - self.dim as f64))
        } else {
            self.w_h_dwdh_at(k, 0.0)
        }
    }

    /// Support radius for smoothing length `h`.
    #[inline(always)]
    pub fn radius(&self, h: f64) -> f64 {
        self.cutoff * h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The self term's shortcut gives the full path's bits, in 1D and 2D, over many `h`.
    #[test]
    fn self_term_is_the_zero_distance_term_bit_for_bit() {
        for dim in [1, 2] {
            let k = Gaussian::new(dim, 3.0);
            let mut h = 1e-6;
            while h < 1e3 {
                let at = k.at(h);
                let (a, b) = (k.w_h_dwdh_self(&at), k.w_h_dwdh_at(&at, 0.0));
                assert_eq!(a.0.to_bits(), b.0.to_bits(), "W at h = {h}");
                assert_eq!(a.1.to_bits(), b.1.to_bits(), "h dW/dh at h = {h}");
                h *= 1.37;
            }
        }
    }

    /// Midpoint quadrature of `W` and `r W` over the support.
    #[test]
    fn normalised_with_zero_first_moment_1d() {
        let k = Gaussian::new(1, 3.0);
        let h = 0.7;
        let n = 200_000;
        let a = k.radius(h);
        let dr = 2.0 * a / n as f64;
        let (mut m0, mut m1, mut m2) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let x = -a + (i as f64 + 0.5) * dr;
            let w = k.w(x.abs(), h);
            m0 += w * dr;
            m1 += x * w * dr;
            m2 += x * x * w * dr;
        }
        // Truncation at 3h loses erfc(3) = 2.2e-5 of the weight.
        assert!((m0 - (1.0 - 2.209e-5)).abs() < 1e-7, "m0 = {m0}");
        assert!(m1.abs() < 1e-12, "m1 = {m1}");
        // Second moment of the truncated Gaussian: h^2/2 (erf(3) - 6 exp(-9) / sqrt(pi)).
        let want =
            h * h / 2.0 * (1.0 - 2.209e-5 - 6.0 * (-9.0f64).exp() / std::f64::consts::PI.sqrt());
        assert!((m2 - want).abs() < 1e-6 * h * h, "m2 = {m2}, want {want}");
    }

    #[test]
    fn normalised_with_zero_first_moment_2d() {
        let k = Gaussian::new(2, 3.0);
        let h = 0.5;
        let n = 1200;
        let a = k.radius(h);
        let d = 2.0 * a / n as f64;
        let (mut m0, mut mx, mut my) = (0.0, 0.0, 0.0);
        for i in 0..n {
            for j in 0..n {
                let x = -a + (i as f64 + 0.5) * d;
                let y = -a + (j as f64 + 0.5) * d;
                let w = k.w((x * x + y * y).sqrt(), h);
                m0 += w * d * d;
                mx += x * w * d * d;
                my += (x + 2.0 * y) * w * d * d;
            }
        }
        // 2D truncation at 3h loses exp(-9) = 1.2e-4.
        assert!((m0 - (1.0 - (-9.0f64).exp())).abs() < 1e-5, "m0 = {m0}");
        assert!(mx.abs() < 1e-12, "mx = {mx}");
        assert!(my.abs() < 1e-12, "my = {my}");
    }

    #[test]
    fn exp_neg_is_within_1e15_of_libm() {
        let mut worst: f64 = 0.0;
        for i in 0..=200_000 {
            let x = -30.0 * i as f64 / 200_000.0;
            let (a, b) = (exp_neg(x), x.exp());
            worst = worst.max((a - b).abs() / b);
        }
        assert!(worst < 1e-15, "relative error {worst:e}");
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(-800.0), 0.0);
    }

    #[test]
    fn at_h_forms_equal_the_plain_ones() {
        for dim in [1, 2] {
            let k = Gaussian::new(dim, 3.0);
            let h = 0.37;
            let a = k.at(h);
            for &r in &[0.0, 0.1, 0.5, 1.0, 1.1099, 1.2] {
                let v = k.all(r, h);
                let (w, h_dwdh) = k.w_h_dwdh_at(&a, r * r);
                assert!((k.f_at(&a, r, r * r) - v.f).abs() <= 1e-14 * v.f.abs());
                assert!((w - v.w).abs() <= 1e-14 * v.w.abs());
                assert!((h_dwdh / h - v.dwdh).abs() <= 1e-13 * v.dwdh.abs().max(v.w / h));
            }
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        for dim in [1, 2] {
            let k = Gaussian::new(dim, 3.0);
            for &(r, h) in &[(0.3, 0.5), (1.0, 0.6), (0.0, 1.0), (2.5, 1.0)] {
                let eps = 1e-6;
                let v = k.all(r, h);
                let fd_r =
                    (k.w(r + eps, h) - k.w((r - eps).max(0.0), h)) / (r + eps - (r - eps).max(0.0));
                let fd_h = (k.w(r, h + eps) - k.w(r, h - eps)) / (2.0 * eps);
                assert!(
                    (v.f - fd_r).abs() < 1e-6 * (1.0 + v.f.abs()),
                    "F {dim} {r} {h}"
                );
                assert!(
                    (v.dwdh - fd_h).abs() < 1e-6 * (1.0 + v.dwdh.abs()),
                    "dW/dh {dim}"
                );
                assert_eq!(v.w, k.w(r, h));
                assert!(v.f <= 0.0);
            }
            assert_eq!(k.all(3.0, 1.0), KernelValues::default());
        }
    }

    /// `exp_neg` in both lanes, and near libm's `exp`: arguments from 0 (and -0) to beyond the
    /// -708 floor, where it gives 0.
    #[test]
    fn exp_neg_in_every_lane() {
        use crate::sph::lane::check_lanes;
        let draw = |r: &mut crate::sph::lane::check::Rng| {
            let u = r.unit();
            [if u < 0.05 {
                0.0
            } else if u < 0.1 {
                -0.0
            } else if u < 0.15 {
                -r.range(708.0, 800.0)
            } else if u < 0.6 {
                -r.range(0.0, 9.0)
            } else {
                -r.range(0.0, 708.0)
            }]
        };
        check_lanes!(
            "kernel::exp_neg",
            draw,
            |x| [exp_neg(x)],
            reference: |[x]: [f64; 1]| [if x < -708.0 { 0.0 } else { x.exp() }],
            tol: 1e-15
        );
    }

    /// `W` and `h dW/dh` in both lanes at distances from 0 (a particle's own term, and
    /// particles at one place) to the cut, in 1D and 2D.
    #[test]
    fn w_h_dwdh_in_every_lane() {
        use crate::sph::lane::check_lanes;
        for dim in [1.0, 2.0] {
            let draw = |r: &mut crate::sph::lane::check::Rng| {
                let h = r.scale(1e-4, 1.0);
                let q = if r.unit() < 0.1 {
                    0.0
                } else {
                    r.range(0.0, 3.0)
                };
                let sigma = std::f64::consts::PI.sqrt().recip().powf(dim) / h.powf(dim);
                [sigma, 1.0 / (h * h), dim, (q * h) * (q * h)]
            };
            check_lanes!(
                "kernel::w_h_dwdh",
                draw,
                |sigma, inv_h2, d, r2| {
                    let (w, dw) = w_h_dwdh(sigma, inv_h2, d, r2);
                    [w, dw]
                },
                reference: |[sigma, inv_h2, d, r2]: [f64; 4]| {
                    let q2 = r2 * inv_h2;
                    let w = sigma * (-q2).exp();
                    [w, w * (2.0 * q2 - d)]
                },
                tol: 1e-13
            );
        }
    }
}
