//! Case files: TOML read with serde (unknown keys rejected), `--set key=value` overrides, and
//! one validation pass whose messages name the file, the key, the value and what is allowed.
//! What the reader itself refuses (a value of the wrong type, a key unknown or missing) is
//! told the same way, with the dotted key (`phase[0].gamma`) and its line and column (`keys`).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::sph::params::{self, FieldValue, Preset, SchemeParams};

mod keys;
mod regions;
pub use regions::{box_energy, exact_region_measures, region_at, tile_owners};

/// Most particles a case may ask for: about 400 bytes a particle, so 2e7 is 8 GB.
pub const MAX_PARTICLES: usize = 20_000_000;
/// Bytes of memory a particle costs (state, rates, derived fields, neighbour grid), estimated.
pub const BYTES_PER_PARTICLE: usize = 400;

/// Everything that can be wrong with a case, as one line.
#[derive(Debug, thiserror::Error)]
pub enum CaseError {
    #[error("{file}: cannot read: {reason}")]
    Io { file: String, reason: String },
    #[error("{file}:{line}:{col}: {message}")]
    Syntax {
        file: String,
        line: usize,
        col: usize,
        message: String,
    },
    /// A value of the wrong type, a key the case file does not know, or one it lacks.
    /// `place` is the file with the line and column where known.
    #[error("{place}: {message}")]
    Key {
        place: String,
        key: String,
        message: String,
    },
    #[error("{file}: {key} = {value}: {allowed}")]
    Invalid {
        file: String,
        key: String,
        value: String,
        allowed: String,
    },
    #[error("--set {arg}: {reason}")]
    Override { arg: String, reason: String },
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// A whole case file.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub dim: u8,
    pub domain: Domain,
    pub resolution: Resolution,
    #[serde(rename = "phase")]
    pub phases: Vec<Phase>,
    #[serde(rename = "region")]
    pub regions: Vec<Region>,
    /// The `[scheme]` section: the live-tunable parameters (`sph::params::FIELDS`).
    #[serde(default)]
    pub scheme: SchemeParams,
    #[serde(default)]
    pub kernel: KernelSection,
    pub time: TimeSection,
    #[serde(default)]
    pub reference: ReferenceSection,
    #[serde(default)]
    pub validate: ValidateSection,
    #[serde(default)]
    pub output: OutputSection,
    /// Where the case was read from (not a key of the file).
    #[serde(skip)]
    pub source: PathBuf,
    /// Whether `kernel.eta` came from the preset (`Preset::eta`: neither the file nor an
    /// override names it), so that a change of preset (the TUI's row) takes the new one's.
    #[serde(skip)]
    pub eta_from_preset: bool,
}

/// The fluid region `[min, max]` (per axis); boundary particles fill a layer of
/// `boundary_width` outside it.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
    /// Default: two kernel supports (`2 cutoff eta dx`), so that every boundary particle a fluid
    /// particle sees has a full support of its own.
    pub boundary_width: Option<f64>,
}

/// How the lattice of particles is anchored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Anchor {
    /// Cell centres counted from `domain.min` (the fluid region's corner); the boundary layer is
    /// whole cells, at least `boundary_width` wide.
    Min,
    /// A particle at the origin.
    Origin,
    /// `min` unless it puts particles on a region face, then `origin`.
    #[default]
    Auto,
}

#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Resolution {
    /// Particles per unit length (lattice spacing `dx = 1 / per_unit_length`).
    pub per_unit_length: i64,
    #[serde(default)]
    pub anchor: Anchor,
}

#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Phase {
    pub name: String,
    pub gamma: f64,
    #[serde(default)]
    pub p_ref: f64,
}

#[derive(Debug, Clone, Default, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct BoxShape {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
}

/// A disc (2D only): the points closer than `radius` to `centre`.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct DiscShape {
    pub centre: Vec<f64>,
    pub radius: f64,
}

