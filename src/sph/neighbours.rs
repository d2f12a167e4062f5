//! A cell-list neighbour search for smoothing lengths that vary in space. Cells have side
//! `R h_90 / 2` (`h_90` the 90th percentile of `h`); each cell gets its own reach, `ceil(R H / side)` cells, where `H` is the
//! largest `h` within `R h_max` of it, so a search from it meets every particle whose pair
//! with it lies inside `R max(h_i, h_j)`. Where a rarefaction has doubled `h` somewhere, the
//! rest of the domain keeps small stencils (one global cell of `R h_max / 2` would make every
//! particle visit four times as many candidates). Particles are counting-sorted by cell and
//! visited in a fixed order, which keeps every sum deterministic.

use rayon::prelude::*;

use super::dim::Vector;

/// Grids of at least this many cells (or particles) fill their per-cell arrays in parallel.
const PAR_CELLS: usize = 4096;

/// Cells over the bounding box of the particles, rebuilt each time positions change; its
/// buffers are kept between builds so a step allocates nothing once warm.
#[derive(Debug, Default, Clone)]
pub struct CellGrid {
    origin: [f64; 2],
    inv_size: f64,
    dims: [usize; 2],
    /// `cell_start[c]..cell_start[c + 1]` indexes `order` for cell `c`.
    cell_start: Vec<u32>,
    /// Particle indices sorted by cell (stable: by index within a cell).
    order: Vec<u32>,
    cell_of: Vec<u32>,
    cursor: Vec<u32>,
    /// Scratch of `spread_marks`, one flag per cell.
    cell_mark2: Vec<bool>,
    /// Scratch of `near_cells`.
    counts: Vec<i32>,
    /// Per cell: how many cells a search from it spans each way.
    reach: Vec<u8>,
    /// The largest `reach`.
    max_reach: usize,
    /// The largest `own_reach`.
    max_own_reach: usize,
    /// Per cell: how many cells its own particles' supports span (`reach` for the largest `h`
    /// of the cell alone, not of those around it).
    own_reach: Vec<u8>,
    /// Scratch: per-cell largest `h`, and its running maximum.
    cell_h: Vec<f64>,
    cell_h2: Vec<f64>,
    /// Cell size and largest `h` of the last `build` (the tests rebuild with them).
    last: (f64, f64),
}

/// What `CellGrid::test_blocks` keeps from one call to the next: each cell's fold and its
/// block's test, for the grid's geometry and cell ranges of that call.
#[derive(Debug, Clone)]
pub struct BlockCache<T> {
    key: Option<([usize; 2], [f64; 2], f64)>,
    start: Vec<u32>,
    own: Vec<T>,
    changed: Vec<bool>,
    /// Scratch: a changed cell in the row's three.
    near: Vec<bool>,
    tested: Vec<bool>,
}

impl<T> Default for BlockCache<T> {
    fn default() -> Self {
        BlockCache {
            key: None,
            start: Vec::new(),
            own: Vec::new(),
            changed: Vec::new(),
            near: Vec::new(),
            tested: Vec::new(),
        }
    }
}

impl<T> BlockCache<T> {
    /// Forget the last call: the next folds every cell.
    pub fn invalidate(&mut self) {
        self.key = None;
    }
}

impl CellGrid {
    /// The reach of a cell whose particles have the typical `h` (cells of half its support).
    const REACH: usize = 2;
    /// The largest reach; cells grow when `h_max / h_min` would need more.
    const MAX_REACH: usize = 12;

    /// Sorts `x` into cells for particles of smoothing lengths `h` and support `cutoff h`
    /// (cells larger if the particles spread so far that the grid would have more than
    /// `4 N + 64` cells, as a runaway particle can make it), and gives each cell its reach.
    /// `ext` is `Extent::of` the particles (taken in a pass that was over them anyway).
    pub fn build<V: Vector>(&mut self, x: &[V], h: &[f64], cutoff: f64, ext: Extent) {
        debug_assert_eq!(x.len(), h.len());
        debug_assert!(ext == Extent::of(x, h), "the extent must be the particles'");
        // Cells for a typical h (the 90th percentile of a fixed sample): most cells then reach
        // two cells, and only those near larger h reach further.
        let mut sample = std::mem::take(&mut self.cell_h2);
        sample.clear();
        sample.extend(
            h.iter()
                .step_by((h.len() / 2048).max(1))
                .copied()
                .filter(|&h| admissible(h)),
        );
        let h_typ = if sample.is_empty() {
            1.0
        } else {
            let k = (sample.len() * 9 / 10).min(sample.len() - 1);
            *sample.select_nth_unstable_by(k, f64::total_cmp).1
        };
        self.cell_h2 = sample;
        let h_max = ext.h_max.max(h_typ);
        let cell_size =
            (cutoff * h_typ / Self::REACH as f64).max(cutoff * h_max / Self::MAX_REACH as f64);
        self.last = (cell_size, h_max);
        self.build_sized(x, h, cutoff, cell_size, Extent { h_max, ..ext });
    }

