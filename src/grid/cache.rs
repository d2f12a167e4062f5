//! A disk cache of reference solutions, so that a reference is computed once per physical
//! problem and resolution.
//!
//! The key is a canonical text of everything that decides the solution: the solver version
//! and Courant number, the dimension, resolution and quarter flag, the domain, `t_end`, each
//! phase's `gamma` and `p_ref` (in order: `alpha` is phase 0's), and each region's phase
//! index, state and box, floats in Rust's shortest round-trip form. Not in it: the case's
//! name and description, the phase names, the SPH resolution, scheme, kernel and output
//! settings. The file is `<dir>/grid<d>d-<FNV-1a 64 of the key>.bin`, and holds the key
//! itself, so that a hash collision reads as a miss.
//!
//! Format (little-endian): `SPHVGRID`, format u32, key length u32, key, dim u8, quarter u8,
//! nx u64, ny u64, x0 y0 dx t f64, cells_per_unit u64, steps u64, cfl wall_s f64, totals at
//! start and end (mass, momentum x, y, energy) and the walls' impulse (x, y) f64, array length
//! u64, then the fields (1D: x rho u p e alpha; 2D: rho u v p e alpha). Written to a temporary
//! file in the same directory and renamed, so that a reader never sees half a file.

use std::path::{Path, PathBuf};

use super::{Conservation, DEFAULT_CFL, Grid1D, Grid2D, RunInfo, SOLVER_VERSION, Totals};
use crate::case::Case;

const MAGIC: &[u8; 8] = b"SPHVGRID";
/// Version of the file layout (the solver's version is in the key).
const FORMAT: u32 = 1;

/// A solution and where it came from.
#[derive(Debug, Clone)]
pub struct Cached<G> {
    pub grid: G,
    /// Read from the cache (not computed).
    pub hit: bool,
    pub path: PathBuf,
    /// The cache key (canonical text of the physical problem).
    pub key: String,
    /// Set when the result could not be stored (it was computed all the same).
    pub warning: Option<String>,
}

/// `$SPHVIEW_CACHE` if set, else `.sphview-cache` in the working directory.
pub fn cache_dir() -> PathBuf {
    match std::env::var_os("SPHVIEW_CACHE") {
        Some(d) if !d.is_empty() => PathBuf::from(d),
        _ => PathBuf::from(".sphview-cache"),
    }
}

/// The canonical text of a case's physical content at a resolution.
pub(crate) fn key(case: &Case, cells_per_unit: usize, quarter: bool) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "sphview grid reference v{SOLVER_VERSION}; cfl {DEFAULT_CFL:?}; dim {}; cells_per_unit {cells_per_unit}; quarter {quarter}",
        case.dim
    );
    let _ = writeln!(
        s,
        "domain {:?} {:?}; t_end {:?}",
        case.domain.min, case.domain.max, case.time.t_end
    );
    for p in &case.phases {
        let _ = writeln!(s, "phase gamma {:?} p_ref {:?}", p.gamma, p.p_ref);
    }
    for r in &case.regions {
        let phase = case.phase_index(&r.phase).unwrap_or(usize::MAX);
        let vel = r
            .velocity
            .clone()
            .unwrap_or_else(|| vec![0.0; case.dim as usize]);
        let _ = writeln!(
            s,
            "region phase {phase} rho {:?} p {:?} velocity {vel:?} box {:?} {:?}",
            r.rho, r.p, r.shape.min, r.shape.max
        );
        if let Some(d) = &r.disc {
            let _ = writeln!(s, "disc {:?} {:?}", d.centre, d.radius);
        }
    }
    s
}

/// FNV-1a, 64 bits: stable across builds and platforms (std's hasher is not promised to be).
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn file_for(dir: &Path, dim: u8, key: &str) -> PathBuf {
    dir.join(format!("grid{dim}d-{:016x}.bin", fnv1a(key.as_bytes())))
}

/// The fields of a stored solution, 1D or 2D.
struct Stored {
    dim: u8,
    quarter: bool,
    nx: u64,
    ny: u64,
    x0: f64,
    y0: f64,
    dx: f64,
    t: f64,
    info: RunInfo,
    fields: Vec<Vec<f64>>,
}

