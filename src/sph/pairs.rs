//! The pair pass's kernel: every term of the scheme for one pair, added to both particles, and
//! its AVX2 twin for 2D (built for each vector `simd::Level`), which takes four pairs at a time
//! with the scalar code's operations in the scalar code's order (no fused multiply-add; sums
//! taken lane by lane in list order), so both give the same bits. Terms whose coefficients are
//! zero are skipped in both.

use glam::DVec2;

use super::dim::Vector;
use super::params::{MassFluxField, SchemeParams};
use super::simd::Level;
use super::{conductivity, density_rate, mass_flux, pressure, signal, viscosity};

/// What the pair loop needs of a particle, packed so two cache lines hold it (`repr(C)`: the
/// AVX2 loop gathers fields by offset).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C)]
pub struct Packed<V> {
    pub x: V,
    pub v: V,
    /// `1 / h^2` (`AtH::inv_h2`).
    pub inv_h2: f64,
    pub n: f64,
    pub rho: f64,
    pub m: f64,
    pub c: f64,
    pub e: f64,
    pub p: f64,
    /// `P / (Omega n^2)`.
    pub p_term: f64,
    pub phase: u8,
}

/// Sums of one particle's pair terms, filled from both sides of each pair: one cache line in
/// 2D (`align(64)`), which the AVX2 loop reads and writes as two vectors.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub struct Acc<V> {
    /// Pressure force (divided by `m_i` at the end).
    pub force: V,
    /// Viscous acceleration.
    pub visc: V,
    pub div: f64,
    pub flux: f64,
    /// Viscous heating and conduction: each pair's two terms added, then summed.
    pub heat: f64,
    /// Largest `c_i + c_j - 3 min(w_ij, 0)` over the particle's pairs.
    pub vsig_max: f64,
}

impl<V: Vector> Acc<V> {
    #[inline(always)]
    pub fn add(&mut self, o: &Acc<V>) {
        self.force += o.force;
        self.visc += o.visc;
        self.div += o.div;
        self.flux += o.flux;
        self.heat += o.heat;
        self.vsig_max = self.vsig_max.max(o.vsig_max);
    }
}

/// Fetches into the cache what the pair loop touches of particle `j`: the two lines of its
/// `Packed` record up to `p_term`, and its `Acc` line. A prefetch reads nothing and cannot
/// fault, so `j` need not index the slices (the addresses wrap rather than overflow).
#[inline(always)]
pub fn prefetch<V>(packed: &[Packed<V>], acc: *const Acc<V>, j: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let p = packed.as_ptr().wrapping_add(j) as *const i8;
        let last = std::mem::offset_of!(Packed<V>, p_term) + 7;
        // SAFETY: a prefetch hint of any address; nothing is read.
        unsafe {
            _mm_prefetch::<_MM_HINT_T0>(p);
            _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(last));
            _mm_prefetch::<_MM_HINT_T0>(acc.wrapping_add(j) as *const i8);
        }
    }
    let _ = (packed, acc, j);
}

/// One particle's listed pairs: partner `j[k]` with `W(r, h_i) = w_i[k]`, `W(r, h_j) = w_j[k]`.
#[derive(Debug, Clone, Copy)]
pub struct List<'a> {
    pub j: &'a [u32],
    pub w_i: &'a [f64],
    pub w_j: &'a [f64],
}

/// The scheme's parameters as the pair loop uses them.
#[derive(Debug, Clone, Copy)]
pub struct PairKernel {
    p: SchemeParams,
    flux_on: bool,
    visc_on: bool,
    cond_on: bool,
    flux_rho: bool,
    flux_across: bool,
}

impl PairKernel {
    pub fn new(p: &SchemeParams, flux_across: bool) -> PairKernel {
        PairKernel {
            p: *p,
            flux_on: p.mass_flux_on(),
            visc_on: p.viscosity_on(),
            cond_on: p.conductivity_on(),
            flux_rho: p.mass_flux_field == MassFluxField::Rho,
            flux_across,
        }
    }

