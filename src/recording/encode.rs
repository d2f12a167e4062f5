//! Turning plain frames into Rerun archetypes (positions and colours built directly as Arrow
//! arrays) and logging them.

use std::collections::{HashMap, HashSet};
use std::sync::{Arc, LazyLock};

use rerun::components::Radius;
use rerun::external::arrow::array::{ArrayRef, FixedSizeListArray, Float32Array, UInt32Array};
use rerun::external::arrow::datatypes::{DataType, FieldRef};
use rerun::{
    ArchetypeName, Clear, ComponentDescriptor, ComponentIdentifier, LineStrips2D, Loggable as _,
    Points2D, RecordingStream, Scalars, SerializedComponentBatch, SeriesLines, TextLog,
    Transform3D,
};

use super::tiles::{Logged, Tiling, ToBits, gather, gather_pairs, same_bits};
use super::{ExactProfile, Level, Metrics, ParticleFrame, RunInfo};

/// The 2D particles: one entity a tile (`{PARTICLES}/tile_i_j`), holding the positions and
/// radius (`Points2D`) and each plotted field's colours and values (archetype
/// [`field_archetype`]), shared by every field's view of the plane.
pub(super) const PARTICLES: &str = "particles/xy";
/// The field name of a plotted field's colours on the tiles.
const FIELD_COLORS: &str = "colors";
/// The field name of a plotted field's raw values on the tiles.
const FIELD_VALUE: &str = "value";

/// The archetype under which the colours and values of field `p` (sanitised) are logged on the
/// tiles, e.g. `sphview.field.rho`.
fn field_archetype(p: &str) -> ArchetypeName {
    ArchetypeName::try_new(format!("sphview.field.{p}")).expect("never empty")
}

/// The component of field `p`'s colours on the tiles, e.g. `sphview.field.rho:colors`.
pub(super) fn field_colors(p: &str) -> ComponentIdentifier {
    ComponentIdentifier::from_archetype_field(field_archetype(p), FIELD_COLORS)
}

/// The component of field `p`'s values on the tiles, e.g. `sphview.field.rho:value`.
pub(super) fn field_values(p: &str) -> ComponentIdentifier {
    ComponentIdentifier::from_archetype_field(field_archetype(p), FIELD_VALUE)
}

/// Height / width of a value plot, in scene units.
const PLOT_ASPECT: f64 = 0.6;

/// Grey of boundary particles.
pub(super) const BOUNDARY_RGBA: u32 = rgba(150, 150, 150);
/// Colour of exact solutions.
pub(super) const EXACT_RGBA: u32 = rgba(235, 235, 235);
/// Colour of non-finite values in colour maps.
const NAN_RGBA: u32 = rgba(255, 0, 255);
const FRAME_RGBA: u32 = rgba(110, 110, 110);
/// Phase colours (category-10 style).
const PHASE_RGBA: [u32; 8] = [
    rgba(31, 119, 180),
    rgba(255, 127, 14),
    rgba(44, 160, 44),
    rgba(214, 39, 40),
    rgba(148, 103, 189),
    rgba(140, 86, 75),
    rgba(227, 119, 194),
    rgba(23, 190, 207),
];
/// Colour of the SPH profile along the x semi-axis in 2D.
const AXIS_RGBA: u32 = PHASE_RGBA[0];

/// Rerun's packed colour: `0xRRGGBBAA`.
pub(super) const fn rgba(r: u8, g: u8, b: u8) -> u32 {
    ((r as u32) << 24) | ((g as u32) << 16) | ((b as u32) << 8) | 0xFF
}

/// Viridis, sampled every 1/8 (matplotlib's values), interpolated linearly into 256 entries.
static VIRIDIS: LazyLock<[u32; 256]> = LazyLock::new(|| {
    const ANCHORS: [[u8; 3]; 9] = [
        [0x44, 0x01, 0x54],
        [0x47, 0x2d, 0x7b],
        [0x3b, 0x52, 0x8b],
        [0x2c, 0x72, 0x8e],
        [0x21, 0x91, 0x8c],
        [0x28, 0xae, 0x80],
        [0x5e, 0xc9, 0x62],
        [0xad, 0xdc, 0x30],
        [0xfd, 0xe7, 0x25],
    ];
    let mut lut = [0u32; 256];
    for (i, entry) in lut.iter_mut().enumerate() {
        let s = i as f64 / 255.0 * 8.0;
        let k = (s.floor() as usize).min(7);
        let f = s - k as f64;
        let c = |j: usize| {
            let a = f64::from(ANCHORS[k][j]);
            let b = f64::from(ANCHORS[k + 1][j]);
            (a + (b - a) * f).round().clamp(0.0, 255.0) as u8
        };
        *entry = rgba(c(0), c(1), c(2));
    }
    lut
});