    /// The particles the grid's `order` moves: `lo..hi` with `order[i] == i` outside it (the
    /// order maps `lo..hi` onto itself); `None` if the particles are in cell order already.
    pub fn moved_span(&self) -> Option<(usize, usize)> {
        let moved = |(i, &j): (usize, &u32)| i != j as usize;
        let lo = self.order.iter().enumerate().position(moved)?;
        let hi = self.order.len() - self.order.iter().enumerate().rev().position(moved)?;
        Some((lo, hi))
    }

    /// The grid of the same particles after those of `span` (`moved_span`) were permuted
    /// into its `order`: the cells keep their particles (and reach); each particle's index is
    /// now its place in the order.
    pub fn sorted(&mut self, (lo, hi): (usize, usize)) {
        let mut moved = std::mem::take(&mut self.cursor);
        moved.clear();
        let (cell_of, order) = (&self.cell_of, &self.order[lo..hi]);
        moved.extend(order.iter().map(|&j| cell_of[j as usize]));
        self.cell_of[lo..hi].copy_from_slice(&moved);
        for (i, o) in self.order[lo..hi].iter_mut().enumerate() {
            *o = (lo + i) as u32;
        }
        self.cursor = moved;
    }

    fn build_sized<V: Vector>(
        &mut self,
        x: &[V],
        h: &[f64],
        cutoff: f64,
        cell_size: f64,
        Extent {
            mut lo,
            mut hi,
            h_max,
        }: Extent,
    ) {
        let d = V::DIM;
        if x.is_empty() {
            lo = [0.0; 2];
            hi = [0.0; 2];
        }
        let max_cells = (4 * x.len() + 64) as f64;
        let mut size = cell_size.max(1e-300);
        loop {
            let mut total = 1.0;
            for k in 0..d {
                total *= ((hi[k] - lo[k]) / size).floor() + 1.0;
            }
            if total <= max_cells {
                break;
            }
            size *= 2.0;
        }
        self.inv_size = 1.0 / size;
        self.origin = lo;
        self.dims = [1, 1];
        for k in 0..d {
            self.dims[k] = (((hi[k] - lo[k]) * self.inv_size).floor() as usize) + 1;
        }
        let ncell = self.dims[0] * self.dims[1];
        let mut cell_of = std::mem::take(&mut self.cell_of);
        cell_of.clear();
        if x.len() >= PAR_CELLS {
            cell_of.par_extend(x.par_iter().map(|&p| self.cell_index(p) as u32));
        } else {
            cell_of.extend(x.iter().map(|&p| self.cell_index(p) as u32));
        }
        self.cell_of = cell_of;
        self.cell_start.clear();
        self.cell_start.resize(ncell + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.order.clear();
        self.order.resize(x.len(), 0);
        self.cursor.clear();
        self.cursor.extend_from_slice(&self.cell_start[..ncell]);
        for (i, &c) in self.cell_of.iter().enumerate() {
            let slot = &mut self.cursor[c as usize];
            self.order[*slot as usize] = i as u32;
            *slot += 1;
        }
        self.set_reach(h, cutoff, size, h_max);
    }

    /// Each cell's reach: `ceil(R H / side)`, with `H` the largest `h` among the cells within
    /// `R h_max` (every partner a pair can have is there).
    fn set_reach(&mut self, h: &[f64], cutoff: f64, size: f64, h_max: f64) {
        let ncell = self.dims[0] * self.dims[1];
        let mut cell_h = std::mem::take(&mut self.cell_h);
        let (start, order) = (&self.cell_start, &self.order);
        // A non-finite h (a state about to be refused) counts as the largest.
        let largest = |c: usize| {
            order[start[c] as usize..start[c + 1] as usize]
                .iter()
                .map(|&j| h[j as usize])
                .fold(0.0, |m: f64, h| {
                    m.max(if h.is_finite() { h } else { h_max })
                })
        };
        cell_h.clear();
        if ncell >= PAR_CELLS {
            cell_h.par_extend((0..ncell).into_par_iter().map(largest));
        } else {
            cell_h.extend((0..ncell).map(largest));
        }
        let reach = |&hc: &f64| {
            let need = cutoff * hc;
            // `ceil` without a libm call (`as` truncates; the quotient is not negative).
            let q = need / size;
            let up = q as usize + usize::from((q as usize as f64) < q);
            let mut r = up.clamp(1, Self::MAX_REACH);
            // `ceil` of a quotient that rounded up (R h / (R h / 2) may come out above 2).
            if r > 1 && (r - 1) as f64 * size >= need {
                r -= 1;
            }
            r as u8
        };
        self.own_reach.clear();
        if ncell >= PAR_CELLS {
            self.own_reach.par_extend(cell_h.par_iter().map(reach));
            self.max_own_reach = self.own_reach.par_iter().copied().max().unwrap_or(0) as usize;
        } else {
            self.own_reach.extend(cell_h.iter().map(reach));
            self.max_own_reach = self.own_reach.iter().copied().max().unwrap_or(0) as usize;
        }
        let far = ((cutoff * h_max / size).ceil() as usize).clamp(1, Self::MAX_REACH);
        let mut tmp = std::mem::take(&mut self.cell_h2);
        dilate(self.dims, &mut cell_h, &mut tmp, far, 0.0, f64::max);
        self.cell_h2 = tmp;
        self.reach.clear();
        if ncell >= PAR_CELLS {
            self.reach.par_extend(cell_h.par_iter().map(reach));
            self.max_reach = self.reach.par_iter().copied().max().unwrap_or(1) as usize;
        } else {
            self.reach.extend(cell_h.iter().map(reach));
            self.max_reach = self.reach.iter().copied().max().unwrap_or(1) as usize;
        }
        self.cell_h = cell_h;
    }

    #[inline(always)]
    fn coord<V: Vector>(&self, p: V, k: usize) -> usize {
        // `as` truncates, which is `floor` here (`origin` is the least coordinate, so the
        // quotient is not negative), and saturates: negative and NaN give 0, +inf the last
        // cell. (`f64::floor` would be a call into libm on the baseline x86-64 target.)
        (((p.get(k) - self.origin[k]) * self.inv_size) as usize).min(self.dims[k] - 1)
    }

    #[inline(always)]
    fn cell_index<V: Vector>(&self, p: V) -> usize {
        if V::DIM == 1 {
            self.coord(p, 0)
        } else {
            self.coord(p, 1) * self.dims[0] + self.coord(p, 0)
        }
    }

    /// Particles in the grid.
    pub fn len(&self) -> usize {
        self.order.len()
    }

    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    /// Particle indices in cell order (for re-sorting particle arrays).
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// Calls `f(s, e)` for runs of candidates `j > i` of particle `i` (`s..e`): the rest of
    /// its own cell with the next `reach` cells of its row, then the `2 reach + 1` cells of
    /// each of the next `reach` rows. Every unordered pair of candidates is met exactly once. Requires the
    /// particles to be in cell order (`is_sorted`), as after building the grid of sorted
    /// positions.
    #[inline(always)]
    pub fn for_each_later_run(&self, i: usize, mut f: impl FnMut(usize, usize)) {
        debug_assert!(self.is_sorted());
        let c = self.cell_of[i] as usize;
        let reach = self.reach[c] as usize;
        let d0 = self.dims[0];
        let (cx, cy) = (c % d0, c / d0);
        let x1 = (cx + reach).min(d0 - 1);
        f(i + 1, self.cell_start[cy * d0 + x1 + 1] as usize);
        let x0 = cx.saturating_sub(reach);
        for y in cy + 1..=(cy + reach).min(self.dims[1] - 1) {
            f(
                self.cell_start[y * d0 + x0] as usize,
                self.cell_start[y * d0 + x1 + 1] as usize,
            );
        }
    }

    /// Whether the particles were already in cell order when the grid was built.
    pub fn is_sorted(&self) -> bool {
        self.order.iter().enumerate().all(|(i, &j)| i == j as usize)
    }

    /// Splits sorted particles into bands of whole rows of cells (rows along the last axis; in
    /// 1D a row is one cell), each at least the largest reach in rows and `min_particles`
    /// particles (the last band may be smaller). `bounds[b]..bounds[b + 1]` are the particles of band `b`. A pair
    /// met by `for_each_later_run` from band `b` has its other particle in band `b` or `b + 1`.
    pub fn bands(&self, min_particles: usize, bounds: &mut Vec<usize>) {
        let row = if self.dims[1] > 1 { self.dims[0] } else { 1 };
        let rows = self.dims[0] * self.dims[1] / row;
        bounds.clear();
        bounds.push(0);
        let mut first_row = 0;
        for r in 0..rows {
            let end = self.cell_start[(r + 1) * row] as usize;
            let start = *bounds.last().unwrap_or(&0);
            if r + 1 - first_row >= self.max_reach && end - start >= min_particles {
                bounds.push(end);
                first_row = r + 1;
            }
        }
        let n = self.order.len();
        if *bounds.last().unwrap_or(&0) < n {
            bounds.push(n);
        }
    }

    /// `out[c]`: whether a particle `j` of cell `c` has `marked(j)`. The particles must be in
    /// cell order (`is_sorted`).
    pub fn cells_any(&self, marked: impl Fn(usize) -> bool + Sync, out: &mut Vec<bool>) {
        let ncell = self.dims[0] * self.dims[1];
        debug_assert!(self.is_sorted());
        let start = &self.cell_start;
        let any = |c: usize| (start[c] as usize..start[c + 1] as usize).any(&marked);
        out.clear();
        if ncell >= PAR_CELLS {
            out.par_extend((0..ncell).into_par_iter().map(any));
        } else {
            out.extend((0..ncell).map(any));
        }
    }

    /// Whether cell `c` holds a particle.
    #[inline(always)]
    pub fn occupied(&self, c: usize) -> bool {
        self.cell_start[c + 1] > self.cell_start[c]
    }

    /// `near_cells` of the marks, in the scratch of `cell_mark2` (to be put back).
    fn near_cells_of(&mut self, marked: &[bool]) -> Vec<bool> {
        let mut near = std::mem::take(&mut self.cell_mark2);
        near_cells(
            self.dims,
            (&self.own_reach, self.max_own_reach),
            marked,
            &mut near,
            &mut self.counts,
        );
        near
    }

    /// The cells near a marked one (`marked[c]`, one flag a cell) into `marked`: within
    /// `own_reach` of the cell or of the marked one (`near_cells`), so a particle with a pair
    /// inside `R max(h_i, h_j)` with a particle of a marked cell is in a marked cell after.
    pub fn spread_marks(&mut self, marked: &mut Vec<bool>) {
        let mut near = self.near_cells_of(marked);
        std::mem::swap(marked, &mut near);
        self.cell_mark2 = near;
    }

    /// `out[c]`: `test` of `of(j)` folded with `merge` over the particles `j` of cell `c` and
    /// its adjacent cells (from `none`; `merge` must not depend on the order, as min and max
    /// do not). `kept(j)`: particle `j` has the index and the `of(j)` it had at the last call
    /// with this `cache` (the caller's promise; the cache must be `invalidate`d whenever that
    /// cannot be said of the particles it holds). A cell whose range of particles and
    /// geometry are those of the last call, all of them kept, keeps its fold; a block of
    /// such cells keeps its test, and only the blocks around a changed cell are folded again,
    /// so the kept particles' `of` is not called. The particles must be in cell order
    /// (`is_sorted`).
    pub fn test_blocks<T: Copy + Send + Sync>(
        &self,
        (of, kept): (impl Fn(usize) -> T + Sync, impl Fn(usize) -> bool + Sync),
        (none, merge): (T, impl Fn(T, T) -> T + Copy + Sync),
        test: impl Fn(T) -> bool + Sync,
        cache: &mut BlockCache<T>,
        out: &mut Vec<bool>,
    ) {
        debug_assert!(self.is_sorted());
        let [d0, d1] = self.dims;
        let ncell = d0 * d1;
        let par = ncell >= PAR_CELLS;
        let start = &self.cell_start;
        let key = (self.dims, self.origin, self.inv_size);
        let valid = cache.key == Some(key) && cache.own.len() == ncell;
        if !valid {
            cache.own.clear();
            cache.own.resize(ncell, none);
            cache.start.clear();
        }
        cache.changed.resize(ncell, true);
        let BlockCache {
            start: before,
            own,
            changed,
            ..
        } = &mut *cache;
        let refold = |c: usize, (own, changed): (&mut T, &mut bool)| {
            let (s, e) = (start[c] as usize, start[c + 1] as usize);
            *changed = !valid
                || before[c] != start[c]
                || before[c + 1] != start[c + 1]
                || !(s..e).all(&kept);
            if *changed {
                *own = (s..e).fold(none, |m, j| merge(m, of(j)));
            }
        };
        if par {
            own.par_iter_mut()
                .zip(changed.par_iter_mut())
                .enumerate()
                .for_each(|(c, p)| refold(c, p));
        } else {
            own.iter_mut()
                .zip(changed.iter_mut())
                .enumerate()
                .for_each(|(c, p)| refold(c, p));
        }
        // Whether a block holds a changed cell, separably: along each row, then across.
        let ch = &cache.changed;
        cache.near.resize(ncell, true);
        each_row(&mut cache.near, d0, par, |y, row: &mut [bool]| {
            let c = &ch[y * d0..(y + 1) * d0];
            for (x, o) in row.iter_mut().enumerate() {
                *o = c[x] | (x > 0 && c[x - 1]) | (x + 1 < d0 && c[x + 1]);
            }
        });
        // The blocks: kept where none of its cells changed, else folded and tested.
        out.clear();
        out.resize(ncell, false);
        let (own, near, tested) = (&cache.own, &cache.near, &cache.tested);
        let block = |y: usize, row: &mut [bool]| {
            let (y0, y1) = (y.saturating_sub(1), (y + 1).min(d1 - 1));
            for (x, o) in row.iter_mut().enumerate() {
                let c = y * d0 + x;
                let changed = near[c] | (y > 0 && near[c - d0]) | (y + 1 < d1 && near[c + d0]);
                *o = if valid && !changed {
                    tested[c]
                } else {
                    let (x0, x1) = (x.saturating_sub(1), (x + 1).min(d0 - 1));
                    let mut m = none;
                    for q in y0..=y1 {
                        for p in x0..=x1 {
                            m = merge(m, own[q * d0 + p]);
                        }
                    }
                    test(m)
                };
            }
        };
        each_row(out, d0, par, block);
        cache.tested.clone_from(out);
        cache.start.clone_from(start);
        cache.key = Some(key);
    }

    /// The cell of particle `i`.
    #[inline(always)]
    pub fn cell_of(&self, i: usize) -> usize {
        self.cell_of[i] as usize
    }
}

/// A smoothing length the grid can use: finite and positive.
fn admissible(h: f64) -> bool {
    h.is_finite() && h > 0.0
}

/// The bounding box of some particles and their largest admissible `h`: minima and maxima,
/// the same in any order (so however a pass splits the particles).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extent {
    pub lo: [f64; 2],
    pub hi: [f64; 2],
    pub h_max: f64,
}