/// A uniform state on a box or a disc; later regions override earlier ones where they overlap.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    pub phase: String,
    pub rho: f64,
    pub p: f64,
    #[serde(default)]
    pub velocity: Option<Vec<f64>>,
    /// The box as written (`box = { min, max }`); a region gives this or `disc`.
    #[serde(rename = "box", default, skip_serializing_if = "Option::is_none")]
    pub box_shape: Option<BoxShape>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disc: Option<DiscShape>,
    /// The region's bounding box: its box, or the square around its disc (set on loading).
    #[serde(skip)]
    pub shape: BoxShape,
}

impl Region {
    /// The bounding box of what the file gives (empty when it gives neither shape).
    fn bounds_as_written(&self) -> BoxShape {
        match (&self.box_shape, &self.disc) {
            (Some(b), _) => b.clone(),
            (None, Some(d)) => BoxShape {
                min: d.centre.iter().map(|c| c - d.radius).collect(),
                max: d.centre.iter().map(|c| c + d.radius).collect(),
            },
            (None, None) => BoxShape::default(),
        }
    }

    /// True when `p` lies strictly inside the region (its box, and its disc if it has one).
    pub fn contains(&self, p: &[f64]) -> bool {
        let in_box = p
            .iter()
            .enumerate()
            .all(|(k, &x)| self.shape.min[k] < x && x < self.shape.max[k]);
        in_box
            && self.disc.as_ref().is_none_or(|d| {
                let r2: f64 = p
                    .iter()
                    .zip(&d.centre)
                    .map(|(x, c)| (x - c) * (x - c))
                    .sum();
                r2 < d.radius * d.radius
            })
    }
}

#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct KernelSection {
    /// `h = eta (1/n)^(1/d)`.
    pub eta: f64,
    /// Kernel support radius in units of `h`.
    pub cutoff: f64,
}

impl Default for KernelSection {
    fn default() -> Self {
        KernelSection {
            eta: 1.2,
            cutoff: 3.0,
        }
    }
}

#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSection {
    pub t_end: f64,
    /// A fixed time step.
    pub dt: Option<f64>,
    /// Courant number of a varying time step.
    pub cfl: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ReferenceKind {
    #[default]
    None,
    /// The exact solution of a two-state 1D Riemann problem.
    Exact,
    /// A grid (ALE) reference solution.
    Grid,
    /// The exact self-similar Sedov-Taylor blast (2D, cylindrical; `crate::sedov`): one ideal
    /// gas at rest with one density, the first region the ambient state and the pressure
    /// excess of the later ones the blast energy, released at their centre.
    Sedov,
}

#[derive(Debug, Clone, Deserialize, serde::Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSection {
    #[serde(default)]
    pub kind: ReferenceKind,
    /// Judge the exact comparison on `[a, b]` only (default: the whole domain); its ends are
    /// also where a wave reaching them ends the comparison's validity.
    #[serde(default)]
    pub window: Option<[f64; 2]>,
    /// Grid reference (`crate::grid`): cells per unit length; unset, the solver's default
    /// (`grid::DEFAULT_CELLS_1D` / `grid::DEFAULT_CELLS_2D`).
    #[serde(default)]
    pub cells_per_unit: Option<i64>,
    /// Grid reference in 2D: solve the quarter `x, y >= 0` with mirror walls on the axes (the
    /// case must be symmetric about both). Four times cheaper. Default false.
    #[serde(default)]
    pub quarter: Option<bool>,
}

/// Thresholds a headless run is judged by (exit code 1 when one fails).
#[derive(Debug, Clone, Deserialize, serde::Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ValidateSection {
    pub l1_rho: Option<f64>,
    pub l1_u: Option<f64>,
    pub l1_p: Option<f64>,
    pub l1_e: Option<f64>,
    /// Judge L1 errors scaled by the maximum of each exact field.
    #[serde(default)]
    pub scaled: bool,
    /// Largest allowed shock position error, in lattice spacings.
    pub shock_spacings: Option<f64>,
    /// Largest allowed contact position error, in lattice spacings.
    pub contact_spacings: Option<f64>,
}

