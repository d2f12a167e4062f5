//! Vector versions of the 2D neighbour pass's inner loop, chosen at run time by what the CPU
//! has (`Level`): four lanes of AVX2, built once for AVX2 alone and once with AVX-512's 32
//! registers. Each performs the scalar code's operations in the scalar code's order (no fused
//! multiply-add, sums taken lane by lane in candidate order), so all give the same bits; the
//! determinism tests check it on the chambers with every term on.

use glam::DVec2;

use super::dim::Vector;
use super::kernel::{AtH, Gaussian};
use super::role;

/// The pairs of a particle `i` with runs of its later candidates, in candidate order. Sums of
/// `W(r, h_i)` and `h dW/dh(r, h_i)` go to `Out::sum`, those at `h_j` to `Out::nacc`; the
/// pairs the pair pass needs (`r > 0`, one of the two a fluid particle) to the lists.
pub struct Run<'a, V> {
    pub kernel: Gaussian,
    pub xi: V,
    pub ati: AtH,
    pub role_i: u8,
    pub x: &'a [V],
    pub at: &'a [AtH],
    /// `at[j].r2_cut`, contiguous.
    pub cut: &'a [f64],
    pub roles: &'a [u8],
}

/// Where a run's pairs go.
pub struct Out<'a> {
    pub sum: [f64; 2],
    /// Sums of the particles `base..`.
    pub nacc: &'a mut [[f64; 2]],
    pub base: usize,
    pub js: &'a mut [u32],
    pub wis: &'a mut [f64],
    pub wjs: &'a mut [f64],
    /// Pairs listed (may exceed the slab: the caller grows it and runs again).
    pub count: usize,
}

impl Out<'_> {
    #[inline(always)]
    fn pair(&mut self, j: usize, w: [f64; 4], listed: bool) {
        self.sum[0] += w[0];
        self.sum[1] += w[1];
        let o = &mut self.nacc[j - self.base];
        o[0] += w[2];
        o[1] += w[3];
        if listed {
            let c = self.count;
            if c < self.js.len() {
                self.js[c] = j as u32;
                self.wis[c] = w[0];
                self.wjs[c] = w[2];
            }
            self.count = c + 1;
        }
    }
}

/// Which build of the vector loops runs. Both vector levels compile the same source (the
/// `x86_kernels!` modules): AVX-512 only lets the compiler use 32 vector registers instead of
/// 16 (fewer spills to the stack), with the same operations on the same four lanes, so all
/// three levels give the same bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    Scalar,
    Avx2,
    Avx512,
}

/// The modules `x86_avx2` and `x86_avx512`: `$kernels!(features)` expanded for each vector
/// `Level`'s target features.
macro_rules! per_level {
    ($kernels:ident) => {
        #[cfg(target_arch = "x86_64")]
        mod x86_avx2 {
            $kernels!("avx2");
        }

        #[cfg(target_arch = "x86_64")]
        mod x86_avx512 {
            $kernels!("avx2,avx512f,avx512vl");
        }
    };
}
pub(crate) use per_level;

/// `$call` with `$m` naming the `per_level!` module of a vector `$level` (not `Scalar`).
macro_rules! on_level {
    ($level:expr, |$m:ident| $call:expr) => {
        match $level {
            Level::Avx512 => {
                use x86_avx512 as $m;
                $call
            }
            _ => {
                use x86_avx2 as $m;
                $call
            }
        }
    };
}
pub(crate) use on_level;

impl std::fmt::Display for Level {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Level::Scalar => "scalar code",
            Level::Avx2 => "AVX2 (4 lanes)",
            Level::Avx512 => "AVX2 (4 lanes) with AVX-512's 32 registers",
        })
    }
}

impl Level {
    /// The highest level this CPU runs.
    pub fn best() -> Level {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx2") && has!("avx512f") && has!("avx512vl") {
                return Level::Avx512;
            }
            if has!("avx2") {
                return Level::Avx2;
            }
        }
        Level::Scalar
    }

    /// `self`, or the best level below it that this CPU runs.
    pub fn supported(self) -> Level {
        self.min(Level::best())
    }
}

