//! The numbers the report's tables hold, measured on profiles (positions sorted ascending,
//! one value a position): windows around a contact, where a shock is, where a contact is,
//! and statistics of SPH against a reference over a window.

/// `[contact - half, contact + half]`, cut to `[left_limit, right_limit]` (the midpoints
/// towards the neighbouring waves, so that a window never takes in a shock or a rarefaction).
pub fn contact_window(contact: f64, half: f64, left_limit: f64, right_limit: f64) -> (f64, f64) {
    (
        (contact - half).max(left_limit),
        (contact + half).min(right_limit),
    )
}

/// The outermost (largest) `x` where `f` crosses `level`, linear between the two points
/// around the crossing; `None` when it never does.
pub fn outermost_crossing(x: &[f64], f: &[f64], level: f64) -> Option<f64> {
    let n = x.len().min(f.len());
    (1..n).rev().find_map(|k| {
        let (a, b) = (f[k - 1] - level, f[k] - level);
        if a * b <= 0.0 && f[k] != f[k - 1] {
            Some(x[k - 1] + a / (a - b) * (x[k] - x[k - 1]))
        } else {
            None
        }
    })
}

/// An outward-running shock on a reference profile.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Shock {
    /// Pressure ahead of it (the profile's outermost value).
    pub pre: f64,
    /// Largest pressure within `behind` of its front.
    pub post: f64,
    /// `(pre + post) / 2`: the level whose outermost crossing is the shock.
    pub level: f64,
    pub x: f64,
}

/// The outermost shock of a pressure profile: its front is the outermost point where `p`
/// departs from the value ahead of it by more than 5 % of the profile's largest rise, the
/// post-shock value is the largest `p` within `behind` inside the front, and the shock is the
/// outermost crossing of the mean of the two. `None` for a flat profile.
pub fn shock_of(x: &[f64], p: &[f64], behind: f64) -> Option<Shock> {
    let n = x.len().min(p.len());
    if n < 2 {
        return None;
    }
    let pre = p[n - 1];
    let rise = p[..n].iter().fold(f64::NEG_INFINITY, |m, v| m.max(*v)) - pre;
    if !(rise > 1e-12 * pre.abs().max(f64::MIN_POSITIVE)) {
        return None;
    }
    let front = (0..n).rev().find(|&i| p[i] - pre > 0.05 * rise)?;
    let post = (0..=front)
        .filter(|&i| x[i] >= x[front] - behind)
        .map(|i| p[i])
        .fold(f64::NEG_INFINITY, f64::max);
    let level = 0.5 * (pre + post);
    let xs = outermost_crossing(&x[..n], &p[..n], level)?;
    Some(Shock {
        pre,
        post,
        level,
        x: xs,
    })
}

/// The contact on a reference profile between `lo` and `hi`: where the density jumps while
/// the pressure does not. Over a stencil of `half` points either side, the point that
/// maximises `|d ln rho| - |d ln p|` (a shock or a rarefaction changes `ln p` at least as much
/// as `ln rho`: by `gamma` times as much, isentropically), then refined to where `rho`
/// crosses the mean of the stencil's two ends. `None` when no point has a positive measure.
pub fn contact_of(x: &[f64], rho: &[f64], p: &[f64], half: usize, lo: f64, hi: f64) -> Option<f64> {
    let n = x.len().min(rho.len()).min(p.len());
    let h = half.max(1);
    if n < 2 * h + 1 {
        return None;
    }
    let ln = |v: f64| v.max(f64::MIN_POSITIVE).ln();
    let mut best: Option<(usize, f64)> = None;
    for i in h..n - h {
        if x[i] < lo || x[i] > hi {
            continue;
        }
        let d = (ln(rho[i + h]) - ln(rho[i - h])).abs() - (ln(p[i + h]) - ln(p[i - h])).abs();
        if d > 0.0 && best.is_none_or(|(_, b)| d > b) {
            best = Some((i, d));
        }
    }
    let (i, _) = best?;
    let level = 0.5 * (rho[i - h] + rho[i + h]);
    let (a, b) = (i - h, i + h + 1);
    Some(outermost_crossing(&x[a..b], &rho[a..b], level).unwrap_or(x[i]))
}

/// SPH against a reference over a window `[lo, hi]`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct WindowStats {
    /// SPH points in the window.
    pub count: usize,
    /// `max - min` of SPH in the window.
    pub range_sph: f64,
    /// `max - min` of the reference profile in the window (its own variation).
    pub range_ref: f64,
    /// `range_sph - range_ref`: what SPH adds (a kink, an oscillation, a spike); negative when
    /// SPH smooths the window more than the reference.
    pub excess: f64,
    /// Largest `|SPH - reference|` at the SPH points.
    pub max_abs_diff: f64,
    /// Largest and smallest `SPH - reference` at the SPH points.
    pub max_diff: f64,
    pub min_diff: f64,
    /// Mean `SPH - reference` and mean reference at the SPH points.
    pub mean_diff: f64,
    pub mean_ref: f64,
}

impl WindowStats {
    /// `mean_diff / mean_ref`.
    pub fn relative_mean_diff(&self) -> f64 {
        self.mean_diff / self.mean_ref
    }
}

/// Statistics of `sph` (at positions `x`, with `ref_at` the reference at the same points)
/// against the reference profile `(ref_x, ref_f)` over `[lo, hi]`. NaN where the window holds
/// no point.
pub fn window_stats(
    x: &[f64],
    sph: &[f64],
    ref_at: &[f64],
    ref_x: &[f64],
    ref_f: &[f64],
    lo: f64,
    hi: f64,
) -> WindowStats {
    let range = |it: &mut dyn Iterator<Item = f64>| {
        let (a, b) = it.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        if a <= b { b - a } else { f64::NAN }
    };
    let inside: Vec<usize> = (0..x.len()).filter(|&i| x[i] >= lo && x[i] <= hi).collect();
    let range_sph = range(&mut inside.iter().map(|&i| sph[i]));
    let range_ref = range(
        &mut ref_x
            .iter()
            .zip(ref_f)
            .filter(|(x, _)| **x >= lo && **x <= hi)
            .map(|(_, f)| *f),
    );
    let diffs: Vec<f64> = inside.iter().map(|&i| sph[i] - ref_at[i]).collect();
    let count = inside.len();
    let mean = |v: &mut dyn Iterator<Item = f64>| {
        if count == 0 {
            f64::NAN
        } else {
            v.sum::<f64>() / count as f64
        }
    };
    let fold = |init: f64, f: fn(f64, f64) -> f64| {
        if count == 0 {
            f64::NAN
        } else {
            diffs.iter().copied().fold(init, f)
        }
    };
    WindowStats {
        count,
        range_sph,
        range_ref,
        excess: range_sph - range_ref,
        max_abs_diff: if count == 0 {
            f64::NAN
        } else {
            diffs.iter().fold(0.0f64, |m, d| m.max(d.abs()))
        },
        max_diff: fold(f64::NEG_INFINITY, f64::max),
        min_diff: fold(f64::INFINITY, f64::min),
        mean_diff: mean(&mut diffs.iter().copied()),
        mean_ref: mean(&mut inside.iter().map(|&i| ref_at[i])),
    }
}

/// Mean `|a - b|` (NaN for no points).
pub fn l1(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    if n == 0 {
        return f64::NAN;
    }
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>() / n as f64
}

/// The order `q` of `error ~ resolution^-q` from two resolutions.
pub fn observed_order(error_coarse: f64, error_fine: f64, res_coarse: f64, res_fine: f64) -> f64 {
    (error_coarse / error_fine).ln() / (res_fine / res_coarse).ln()
}