impl Extent {
    /// Of no particle.
    pub const EMPTY: Extent = Extent {
        lo: [f64::INFINITY; 2],
        hi: [f64::NEG_INFINITY; 2],
        h_max: 0.0,
    };

    /// With the particle at `p`, of smoothing length `h`.
    #[inline(always)]
    pub fn add<V: Vector>(mut self, p: V, h: f64) -> Extent {
        for k in 0..V::DIM {
            let c = p.get(k);
            self.lo[k] = self.lo[k].min(c);
            self.hi[k] = self.hi[k].max(c);
        }
        if admissible(h) {
            self.h_max = self.h_max.max(h);
        }
        self
    }

    /// Of both sets of particles.
    pub fn merge(a: Extent, b: Extent) -> Extent {
        let m = |f: fn(f64, f64) -> f64, u: [f64; 2], v: [f64; 2]| [f(u[0], v[0]), f(u[1], v[1])];
        Extent {
            lo: m(f64::min, a.lo, b.lo),
            hi: m(f64::max, a.hi, b.hi),
            h_max: a.h_max.max(b.h_max),
        }
    }
}

impl Extent {
    /// Of the particles at `x` with smoothing lengths `h`, in one pass.
    pub fn of<V: Vector>(x: &[V], h: &[f64]) -> Extent {
        let add = |e: Extent, (&p, &h): (&V, &f64)| e.add(p, h);
        if x.len() >= PAR_CELLS {
            x.par_iter()
                .zip(h.par_iter())
                .with_min_len(PAR_CELLS)
                .fold(|| Extent::EMPTY, add)
                .reduce(|| Extent::EMPTY, Extent::merge)
        } else {
            x.iter().zip(h).fold(Extent::EMPTY, add)
        }
    }
}