fn totals_f64(t: &Totals) -> [f64; 4] {
    [t.mass, t.momentum[0], t.momentum[1], t.energy]
}

fn encode(key: &str, s: &Stored) -> Vec<u8> {
    let len = s.fields.first().map_or(0, Vec::len);
    let mut b = Vec::with_capacity(256 + key.len() + 8 * len * s.fields.len());
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&FORMAT.to_le_bytes());
    b.extend_from_slice(&(key.len() as u32).to_le_bytes());
    b.extend_from_slice(key.as_bytes());
    b.push(s.dim);
    b.push(s.quarter as u8);
    for v in [s.nx, s.ny] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    let c = &s.info.conservation;
    let mut floats = vec![s.x0, s.y0, s.dx, s.t];
    let mut ints = vec![s.info.cells_per_unit as u64, s.info.steps];
    floats.extend([s.info.cfl, s.info.wall_s]);
    floats.extend(totals_f64(&c.initial));
    floats.extend(totals_f64(&c.last));
    floats.extend(c.wall_impulse);
    for v in floats.drain(..4) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in ints.drain(..) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in floats {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend_from_slice(&(len as u64).to_le_bytes());
    for f in &s.fields {
        for v in f {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    b
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Option<&[u8]> {
        let s = self.b.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        Some(s)
    }
    fn u8(&mut self) -> Option<u8> {
        self.take(1).map(|s| s[0])
    }
    fn u32(&mut self) -> Option<u32> {
        self.take(4)?.try_into().ok().map(u32::from_le_bytes)
    }
    fn u64(&mut self) -> Option<u64> {
        self.take(8)?.try_into().ok().map(u64::from_le_bytes)
    }
    fn f64(&mut self) -> Option<f64> {
        self.take(8)?.try_into().ok().map(f64::from_le_bytes)
    }
    fn f64s(&mut self, n: usize) -> Option<Vec<f64>> {
        let s = self.take(n.checked_mul(8)?)?;
        Some(
            s.chunks_exact(8)
                .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect(),
        )
    }
}

/// The stored solution under `key`, if the file is whole and holds that key.
fn decode(bytes: &[u8], key: &str, nfields: usize) -> Option<Stored> {
    let mut r = Reader { b: bytes, at: 0 };
    if r.take(8)? != MAGIC || r.u32()? != FORMAT {
        return None;
    }
    let klen = r.u32()? as usize;
    if r.take(klen)? != key.as_bytes() {
        return None;
    }
    let dim = r.u8()?;
    let quarter = r.u8()? != 0;
    let (nx, ny) = (r.u64()?, r.u64()?);
    let (x0, y0, dx, t) = (r.f64()?, r.f64()?, r.f64()?, r.f64()?);
    let (cells, steps) = (r.u64()?, r.u64()?);
    let (cfl, wall_s) = (r.f64()?, r.f64()?);
    let mut tot = || -> Option<Totals> {
        Some(Totals {
            mass: r.f64()?,
            momentum: [r.f64()?, r.f64()?],
            energy: r.f64()?,
        })
    };
    let initial = tot()?;
    let last = tot()?;
    let wall_impulse = [r.f64()?, r.f64()?];
    let len = r.u64()? as usize;
    if len as u64 != nx.checked_mul(ny)? {
        return None;
    }
    let mut fields = Vec::with_capacity(nfields);
    for _ in 0..nfields {
        fields.push(r.f64s(len)?);
    }
    if r.at != bytes.len() {
        return None;
    }
    Some(Stored {
        dim,
        quarter,
        nx,
        ny,
        x0,
        y0,
        dx,
        t,
        info: RunInfo {
            cells_per_unit: cells as usize,
            steps,
            cfl,
            wall_s,
            conservation: Conservation {
                initial,
                last,
                wall_impulse,
            },
        },
        fields,
    })
}

pub(super) use crate::headless::write_atomic;

fn store(path: &Path, key: &str, s: &Stored) -> Option<String> {
    write_atomic(path, &encode(key, s))
        .err()
        .map(|e| format!("could not write the grid cache {}: {e}", path.display()))
}

/// [`cached_2d_with`] in [`cache_dir`], without progress.
pub fn cached_2d(case: &Case, cells_per_unit: usize, quarter: bool) -> anyhow::Result<Grid2D> {
    cached_2d_with(&cache_dir(), case, cells_per_unit, quarter, &mut |_| {}).map(|c| c.grid)
}

/// The 2D reference from the cache in `dir`, or computed by [`super::solve_2d`] (reporting
/// progress) and stored there.
pub fn cached_2d_with(
    dir: &Path,
    case: &Case,
    cells_per_unit: usize,
    quarter: bool,
    progress: &mut dyn FnMut(f64),
) -> anyhow::Result<Cached<Grid2D>> {
    let key = key(case, cells_per_unit, quarter);
    cached_or_computed(
        dir,
        2,
        key,
        |s| {
            let mut f = s.fields.into_iter();
            let mut next = || f.next().unwrap_or_default();
            Grid2D {
                nx: s.nx as usize,
                ny: s.ny as usize,
                x0: s.x0,
                y0: s.y0,
                dx: s.dx,
                rho: next(),
                u: next(),
                v: next(),
                p: next(),
                e: next(),
                alpha: next(),
                t: s.t,
                quarter: s.quarter,
                info: s.info,
            }
        },
        || super::solve_2d(case, cells_per_unit, quarter, progress),
        |grid| Stored {
            dim: 2,
            quarter: grid.quarter,
            nx: grid.nx as u64,
            ny: grid.ny as u64,
            x0: grid.x0,
            y0: grid.y0,
            dx: grid.dx,
            t: grid.t,
            info: grid.info,
            fields: vec![
                grid.rho.clone(),
                grid.u.clone(),
                grid.v.clone(),
                grid.p.clone(),
                grid.e.clone(),
                grid.alpha.clone(),
            ],
        },
    )
}

/// The cache protocol shared by 1D and 2D: read the file for `key` if it holds a solution of
/// this dimension, else compute, store (a failure to store is a warning) and return it.
fn cached_or_computed<G>(
    dir: &Path,
    dim: u8,
    key: String,
    load: impl FnOnce(Stored) -> G,
    compute: impl FnOnce() -> anyhow::Result<G>,
    to_stored: impl FnOnce(&G) -> Stored,
) -> anyhow::Result<Cached<G>> {
    let path = file_for(dir, dim, &key);
    if let Ok(bytes) = std::fs::read(&path)
        && let Some(s) = decode(&bytes, &key, 6)
        && s.dim == dim
    {
        return Ok(Cached {
            grid: load(s),
            hit: true,
            path,
            key,
            warning: None,
        });
    }
    let grid = compute()?;
    let warning = store(&path, &key, &to_stored(&grid));
    Ok(Cached {
        grid,
        hit: false,
        path,
        key,
        warning,
    })
}

/// [`cached_1d_with`] in [`cache_dir`], without progress.
pub fn cached_1d(case: &Case, cells_per_unit: usize) -> anyhow::Result<Grid1D> {
    cached_1d_with(&cache_dir(), case, cells_per_unit, &mut |_| {}).map(|c| c.grid)
}

/// The 1D reference from the cache in `dir`, or computed by [`super::solve_1d`] and stored.
pub fn cached_1d_with(
    dir: &Path,
    case: &Case,
    cells_per_unit: usize,
    progress: &mut dyn FnMut(f64),
) -> anyhow::Result<Cached<Grid1D>> {
    let key = key(case, cells_per_unit, false);
    cached_or_computed(
        dir,
        1,
        key,
        |s| {
            let mut f = s.fields.into_iter();
            let mut next = || f.next().unwrap_or_default();
            Grid1D {
                x: next(),
                dx: s.dx,
                rho: next(),
                u: next(),
                p: next(),
                e: next(),
                alpha: next(),
                t: s.t,
                info: s.info,
            }
        },
        || super::solve_1d(case, cells_per_unit, progress),
        |grid| Stored {
            dim: 1,
            quarter: false,
            nx: grid.x.len() as u64,
            ny: 1,
            x0: grid.x.first().map_or(0.0, |x| x - 0.5 * grid.dx),
            y0: 0.0,
            dx: grid.dx,
            t: grid.t,
            info: grid.info,
            fields: vec![
                grid.x.clone(),
                grid.rho.clone(),
                grid.u.clone(),
                grid.p.clone(),
                grid.e.clone(),
                grid.alpha.clone(),
            ],
        },
    )
}