    /// One pair `(i, j)` with its kernel values at both smoothing lengths: `i`'s share into
    /// `sum`, `j`'s into `o`.
    #[inline(always)]
    fn one<V: Vector>(
        &self,
        pi: &Packed<V>,
        pj: &Packed<V>,
        w_i: f64,
        w_j: f64,
        sum: &mut Acc<V>,
        o: &mut Acc<V>,
    ) {
        let params = &self.p;
        let dx = pi.x - pj.x;
        // F = dW/dr = -2 r / h^2 W, from the W the neighbour pass computed: `F xhat = G dx`
        // with `G = F / r`, and `w F = s G` with `s = (v_i - v_j) . dx = w r`, so the terms
        // every pair takes need neither `r` nor `1 / r`.
        let g_i = -2.0 * pi.inv_h2 * w_i;
        let g_j = -2.0 * pj.inv_h2 * w_j;
        // s (and w) are symmetric: both the velocity difference and the separation flip.
        let s = (pi.v - pj.v).dot(dx);
        sum.div += density_rate::divergence_term(s, g_i);
        o.div += density_rate::divergence_term(s, g_j);
        let fp = dx * pressure::force_term(pi.p_term, g_i, pj.p_term, g_j);
        sum.force += fp;
        o.force -= fp;
        // The dissipation acts on approaching pairs (w < 0, the sign of s) alone.
        let mut w = 0.0;
        if s < 0.0 {
            let r = dx.norm2().sqrt();
            let inv_r = 1.0 / r;
            let xhat = dx * inv_r;
            w = s * inv_r;
            let (f_i, f_j) = (g_i * r, g_j * r);
            let fbar = 0.5 * (f_i + f_j);
            let cbar = 0.5 * (pi.c + pj.c);
            if self.flux_on && (self.flux_across || pi.phase == pj.phase) {
                let vs = signal::vsig(params.alpha_rho, params.beta_rho, cbar, w);
                let nbar = 0.5 * (pi.n + pj.n);
                let t = if self.flux_rho {
                    mass_flux::pair_term(vs, pi.rho, pj.rho, nbar, fbar)
                } else {
                    mass_flux::pair_term(vs, pi.n, pj.n, nbar, fbar)
                };
                sum.flux += t;
                o.flux -= t;
            }
            if self.visc_on || self.cond_on {
                let rhobar = 0.5 * (pi.rho + pj.rho);
                let (mut heat_i, mut heat_j) = (0.0, 0.0);
                if self.visc_on {
                    let vs = signal::vsig(params.alpha_v, params.beta_v, cbar, w);
                    let factor = viscosity::pair_factor(vs, w, rhobar, fbar);
                    let (k_i, q_i) = viscosity::pair_terms(pj.m, factor, w);
                    let (k_j, q_j) = viscosity::pair_terms(pi.m, factor, w);
                    sum.visc += xhat * k_i;
                    o.visc -= xhat * k_j;
                    (heat_i, heat_j) = (q_i, q_j);
                }
                if self.cond_on {
                    let vs = signal::vsig(params.alpha_e, params.beta_e, cbar, w);
                    let factor = conductivity::pair_factor(vs, pi.e, pj.e, rhobar, fbar);
                    heat_i += pj.m * factor;
                    heat_j += -(pi.m * factor);
                }
                sum.heat += heat_i;
                o.heat += heat_j;
            }
        }
        let vs = signal::timestep_signal(pi.c, pj.c, w);
        sum.vsig_max = sum.vsig_max.max(vs);
        o.vsig_max = o.vsig_max.max(vs);
    }

