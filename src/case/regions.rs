//! The regions' geometry: which region a point takes its state from, the area of the fluid
//! domain each owns, and the blast energy a Sedov case poses by those areas.

use super::Case;

/// The region whose state a point takes: the last one strictly containing it.
pub fn region_at(case: &Case, p: &[f64]) -> Option<usize> {
    case.regions
        .iter()
        .rposition(|r| r.contains(&p[..case.dim as usize]))
}

/// How many times `tile_owners` halves a tile that a disc's edge crosses, for the region
/// measures: the edge's cells are then `2^-16` of the tile across.
pub const DISC_DEPTH: u32 = 16;

/// Who owns the tile `lo..hi` of a tiling along every region's bounding-box faces, and how much
/// of it: `f(region, fraction)`, `None` for what lies in no region. A tile that no disc's edge
/// crosses has one owner, the region at its middle (no box face lies inside it). One that an
/// edge crosses is halved along both axes, down to `depth` times, and the quarters the edge
/// still crosses at the last level go to the region at their middles: the disc's area to
/// within the area of those cells along its edge, with errors of both signs.
pub fn tile_owners(
    case: &Case,
    lo: [f64; 2],
    hi: [f64; 2],
    depth: u32,
    mut f: impl FnMut(Option<usize>, f64),
) {
    let d = case.dim as usize;
    if d < 2 || case.regions.iter().all(|r| r.disc.is_none()) {
        let mid = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
        f(region_at(case, &mid[..d]), 1.0);
        return;
    }
    let whole = (hi[0] - lo[0]) * (hi[1] - lo[1]);
    split_tile(case, lo, hi, depth, whole, &mut f);
}

/// True when the edge of some disc passes through the open box `lo..hi`.
fn crossed_by_a_disc_edge(case: &Case, lo: [f64; 2], hi: [f64; 2]) -> bool {
    case.regions
        .iter()
        .filter_map(|r| r.disc.as_ref())
        .any(|disc| {
            let (c, r2) = (&disc.centre, disc.radius * disc.radius);
            // Nearest and farthest points of the box from the centre.
            let near: f64 = (0..2)
                .map(|k| (c[k].clamp(lo[k], hi[k]) - c[k]).powi(2))
                .sum();
            let far: f64 = (0..2)
                .map(|k| (c[k] - lo[k]).abs().max((hi[k] - c[k]).abs()).powi(2))
                .sum();
            near < r2 && far > r2
        })
}

fn split_tile(
    case: &Case,
    lo: [f64; 2],
    hi: [f64; 2],
    depth: u32,
    whole: f64,
    f: &mut impl FnMut(Option<usize>, f64),
) {
    let mid = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
    if depth == 0 || !crossed_by_a_disc_edge(case, lo, hi) {
        f(
            region_at(case, &mid),
            (hi[0] - lo[0]) * (hi[1] - lo[1]) / whole,
        );
        return;
    }
    for (a, b) in [(lo[0], mid[0]), (mid[0], hi[0])] {
        for (c, e) in [(lo[1], mid[1]), (mid[1], hi[1])] {
            split_tile(case, [a, c], [b, e], depth - 1, whole, f);
        }
    }
}

/// Area (length in 1D) of the fluid domain owned by each region (the last region containing a
/// point owns it), from the regions' bounding-box edges: a tiling into cells on which one
/// region owns everything, exact for boxes; a cell a disc's edge crosses is split
/// (`tile_owners`).
pub fn exact_region_measures(case: &Case) -> Vec<f64> {
    let d = case.dim as usize;
    let mut edges: Vec<Vec<f64>> = (0..d)
        .map(|k| {
            let (lo, hi) = (case.domain.min[k], case.domain.max[k]);
            let mut e = vec![lo, hi];
            for r in &case.regions {
                for f in [r.shape.min[k], r.shape.max[k]] {
                    if f > lo && f < hi {
                        e.push(f);
                    }
                }
            }
            e.sort_by(f64::total_cmp);
            e.dedup();
            e
        })
        .collect();
    if d == 1 {
        edges.push(vec![0.0, 1.0]);
    }
    let mut out = vec![0.0; case.regions.len()];
    for wx in edges[0].windows(2) {
        for wy in edges[1].windows(2) {
            let area = (wx[1] - wx[0]) * (wy[1] - wy[0]);
            tile_owners(
                case,
                [wx[0], wy[0]],
                [wx[1], wy[1]],
                DISC_DEPTH,
                |r, frac| {
                    if let Some(r) = r {
                        out[r] += frac * area;
                    }
                },
            );
        }
    }
    out
}

/// The blast energy of a case by the regions' exact areas: the sum over regions of
/// `(p - p_ambient) / (gamma - 1)` times the fluid area each owns, `p_ambient` that of the
/// first region (one ideal phase, as `Case::validate` requires of a Sedov case).
pub fn box_energy(case: &Case) -> f64 {
    let gamma = case.phases.first().map_or(f64::NAN, |p| p.gamma);
    let p0 = case.regions.first().map_or(f64::NAN, |r| r.p);
    exact_region_measures(case)
        .iter()
        .zip(&case.regions)
        .map(|(area, r)| (r.p - p0) / (gamma - 1.0) * area)
        .sum()
}