impl ValidateSection {
    /// True when any threshold is set.
    pub fn any(&self) -> bool {
        [
            self.l1_rho,
            self.l1_u,
            self.l1_p,
            self.l1_e,
            self.shock_spacings,
            self.contact_spacings,
        ]
        .iter()
        .any(Option::is_some)
    }
}

/// How often the interactive app and recordings take a frame.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSection {
    pub frame_every_steps: i64,
    pub frame_every_ms: i64,
    /// The fields a recording plots (default: `crate::frames::frame_fields`); fewer make
    /// smaller recordings.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fields: Option<Vec<String>>,
}

impl Default for OutputSection {
    fn default() -> Self {
        OutputSection {
            frame_every_steps: 20,
            frame_every_ms: 100,
            fields: None,
        }
    }
}

impl Case {
    /// Reads, applies `--set` overrides and validates.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Case, CaseError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| CaseError::Io {
            file: file.clone(),
            reason: e.to_string(),
        })?;
        Case::from_toml(&text, &file, overrides)
    }

    /// Parses case text (`file` names it in messages).
    pub fn from_toml(text: &str, file: &str, overrides: &[String]) -> Result<Case, CaseError> {
        // Read the text as written first, so that errors carry a line and column.
        let de = toml::Deserializer::parse(text).map_err(|e| syntax_error(text, file, &e))?;
        let table = || toml::from_str::<toml::Table>(text).unwrap_or_default();
        let _: Case = serde_path_to_error::deserialize(de)
            .map_err(|e| keys::key_error(e, file, Some(text), &table()))?;
        // Then with the overrides, and the scheme's keys the file leaves out from its preset.
        let mut table = table();
        for arg in overrides {
            apply_override(&mut table, arg)?;
        }
        let mut filled = table.clone();
        let preset = match filled
            .entry("scheme")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        {
            toml::Value::Table(scheme) => params::fill_from_preset(scheme),
            _ => None,
        };
        let eta_from_preset = preset.is_some_and(|p| fill_eta_from_preset(&mut filled, p));
        let mut case: Case = serde_path_to_error::deserialize(toml::Value::Table(filled))
            .map_err(|e| keys::key_error(e, file, None, &table))?;
        case.source = PathBuf::from(file);
        case.eta_from_preset = eta_from_preset;
        for r in &mut case.regions {
            r.shape = r.bounds_as_written();
        }
        case.validate()?;
        Ok(case)
    }

    /// The name of the file this case came from, for messages.
    pub fn file(&self) -> String {
        self.source.display().to_string()
    }

    fn invalid(&self, key: &str, value: impl std::fmt::Display, allowed: &str) -> CaseError {
        CaseError::Invalid {
            file: self.file(),
            key: key.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        }
    }

    /// Lattice spacing.
    pub fn dx(&self) -> f64 {
        1.0 / self.resolution.per_unit_length as f64
    }

    /// Width of the boundary layer.
    pub fn boundary_width(&self) -> f64 {
        self.domain
            .boundary_width
            .unwrap_or(2.0 * self.kernel.cutoff * self.kernel.eta * self.dx())
    }

    /// The live-tunable part of the scheme.
    pub fn params(&self) -> SchemeParams {
        self.scheme
    }

    /// Writes live parameters back (so a restart keeps the edits).
    pub fn set_params(&mut self, p: &SchemeParams) {
        self.scheme = *p;
    }

    /// Index of a phase by name.
    pub fn phase_index(&self, name: &str) -> Option<usize> {
        self.phases.iter().position(|p| p.name == name)
    }

    /// Particles per axis of the lattice including the boundary layer, estimated before
    /// anything is allocated.
    pub fn particle_estimate(&self) -> f64 {
        let dx = self.dx();
        let bw = self.boundary_width();
        (0..self.dim as usize)
            .map(|k| {
                let len = self.domain.max.get(k).copied().unwrap_or(0.0)
                    - self.domain.min.get(k).copied().unwrap_or(0.0)
                    + 2.0 * bw;
                (len / dx).ceil().max(1.0)
            })
            .product()
    }

    fn check_finite(&self, key: &str, v: f64) -> Result<(), CaseError> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(self.invalid(key, v, "must be a finite number"))
        }
    }

    fn check_vec(&self, key: &str, v: &[f64]) -> Result<(), CaseError> {
        let d = self.dim as usize;
        if v.len() != d {
            return Err(self.invalid(
                key,
                format!("{v:?}"),
                &format!("must have {d} component(s), one per axis (dim = {d})"),
            ));
        }
        for (k, &x) in v.iter().enumerate() {
            self.check_finite(&format!("{key}[{k}]"), x)?;
        }
        Ok(())
    }

    fn check_range(&self, key: &str, v: f64, lo: f64, hi: f64) -> Result<(), CaseError> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(())
        } else {
            Err(self.invalid(key, v, &format!("must lie in [{lo}, {hi}]")))
        }
    }

    /// Every check that needs no particles.
    pub fn validate(&self) -> Result<(), CaseError> {
        if self.name.trim().is_empty() {
            return Err(self.invalid("name", "\"\"", "must not be empty"));
        }
        if self.dim != 1 && self.dim != 2 {
            return Err(self.invalid("dim", self.dim, "must be 1 or 2"));
        }
        self.check_vec("domain.min", &self.domain.min)?;
        self.check_vec("domain.max", &self.domain.max)?;
        for k in 0..self.dim as usize {
            if self.domain.max[k] <= self.domain.min[k] {
                return Err(self.invalid(
                    &format!("domain.max[{k}]"),
                    self.domain.max[k],
                    &format!(
                        "must be greater than domain.min[{k}] = {}",
                        self.domain.min[k]
                    ),
                ));
            }
        }
        if let Some(bw) = self.domain.boundary_width {
            self.check_range("domain.boundary_width", bw, 0.0, 1e6)?;
        }
        let r = self.resolution.per_unit_length;
        if !(2..=1_000_000).contains(&r) {
            return Err(self.invalid(
                "resolution.per_unit_length",
                r,
                "must be a whole number from 2 to 1000000",
            ));
        }
        self.check_range("kernel.eta", self.kernel.eta, 0.5, 3.0)?;
        self.check_range("kernel.cutoff", self.kernel.cutoff, 2.0, 5.0)?;
        let count = self.particle_estimate();
        if count > MAX_PARTICLES as f64 {
            let gb = count * BYTES_PER_PARTICLE as f64 / 1e9;
            return Err(self.invalid(
                "resolution.per_unit_length",
                r,
                &format!(
                    "would make {count:.3e} particles (about {gb:.1} GB); at most {MAX_PARTICLES} are allowed: lower the resolution"
                ),
            ));
        }
        if self.phases.is_empty() {
            return Err(self.invalid("phase", "[]", "at least one [[phase]] is needed"));
        }
        for (i, ph) in self.phases.iter().enumerate() {
            if ph.name.trim().is_empty() {
                return Err(self.invalid(&format!("phase[{i}].name"), "\"\"", "must not be empty"));
            }
            if self.phases[..i].iter().any(|q| q.name == ph.name) {
                return Err(self.invalid(
                    &format!("phase[{i}].name"),
                    format!("{:?}", ph.name),
                    "must differ from the names of the phases before it",
                ));
            }
            if !(ph.gamma.is_finite() && ph.gamma > 1.0 && ph.gamma <= 100.0) {
                return Err(self.invalid(
                    &format!("phase[{i}].gamma"),
                    ph.gamma,
                    "must be greater than 1 (and at most 100)",
                ));
            }
            self.check_range(&format!("phase[{i}].p_ref"), ph.p_ref, 0.0, 1e15)?;
        }
        if self.regions.is_empty() {
            return Err(self.invalid("region", "[]", "at least one [[region]] is needed"));
        }
        let bw = self.boundary_width();
        for (i, reg) in self.regions.iter().enumerate() {
            let key = |k: &str| format!("region[{i}].{k}");
            let Some(pi) = self.phase_index(&reg.phase) else {
                let names: Vec<_> = self.phases.iter().map(|p| p.name.as_str()).collect();
                return Err(self.invalid(
                    &key("phase"),
                    format!("{:?}", reg.phase),
                    &format!("must name a [[phase]]: one of {names:?}"),
                ));
            };
            if !(reg.rho.is_finite() && reg.rho > 0.0) {
                return Err(self.invalid(&key("rho"), reg.rho, "must be a finite number > 0"));
            }
            self.check_finite(&key("p"), reg.p)?;
            let ph = &self.phases[pi];
            if reg.p + ph.p_ref <= 0.0 {
                return Err(self.invalid(
                    &key("p"),
                    reg.p,
                    &format!(
                        "p + p_ref must be > 0 (phase {:?} has p_ref = {}), else the sound speed is not real",
                        ph.name, ph.p_ref
                    ),
                ));
            }
            if let Some(v) = &reg.velocity {
                self.check_vec(&key("velocity"), v)?;
            }
            let shape_key = match (&reg.box_shape, &reg.disc) {
                (Some(_), Some(_)) => {
                    return Err(self.invalid(
                        &key("disc"),
                        "a disc beside a box",
                        "a region is a box or a disc: give one of box = { min, max } and disc = { centre, radius }",
                    ));
                }
                (None, None) => {
                    return Err(self.invalid(
                        &key("box"),
                        "missing",
                        "a region needs its shape: box = { min = [...], max = [...] } or (2D) disc = { centre = [...], radius = ... }",
                    ));
                }
                (Some(b), None) => {
                    self.check_vec(&key("box.min"), &b.min)?;
                    self.check_vec(&key("box.max"), &b.max)?;
                    for k in 0..self.dim as usize {
                        if b.max[k] <= b.min[k] {
                            return Err(self.invalid(
                                &key(&format!("box.max[{k}]")),
                                b.max[k],
                                &format!("must be greater than box.min[{k}] = {}", b.min[k]),
                            ));
                        }
                    }
                    "box"
                }
                (None, Some(d)) => {
                    if self.dim != 2 {
                        return Err(self.invalid(
                            &key("disc"),
                            format!("a disc in dim = {}", self.dim),
                            "a disc needs dim = 2; in 1D give the segment as box = { min = [a], max = [b] }",
                        ));
                    }
                    self.check_vec(&key("disc.centre"), &d.centre)?;
                    if !(d.radius.is_finite() && d.radius > 0.0) {
                        return Err(self.invalid(
                            &key("disc.radius"),
                            d.radius,
                            "must be a finite number > 0",
                        ));
                    }
                    "disc"
                }
            };
            for k in 0..self.dim as usize {
                let (lo, hi) = (reg.shape.min[k], reg.shape.max[k]);
                let (dlo, dhi) = (self.domain.min[k] - bw, self.domain.max[k] + bw);
                if hi <= dlo || lo >= dhi {
                    return Err(self.invalid(
                        &key(shape_key),
                        format!("{:?}..{:?}", reg.shape.min, reg.shape.max),
                        &format!(
                            "lies outside the domain with its boundary layer ({dlo}..{dhi} on axis {k})"
                        ),
                    ));
                }
            }
        }
        for (i, ph) in self.phases.iter().enumerate() {
            if !self.regions.iter().any(|r| r.phase == ph.name) {
                return Err(self.invalid(
                    &format!("phase[{i}].name"),
                    format!("{:?}", ph.name),
                    "is not used by any [[region]]: remove the phase or use it",
                ));
            }
        }
        for f in params::FIELDS {
            if let (Some((lo, hi)), FieldValue::Number(v)) = (f.range(), f.get(&self.scheme)) {
                self.check_range(&format!("scheme.{}", f.key), v, lo, hi)?;
            }
        }
        // Two readings of one thing, or two gates that undo each other: one at a time.
        let sc = &self.scheme;
        if sc.conduction_quiet && sc.conduction_switch {
            return Err(self.invalid(
                "scheme.conduction_quiet",
                true,
                "must be false while scheme.conduction_switch is true (one gates the conduction by the switch's factor a, the other by 1 - a)",
            ));
        }
        if sc.mass_flux_carries_energy && sc.mass_flux_in_energy {
            return Err(self.invalid(
                "scheme.mass_flux_carries_energy",
                true,
                "must be false while scheme.mass_flux_in_energy is true (the flux's energy is either carried with its mass or a Gibbs term, not both)",
            ));
        }
        let t = &self.time;
        if !(t.t_end.is_finite() && t.t_end > 0.0) {
            return Err(self.invalid("time.t_end", t.t_end, "must be a finite number > 0"));
        }
        match (t.dt, t.cfl) {
            (Some(_), Some(_)) | (None, None) => {
                return Err(self.invalid(
                    "time",
                    "dt and cfl",
                    "give exactly one of time.dt (fixed step) or time.cfl (varying step)",
                ));
            }
            (Some(dt), None) => {
                if !(dt.is_finite() && dt > 0.0 && dt <= t.t_end) {
                    return Err(self.invalid(
                        "time.dt",
                        dt,
                        &format!("must be > 0 and at most time.t_end = {}", t.t_end),
                    ));
                }
                if t.t_end / dt > 1e9 {
                    return Err(self.invalid(
                        "time.dt",
                        dt,
                        "would take more than 1e9 steps to reach time.t_end",
                    ));
                }
            }
            (None, Some(c)) => {
                if !(c.is_finite() && c > 0.0 && c <= 1.0) {
                    return Err(self.invalid("time.cfl", c, "must lie in (0, 1]"));
                }
            }
        }
        if self.reference.kind == ReferenceKind::Exact && self.dim != 1 {
            return Err(self.invalid(
                "reference.kind",
                "\"exact\"",
                "needs a 1D case (dim = 1); use \"none\", \"grid\" or \"sedov\" in 2D",
            ));
        }
        if self.reference.kind == ReferenceKind::Sedov {
            self.validate_sedov()?;
        }
        if let Some([a, b]) = self.reference.window
            && !(a.is_finite() && b.is_finite() && b > a && self.dim == 1)
        {
            return Err(self.invalid(
                "reference.window",
                format!("[{a}, {b}]"),
                "must be two finite numbers a < b, in a 1D case",
            ));
        }
        if let Some(n) = self.reference.cells_per_unit
            && !(2..=100_000).contains(&n)
        {
            return Err(self.invalid(
                "reference.cells_per_unit",
                n,
                "must be a whole number from 2 to 100000",
            ));
        }
        if self.reference.quarter == Some(true) && self.dim != 2 {
            return Err(self.invalid(
                "reference.quarter",
                true,
                "needs a 2D case (dim = 2); a 1D grid reference is cheap on the whole tube",
            ));
        }
        let v = &self.validate;
        for (k, x) in [
            ("validate.l1_rho", v.l1_rho),
            ("validate.l1_u", v.l1_u),
            ("validate.l1_p", v.l1_p),
            ("validate.l1_e", v.l1_e),
            ("validate.shock_spacings", v.shock_spacings),
            ("validate.contact_spacings", v.contact_spacings),
        ] {
            if let Some(x) = x
                && !(x.is_finite() && x > 0.0)
            {
                return Err(self.invalid(k, x, "must be a finite number > 0"));
            }
        }
        let o = &self.output;
        if !(1..=1_000_000).contains(&o.frame_every_steps) {
            return Err(self.invalid(
                "output.frame_every_steps",
                o.frame_every_steps,
                "must be a whole number from 1 to 1000000",
            ));
        }
        if !(0..=3_600_000).contains(&o.frame_every_ms) {
            return Err(self.invalid(
                "output.frame_every_ms",
                o.frame_every_ms,
                "must be a whole number of milliseconds from 0 to 3600000",
            ));
        }
        if let Some(fields) = &o.fields {
            let known = crate::frames::available_fields(self.dim as usize);
            let allowed = || format!("a list of one or more of {}", known.join(", "));
            if fields.is_empty() {
                return Err(self.invalid("output.fields", "[]", &allowed()));
            }
            for (i, f) in fields.iter().enumerate() {
                if !known.contains(&f.as_str()) || fields[..i].contains(f) {
                    return Err(self.invalid(
                        "output.fields",
                        format!("{fields:?}"),
                        &format!("{} ({f:?} is unknown or repeated)", allowed()),
                    ));
                }
            }
        }
        Ok(())
    }
}