    /// The listed pairs of particle `i`: the partners' shares into `acc[j - base]`, `i`'s
    /// share returned; `packed` starts at particle `base` too. Four pairs at a time in 2D at a
    /// vector `level`.
    #[inline(always)]
    pub fn run<V: Vector>(
        &self,
        packed: &[Packed<V>],
        i: usize,
        list: List,
        (acc, base): (&mut [Acc<V>], usize),
        level: Level,
    ) -> Acc<V> {
        let List {
            j: js,
            w_i: wis,
            w_j: wjs,
        } = list;
        let mut sum = Acc::<V>::default();
        let pi = packed[i - base];
        let mut k = 0;
        #[cfg(target_arch = "x86_64")]
        if level > Level::Scalar
            && js.len() >= 4
            && let (Some(p2), Some(a2)) = (as_2d(packed), as_2d_mut(acc))
        {
            let mut sum2 = Acc::<DVec2>::default();
            let list2 = (a2, base);
            // SAFETY: the level's features were detected at run time (`Level::supported`);
            // every `j - base` listed indexes `packed` and `acc` (the band window), checked
            // in `run4`.
            k = unsafe {
                super::simd::on_level!(level, |m| m::run4(self, p2, i, list, list2, &mut sum2))
            };
            sum = from_2d(sum2);
        }
        let _ = level;
        while k < js.len() {
            let j = js[k] as usize;
            self.one(
                &pi,
                &packed[j - base],
                wis[k],
                wjs[k],
                &mut sum,
                &mut acc[j - base],
            );
            k += 1;
        }
        sum
    }
}

/// `Packed<V>` as `Packed<DVec2>` when `V` is `DVec2`.
fn is_2d<V: 'static>() -> bool {
    std::any::TypeId::of::<V>() == std::any::TypeId::of::<DVec2>()
}

fn as_2d<V: Vector>(p: &[Packed<V>]) -> Option<&[Packed<DVec2>]> {
    if is_2d::<V>() {
        // SAFETY: `V` is `DVec2`, so the types are the same.
        Some(unsafe { std::slice::from_raw_parts(p.as_ptr() as *const Packed<DVec2>, p.len()) })
    } else {
        None
    }
}

fn as_2d_mut<V: Vector>(a: &mut [Acc<V>]) -> Option<&mut [Acc<DVec2>]> {
    if is_2d::<V>() {
        // SAFETY: as in `as_2d`.
        Some(unsafe { std::slice::from_raw_parts_mut(a.as_mut_ptr() as *mut Acc<DVec2>, a.len()) })
    } else {
        None
    }
}

fn from_2d<V: Vector>(a: Acc<DVec2>) -> Acc<V> {
    let v = |d: DVec2| V::from_slice(&[d.x, d.y]);
    Acc {
        force: v(a.force),
        visc: v(a.visc),
        div: a.div,
        flux: a.flux,
        heat: a.heat,
        vsig_max: a.vsig_max,
    }
}