/// Colour of `v` on viridis over `[lo, hi]`.
pub(super) fn colormap(v: f64, lo: f64, hi: f64) -> u32 {
    if !v.is_finite() {
        return NAN_RGBA;
    }
    let s = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
    VIRIDIS[(s.clamp(0.0, 1.0) * 255.0).round() as usize]
}

/// Viridis colours of `values` over `[lo, hi]`, boundary particles grey.
pub(super) fn colormap_all(values: &[f64], boundary: &[bool], lo: f64, hi: f64) -> Vec<u32> {
    let lut = &*VIRIDIS;
    // Same mapping as `colormap`; a degenerate range gives the middle colour.
    let scale = if hi > lo { 255.0 / (hi - lo) } else { 0.0 };
    let one = |v: f64| {
        if v.is_finite() {
            let s = if scale > 0.0 { (v - lo) * scale } else { 127.5 };
            lut[s.clamp(0.0, 255.0).round() as usize]
        } else {
            NAN_RGBA
        }
    };
    if boundary.is_empty() {
        values.iter().map(|v| one(*v)).collect()
    } else {
        values
            .iter()
            .zip(boundary)
            .map(|(v, b)| if *b { BOUNDARY_RGBA } else { one(*v) })
            .collect()
    }
}

/// Entity-path-safe version of a field name.
pub(super) fn sanitize(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() { "_".to_owned() } else { s }
}

/// Compact number for labels.
fn fmt_num(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 {
        "0".to_owned()
    } else if (1e-3..1e4).contains(&a) {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_owned()
    } else {
        format!("{v:.3e}")
    }
}

/// The Arrow field inside Rerun's `Position2D` (`FixedSizeList<2, Float32>`).
fn vec2_item_field() -> FieldRef {
    static FIELD: LazyLock<FieldRef> =
        LazyLock::new(|| match rerun::components::Position2D::arrow_datatype() {
            DataType::FixedSizeList(field, 2) => field,
            other => panic!("unexpected Position2D arrow type {other:?}"),
        });
    FIELD.clone()
}

/// `Position2D` array from interleaved `x0, y0, x1, y1, ...`.
pub(super) fn vec2_array(flat: Vec<f32>) -> ArrayRef {
    debug_assert!(flat.len() % 2 == 0);
    Arc::new(FixedSizeListArray::new(
        vec2_item_field(),
        2,
        Arc::new(Float32Array::from(flat)),
        None,
    ))
}

/// `Points2D` from ready Arrow arrays.
fn points(positions: ArrayRef, colors: ArrayRef, radius: Radius) -> Points2D {
    let mut p = Points2D::update_fields().with_radii([radius]);
    p.positions = Some(SerializedComponentBatch::new(
        positions,
        Points2D::descriptor_positions(),
    ));
    p.colors = Some(SerializedComponentBatch::new(
        colors,
        Points2D::descriptor_colors(),
    ));
    p
}

