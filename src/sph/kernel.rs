//! The Gaussian kernel in `d` dimensions, cut at `r = R h` (`scheme.md`, Kernel):
//! `W(r, h) = (1 / (sqrt(pi) h))^d exp(-(r/h)^2)`, `F = dW/dr = -2 r / h^2 W`,
//! `dW/dh = (W / h) (2 (r/h)^2 - d)`. Beyond the cut all three are exactly zero, so a pair
//! term is the same whichever side's support decides that the pair interacts.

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
        self.sigma(h) * (-q * q).exp()
    }

    /// `F(r, h) = dW/dr`, never positive.
    #[inline(always)]
    pub fn f(&self, r: f64, h: f64) -> f64 {
        let q = r / h;
        if q >= self.cutoff {
            return 0.0;
        }
        -2.0 * q / h * self.sigma(h) * (-q * q).exp()
    }

    /// `W`, `F` and `dW/dh` from one exponential.
    #[inline(always)]
    pub fn all(&self, r: f64, h: f64) -> KernelValues {
        let q = r / h;
        if q >= self.cutoff {
            return KernelValues::default();
        }
        let w = self.sigma(h) * (-q * q).exp();
        KernelValues {
            w,
            f: -2.0 * q / h * w,
            dwdh: w / h * (2.0 * q * q - self.dim as f64),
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
}