/// The four-lane pair loop, compiled for the target features `$features` (see
/// `simd::Level`).
#[cfg(target_arch = "x86_64")]
macro_rules! x86_kernels {
    ($features:literal) => {
        use super::*;
        use std::arch::x86_64::*;
        use std::mem::offset_of;

        /// Rows of the 4 x 4 matrix with columns `a, b, c, d`: row `l` is `[a_l, b_l, c_l, d_l]`.
        #[inline(always)]
        fn transpose(a: __m256d, b: __m256d, c: __m256d, d: __m256d) -> [__m256d; 4] {
            // SAFETY: register shuffles only (AVX, implied by the callers' AVX2).
            unsafe {
                let t0 = _mm256_unpacklo_pd(a, b); // a0 b0 | a2 b2
                let t1 = _mm256_unpackhi_pd(a, b); // a1 b1 | a3 b3
                let t2 = _mm256_unpacklo_pd(c, d); // c0 d0 | c2 d2
                let t3 = _mm256_unpackhi_pd(c, d); // c1 d1 | c3 d3
                [
                    _mm256_permute2f128_pd::<0x20>(t0, t2),
                    _mm256_permute2f128_pd::<0x20>(t1, t3),
                    _mm256_permute2f128_pd::<0x31>(t0, t2),
                    _mm256_permute2f128_pd::<0x31>(t1, t3),
                ]
            }
        }

        /// `PairKernel::one` for the pairs `0..` of `js`, four at a time while four remain;
        /// returns the first pair left.
        #[target_feature(enable = $features)]
        pub(super) unsafe fn run4(
            kern: &PairKernel,
            packed: &[Packed<DVec2>],
            i: usize,
            List {
                j: js,
                w_i: wis,
                w_j: wjs,
            }: List,
            (acc, base): (&mut [Acc<DVec2>], usize),
            sum: &mut Acc<DVec2>,
        ) -> usize {
            let pr = &kern.p;
            let pi = packed[i - base];
            let stride = (size_of::<Packed<DVec2>>() / 8) as i32;
            let fields = packed.as_ptr() as *const f64;
            let off = |o: usize| o / 8;
            let (ox, ov, ok) = (
                off(offset_of!(Packed<DVec2>, x)),
                off(offset_of!(Packed<DVec2>, v)),
                off(offset_of!(Packed<DVec2>, inv_h2)),
            );
            let (on, orho, om, oc, oe, opt) = (
                off(offset_of!(Packed<DVec2>, n)),
                off(offset_of!(Packed<DVec2>, rho)),
                off(offset_of!(Packed<DVec2>, m)),
                off(offset_of!(Packed<DVec2>, c)),
                off(offset_of!(Packed<DVec2>, e)),
                off(offset_of!(Packed<DVec2>, p_term)),
            );
            let mut k = 0;
            // SAFETY: every gather reads a field of `packed[j - base]` for a `j` checked against
            // `base + packed.len()` below; the loads read `wis`/`wjs[k..k + 4]` with `k + 4 <= len`.
            unsafe {
                let set = _mm256_set1_pd;
                let (half, neg2, three, zero) =
                    (set(0.5), set(-2.0), set(3.0), _mm256_setzero_pd());
                let (xi, yi, vxi, vyi) = (set(pi.x.x), set(pi.x.y), set(pi.v.x), set(pi.v.y));
                let (inv_i, pti, ci, ni, rhoi, mi, ei) = (
                    set(pi.inv_h2),
                    set(pi.p_term),
                    set(pi.c),
                    set(pi.n),
                    set(pi.rho),
                    set(pi.m),
                    set(pi.e),
                );
                // i's running sums of [force.x force.y visc.x visc.y] and [div flux heat vsig_max].
                let sp = sum as *mut Acc<DVec2> as *mut f64;
                let mut sum_a = _mm256_loadu_pd(sp);
                let mut sum_b = _mm256_loadu_pd(sp.add(4));
                let groups = js.len() / 4 * 4;
                // Every listed partner inside the window: its least and largest (a reduction
                // the compiler vectorises) bound them all.
                let (mut lo, mut hi) = (u32::MAX, 0);
                for &j in &js[..groups] {
                    (lo, hi) = (lo.min(j), hi.max(j));
                }
                assert!(
                    groups == 0
                        || (lo as usize >= base
                            && hi as usize - base < packed.len().min(acc.len()))
                );
                let index = |k: usize| {
                    let jv = _mm_loadu_si128(js.as_ptr().add(k) as *const __m128i);
                    let local = _mm256_sub_epi64(
                        _mm256_cvtepu32_epi64(jv),
                        _mm256_set1_epi64x(base as i64),
                    );
                    _mm256_mul_epu32(local, _mm256_set1_epi64x(stride as i64))
                };
                // -2 / h_i^2, as the scalar code's `-2.0 * inv_h2` before its product with W.
                let g_i_of = _mm256_mul_pd(neg2, inv_i);
                // The records of the pairs two groups ahead are fetched while this one runs
                // (gathers from records a few rows of particles apart wait on the caches):
                // a `k + AHEAD < groups` group's entries are below `groups`, all checked above.
                const AHEAD: usize = 8;
                let acc_at = acc.as_ptr();
                let fetch = |k: usize| {
                    for l in 0..4 {
                        prefetch(packed, acc_at, *js.get_unchecked(k + l) as usize - base);
                    }
                };
                while k < groups {
                    if k + AHEAD < groups {
                        fetch(k + AHEAD);
                    }
                    let idx = index(k);
                    let g = |o: usize| _mm256_i64gather_pd::<8>(fields.add(o), idx);
                    let dx = _mm256_sub_pd(xi, g(ox));
                    let dy = _mm256_sub_pd(yi, g(ox + 1));
                    let (vxj, vyj) = (g(ov), g(ov + 1));
                    let (inv_j, ptj, cj) = (g(ok), g(opt), g(oc));
                    let w_i = _mm256_loadu_pd(wis.as_ptr().add(k));
                    let w_j = _mm256_loadu_pd(wjs.as_ptr().add(k));
                    let g_i = _mm256_mul_pd(g_i_of, w_i);
                    let g_j = _mm256_mul_pd(_mm256_mul_pd(neg2, inv_j), w_j);
                    let s = _mm256_add_pd(
                        _mm256_mul_pd(_mm256_sub_pd(vxi, vxj), dx),
                        _mm256_mul_pd(_mm256_sub_pd(vyi, vyj), dy),
                    );
                    let div_i = _mm256_mul_pd(s, g_i);
                    let div_j = _mm256_mul_pd(s, g_j);
                    // -(a + b), the sign flipped exactly as the scalar negation does.
                    let fterm = _mm256_xor_pd(
                        set(-0.0),
                        _mm256_add_pd(_mm256_mul_pd(pti, g_i), _mm256_mul_pd(ptj, g_j)),
                    );
                    let fx = _mm256_mul_pd(dx, fterm);
                    let fy = _mm256_mul_pd(dy, fterm);
                    let csum = _mm256_add_pd(ci, cj);
                    let mut ts = csum;
                    let negm = _mm256_cmp_pd::<_CMP_LT_OQ>(s, zero);
                    let any_neg = _mm256_movemask_pd(negm) != 0;
                    // Dissipation: zero in the lanes with w >= 0 (adding +0 changes no sum).
                    let mut flux = zero;
                    let mut visc = [zero; 6];
                    let mut cond = [zero; 2];
                    if any_neg {
                        // r, 1 / r and w where some pair approaches: zero (w = s / r = 0) in the
                        // lanes that do not, whose r is never divided by.
                        let r2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
                        let r = _mm256_sqrt_pd(_mm256_and_pd(negm, r2));
                        let inv_r = _mm256_and_pd(negm, _mm256_div_pd(set(1.0), r));
                        let (hx, hy) = (_mm256_mul_pd(dx, inv_r), _mm256_mul_pd(dy, inv_r));
                        let w = _mm256_mul_pd(s, inv_r);
                        ts = _mm256_sub_pd(csum, _mm256_mul_pd(three, _mm256_min_pd(w, zero)));
                        let (f_i, f_j) = (_mm256_mul_pd(g_i, r), _mm256_mul_pd(g_j, r));
                        let fbar = _mm256_mul_pd(half, _mm256_add_pd(f_i, f_j));
                        let cbar = _mm256_mul_pd(half, csum);
                        let vsig = |a: f64, b: f64| {
                            _mm256_sub_pd(_mm256_mul_pd(set(a), cbar), _mm256_mul_pd(set(b), w))
                        };
                        if kern.flux_on {
                            let mut mask = negm;
                            if !kern.flux_across {
                                let same: [f64; 4] = std::array::from_fn(|l| {
                                    let j = js[k + l] as usize;
                                    if packed[j - base].phase == pi.phase {
                                        f64::from_bits(u64::MAX)
                                    } else {
                                        0.0
                                    }
                                });
                                mask = _mm256_and_pd(mask, _mm256_loadu_pd(same.as_ptr()));
                            }
                            let vs = vsig(pr.alpha_rho, pr.beta_rho);
                            let nbar = _mm256_mul_pd(half, _mm256_add_pd(ni, g(on)));
                            let (qi, qj) = if kern.flux_rho {
                                (rhoi, g(orho))
                            } else {
                                (ni, g(on))
                            };
                            let t = _mm256_mul_pd(
                                _mm256_div_pd(_mm256_mul_pd(vs, _mm256_sub_pd(qi, qj)), nbar),
                                fbar,
                            );
                            flux = _mm256_and_pd(mask, t);
                        }
                        if kern.visc_on || kern.cond_on {
                            let mj = g(om);
                            let rhobar = _mm256_mul_pd(half, _mm256_add_pd(rhoi, g(orho)));
                            if kern.visc_on {
                                let vs = vsig(pr.alpha_v, pr.beta_v);
                                let factor = _mm256_mul_pd(
                                    _mm256_div_pd(_mm256_mul_pd(vs, w), rhobar),
                                    fbar,
                                );
                                let kk = |m: __m256d| _mm256_and_pd(negm, _mm256_mul_pd(m, factor));
                                let (k_i, k_j) = (kk(mj), kk(mi));
                                let q = |k: __m256d| _mm256_mul_pd(_mm256_mul_pd(set(-0.5), k), w);
                                visc = [
                                    _mm256_mul_pd(hx, k_i),
                                    _mm256_mul_pd(hy, k_i),
                                    _mm256_mul_pd(hx, k_j),
                                    _mm256_mul_pd(hy, k_j),
                                    q(k_i),
                                    q(k_j),
                                ];
                            }
                            if kern.cond_on {
                                let vs = vsig(pr.alpha_e, pr.beta_e);
                                let factor = _mm256_mul_pd(
                                    _mm256_div_pd(
                                        _mm256_mul_pd(vs, _mm256_sub_pd(ei, g(oe))),
                                        rhobar,
                                    ),
                                    fbar,
                                );
                                let cc = |m: __m256d| _mm256_and_pd(negm, _mm256_mul_pd(m, factor));
                                cond = [cc(mj), _mm256_xor_pd(set(-0.0), cc(mi))];
                            }
                        }
                    }
                    // Per pair (row l of the transposes), the fields in `Acc` order: i's share
                    // added to the running sums, j's (its subtractions as additions of negated
                    // values, the same in IEEE arithmetic) to the partner's; the last field,
                    // the signal speed, is a maximum (`max_pd(new, old)` keeps `old` if `new`
                    // is not a number, as `f64::max` does).
                    let neg = |v: __m256d| _mm256_xor_pd(set(-0.0), v);
                    let heat = |q: __m256d, c: __m256d| {
                        if kern.cond_on { _mm256_add_pd(q, c) } else { q }
                    };
                    let i_a = transpose(fx, fy, visc[0], visc[1]);
                    let i_b = transpose(div_i, flux, heat(visc[4], cond[0]), ts);
                    let j_a = transpose(neg(fx), neg(fy), neg(visc[2]), neg(visc[3]));
                    let j_b = transpose(div_j, neg(flux), heat(visc[5], cond[1]), ts);
                    let fold = |old: __m256d, new: __m256d| {
                        _mm256_blend_pd::<0b1000>(_mm256_add_pd(old, new), _mm256_max_pd(new, old))
                    };
                    for l in 0..4 {
                        sum_a = _mm256_add_pd(sum_a, i_a[l]);
                        sum_b = fold(sum_b, i_b[l]);
                        // In bounds: checked with the whole list above.
                        let j = *js.get_unchecked(k + l) as usize - base;
                        let q = acc.as_mut_ptr().add(j) as *mut f64;
                        _mm256_storeu_pd(q, _mm256_add_pd(_mm256_loadu_pd(q), j_a[l]));
                        _mm256_storeu_pd(q.add(4), fold(_mm256_loadu_pd(q.add(4)), j_b[l]));
                    }
                    k += 4;
                }
                _mm256_storeu_pd(sp, sum_a);
                _mm256_storeu_pd(sp.add(4), sum_b);
            }
            k
        }
    };
}

super::simd::per_level!(x86_kernels);