/// `near[c]`: whether a cell `m` with `marked[m]` lies within `max(reach[c], reach[m])`
/// cells of `c` (in every axis). With each cell's own reach (the support of its own largest
/// `h`), a pair inside `R max(h_i, h_j)` is within the reach of the cell of the particle of
/// the larger `h`; and where a rarefied patch has large `h`, the rest of the grid is not
/// dilated by its reach. Counts in integers through summed
/// tables (`counts` is scratch), so the cost is two passes over the cells whatever the
/// reach.
fn near_cells(
    dims: [usize; 2],
    (reach, rmax): (&[u8], usize),
    marked: &[bool],
    near: &mut Vec<bool>,
    counts: &mut Vec<i32>,
) {
    let [d0, d1] = dims;
    near.clear();
    near.resize(d0 * d1, false);
    // The box of the marked cells, widened by the largest reach: no cell outside it is near
    // one, and the tables cover it alone.
    let par = d0 * d1 >= PAR_CELLS;
    let span = |(y, row): (usize, &[bool])| {
        let a = row.iter().position(|&m| m)?;
        let b = d0 - 1 - row.iter().rev().position(|&m| m).unwrap_or(0);
        Some(([a, y], [b, y]))
    };
    let join = |(l0, h0): ([usize; 2], [usize; 2]), (l1, h1): ([usize; 2], [usize; 2])| {
        (
            [l0[0].min(l1[0]), l0[1].min(l1[1])],
            [h0[0].max(h1[0]), h0[1].max(h1[1])],
        )
    };
    let found = if par {
        marked
            .par_chunks(d0)
            .enumerate()
            .filter_map(span)
            .reduce_with(join)
    } else {
        marked.chunks(d0).enumerate().filter_map(span).reduce(join)
    };
    let Some((lo, hi)) = found else {
        return;
    };
    let (x_lo, y_lo) = (lo[0].saturating_sub(rmax), lo[1].saturating_sub(rmax));
    let (x_hi, y_hi) = ((hi[0] + rmax).min(d0 - 1), (hi[1] + rmax).min(d1 - 1));
    // Local coordinates of the box: `e0 x e1` cells from `(x_lo, y_lo)`.
    let (e0, e1) = (x_hi - x_lo + 1, y_hi - y_lo + 1);
    let w = e0 + 1;
    // The box of cells within the reach of cell `(x, y)` (local), clipped to the box.
    let bounds = |x: usize, y: usize| {
        let r = reach[(y + y_lo) * d0 + x + x_lo] as usize;
        let (x0, y0) = (x.saturating_sub(r), y.saturating_sub(r));
        ((x0, (x + r).min(e0 - 1)), (y0, (y + r).min(e1 - 1)))
    };
    let marked_at = |x: usize, y: usize| marked[(y + y_lo) * d0 + x + x_lo];
    // The box's rows of `near`, each with its row `y` (local).
    let rows = |near: &mut [bool], f: &(dyn Fn(usize, &mut [bool]) + Sync)| {
        let box_rows = &mut near[y_lo * d0..(y_lo + e1) * d0];
        each_row(box_rows, d0, par, |y, row| f(y, &mut row[x_lo..x_lo + e0]));
    };
    // `counts[(y + 1) w + x + 1]`: the marked cells in `[0, x] x [0, y]`: each row's running
    // sum, then the rows added down the table.
    counts.clear();
    counts.resize(w * (e1 + 1), 0);
    each_row(&mut counts[w..], w, par, |y, row| {
        let mut sum = 0;
        for (x, c) in row[1..].iter_mut().enumerate() {
            sum += i32::from(marked_at(x, y));
            *c = sum;
        }
    });
    sum_down(counts, w, 1..e1 + 1);
    // Gathered: a marked cell within the cell's own reach.
    let sums = &*counts;
    rows(near, &|y, out| {
        for (x, o) in out.iter_mut().enumerate() {
            let ((x0, x1), (y0, y1)) = bounds(x, y);
            let box_sum = |x: usize, y: usize| sums[y * w + x];
            *o = box_sum(x1 + 1, y1 + 1) - box_sum(x0, y1 + 1) - box_sum(x1 + 1, y0)
                + box_sum(x0, y0)
                > 0;
        }
    });
    // Scattered: each marked cell's own reach, as a difference table summed back (along the
    // rows, then down them).
    counts.fill(0);
    for y in 0..e1 {
        for x in (0..e0).filter(|&x| marked_at(x, y)) {
            let ((x0, x1), (y0, y1)) = bounds(x, y);
            counts[y0 * w + x0] += 1;
            counts[y0 * w + x1 + 1] -= 1;
            counts[(y1 + 1) * w + x0] -= 1;
            counts[(y1 + 1) * w + x1 + 1] += 1;
        }
    }
    each_row(&mut counts[..e1 * w], w, par, |_, row| {
        let mut sum = 0;
        for c in row.iter_mut() {
            sum += *c;
            *c = sum;
        }
    });
    sum_down(counts, w, 1..e1);
    let sums = &*counts;
    rows(near, &|y, out| {
        for (o, &c) in out.iter_mut().zip(&sums[y * w..y * w + e0]) {
            *o |= c > 0;
        }
    });
}

