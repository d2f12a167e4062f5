//! The 2D plane logged by tiles, each tile only when something of it changed.
//!
//! The particles are split into square tiles by where they are at the first frame a run logs
//! (their *home*): a particle belongs to one tile for the whole run, whatever its motion, so
//! every particle is in exactly one tile entity, which every field's view shares. At each frame
//! a tile's positions, radius and each field's colours and values are compared, bit for bit,
//! with what was last logged for it; only the components that differ are logged (all of them
//! the first time), and a tile with nothing new is not logged at all. Rerun's latest-at then shows every tile as the frame has it. This does
//! not rely on the solver's activity flags: a quiet particle keeps its bits, so its tile is not
//! logged again unless its colour moves with the frame's colour range.

/// A tile's side, in mean particle spacings (about 4,000 particles a tile). A tile logged costs
/// its chunk's own bytes (schema, row and time columns, 1 to 2 kB) besides its data, and each
/// tile costs the layout some 6.7 kB per field (a view's colour mapping for it); a larger tile
/// logs more particles that did not change. Measured here, the chamber at 50 per unit to
/// t = 0.5: tiles of 24, 32, 48, 64 and 96 spacings took 38.6, 32.7, 29.0, 26.3 and 28.1 MB; at
/// 25 per unit, 32, 48, 64 and 96 took 7.4, 6.6, 6.6 and 6.7 MB.
pub(super) const TILE_SPACINGS: f64 = 64.0;

/// Which particles each tile holds.
pub(super) struct Tiling {
    /// Particles at the frame the tiling was made from.
    pub n: usize,
    /// `(entity name under the particles' entity, member indices in increasing order)`.
    pub tiles: Vec<(String, Vec<u32>)>,
}

impl Tiling {
    /// Tiles of side [`TILE_SPACINGS`] mean spacings over the bounding box of `x`, `y`
    /// (non-finite positions go to the first tile of their row or column).
    pub fn new(x: &[f64], y: &[f64]) -> Tiling {
        let n = x.len().min(y.len());
        let range = |v: &[f64]| {
            v.iter()
                .filter(|v| v.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                    (lo.min(v), hi.max(v))
                })
        };
        let (x0, x1) = range(&x[..n]);
        let (y0, y1) = range(&y[..n]);
        let (w, h) = ((x1 - x0).max(0.0), (y1 - y0).max(0.0));
        let spacing = (w * h / n.max(1) as f64).sqrt();
        let side = TILE_SPACINGS * spacing;
        let count = |extent: f64| {
            if side > 0.0 && side.is_finite() {
                ((extent / side).floor() as usize + 1).min(1 << 12)
            } else {
                1
            }
        };
        let (nx, ny) = (count(w), count(h));
        let cell = |v: f64, lo: f64, k: usize| {
            let c = if side > 0.0 { (v - lo) / side } else { 0.0 };
            // `as` maps NaN to 0 and saturates.
            (c.floor().max(0.0) as usize).min(k - 1)
        };
        let mut members = vec![Vec::new(); nx * ny];
        for i in 0..n {
            let (cx, cy) = (cell(x[i], x0, nx), cell(y[i], y0, ny));
            members[cy * nx + cx].push(i as u32);
        }
        let tiles = members
            .into_iter()
            .enumerate()
            .filter(|(_, m)| !m.is_empty())
            .map(|(k, m)| (format!("tile_{:03}_{:03}", k % nx, k / nx), m))
            .collect();
        Tiling { n, tiles }
    }
}

/// What was last logged for one tile (empty: nothing yet).
#[derive(Default)]
pub(super) struct Logged {
    pub positions: Vec<f32>,
    pub radius: Option<f32>,
    /// Per plotted field, in the encoder's order: the colours and the values.
    pub colors: Vec<Vec<u32>>,
    pub values: Vec<Vec<f32>>,
}

/// True if `a` and `b` hold the same bits.
pub(super) fn same_bits<T: Copy + ToBits>(a: &[T], b: &[T]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits())
}

/// The bits of a value, for [`same_bits`].
pub(super) trait ToBits {
    /// The value's bits.
    fn to_bits(self) -> u32;
}

impl ToBits for f32 {
    fn to_bits(self) -> u32 {
        f32::to_bits(self)
    }
}

impl ToBits for u32 {
    fn to_bits(self) -> u32 {
        self
    }
}

/// `values[i]` for each member `i`.
pub(super) fn gather<T: Copy>(values: &[T], members: &[u32]) -> Vec<T> {
    members.iter().map(|&i| values[i as usize]).collect()
}

/// Interleaved `x, y` of each member from interleaved positions of every particle.
pub(super) fn gather_pairs(flat: &[f32], members: &[u32]) -> Vec<f32> {
    let mut out = Vec::with_capacity(2 * members.len());
    for &i in members {
        let i = 2 * i as usize;
        out.extend_from_slice(&flat[i..i + 2]);
    }
    out
}