/// Min and max of the finite values; `None` if there are none.
fn finite_range(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        if v.is_finite() {
            if v < lo {
                lo = v;
            }
            if v > hi {
                hi = v;
            }
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// Min and max of the finite `values[i]` with `!boundary[i]` (all if `boundary` is empty).
fn fluid_range(values: &[f64], boundary: &[bool]) -> Option<(f64, f64)> {
    if boundary.is_empty() {
        finite_range(values.iter().copied())
    } else {
        finite_range(
            values
                .iter()
                .zip(boundary)
                .filter(|(_, b)| !**b)
                .map(|(v, _)| *v),
        )
    }
}

/// Interleaves two coordinate slices into `x0, y0, x1, y1, ...` as f32.
fn interleave(a: &[f64], b: &[f64]) -> Vec<f32> {
    let mut flat = vec![0.0f32; 2 * a.len().min(b.len())];
    for ((out, x), y) in flat.chunks_exact_mut(2).zip(a).zip(b) {
        out[0] = *x as f32;
        out[1] = *y as f32;
    }
    flat
}

fn union(a: Option<(f64, f64)>, b: Option<(f64, f64)>) -> Option<(f64, f64)> {
    match (a, b) {
        (Some((a0, a1)), Some((b0, b1))) => Some((a0.min(b0), a1.max(b1))),
        (a, None) => a,
        (None, b) => b,
    }
}

/// `[lo, hi]` widened by `headroom` times its extent, or to a small interval if degenerate.
fn widen((lo, hi): (f64, f64), headroom: f64) -> (f64, f64) {
    let mag = lo.abs().max(hi.abs());
    let ext = hi - lo;
    if ext <= 1e-12 * mag || ext <= f64::MIN_POSITIVE {
        let half = if mag > 0.0 { 0.05 * mag } else { 0.5 };
        (lo - half, hi + half)
    } else {
        (lo - headroom * ext, hi + headroom * ext)
    }
}

/// Display range of one value plot; see the module docs of `recording`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PlotScale {
    pub x: (f64, f64),
    pub v: (f64, f64),
}

impl PlotScale {
    /// y scale factor (positive; the transform uses its negative to point y up).
    pub fn s(&self) -> f64 {
        let dx = self.x.1 - self.x.0;
        let dv = self.v.1 - self.v.0;
        if dx > 0.0 && dv > 0.0 && (PLOT_ASPECT * dx / dv).is_finite() {
            PLOT_ASPECT * dx / dv
        } else {
            1.0
        }
    }

    /// The new range for data spanning `x`, `v`, or `None` if the current one still covers it.
    pub fn updated(current: Option<Self>, x: (f64, f64), v: (f64, f64)) -> Option<Self> {
        match current {
            None => Some(Self {
                x: widen(x, 0.0),
                v: widen(v, 0.05),
            }),
            Some(c) => {
                let covers = |r: (f64, f64), d: (f64, f64)| d.0 >= r.0 && d.1 <= r.1;
                if covers(c.x, x) && covers(c.v, v) {
                    None
                } else {
                    let nx = if covers(c.x, x) {
                        c.x
                    } else {
                        widen(union(Some(c.x), Some(x)).unwrap_or(x), 0.05)
                    };
                    let nv = if covers(c.v, v) {
                        c.v
                    } else {
                        widen(union(Some(c.v), Some(v)).unwrap_or(v), 0.25)
                    };
                    Some(Self { x: nx, v: nv })
                }
            }
        }
    }
}

/// Per-run logging state.
pub(super) struct Encoder {
    dim: u8,
    /// `(field name, sanitised path part)`, in plotting order.
    fields: Vec<(String, String)>,
    scales: HashMap<String, PlotScale>,
    styled: HashSet<String>,
    warned: HashSet<String>,
    /// 2D: the tiles of the plane, made at the first frame logged (`tiles`).
    tiling: Option<Tiling>,
    /// 2D: what was last logged of each tile.
    logged: Vec<Logged>,
    /// 2D: the names of the tiles of a tiling made since [`Encoder::take_new_tiles`] was last
    /// called (the blueprint maps each field's colours onto them).
    new_tiles: Option<Vec<String>>,
    /// 2D: for each plotted field, in order, the descriptors of its colours and of its values
    /// on the shared tiles.
    plane_components: Vec<(ComponentDescriptor, ComponentDescriptor)>,
    /// Log every tile at every frame (what a recording took before it logged changes only).
    every_tile: bool,
}

fn set_time(rec: &RecordingStream, step: u64, t: f64) {
    rec.set_time_sequence("step", i64::try_from(step).unwrap_or(i64::MAX));
    rec.set_duration_secs("sim_time", if t.is_finite() { t } else { 0.0 });
}

fn level_str(level: Level) -> &'static str {
    match level {
        Level::Info => rerun::components::TextLogLevel::INFO,
        Level::Warn => rerun::components::TextLogLevel::WARN,
        Level::Error => rerun::components::TextLogLevel::ERROR,
    }
}