/// Adds each row of `w` entries of `t` in `ys` the row above it, in order down the table.
fn sum_down(t: &mut [i32], w: usize, ys: std::ops::Range<usize>) {
    for y in ys {
        let (above, row) = t[(y - 1) * w..(y + 1) * w].split_at_mut(w);
        for (c, &a) in row.iter_mut().zip(above.iter()) {
            *c += a;
        }
    }
}

/// `f(y, row)` for each row `y` of `d0` cells of `v`, in parallel when `par`.
fn each_row<T: Send>(v: &mut [T], d0: usize, par: bool, f: impl Fn(usize, &mut [T]) + Sync) {
    if par {
        v.par_chunks_mut(d0)
            .enumerate()
            .for_each(|(y, row)| f(y, row));
    } else {
        v.chunks_mut(d0).enumerate().for_each(|(y, row)| f(y, row));
    }
}

/// `v[c] = op` over the cells within `r` of `c` (a box, separably: along rows, then across
/// them; each output row on its own, in parallel for large grids).
fn dilate<T: Copy + Send + Sync>(
    dims: [usize; 2],
    v: &mut [T],
    tmp: &mut Vec<T>,
    r: usize,
    none: T,
    op: impl Fn(T, T) -> T + Copy + Sync,
) {
    let [d0, d1] = dims;
    for axis in 0..2 {
        if dims[axis] == 1 {
            continue;
        }
        tmp.clear();
        tmp.resize(v.len(), none);
        let src = &*v;
        // Each output cell takes its inputs in increasing order from `none`; across rows, a
        // whole source row at a time (contiguous, so the compiler's vector loop applies).
        let row = |y: usize, out: &mut [T]| {
            if axis == 0 {
                // Shifted copies of the row, each taken over the whole row at once (so the
                // compiler's vector loop applies), in increasing order of the source cell.
                // A shift of a row's length or more reaches no cell of it.
                let (s, r) = (&src[y * d0..(y + 1) * d0], r.min(d0 - 1));
                for k in 0..=2 * r {
                    let (o0, s0) = if k < r { (r - k, 0) } else { (0, k - r) };
                    let len = d0 - o0.max(s0);
                    for (o, &c) in out[o0..o0 + len].iter_mut().zip(&s[s0..s0 + len]) {
                        *o = op(*o, c);
                    }
                }
            } else {
                for q in y.saturating_sub(r)..=(y + r).min(d1 - 1) {
                    for (o, &c) in out.iter_mut().zip(&src[q * d0..(q + 1) * d0]) {
                        *o = op(*o, c);
                    }
                }
            }
        };
        each_row(tmp, d0, v.len() >= PAR_CELLS, row);
        v.copy_from_slice(tmp);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    /// A small deterministic generator, so the test needs no crate.
    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*state >> 11) as f64) / ((1u64 << 53) as f64)
    }

    /// Every pair inside `cutoff max(h_i, h_j)` is met exactly once by `for_each_later_run`
    /// once the particles are in cell order.
    fn check<V: Vector>(x: &[V], h: &[f64], cutoff: f64) {
        let mut g = CellGrid::default();
        g.build(x, h, cutoff, Extent::of(x, h));
        let order = g.order().to_vec();
        let x: Vec<V> = order.iter().map(|&j| x[j as usize]).collect();
        let h: Vec<f64> = order.iter().map(|&j| h[j as usize]).collect();
        if let Some(span) = g.moved_span() {
            g.sorted(span);
        }
        assert!(g.is_sorted());
        // The same cells as a grid built afresh from the sorted particles.
        let mut fresh = CellGrid::default();
        let (size, h_max) = g.last;
        let ext = Extent::of(&x, &h);
        fresh.build_sized(&x, &h, cutoff, size, Extent { h_max, ..ext });
        assert_eq!(
            (&g.cell_start, &g.cell_of, &g.order, &g.reach),
            (
                &fresh.cell_start,
                &fresh.cell_of,
                &fresh.order,
                &fresh.reach
            )
        );
        let inside = |i: usize, j: usize| (x[i] - x[j]).norm2() < (cutoff * h[i].max(h[j])).powi(2);
        for i in 0..x.len() {
            let mut got = Vec::new();
            g.for_each_later_run(i, |s, e| {
                got.extend((s..e).filter(|&j| inside(i, j)));
            });
            got.sort_unstable();
            let want: Vec<usize> = (i + 1..x.len()).filter(|&j| inside(i, j)).collect();
            assert_eq!(got, want, "particle {i}");
        }
        // Every particle with a pair inside the support with a marked one is near it.
        let marked = |j: usize| j % 97 == 3;
        let mut near = Vec::new();
        g.cells_any(marked, &mut near);
        g.spread_marks(&mut near);
        for i in 0..x.len() {
            if (0..x.len()).any(|j| marked(j) && inside(i, j)) {
                assert!(
                    near[g.cell_of(i)],
                    "particle {i} has a pair with a marked one"
                );
            }
        }
    }

    /// `test_blocks` with its cache: the blocks around changed particles are tested again,
    /// the rest keep their test, and the result is that of a fresh call (and of brute force);
    /// a particle said to be kept whose value changed is not read again (so the cache is
    /// what answers, and the caller's promise matters).
    #[test]
    fn test_blocks_keeps_the_blocks_of_kept_particles() {
        let dx = 0.05;
        let mut s = 5;
        let mut x = Vec::new();
        for i in 0..120 {
            for j in 0..130 {
                x.push(DVec2::new(i as f64 * dx, j as f64 * dx));
            }
        }
        let h = vec![1.2 * dx; x.len()];
        let mut g = CellGrid::default();
        g.build(&x, &h, 3.0, Extent::of(&x, &h));
        // In cell order, as the simulation keeps them.
        let x: Vec<DVec2> = g.order.iter().map(|&j| x[j as usize]).collect();
        g.build(&x, &h, 3.0, Extent::of(&x, &h));
        assert!(g.is_sorted());
        assert!(g.dims[0] * g.dims[1] >= PAR_CELLS, "{:?}", g.dims);
        // Values in cell order; a block is "disturbed" when its values are not all equal.
        let mut value: Vec<i64> = vec![0; x.len()];
        let merge = |a: (i64, i64), b: (i64, i64)| (a.0.min(b.0), a.1.max(b.1));
        let none = (i64::MAX, i64::MIN);
        let test = |m: (i64, i64)| m.0 < m.1;
        let run =
            |value: &[i64], kept: &(dyn Fn(usize) -> bool + Sync), cache: &mut BlockCache<_>| {
                let mut out = Vec::new();
                g.test_blocks(
                    (|j| (value[j], value[j]), kept),
                    (none, merge),
                    test,
                    cache,
                    &mut out,
                );
                out
            };
        let brute = |value: &[i64]| -> Vec<bool> {
            let [d0, d1] = g.dims;
            (0..d0 * d1)
                .map(|c| {
                    let (cx, cy) = (c % d0, c / d0);
                    let vals = (0..x.len()).filter(|&j| {
                        let k = g.cell_of(j);
                        (k % d0).abs_diff(cx) <= 1 && (k / d0).abs_diff(cy) <= 1
                    });
                    test(vals.fold(none, |m, j| merge(m, (value[j], value[j]))))
                })
                .collect()
        };
        let mut cache = BlockCache::default();
        let first = run(&value, &|_| true, &mut cache);
        assert!(
            first.iter().all(|&d| !d),
            "a fresh cache reads every particle"
        );
        for round in 0..4 {
            // Change a few particles; the caller says so (not kept).
            let changed: Vec<usize> = (0..12)
                .map(|_| (lcg(&mut s) * x.len() as f64) as usize % x.len())
                .collect();
            for &j in &changed {
                value[j] += 1 + round;
            }
            let kept = |j: usize| !changed.contains(&j);
            let got = run(&value, &kept, &mut cache);
            let mut fresh = BlockCache::default();
            assert!(got == run(&value, &|_| true, &mut fresh), "round {round}");
            assert!(got == brute(&value), "round {round}");
            assert!(got.iter().any(|&d| d));
        }
        // A change the caller hides is not seen until the cache is invalidated.
        let before = run(&value, &|_| true, &mut cache);
        let j = x.len() / 2 + 35;
        value[j] += 100;
        assert!(run(&value, &|_| true, &mut cache) == before);
        cache.invalidate();
        assert!(run(&value, &|_| true, &mut cache) == brute(&value));
        assert!(brute(&value) != before);
    }

    /// `dilate` takes the largest value within `r` cells of each cell, a box clipped to the
    /// grid, also where `r` is as long as the grid or longer (a smoothing length of a large
    /// share of the domain: Leblanc's fan without grad-h terms), and above `PAR_CELLS`.
    #[test]
    fn dilate_equals_brute_force_at_any_reach() {
        let mut s = 17;
        for dims in [[11, 1], [1, 7], [5, 4], [90, 70]] {
            let ncell = dims[0] * dims[1];
            let v: Vec<f64> = (0..ncell).map(|_| lcg(&mut s)).collect();
            let big = dims[0].max(dims[1]);
            for r in [1, 2, big - 1, big, big + 1, 3 * big] {
                let (mut out, mut tmp) = (v.clone(), Vec::new());
                dilate(dims, &mut out, &mut tmp, r, 0.0, f64::max);
                for c in 0..ncell {
                    let (x, y) = (c % dims[0], c / dims[0]);
                    let want = (0..ncell)
                        .filter(|&m| {
                            (m % dims[0]).abs_diff(x) <= r && (m / dims[0]).abs_diff(y) <= r
                        })
                        .map(|m| v[m])
                        .fold(0.0, f64::max);
                    assert_eq!(out[c], want, "{dims:?} r {r} cell {c}");
                }
            }
        }
    }

    /// `near_cells` marks the cells within either cell's reach of a marked one, in 1D and 2D.
    #[test]
    fn near_cells_equals_brute_force() {
        let mut s = 3;
        // Marks anywhere, in a patch of a larger grid (the tables cover the patch's box and
        // its reach alone), and none.
        let patch =
            |c: usize, d0: usize| (20..26).contains(&(c % d0)) && (30..34).contains(&(c / d0));
        for (dims, share, only_patch) in [
            ([37, 1], 0.03, false),
            ([23, 17], 0.03, false),
            ([1, 9], 0.03, false),
            ([60, 50], 0.3, true),
            ([60, 50], 0.0, false),
            // Above `PAR_CELLS`: the parallel passes.
            ([90, 70], 0.02, false),
            ([90, 70], 0.3, true),
        ] {
            let ncell = dims[0] * dims[1];
            let reach: Vec<u8> = (0..ncell).map(|_| 1 + (lcg(&mut s) * 4.0) as u8).collect();
            let marked: Vec<bool> = (0..ncell)
                .map(|c| lcg(&mut s) < share && (!only_patch || patch(c, dims[0])))
                .collect();
            let (mut near, mut counts) = (Vec::new(), Vec::new());
            let rmax = reach.iter().copied().max().unwrap_or(0) as usize;
            near_cells(dims, (&reach, rmax), &marked, &mut near, &mut counts);
            for c in 0..ncell {
                let (x, y) = (c % dims[0], c / dims[0]);
                let want = (0..ncell).any(|m| {
                    let r = reach[c].max(reach[m]) as usize;
                    marked[m] && (m % dims[0]).abs_diff(x) <= r && (m / dims[0]).abs_diff(y) <= r
                });
                assert_eq!(near[c], want, "{dims:?} cell {c}");
            }
        }
    }

    #[test]
    fn equals_brute_force_1d_with_boundary_layers() {
        // A tube lattice with boundary particles past both ends and a jittered interior.
        let dx = 0.01;
        let mut s = 7;
        let x: Vec<f64> = (-8..108)
            .map(|k| (k as f64 + 0.5) * dx + 0.3 * dx * (lcg(&mut s) - 0.5))
            .collect();
        let h: Vec<f64> = x
            .iter()
            .map(|_| 1.2 * dx * (0.7 + 0.6 * lcg(&mut s)))
            .collect();
        check(&x, &h, 3.0);
    }

    #[test]
    fn equals_brute_force_2d_edges_and_corners() {
        let dx = 0.05;
        let mut s = 11;
        let mut x = Vec::new();
        for i in -6..26 {
            for j in -6..26 {
                let p = DVec2::new(i as f64 * dx, j as f64 * dx);
                x.push(p + DVec2::new(lcg(&mut s) - 0.5, lcg(&mut s) - 0.5) * 0.4 * dx);
            }
        }
        // A far outlier stretches the box: the grid must coarsen, not explode.
        x.push(DVec2::new(50.0, -30.0));
        let h: Vec<f64> = x
            .iter()
            .map(|_| 1.2 * dx * (0.8 + 0.4 * lcg(&mut s)))
            .collect();
        check(&x, &h, 3.0);
    }

    /// A patch of smoothing lengths three times the rest (a rarefaction): its cells and those
    /// within `R h_max` reach further, the others keep a small stencil.
    #[test]
    fn equals_brute_force_2d_with_a_patch_of_large_h() {
        let dx = 0.05;
        let mut s = 5;
        let mut x = Vec::new();
        for i in 0..80 {
            for j in 0..60 {
                let p = DVec2::new(i as f64 * dx, j as f64 * dx);
                x.push(p + DVec2::new(lcg(&mut s) - 0.5, lcg(&mut s) - 0.5) * 0.3 * dx);
            }
        }
        let h: Vec<f64> = x
            .iter()
            .map(|p| {
                let big = (p.x - 0.6).abs() < 0.25 && (p.y - 0.7).abs() < 0.25;
                1.2 * dx * if big { 3.0 } else { 0.9 + 0.2 * lcg(&mut s) }
            })
            .collect();
        check(&x, &h, 3.0);
        let mut g = CellGrid::default();
        g.build(&x, &h, 3.0, Extent::of(&x, &h));
        let small = g
            .reach
            .iter()
            .filter(|&&r| r as usize <= CellGrid::REACH + 1)
            .count();
        assert!(
            g.max_reach >= 6 && small * 2 > g.reach.len(),
            "reach {:?}",
            g.max_reach
        );
    }
}
