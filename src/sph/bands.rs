//! Deterministic parallel scatter over bands of cells. Each unordered pair is evaluated once,
//! by its lower-indexed particle, and its contributions are added to both particles. With
//! particles in cell order and bands of at least `REACH` rows of cells, the partner of a pair
//! met from band `b` lies in band `b` or `b + 1`. So the even bands can run together, each
//! owning the accumulators of itself and the next band; then the odd bands run the same way.
//! Every particle receives its contributions in one fixed order (even phase then odd phase, and
//! particle order inside a band), whatever the thread count, so sums are bit-identical.

use rayon::join;

/// Per-particle output arrays a band task may write, split at a particle index.
pub trait Window: Sized + Send {
    /// The particles `..at` and `at..`.
    fn split(self, at: usize) -> (Self, Self);
}

impl<T: Send> Window for &mut [T] {
    fn split(self, at: usize) -> (Self, Self) {
        self.split_at_mut(at)
    }
}

impl<A: Window, B: Window> Window for (A, B) {
    fn split(self, at: usize) -> (Self, Self) {
        let (a0, a1) = self.0.split(at);
        let (b0, b1) = self.1.split(at);
        ((a0, b0), (a1, b1))
    }
}

/// A struct of per-particle arrays that split together at a particle index (each field a
/// `Window`): the named windows of a pass, instead of nested pairs.
macro_rules! window {
    ($(#[$m:meta])* $vis:vis struct $name:ident<$lt:lifetime, $v:ident> {
        $($(#[$fm:meta])* $f:ident: $t:ty,)*
    }) => {
        $(#[$m])*
        $vis struct $name<$lt, $v> {
            $($(#[$fm])* pub $f: $t,)*
        }

        impl<$lt, $v: Send> $crate::sph::bands::Window for $name<$lt, $v> {
            fn split(self, at: usize) -> (Self, Self) {
                $(let $f = $crate::sph::bands::Window::split(self.$f, at);)*
                ($name { $($f: $f.0,)* }, $name { $($f: $f.1,)* })
            }
        }
    };
}
pub(crate) use window;

/// Slabs of `cap` entries per particle (neighbour lists), split at a particle index.
pub struct Slabs<'a, T> {
    pub cap: usize,
    pub data: &'a mut [T],
}

impl<T: Send> Window for Slabs<'_, T> {
    fn split(self, at: usize) -> (Self, Self) {
        let (a, b) = self.data.split_at_mut(at * self.cap);
        (
            Slabs {
                cap: self.cap,
                data: a,
            },
            Slabs {
                cap: self.cap,
                data: b,
            },
        )
    }
}

/// One phase of the scatter: runs `task(b, base, window)` for the bands `b = parity,
/// parity + 2, ...` of `bounds` (band `b` holds the particles `bounds[b]..bounds[b + 1]`).
/// `out` covers all particles; `window` covers those of bands `b` and `b + 1`, starting at
/// particle `base = bounds[b]`. Call it with parity 0, then 1. In parallel when `par`; the
/// windows of one phase are disjoint, so the order the tasks run in changes nothing.
pub fn phase<W: Window>(
    out: W,
    bounds: &[usize],
    parity: usize,
    par: bool,
    task: &(impl Fn(usize, usize, W) + Sync),
) {
    let bands = bounds.len().saturating_sub(1);
    if parity >= bands {
        return;
    }
    let band = |k: usize| parity + 2 * k;
    let span = |k: usize| (bounds[band(k)], bounds[(band(k) + 2).min(bands)]);
    let count = (bands - parity).div_ceil(2);
    spans(out, count, &span, par, &|k, base, w| task(band(k), base, w));
}

/// Runs `task(k, lo, window)` for `k in 0..count`, where `(lo, hi) = span(k)` and `window`
/// covers the particles `lo..hi` of `out` (which starts at particle 0). The spans must be in
/// order and disjoint (`span(k).1 <= span(k + 1).0`), so the order the tasks run in changes
/// nothing. In parallel when `par`.
pub fn spans<W: Window>(
    out: W,
    count: usize,
    span: &(impl Fn(usize) -> (usize, usize) + Sync),
    par: bool,
    task: &(impl Fn(usize, usize, W) + Sync),
) {
    if count > 0 {
        run_spans(out, 0, 0, count, span, par, task);
    }
}

/// Tasks `k0..k1` of `spans`, `out` starting at particle `start` (at most `span(k0).0`).
fn run_spans<W: Window>(
    out: W,
    start: usize,
    k0: usize,
    k1: usize,
    span: &(impl Fn(usize) -> (usize, usize) + Sync),
    par: bool,
    task: &(impl Fn(usize, usize, W) + Sync),
) {
    if k1 - k0 == 1 {
        let (lo, hi) = span(k0);
        let (_, rest) = out.split(lo - start);
        let (window, _) = rest.split(hi - lo);
        task(k0, lo, window);
        return;
    }
    let mid = (k0 + k1) / 2;
    let at = span(mid).0;
    debug_assert!(span(mid - 1).1 <= at, "spans overlap");
    let (left, right) = out.split(at - start);
    if par {
        join(
            || run_spans(left, start, k0, mid, span, par, task),
            || run_spans(right, at, mid, k1, span, par, task),
        );
    } else {
        run_spans(left, start, k0, mid, span, par, task);
        run_spans(right, at, mid, k1, span, par, task);
    }
}

/// Runs `task(start, window)` over chunks of at least `min` of the `len` particles that `out`
/// covers (`window` starting at particle `start`), in parallel when `par`: for per-particle
/// loops whose outputs are several arrays.
pub fn chunks<W: Window>(
    out: W,
    start: usize,
    len: usize,
    min: usize,
    par: bool,
    task: &(impl Fn(usize, W) + Sync),
) {
    reduce(out, start, len, min, par, task, &|(), ()| ());
}

/// `chunks` whose tasks return partial results, combined pairwise as `merge(left, right)`
/// along the halving that splits the particles. The chunks depend on `len`, `min` and `par`
/// alone, never on the thread count, so a sum taken this way has the same bits on any
/// number of threads.
pub fn reduce<W: Window, R: Send>(
    out: W,
    start: usize,
    len: usize,
    min: usize,
    par: bool,
    task: &(impl Fn(usize, W) -> R + Sync),
    merge: &(impl Fn(R, R) -> R + Sync),
) -> R {
    if !par || len < 2 * min {
        return task(start, out);
    }
    let mid = len / 2;
    let (left, right) = out.split(mid);
    let (a, b) = join(
        || reduce(left, start, mid, min, par, task, merge),
        || reduce(right, start + mid, len - mid, min, par, task, merge),
    );
    merge(a, b)
}

/// Groups the bands of `bounds` into chunks of whole bands for a phase scatter over chunks:
/// about one per `per_chunk` bands, their count a multiple of 8 where there are enough (so
/// each phase's chunks divide evenly among 2, 4 or 8 threads), of about equal `weight(s, e)`
/// (of the particles `s..e`), each at least three bands (so a chunk's first band, with its
/// partners, and its last band are apart). `out[c]..out[c + 1]` are the particles of chunk `c`.
pub fn group(
    bounds: &[usize],
    per_chunk: usize,
    weight: impl Fn(usize, usize) -> usize,
    out: &mut Vec<usize>,
) {
    let bands = bounds.len().saturating_sub(1);
    let c = bands / per_chunk.max(1);
    let chunks = match c {
        8.. => c / 8 * 8,
        4..=7 => 4,
        2..=3 => 2,
        _ => 1,
    };
    out.clear();
    out.push(bounds.first().copied().unwrap_or(0));
    if bands == 0 {
        return;
    }
    let total: usize = (0..bands).map(|b| weight(bounds[b], bounds[b + 1])).sum();
    let (mut sum, mut first) = (0, 0);
    for b in 0..bands {
        sum += weight(bounds[b], bounds[b + 1]);
        let made = out.len();
        // Cut after band b once the chunk's share is reached, leaving three bands a chunk
        // (and cut anyway when a later cut would leave the rest too few).
        let (left, need) = (bands - (b + 1), 3 * (chunks - made));
        if made < chunks
            && b + 1 - first >= 3
            && left >= need
            && (sum * chunks >= total * made || left == need)
        {
            out.push(bounds[b + 1]);
            first = b + 1;
        }
    }
    out.push(bounds[bands]);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every pair `(i, i + 1)` and `(i, i + 2)` of a chain adds `i` to both sides: with bands of
    /// two particles the partner is in the same or the next band. The sums equal the serial
    /// ones and come out the same in parallel.
    #[test]
    fn scatter_reaches_the_next_band_and_matches_serial() {
        let n = 101;
        let bounds: Vec<usize> = (0..n).step_by(2).chain([n]).collect();
        let expected: Vec<f64> = (0..n)
            .map(|j| {
                let mut s = 0.0;
                for i in 0..n {
                    for d in [1, 2] {
                        if i + d < n && (j == i || j == i + d) {
                            s += (i * 10 + d) as f64;
                        }
                    }
                }
                s
            })
            .collect();
        for par in [false, true] {
            let mut acc = vec![0.0; n];
            let task = |b: usize, base: usize, w: &mut [f64]| {
                for i in bounds[b]..bounds[b + 1] {
                    for d in [1, 2] {
                        if i + d < n {
                            let v = (i * 10 + d) as f64;
                            w[i - base] += v;
                            w[i + d - base] += v;
                        }
                    }
                }
            };
            for parity in 0..2 {
                phase(&mut acc[..], &bounds, parity, par, &task);
            }
            assert_eq!(acc, expected, "par = {par}");
        }
    }

    /// Each task of `spans` sees its own particles, at their indices, serially and in
    /// parallel; the particles between spans are left alone.
    #[test]
    fn spans_give_each_task_its_particles() {
        let n = 1000;
        let span = |k: usize| (k * 100 + k % 3, k * 100 + 60 + 7 * (k % 5));
        for par in [false, true] {
            let mut a = vec![0usize; n];
            let task = |k: usize, lo: usize, w: &mut [usize]| {
                let (s, e) = span(k);
                assert_eq!((lo, w.len()), (s, e - s));
                for (i, v) in w.iter_mut().enumerate() {
                    *v = lo + i + 1;
                }
            };
            spans(&mut a[..], 10, &span, par, &task);
            for (i, &v) in a.iter().enumerate() {
                let inside = (0..10).any(|k| (span(k).0..span(k).1).contains(&i));
                assert_eq!(v, if inside { i + 1 } else { 0 }, "par = {par}, i = {i}");
            }
        }
    }

    /// Chunks cover every band once, in order, at least three bands each, in a multiple of 8
    /// where the bands allow, with about equal weights.
    #[test]
    fn groups_are_whole_bands_of_about_equal_weight() {
        for bands in [1, 2, 3, 5, 9, 17, 40, 41, 83, 166] {
            let bounds: Vec<usize> = (0..=bands).map(|b| b * 100).collect();
            // Weight: the particles past 30 % of the range count double, the first 10 % none.
            let weight = |s: usize, e: usize| {
                (s..e)
                    .map(|i| match i * 10 / (bands * 100) {
                        0 => 0,
                        1 | 2 => 1,
                        _ => 2,
                    })
                    .sum::<usize>()
            };
            let mut out = Vec::new();
            group(&bounds, 5, weight, &mut out);
            assert_eq!(out[0], 0);
            assert_eq!(*out.last().unwrap(), bands * 100);
            let chunks = out.len() - 1;
            for w in out.windows(2) {
                assert!(w[1] - w[0] >= 300 || chunks == 1, "{bands}: {out:?}");
                assert_eq!(w[0] % 100, 0);
            }
            if bands >= 40 {
                assert_eq!(chunks % 8, 0, "{bands}: {chunks}");
                let ws: Vec<usize> = out.windows(2).map(|w| weight(w[0], w[1])).collect();
                let mean = ws.iter().sum::<usize>() / chunks;
                // Within a band's weight (200) or so of the mean, beyond the weightless start.
                for &w in &ws[1..] {
                    assert!(w.abs_diff(mean) <= 2 * 200 + mean / 4, "{bands}: {ws:?}");
                }
            }
        }
    }
}