/// One candidate, scalar: the reference the vector loop reproduces.
#[inline(always)]
fn one<V: Vector>(run: &Run<V>, j: usize, out: &mut Out) {
    let role_j = run.roles[j];
    // Pairs of two boundary particles that are both beyond the fluid's neighbours change no
    // sum anyone needs.
    if run.role_i.min(role_j) > role::NEAR {
        return;
    }
    let r2 = (run.xi - run.x[j]).norm2();
    let atj = &run.at[j];
    if r2 >= run.ati.r2_cut.max(atj.r2_cut) {
        return;
    }
    let (w_i, dw_i) = run.kernel.w_h_dwdh_at(&run.ati, r2);
    let (w_j, dw_j) = run.kernel.w_h_dwdh_at(atj, r2);
    let listed = r2 > 0.0 && run.role_i.min(role_j) == role::FLUID;
    out.pair(j, [w_i, dw_i, w_j, dw_j], listed);
}

/// Room for candidates found inside the cutoff before their kernel values are taken.
const HITS: usize = 64;

/// A particle's walk over its runs of candidates. With AVX2 in 2D (a particle whose partners
/// all count) it goes in two stages: each run's candidates are tested four at a time and those
/// inside the cutoff packed, in candidate order and without a branch per candidate, into a
/// buffer; the kernel values of the buffer are then taken four at a time. So every vector
/// holds hits, and no run's remainder falls to the scalar loop. Otherwise candidates go one at
/// a time through the scalar reference. Both orders of summation are candidate order.
pub struct Finder<'r, 'a, V> {
    run: &'r Run<'a, V>,
    /// `Scalar` where the vector stages do not apply.
    level: Level,
    len: usize,
    hits: &'r mut Hits,
}

/// Stage one's buffer of hits, kept by the caller across particles: every entry is written
/// before it is read, so it is set up once per chunk of particles, not once per particle (it
/// is 816 bytes).
pub struct Hits {
    j: [u32; HITS + 4],
    r2: [f64; HITS + 4],
}

impl Default for Hits {
    fn default() -> Self {
        Hits {
            j: [0; HITS + 4],
            r2: [0.0; HITS + 4],
        }
    }
}

impl<'r, 'a, V: Vector> Finder<'r, 'a, V> {
    #[inline(always)]
    pub fn new(run: &'r Run<'a, V>, level: Level, hits: &'r mut Hits) -> Self {
        let vector = cfg!(target_arch = "x86_64")
            && level > Level::Scalar
            && run.role_i <= role::NEAR
            && V::as_dvec2(run.x).is_some()
            && run.at.len() == run.x.len()
            && run.cut.len() == run.x.len()
            && run.roles.len() == run.x.len();
        Finder {
            run,
            level: if vector { level } else { Level::Scalar },
            len: 0,
            hits,
        }
    }

    /// The candidates `s..e`.
    #[inline(always)]
    pub fn run(&mut self, s: usize, e: usize, out: &mut Out) {
        #[cfg(target_arch = "x86_64")]
        if self.level > Level::Scalar
            && let (Some(x), Some(xi)) = (
                V::as_dvec2(self.run.x),
                V::as_dvec2(std::slice::from_ref(&self.run.xi)),
            )
        {
            // SAFETY: the level's features were detected at run time (`Level::supported`);
            // `s..e` index `x`, `at`, `cut` and `roles` (checked: equal lengths, in `new`).
            assert!(e <= x.len());
            unsafe { on_level!(self.level, |m| m::find4(self, xi[0], x, s, e, out)) };
            return;
        }
        for j in s..e {
            one(self.run, j, out);
        }
    }

    /// Takes the kernel values of the hits still buffered; call once the runs are done.
    #[inline(always)]
    pub fn finish(&mut self, out: &mut Out) {
        #[cfg(target_arch = "x86_64")]
        if self.level > Level::Scalar && self.len > 0 {
            // SAFETY: as in `run`; every buffered `j` indexes `at` (it came from a run).
            unsafe { flush4(self, out) };
        }
        let _ = out;
    }
}

/// Stage two at the finder's level (not `Scalar`).
///
/// # Safety
/// The level's features must have been detected; every buffered `j` must index `at`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn flush4<V: Vector>(f: &mut Finder<V>, out: &mut Out) {
    // SAFETY: passed on from the caller.
    unsafe { on_level!(f.level, |m| m::flush4(f, out)) }
}