impl Case {
    /// The checks `reference.kind = "sedov"` adds: the exact blast is that of one ideal gas
    /// at rest with one density (the first region), into which the later regions put energy
    /// as a pressure excess.
    fn validate_sedov(&self) -> Result<(), CaseError> {
        let sedov = "with reference.kind = \"sedov\"";
        if self.dim != 2 {
            return Err(self.invalid(
                "reference.kind",
                "\"sedov\"",
                "needs a 2D case (dim = 2): the exact solution is the cylindrical blast; use \"exact\" or \"none\" in 1D",
            ));
        }
        if self.phases.len() != 1 || self.phases[0].p_ref != 0.0 {
            return Err(self.invalid(
                "phase",
                format!("{} phase(s)", self.phases.len()),
                &format!("{sedov} the gas must be one ideal [[phase]] (p_ref = 0)"),
            ));
        }
        let ambient = &self.regions[0];
        for (i, r) in self.regions.iter().enumerate() {
            if r.rho != ambient.rho {
                return Err(self.invalid(
                    &format!("region[{i}].rho"),
                    r.rho,
                    &format!(
                        "must equal region[0].rho = {} {sedov} (the blast runs into uniform density)",
                        ambient.rho
                    ),
                ));
            }
            if let Some(v) = &r.velocity
                && v.iter().any(|&c| c != 0.0)
            {
                return Err(self.invalid(
                    &format!("region[{i}].velocity"),
                    format!("{v:?}"),
                    &format!("must be zero or absent {sedov} (the gas starts at rest)"),
                ));
            }
            if r.p < ambient.p {
                return Err(self.invalid(
                    &format!("region[{i}].p"),
                    r.p,
                    &format!(
                        "must be at least the ambient region[0].p = {} {sedov} (the excess is the blast energy)",
                        ambient.p
                    ),
                ));
            }
        }
        let energy = box_energy(self);
        if !(energy.is_finite() && energy > 0.0) {
            return Err(self.invalid(
                "region",
                format!("blast energy {energy:e}"),
                &format!(
                    "{sedov} a [[region]] after the first must raise the pressure above the ambient region[0].p inside the domain: that excess, (p - p_ambient) / (gamma - 1) times its area, is the blast energy"
                ),
            ));
        }
        let v = &self.validate;
        if let Some(x) = v.l1_e {
            return Err(self.invalid(
                "validate.l1_e",
                x,
                &format!(
                    "is not judged {sedov} (e is unbounded at the blast's centre): use l1_rho, l1_u, l1_p or shock_spacings"
                ),
            ));
        }
        if let Some(x) = v.contact_spacings {
            return Err(self.invalid(
                "validate.contact_spacings",
                x,
                &format!("is not judged {sedov}: the blast has no contact"),
            ));
        }
        Ok(())
    }
}