fn field_of<'a>(fields: &'a [(String, Vec<f64>)], name: &str) -> Option<&'a [f64]> {
    fields
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, v)| v.as_slice())
}

impl Encoder {
    pub fn new(info: &RunInfo) -> Self {
        let mut seen = HashSet::new();
        let fields = info
            .fields
            .iter()
            .filter(|f| seen.insert(sanitize(f)))
            .map(|f| (f.clone(), sanitize(f)))
            .collect::<Vec<_>>();
        let plane_components =
            fields
                .iter()
                .map(|(_, p)| {
                    let archetype = field_archetype(p);
                    let descriptor = |field: &str| ComponentDescriptor {
                        archetype: Some(archetype),
                        component: ComponentIdentifier::from_archetype_field(archetype, field),
                        component_type: None,
                    };
                    (
                        ComponentDescriptor {
                            component_type: Some(
                                <rerun::components::Color as rerun::Component>::name(),
                            ),
                            ..descriptor(FIELD_COLORS)
                        },
                        descriptor(FIELD_VALUE),
                    )
                })
                .collect();
        Self {
            dim: info.dim,
            fields,
            scales: HashMap::new(),
            styled: HashSet::new(),
            warned: HashSet::new(),
            tiling: None,
            logged: Vec::new(),
            new_tiles: None,
            plane_components,
            every_tile: false,
        }
    }

    /// Logs every tile of the plane at every frame, changed or not (for comparisons).
    #[cfg(test)]
    pub fn log_every_tile(&mut self) {
        self.every_tile = true;
    }

    /// The names of the tiles (entities under [`PARTICLES`]) of a tiling made since the last
    /// call, if one was: the layout must map each field's colours onto each of them.
    pub fn take_new_tiles(&mut self) -> Option<Vec<String>> {
        self.new_tiles.take()
    }

    /// Static content of a run and its opening message (at step 0).
    pub fn log_run_header(&self, rec: &RecordingStream, info: &RunInfo, run: u32) {
        if self.dim >= 2 {
            // Rerun's 2D views point +y down: flip the plane so +y is up.
            let flip = Transform3D::from_scale([1.0f32, -1.0, 1.0]);
            for (_, p) in &self.fields {
                let _ = rec.log_static(format!("plane/{p}/xy"), &flip);
            }
            let _ = rec.log_static(PARTICLES, &flip);
        }
        for (path, name) in [
            ("metrics/perf/dt", "dt"),
            ("metrics/perf/steps_per_s", "steps/s"),
            ("metrics/perf/active_fraction", "active fraction"),
            ("metrics/perf/active_particles", "active particles"),
        ] {
            let _ = rec.log_static(path, &SeriesLines::new().with_names([name]));
        }
        let props = rerun::AnyValues::default()
            .with_component_from_data("case", string_array(&info.case_name))
            .with_component_from_data("params", string_array(&info.params_label))
            .with_component_from_data("dim", string_array(&info.dim.to_string()))
            .with_component_from_data("run", string_array(&run.to_string()));
        let _ = rec.send_property("sphview", &props);
        let fields: Vec<&str> = info.fields.iter().map(String::as_str).collect();
        self.log_text(
            rec,
            0,
            0.0,
            Level::Info,
            &format!(
                "run {run}: case {} | {} | {}D | fields {}",
                info.case_name,
                if info.params_label.is_empty() {
                    "(no parameters)"
                } else {
                    &info.params_label
                },
                info.dim,
                fields.join(", ")
            ),
        );
    }

    pub fn log_text(&self, rec: &RecordingStream, step: u64, t: f64, level: Level, msg: &str) {
        set_time(rec, step, t);
        let _ = rec.log("log", &TextLog::new(msg).with_level(level_str(level)));
    }

    /// Logs a warning once per `key`.
    fn warn_once(&mut self, rec: &RecordingStream, step: u64, t: f64, key: String, msg: String) {
        if self.warned.insert(key) {
            self.log_text(rec, step, t, Level::Warn, &format!("recorder: {msg}"));
        }
    }