/// The vector stages, compiled for the target features `$features` (see `Level`).
#[cfg(target_arch = "x86_64")]
macro_rules! x86_kernels {
    ($features:literal) => {
        use super::*;
        use crate::sph::kernel::w_h_dwdh;
        use crate::sph::lane::{F64x4, Lane};
        use std::arch::x86_64::*;

        /// For `m` a 4-bit mask, the lanes set in it, in order (then zeros): the indices that
        /// pack those lanes to the front.
        const fn packing() -> ([[i32; 4]; 16], [[i32; 8]; 16]) {
            let mut idx = [[0i32; 4]; 16];
            let mut perm = [[0i32; 8]; 16];
            let mut m = 0;
            while m < 16 {
                let (mut n, mut l) = (0, 0);
                while l < 4 {
                    if m & (1 << l) != 0 {
                        idx[m][n] = l as i32;
                        perm[m][2 * n] = 2 * l as i32;
                        perm[m][2 * n + 1] = 2 * l as i32 + 1;
                        n += 1;
                    }
                    l += 1;
                }
                m += 1;
            }
            (idx, perm)
        }
        const PACKING: ([[i32; 4]; 16], [[i32; 8]; 16]) = packing();

        /// Stage one: the candidates `s..e` of `f.run` whose `r^2` lies inside either cutoff,
        /// packed in order into `f`'s buffer (flushed through stage two when it fills).
        #[target_feature(enable = $features)]
        pub(super) unsafe fn find4<V: Vector>(
            f: &mut Finder<V>,
            xi: DVec2,
            x: &[DVec2],
            s: usize,
            e: usize,
            out: &mut Out,
        ) {
            // SAFETY: the caller checked `e <= x.len() == cut.len()`: the loads below read entries
            // `j..j + 4` with `j + 4 <= e`; the buffer stores write `len..len + 4` with
            // `len <= HITS` (flushed before).
            unsafe {
                let (xi_, yi) = (_mm256_set1_pd(xi.x), _mm256_set1_pd(xi.y));
                let cut_i = _mm256_set1_pd(f.run.ati.r2_cut);
                let cut = f.run.cut.as_ptr();
                let mut j = s;
                while j + 4 <= e {
                    let p = x.as_ptr().add(j) as *const f64;
                    let a = _mm256_loadu_pd(p);
                    let b = _mm256_loadu_pd(p.add(4));
                    let xs = _mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_unpacklo_pd(a, b));
                    let ys = _mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_unpackhi_pd(a, b));
                    let dx = _mm256_sub_pd(xi_, xs);
                    let dy = _mm256_sub_pd(yi, ys);
                    let r2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
                    let cut_j = _mm256_loadu_pd(cut.add(j));
                    let hit = _mm256_or_pd(
                        _mm256_cmp_pd::<_CMP_LT_OQ>(r2, cut_i),
                        _mm256_cmp_pd::<_CMP_LT_OQ>(r2, cut_j),
                    );
                    let m = _mm256_movemask_pd(hit) as usize;
                    if f.len > HITS {
                        flush4(f, out);
                    }
                    let (idx, perm) = (&PACKING.0[m], &PACKING.1[m]);
                    let js = _mm_add_epi32(
                        _mm_set1_epi32(j as i32),
                        _mm_loadu_si128(idx.as_ptr() as *const __m128i),
                    );
                    _mm_storeu_si128(f.hits.j.as_mut_ptr().add(f.len) as *mut __m128i, js);
                    let packed = _mm256_permutevar8x32_ps(
                        _mm256_castpd_ps(r2),
                        _mm256_loadu_si256(perm.as_ptr() as *const __m256i),
                    );
                    _mm256_storeu_pd(f.hits.r2.as_mut_ptr().add(f.len), _mm256_castps_pd(packed));
                    f.len += m.count_ones() as usize;
                    j += 4;
                }
                while j < e {
                    let r2 = (f.run.xi - f.run.x[j]).norm2();
                    if r2 < f.run.ati.r2_cut || r2 < f.run.cut[j] {
                        if f.len > HITS {
                            flush4(f, out);
                        }
                        f.hits.j[f.len] = j as u32;
                        f.hits.r2[f.len] = r2;
                        f.len += 1;
                    }
                    j += 1;
                }
            }
        }

        /// Stage two: `W` and `h dW/dh` at both smoothing lengths of the buffered hits, four at a
        /// time, handed to `out` in order; empties the buffer.
        #[target_feature(enable = $features)]
        pub(super) unsafe fn flush4<V: Vector>(f: &mut Finder<V>, out: &mut Out) {
            let len = f.len;
            // Pad the last group with copies of a real hit outside every cutoff.
            let pad = len.next_multiple_of(4);
            for k in len..pad {
                f.hits.j[k] = f.hits.j[0];
                f.hits.r2[k] = f64::INFINITY;
            }
            let run = f.run;
            let fluid_only = run.role_i != role::FLUID;
            assert!(out.wis.len() == out.js.len() && out.wjs.len() == out.js.len());
            // SAFETY: every buffered `j` indexes `at` (checked by the caller); the buffer loads
            // read `k..k + 4` with `k + 4 <= pad <= HITS + 4`; the list stores write
            // `c..c + 4` with `c + 4 <= js.len() == wis.len() == wjs.len()`; `nacc[j - base]` is
            // indexed (bounds-checked) before its pointer is taken.
            unsafe {
                let ai = &run.ati;
                let (inv_i, sig_i, cut_i) = (
                    F64x4::splat(ai.inv_h2),
                    F64x4::splat(ai.sigma),
                    F64x4::splat(ai.r2_cut),
                );
                let dim = F64x4::splat(run.kernel.dim() as f64);
                let zero = _mm256_setzero_pd();
                let at = run.at.as_ptr() as *const f64;
                // `AtH`'s fields in words: `inv_h2`, `sigma`, `r2_cut` (checked in `kernel`).
                let field = |i4: __m128i, w: usize| F64x4(_mm256_i32gather_pd::<8>(at.add(w), i4));
                let mut k = 0;
                while k < len {
                    let js = _mm_loadu_si128(f.hits.j.as_ptr().add(k) as *const __m128i);
                    let r2 = F64x4(_mm256_loadu_pd(f.hits.r2.as_ptr().add(k)));
                    let i4 = _mm_slli_epi32::<2>(js);
                    let (inv_j, sig_j, cut_j) = (field(i4, 1), field(i4, 2), field(i4, 3));
                    let (in_i, in_j) = (r2.lt(cut_i), r2.lt(cut_j));
                    let (wi, dwi) = w_h_dwdh(sig_i, inv_i, dim, r2);
                    let (wj, dwj) = w_h_dwdh(sig_j, inv_j, dim, r2);
                    let (wi, dwi, wj, dwj) = (
                        wi.and(in_i).0,
                        dwi.and(in_i).0,
                        wj.and(in_j).0,
                        dwj.and(in_j).0,
                    );
                    let r2 = r2.0;
                    let mut l = [[0.0f64; 4]; 5];
                    _mm256_storeu_pd(l[0].as_mut_ptr(), wi);
                    _mm256_storeu_pd(l[1].as_mut_ptr(), dwi);
                    // Four hits of a fluid particle, all listed (r > 0), with room in the list:
                    // `Out::pair` four times, its sums in the same order, its stores as vectors.
                    let c = out.count;
                    let all_listed = !fluid_only
                        && k + 4 <= len
                        && _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(r2, zero)) == 0b1111
                        && c + 4 <= out.js.len();
                    if all_listed {
                        // [w_j, dw_j] of hits 0 and 2, and of 1 and 3.
                        let (even, odd) =
                            (_mm256_unpacklo_pd(wj, dwj), _mm256_unpackhi_pd(wj, dwj));
                        let nj = [
                            _mm256_castpd256_pd128(even),
                            _mm256_castpd256_pd128(odd),
                            _mm256_extractf128_pd::<1>(even),
                            _mm256_extractf128_pd::<1>(odd),
                        ];
                        for (lane, nj) in nj.into_iter().enumerate() {
                            out.sum[0] += l[0][lane];
                            out.sum[1] += l[1][lane];
                            let jj = f.hits.j[k + lane] as usize;
                            let o = out.nacc[jj - out.base].as_mut_ptr();
                            _mm_storeu_pd(o, _mm_add_pd(_mm_loadu_pd(o), nj));
                        }
                        _mm_storeu_si128(
                            out.js.as_mut_ptr().add(c) as *mut __m128i,
                            _mm_loadu_si128(f.hits.j.as_ptr().add(k) as *const __m128i),
                        );
                        _mm256_storeu_pd(out.wis.as_mut_ptr().add(c), wi);
                        _mm256_storeu_pd(out.wjs.as_mut_ptr().add(c), wj);
                        out.count = c + 4;
                        k += 4;
                        continue;
                    }
                    _mm256_storeu_pd(l[2].as_mut_ptr(), wj);
                    _mm256_storeu_pd(l[3].as_mut_ptr(), dwj);
                    _mm256_storeu_pd(l[4].as_mut_ptr(), r2);
                    for lane in 0..(len - k).min(4) {
                        let jj = f.hits.j[k + lane] as usize;
                        let listed =
                            l[4][lane] > 0.0 && (!fluid_only || run.roles[jj] == role::FLUID);
                        out.pair(jj, [l[0][lane], l[1][lane], l[2][lane], l[3][lane]], listed);
                    }
                    k += 4;
                }
            }
            f.len = 0;
        }
    };
}

per_level!(x86_kernels);