/// `kernel.eta` from `preset` (`Preset::eta`; the one `fill_from_preset` resolved) where the
/// case names none. True when it filled `eta` in; a missing or mistyped `dim` is left for
/// deserializing to report.
fn fill_eta_from_preset(table: &mut toml::Table, preset: Preset) -> bool {
    let Some(dim) = table.get("dim").and_then(|d| d.as_integer()) else {
        return false;
    };
    match table
        .entry("kernel")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
    {
        toml::Value::Table(kernel) if !kernel.contains_key("eta") => {
            kernel.insert("eta".into(), toml::Value::Float(preset.eta(dim)));
            true
        }
        _ => false,
    }
}

fn syntax_error(text: &str, file: &str, e: &toml::de::Error) -> CaseError {
    let (line, col) = e
        .span()
        .map_or((0, 0), |span| keys::line_col(text, span.start));
    CaseError::Syntax {
        file: file.to_string(),
        line,
        col,
        message: one_line(e.message()),
    }
}

/// Applies `key.path=value` to a parsed table. The value is read as TOML (`0.5`, `true`,
/// `"rho"`, `[0.0, 1.0]`); anything that is not TOML is taken as a string. Array elements are
/// addressed by index: `region.1.rho=2.0`.
pub fn apply_override(table: &mut toml::Table, arg: &str) -> Result<(), CaseError> {
    let err = |reason: String| CaseError::Override {
        arg: arg.to_string(),
        reason,
    };
    let Some((key, raw)) = arg.split_once('=') else {
        return Err(err("expected key=value, e.g. scheme.alpha_rho=0.0".into()));
    };
    let key = key.trim();
    let raw = raw.trim();
    // A preset given on the command line starts the scheme over: the file's own [scheme] keys
    // are dropped, and the `--set scheme.*` after it apply on top.
    if key == "scheme.preset" {
        let mut scheme = toml::Table::new();
        scheme.insert(
            "preset".into(),
            toml::Value::String(raw.trim_matches('"').into()),
        );
        table.insert("scheme".into(), toml::Value::Table(scheme));
        return Ok(());
    }
    let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(err(format!("{key:?} is not a dotted key path")));
    }
    if !table.contains_key(parts[0]) {
        match parts.len() {
            1 => {
                table.insert(parts[0].to_string(), value);
                return Ok(());
            }
            // A section left out of the file (all defaults) may still be overridden.
            2 => {
                table.insert(parts[0].to_string(), toml::Value::Table(toml::Table::new()));
            }
            _ => return Err(err(format!("the case has no [{}] section", parts[0]))),
        }
    }
    let Some(mut cur) = table.get_mut(parts[0]) else {
        return Err(err(format!("the case has no [{}] section", parts[0])));
    };
    if parts.len() == 1 {
        *cur = value;
        return Ok(());
    }
    // serde names arrays of tables `phase` and `region`; let `region.1` address them.
    for (depth, part) in parts.iter().enumerate().skip(1) {
        let last = depth == parts.len() - 1;
        match cur {
            toml::Value::Table(t) => {
                if last {
                    t.insert(part.to_string(), value);
                    return Ok(());
                }
                cur = match t.get_mut(*part) {
                    Some(v) => v,
                    None => {
                        return Err(err(format!(
                            "no key {part:?} under {}",
                            parts[..depth].join(".")
                        )));
                    }
                };
            }
            toml::Value::Array(a) => {
                let len = a.len();
                let idx: usize = part.parse().map_err(|_| {
                    err(format!(
                        "{} is a list: address an element by index 0..{len}",
                        parts[..depth].join(".")
                    ))
                })?;
                let Some(elem) = a.get_mut(idx) else {
                    return Err(err(format!(
                        "index {idx} is past the end of {} (it has {len} element(s))",
                        parts[..depth].join(".")
                    )));
                };
                if last {
                    *elem = value;
                    return Ok(());
                }
                cur = elem;
            }
            _ => {
                return Err(err(format!(
                    "{} is a value, not a section",
                    parts[..depth].join(".")
                )));
            }
        }
    }
    Err(err(format!(
        "{key:?} names a whole section; name a key inside it"
    )))
}