    /// Field `name` of `frame`, if it has one value per particle (`n`); else a warning, once.
    fn checked_field<'f>(
        &mut self,
        rec: &RecordingStream,
        frame: &'f ParticleFrame,
        name: &str,
        n: usize,
    ) -> Option<&'f [f64]> {
        let (step, t) = (frame.step, frame.t);
        let Some(values) = field_of(&frame.fields, name) else {
            let msg = format!("frame has no field {name:?}");
            self.warn_once(rec, step, t, format!("missing-{name}"), msg);
            return None;
        };
        if values.len() != n {
            let msg = format!(
                "field {name:?} has {} values for {n} particles: skipped",
                values.len()
            );
            self.warn_once(rec, step, t, format!("len-{name}"), msg);
            return None;
        }
        Some(values)
    }

    pub fn log_metrics(&mut self, rec: &RecordingStream, m: &Metrics) {
        set_time(rec, m.step, m.t);
        let _ = rec.log("metrics/perf/dt", &Scalars::new([m.dt]));
        let _ = rec.log("metrics/perf/steps_per_s", &Scalars::new([m.steps_per_s]));
        let _ = rec.log(
            "metrics/perf/active_fraction",
            &Scalars::new([m.active_fraction]),
        );
        let _ = rec.log(
            "metrics/perf/active_particles",
            &Scalars::new([m.active_particles as f64]),
        );
        for (group, label, list) in [("l1", "L1 ", &m.l1), ("drift", "drift ", &m.drift)] {
            for (name, v) in list {
                let path = format!("metrics/{group}/{}", sanitize(name));
                if self.styled.insert(path.clone()) {
                    let _ = rec.log_static(
                        path.as_str(),
                        &SeriesLines::new().with_names([format!("{label}{name}")]),
                    );
                }
                let _ = rec.log(path, &Scalars::new([*v]));
            }
        }
    }

    pub fn log_frame(&mut self, rec: &RecordingStream, frame: &ParticleFrame) {
        set_time(rec, frame.step, frame.t);
        let n = frame.x.len();
        if !frame.boundary.is_empty() && frame.boundary.len() != n {
            self.warn_once(
                rec,
                frame.step,
                frame.t,
                "boundary-len".into(),
                format!(
                    "boundary flags have {} entries for {n} particles: ignored",
                    frame.boundary.len()
                ),
            );
        }
        if !frame.phase.is_empty() && frame.phase.len() != n {
            self.warn_once(
                rec,
                frame.step,
                frame.t,
                "phase-len".into(),
                format!(
                    "phases have {} entries for {n} particles: ignored",
                    frame.phase.len()
                ),
            );
        }
        // Ill-sized flags are ignored (warned above).
        let boundary: &[bool] = if frame.boundary.len() == n {
            &frame.boundary
        } else {
            &[]
        };
        let phase: &[u8] = if frame.phase.len() == n {
            &frame.phase
        } else {
            &[]
        };

        if self.dim >= 2 {
            match frame.y.as_deref() {
                Some(y) if y.len() == n => self.log_plane(rec, frame, y, boundary),
                other => {
                    let got = other.map_or(0, <[f64]>::len);
                    self.warn_once(
                        rec,
                        frame.step,
                        frame.t,
                        "y-len".into(),
                        format!(
                            "2D frame has {got} y positions for {n} particles: plane not drawn"
                        ),
                    );
                }
            }
            if let Some(profile) = &frame.axis_profile {
                self.log_profile_plots(rec, frame, "axis", profile, AXIS_RGBA, "sph", true);
            }
            if let Some(exact) = &frame.exact {
                self.log_profile_plots(rec, frame, "axis", exact, EXACT_RGBA, "exact", false);
            }
        } else {
            self.log_1d(rec, frame, boundary, phase);
        }
    }

    fn log_1d(
        &mut self,
        rec: &RecordingStream,
        frame: &ParticleFrame,
        boundary: &[bool],
        phase: &[u8],
    ) {
        let n = frame.x.len();
        let colors: ArrayRef = Arc::new(UInt32Array::from(
            (0..n)
                .map(|i| {
                    if boundary.get(i).copied().unwrap_or(false) {
                        BOUNDARY_RGBA
                    } else {
                        let ph = phase.get(i).copied().unwrap_or(0);
                        PHASE_RGBA[usize::from(ph) % PHASE_RGBA.len()]
                    }
                })
                .collect::<Vec<u32>>(),
        ));
        let x_range = finite_range(frame.x.iter().copied());
        let radius = Radius::new_ui_points(2.5);
        for (name, p) in self.fields.clone() {
            let Some(values) = self.checked_field(rec, frame, &name, n) else {
                continue;
            };
            let flat = interleave(&frame.x, values);
            let mut v_range =
                fluid_range(values, boundary).or_else(|| finite_range(values.iter().copied()));
            let mut xr = x_range;
            let exact = frame.exact.as_ref().and_then(|e| {
                field_of(&e.fields, &name)
                    .filter(|v| v.len() == e.x.len())
                    .map(|v| (e.x.as_slice(), v))
            });
            if let Some((ex, ev)) = exact {
                v_range = union(v_range, finite_range(ev.iter().copied()));
                xr = union(xr, finite_range(ex.iter().copied()));
            }
            self.update_scale(rec, "fields", &name, &p, xr, v_range);
            let _ = rec.log(
                format!("fields/{p}/plot/sph"),
                &points(vec2_array(flat), colors.clone(), radius),
            );
            if let Some((ex, ev)) = exact {
                let strip: Vec<[f32; 2]> = ex
                    .iter()
                    .zip(ev)
                    .filter(|(x, v)| x.is_finite() && v.is_finite())
                    .map(|(x, v)| [*x as f32, *v as f32])
                    .collect();
                let _ = rec.log(
                    format!("fields/{p}/plot/exact"),
                    &LineStrips2D::new([strip])
                        .with_colors([EXACT_RGBA])
                        .with_radii([Radius::new_ui_points(1.0)]),
                );
            }
        }
    }

    /// Logs `profile` (x, per-field values) into the value plots under `root`, e.g. the SPH
    /// values along the x semi-axis of a 2D run (`as_points`: dots plus a thin line) or an exact
    /// solution (a line).
    #[allow(clippy::too_many_arguments)]
    fn log_profile_plots(
        &mut self,
        rec: &RecordingStream,
        frame: &ParticleFrame,
        root: &str,
        profile: &ExactProfile,
        color: u32,
        leaf: &str,
        as_points: bool,
    ) {
        let m = profile.x.len();
        for (name, p) in self.fields.clone() {
            let Some(values) = field_of(&profile.fields, &name) else {
                continue;
            };
            if values.len() != m {
                self.warn_once(
                    rec,
                    frame.step,
                    frame.t,
                    format!("{root}-{leaf}-len-{name}"),
                    format!(
                        "{leaf} profile of {name:?} has {} values for {m} positions: skipped",
                        values.len()
                    ),
                );
                continue;
            }
            let xr = finite_range(profile.x.iter().copied());
            let vr = finite_range(values.iter().copied());
            self.update_scale(rec, root, &name, &p, xr, vr);
            let strip: Vec<[f32; 2]> = profile
                .x
                .iter()
                .zip(values)
                .filter(|(x, v)| x.is_finite() && v.is_finite())
                .map(|(x, v)| [*x as f32, *v as f32])
                .collect();
            if as_points {
                let flat: Vec<f32> = strip.iter().flatten().copied().collect();
                let colors: ArrayRef = Arc::new(UInt32Array::from(vec![color]));
                let _ = rec.log(
                    format!("{root}/{p}/plot/{leaf}"),
                    &points(vec2_array(flat), colors, Radius::new_ui_points(2.0)),
                );
                let _ = rec.log(
                    format!("{root}/{p}/plot/{leaf}_line"),
                    &LineStrips2D::new([strip])
                        .with_colors([color])
                        .with_radii([Radius::new_ui_points(0.5)]),
                );
            } else {
                let _ = rec.log(
                    format!("{root}/{p}/plot/{leaf}"),
                    &LineStrips2D::new([strip])
                        .with_colors([color])
                        .with_radii([Radius::new_ui_points(1.0)]),
                );
            }
        }
    }

    /// Updates the display transform, range box and tick labels of plot `{root}/{p}` if the new
    /// data leave the current range.
    fn update_scale(
        &mut self,
        rec: &RecordingStream,
        root: &str,
        name: &str,
        p: &str,
        x: Option<(f64, f64)>,
        v: Option<(f64, f64)>,
    ) {
        let (Some(x), Some(v)) = (x, v) else {
            return;
        };
        let key = format!("{root}/{p}");
        let current = self.scales.get(&key).copied();
        let Some(next) = PlotScale::updated(current, x, v) else {
            return;
        };
        self.scales.insert(key.clone(), next);
        let s = next.s() as f32;
        let _ = rec.log(
            format!("{key}/plot"),
            &Transform3D::from_scale([1.0f32, -s, 1.0]),
        );
        let (x0, x1) = (next.x.0 as f32, next.x.1 as f32);
        let (v0, v1) = (next.v.0 as f32, next.v.1 as f32);
        let mut strips = vec![vec![[x0, v0], [x1, v0], [x1, v1], [x0, v1], [x0, v0]]];
        if next.v.0 < 0.0 && next.v.1 > 0.0 {
            strips.push(vec![[x0, 0.0], [x1, 0.0]]);
        }
        let _ = rec.log(
            format!("{key}/plot/frame"),
            &LineStrips2D::new(strips)
                .with_colors([FRAME_RGBA])
                .with_radii([Radius::new_ui_points(0.5)]),
        );
        let _ = rec.log(
            format!("{key}/plot/ticks"),
            &Points2D::new([[x0, v1], [x0, v0], [x1, v0]])
                .with_labels([
                    format!("{name} {}", fmt_num(next.v.1)),
                    fmt_num(next.v.0),
                    format!("x {}", fmt_num(next.x.1)),
                ])
                .with_colors([FRAME_RGBA])
                .with_radii([Radius::new_ui_points(1.0)]),
        );
    }

    /// The plane, by tiles (`tiles`) shared by every field: a tile is logged only with what
    /// changed since it was last logged (its positions and radius, and each field's colours and
    /// values), in one row. The colour bar of each field comes every frame.
    fn log_plane(
        &mut self,
        rec: &RecordingStream,
        frame: &ParticleFrame,
        y: &[f64],
        boundary: &[bool],
    ) {
        let n = frame.x.len();
        let flat = interleave(&frame.x, y);
        let xr = finite_range(frame.x.iter().copied()).unwrap_or((0.0, 1.0));
        let yr = finite_range(y.iter().copied()).unwrap_or((0.0, 1.0));
        let (w, h) = ((xr.1 - xr.0).max(1e-12), (yr.1 - yr.0).max(1e-12));
        let radius = (0.5 * (w * h / n.max(1) as f64).sqrt()) as f32;
        let tiling = match self.tiling.take() {
            Some(t) if t.n == n => t,
            old => {
                // Another particle count: the old tiles go, so none is shown twice.
                if old.is_some() {
                    let _ = rec.log(PARTICLES, &Clear::recursive());
                }
                let t = Tiling::new(&frame.x, y);
                self.new_tiles = Some(t.tiles.iter().map(|(name, _)| name.clone()).collect());
                self.logged.clear();
                t
            }
        };
        if self.every_tile || self.logged.len() != tiling.tiles.len() {
            self.logged = std::iter::repeat_with(Logged::default)
                .take(tiling.tiles.len())
                .collect();
        }
        // Each field's colour range, colours and values (`None`: not in this frame).
        let mut planes = Vec::with_capacity(self.fields.len());
        for (name, _) in self.fields.clone() {
            planes.push(self.checked_field(rec, frame, &name, n).map(|values| {
                let (range, colors) = plane_colors(values, boundary);
                let values: Vec<f32> = values.iter().map(|v| *v as f32).collect();
                (range, colors, values)
            }));
        }
        for ((tile, members), last) in tiling.tiles.iter().zip(self.logged.iter_mut()) {
            let mut batches = Vec::new();
            push_changed(
                &mut batches,
                &mut last.positions,
                gather_pairs(&flat, members),
                vec2_array,
                &Points2D::descriptor_positions(),
            );
            if last.radius.map(f32::to_bits) != Some(radius.to_bits())
                && let Some(radii) = Points2D::update_fields()
                    .with_radii([Radius::new_scene_units(radius)])
                    .radii
            {
                batches.push(radii);
                last.radius = Some(radius);
            }
            last.colors.resize_with(planes.len(), Vec::new);
            last.values.resize_with(planes.len(), Vec::new);
            for (k, plane) in planes.iter().enumerate() {
                let Some((_, colors, values)) = plane else {
                    continue;
                };
                let (colors_descr, values_descr) = &self.plane_components[k];
                push_changed(
                    &mut batches,
                    &mut last.colors[k],
                    gather(colors, members),
                    |c| Arc::new(UInt32Array::from(c)),
                    colors_descr,
                );
                push_changed(
                    &mut batches,
                    &mut last.values[k],
                    gather(values, members),
                    |v| Arc::new(Float32Array::from(v)),
                    values_descr,
                );
            }
            if !batches.is_empty() {
                let _ = rec.log_serialized_batches(format!("{PARTICLES}/{tile}"), false, batches);
            }
        }
        for ((name, p), plane) in self.fields.iter().zip(&planes) {
            if let Some((range, _, _)) = plane {
                self.log_colorbar(rec, p, name, xr, yr, *range);
            }
        }
        self.tiling = Some(tiling);
    }

    /// A vertical colour bar right of the domain, labelled with the frame's range.
    fn log_colorbar(
        &self,
        rec: &RecordingStream,
        p: &str,
        name: &str,
        xr: (f64, f64),
        yr: (f64, f64),
        (lo, hi): (f64, f64),
    ) {
        const SEGMENTS: usize = 32;
        let w = (xr.1 - xr.0).max(yr.1 - yr.0).max(1e-12);
        let xc = (xr.1 + 0.06 * w) as f32;
        let mut strips = Vec::with_capacity(SEGMENTS);
        let mut colors = Vec::with_capacity(SEGMENTS);
        for k in 0..SEGMENTS {
            let a = yr.0 + (yr.1 - yr.0) * k as f64 / SEGMENTS as f64;
            let b = yr.0 + (yr.1 - yr.0) * (k + 1) as f64 / SEGMENTS as f64;
            strips.push(vec![[xc, a as f32], [xc, b as f32]]);
            let mid = (k as f64 + 0.5) / SEGMENTS as f64;
            colors.push(colormap(lo + (hi - lo) * mid, lo, hi));
        }
        let _ = rec.log(
            format!("plane/{p}/xy/colorbar"),
            &LineStrips2D::new(strips)
                .with_colors(colors)
                .with_radii([Radius::new_scene_units((0.015 * w) as f32)]),
        );
        let xl = (xr.1 + 0.09 * w) as f32;
        let _ = rec.log(
            format!("plane/{p}/xy/colorbar_labels"),
            &Points2D::new([[xl, yr.1 as f32], [xl, yr.0 as f32]])
                .with_labels([
                    format!("{name} max {}", fmt_num(hi)),
                    format!("min {}", fmt_num(lo)),
                ])
                .with_colors([FRAME_RGBA])
                .with_radii([Radius::new_ui_points(1.0)]),
        );
    }
}

/// If `now` differs (bitwise) from `last`: pushes it onto `batches` as `descr` (its Arrow array
/// made by `array`) and keeps it as `last`.
fn push_changed<T: Copy + ToBits>(
    batches: &mut Vec<SerializedComponentBatch>,
    last: &mut Vec<T>,
    now: Vec<T>,
    array: impl FnOnce(Vec<T>) -> ArrayRef,
    descr: &ComponentDescriptor,
) {
    if !same_bits(last, &now) {
        batches.push(SerializedComponentBatch::new(
            array(now.clone()),
            descr.clone(),
        ));
        *last = now;
    }
}

/// The colour range of a 2D field (its fluid particles' finite values) and every particle's
/// colour on it.
pub(super) fn plane_colors(values: &[f64], boundary: &[bool]) -> ((f64, f64), Vec<u32>) {
    let (lo, hi) = fluid_range(values, boundary)
        .or_else(|| finite_range(values.iter().copied()))
        .unwrap_or((0.0, 1.0));
    ((lo, hi), colormap_all(values, boundary, lo, hi))
}

fn string_array(s: &str) -> ArrayRef {
    Arc::new(rerun::external::arrow::array::StringArray::from(vec![s]))
}
