//! The initial lattice: one particle at the centre of each cell of spacing `dx`, fluid inside
//! the domain and boundary particles in a layer around it, each taking the state of the last
//! region (strictly) containing it.

use super::dim::Vector;
use crate::case::{Anchor, Case, CaseError};
// The regions' geometry is the case's own (`case::regions`); the solver reads it from here.
pub use crate::case::{exact_region_measures, region_at};

/// One lattice site.
#[derive(Debug, Clone, Copy)]
pub struct Site<V> {
    pub x: V,
    pub region: usize,
    pub boundary: bool,
}

/// The lattice and how it was anchored.
#[derive(Debug, Clone)]
pub struct Lattice<V> {
    pub sites: Vec<Site<V>>,
    pub anchor: Anchor,
    pub dx: f64,
}

const TOL: f64 = 1e-6;

/// Per-axis offset `o` (sites at `o + i dx`) and the half-open index range of the sites.
fn axis_sites(case: &Case, k: usize, anchor: Anchor) -> (f64, i64, i64) {
    let dx = case.dx();
    let bw = case.boundary_width();
    let (min, max) = (case.domain.min[k], case.domain.max[k]);
    let (o, bw_eff) = match anchor {
        Anchor::Origin => (0.0, bw),
        // Cell centres from the fluid region's corner; the layer is whole cells.
        _ => (min + 0.5 * dx, (bw / dx - TOL).ceil().max(0.0) * dx),
    };
    let (lo, hi) = (min - bw_eff, max + bw_eff);
    let i_lo = ((lo - o) / dx + TOL).ceil() as i64;
    let i_hi = ((hi - o) / dx - TOL).floor() as i64;
    (o, i_lo, i_hi + 1)
}

/// True when an anchor puts a site on a face of some region box (which makes `|x| < a`
/// ambiguous and shifts mass between regions).
fn sites_on_faces(case: &Case, anchor: Anchor) -> bool {
    let dx = case.dx();
    let bw = case.boundary_width();
    (0..case.dim as usize).any(|k| {
        let (o, _, _) = axis_sites(case, k, anchor);
        let (lo, hi) = (case.domain.min[k] - bw, case.domain.max[k] + bw);
        // A disc's bounding box has no faces of its own.
        case.regions.iter().filter(|r| r.disc.is_none()).any(|r| {
            [r.shape.min[k], r.shape.max[k]].iter().any(|&f| {
                let q = (f - o) / dx;
                f > lo && f < hi && (q - q.round()).abs() < 1e-6
            })
        })
    })
}

/// Which anchor a case gets (`auto` avoids sites on region faces when it can).
pub fn resolve_anchor(case: &Case) -> Anchor {
    match case.resolution.anchor {
        Anchor::Auto => {
            if sites_on_faces(case, Anchor::Min) && !sites_on_faces(case, Anchor::Origin) {
                Anchor::Origin
            } else {
                Anchor::Min
            }
        }
        a => a,
    }
}

/// Lays the lattice out (the particle count was checked by `Case::validate`).
pub fn lattice<V: Vector>(case: &Case) -> Result<Lattice<V>, CaseError> {
    let anchor = resolve_anchor(case);
    let dx = case.dx();
    let d = case.dim as usize;
    let axes: Vec<(f64, i64, i64)> = (0..d).map(|k| axis_sites(case, k, anchor)).collect();
    let counts: Vec<usize> = axes.iter().map(|a| (a.2 - a.1).max(0) as usize).collect();
    let total: usize = counts.iter().product();
    let mut sites = Vec::with_capacity(total);
    let mut c = [0.0f64; 2];
    for flat in 0..total {
        let mut rest = flat;
        let mut boundary = false;
        for k in 0..d {
            let i = (rest % counts[k]) as i64 + axes[k].1;
            rest /= counts[k];
            c[k] = axes[k].0 + i as f64 * dx;
            if c[k] < case.domain.min[k] - TOL * dx || c[k] > case.domain.max[k] + TOL * dx {
                boundary = true;
            }
        }
        // A boundary particle outside every box takes the state of the nearest fluid site.
        let region = region_at(case, &c[..d]).or_else(|| {
            if !boundary {
                return None;
            }
            let mut q = c;
            for k in 0..d {
                let (lo, hi) = (case.domain.min[k] + 0.5 * dx, case.domain.max[k] - 0.5 * dx);
                // A domain narrower than one spacing has no fluid site: take its middle.
                q[k] = if lo <= hi {
                    q[k].clamp(lo, hi)
                } else {
                    0.5 * (case.domain.min[k] + case.domain.max[k])
                };
            }
            region_at(case, &q[..d])
        });
        let Some(region) = region else {
            return Err(CaseError::Invalid {
                file: case.file(),
                key: "region".into(),
                value: format!("none at x = {:?}", &c[..d]),
                allowed: "every particle needs a region: let the first [[region]] box cover the domain and its boundary layer (domain.min - boundary_width to domain.max + boundary_width)".into(),
            });
        };
        sites.push(Site {
            x: V::from_slice(&c[..d]),
            region,
            boundary,
        });
    }
    if !sites.iter().any(|s| !s.boundary) {
        return Err(CaseError::Invalid {
            file: case.file(),
            key: "domain".into(),
            value: format!("{:?}..{:?}", case.domain.min, case.domain.max),
            allowed: "holds no fluid particle at this resolution: widen it or raise resolution.per_unit_length".into(),
        });
    }
    Ok(Lattice { sites, anchor, dx })
}
