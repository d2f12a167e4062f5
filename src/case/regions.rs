//! The regions' geometry: which region a point takes its state from, the area of the fluid
//! domain each owns, and the blast energy a Sedov case poses by those areas.

use super::Case;

/// The region whose state a point takes: the last one strictly containing it.
pub fn region_at(case: &Case, p: &[f64]) -> Option<usize> {
    case.regions.iter().rposition(|r| {
        (0..case.dim as usize).all(|k| r.shape.min[k] < p[k] && p[k] < r.shape.max[k])
    })
}

/// Exact area (length in 1D) of the fluid domain owned by each region (the last region
/// containing a point owns it), from the boxes' edges: a tiling into cells on which one region
/// owns everything.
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
            let mid = [0.5 * (wx[0] + wx[1]), 0.5 * (wy[0] + wy[1])];
            if let Some(r) = region_at(case, &mid[..d]) {
                out[r] += (wx[1] - wx[0]) * (wy[1] - wy[0]);
            }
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
