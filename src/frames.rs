//! Turning a snapshot into what the outside sees: a recording frame (every particle), its
//! metrics (errors, drift, speed), and the small view the terminal draws. Shared by the TUI's
//! solver thread and headless recording, so both record the same thing.

use crate::case::Case;
use crate::recording::{ExactProfile, Metrics, ParticleFrame, RecordingOutcome, RunInfo};
use crate::sph::{AnySimulation, Snapshot};
use crate::status::View;
use crate::validation::{self, Exact, FIELDS};

/// Points of the exact solution drawn as a line.
const EXACT_POINTS: usize = 801;
/// Side of the 2D density raster sent to the terminal.
const RASTER: usize = 96;

/// Every field a frame carries (what `[output] fields` may name).
pub fn available_fields(dim: usize) -> &'static [&'static str] {
    if dim == 1 {
        &["rho", "n", "u", "p", "e", "n_minus_nsum"]
    } else {
        &["rho", "n", "u", "v", "p", "e", "n_minus_nsum", "active"]
    }
}

/// The fields a recording plots by default. In 2D each plotted field repeats the positions of
/// the tiles it logs (about 0.55 MB a frame at 90,000 particles when all are), so only five are
/// plotted there (`active`: 1 where a fluid particle took work in the last step,
/// `sph::activity`).
pub fn frame_fields(dim: usize) -> Vec<String> {
    let f: &[&str] = if dim == 1 {
        &["rho", "u", "p", "e", "n_minus_nsum"]
    } else {
        &["rho", "p", "e", "n_minus_nsum", "active"]
    };
    f.iter().map(|s| s.to_string()).collect()
}

/// What a recording of a case (with its current parameters) is called and shows.
pub fn run_info(case: &Case) -> RunInfo {
    RunInfo {
        app_id: "sphview".into(),
        case_name: case.name.clone(),
        params_label: format!(
            "{} res={} eta={}",
            case.params().label(),
            case.resolution.per_unit_length,
            case.kernel.eta
        ),
        dim: case.dim,
        has_exact: case.reference.kind == crate::case::ReferenceKind::Exact,
        fields: case
            .output
            .fields
            .clone()
            .unwrap_or_else(|| frame_fields(case.dim as usize)),
    }
}

fn exact_profile(exact: &Exact, t: f64) -> ExactProfile {
    let (x, f) = exact.profile(t, EXACT_POINTS);
    ExactProfile {
        x,
        fields: FIELDS
            .iter()
            .zip(f)
            .map(|(n, v)| (n.to_string(), v))
            .collect(),
    }
}

/// Fluid particles of the lattice row on or just above the positive x semi-axis
/// (`0 <= y < dx`: the row at `y = dx/2` of a lattice laid from a corner, or `y = 0` of one
/// centred on the origin), sorted by x.
pub fn axis_indices(s: &Snapshot, dx: f64) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..s.len())
        .filter(|&i| {
            !s.boundary[i] && s.x[i] >= 0.0 && s.y[i] >= -1e-9 * dx && s.y[i] < dx * (1.0 - 1e-9)
        })
        .collect();
    idx.sort_by(|&a, &b| s.x[a].total_cmp(&s.x[b]));
    idx
}

/// A recording frame of every particle.
pub fn particle_frame(s: &Snapshot, exact: Option<&Exact>, dx: f64) -> ParticleFrame {
    let two = s.dim > 1;
    let diff: Vec<f64> = s.n.iter().zip(&s.n_sum).map(|(a, b)| a - b).collect();
    let mut fields = vec![
        ("rho".to_string(), s.rho.clone()),
        ("n".to_string(), s.n.clone()),
        ("u".to_string(), s.u.clone()),
    ];
    if two {
        fields.push(("v".to_string(), s.v.clone()));
    }
    fields.push(("p".to_string(), s.p.clone()));
    fields.push(("e".to_string(), s.e.clone()));
    fields.push(("n_minus_nsum".to_string(), diff));
    // 1 where a fluid particle took work in the last step (`sph::activity`).
    let active = s.active.iter().map(|&a| f64::from(u8::from(a))).collect();
    fields.push(("active".to_string(), active));
    let axis_profile = two.then(|| {
        let idx = axis_indices(s, dx);
        ExactProfile {
            x: idx.iter().map(|&i| s.x[i]).collect(),
            fields: [("rho", &s.rho), ("u", &s.u), ("p", &s.p), ("e", &s.e)]
                .iter()
                .map(|(n, v)| (n.to_string(), idx.iter().map(|&i| v[i]).collect()))
                .collect(),
        }
    });
    ParticleFrame {
        step: s.step,
        t: s.t,
        x: s.x.clone(),
        y: two.then(|| s.y.clone()),
        fields,
        boundary: s.boundary.clone(),
        phase: s.phase.clone(),
        exact: exact.map(|e| exact_profile(e, s.t)),
        axis_profile,
    }
}

/// What the UI shows of a comparison with the exact solution.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Errors {
    /// L1 of rho, u, p, e (scaled by each field's maximum when asked).
    pub l1: [f64; 4],
    /// False once a wave has reached a domain end.
    pub valid: bool,
    /// Shock offsets by side, and the contact's, in lattice spacings.
    pub shocks: Vec<(String, f64)>,
    pub contact: Option<f64>,
}

/// The errors of a snapshot against the exact solution.
pub fn errors(s: &Snapshot, exact: &Exact, dx: f64, scaled: bool) -> Errors {
    let rep = validation::compare(s, exact, dx);
    let mut l1 = [f64::NAN; 4];
    for (k, f) in FIELDS.iter().enumerate() {
        l1[k] = rep.l1(f, scaled).unwrap_or(f64::NAN);
    }
    Errors {
        l1,
        valid: rep.valid,
        shocks: rep.shocks,
        contact: rep.contact,
    }
}

/// L1 errors of rho, u, p, e (scaled by each field's maximum when `scaled`) and whether the
/// comparison is still valid.
pub fn l1_errors(s: &Snapshot, exact: &Exact, dx: f64, scaled: bool) -> ([f64; 4], bool) {
    let e = errors(s, exact, dx, scaled);
    (e.l1, e.valid)
}

/// The scalar series of a recording.
pub fn metrics(sim: &AnySimulation, l1: Option<[f64; 4]>, steps_per_s: f64) -> Metrics {
    let d = sim.drift();
    Metrics {
        step: sim.steps(),
        t: sim.time(),
        dt: sim.dt_next(),
        steps_per_s,
        active_fraction: sim.active() as f64 / sim.fluid().max(1) as f64,
        active_particles: sim.active() as u64,
        l1: l1
            .map(|v| {
                FIELDS
                    .iter()
                    .zip(v)
                    .map(|(f, x)| (f.to_string(), x))
                    .collect()
            })
            .unwrap_or_default(),
        drift: vec![
            ("mass".into(), d.mass),
            ("momentum".into(), d.momentum),
            ("energy".into(), d.energy),
        ],
    }
}

/// The small picture the terminal draws.
pub fn view(s: &Snapshot, exact: Option<&Exact>, dx: f64) -> View {
    if s.dim == 1 {
        let mut idx: Vec<usize> = (0..s.len()).filter(|&i| !s.boundary[i]).collect();
        idx.sort_by(|&a, &b| s.x[a].total_cmp(&s.x[b]));
        let pick = |v: &Vec<f64>| idx.iter().map(|&i| v[i]).collect::<Vec<f64>>();
        let (exact_x, exact_f) = match exact {
            Some(e) => {
                let (x, f) = e.profile(s.t, 401);
                (x, Some(f))
            }
            None => (Vec::new(), None),
        };
        return View::Profiles {
            x: pick(&s.x),
            fields: [pick(&s.rho), pick(&s.u), pick(&s.p), pick(&s.e)],
            exact_x,
            exact: exact_f,
        };
    }
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for i in 0..s.len() {
        x0 = x0.min(s.x[i]);
        x1 = x1.max(s.x[i]);
        y0 = y0.min(s.y[i]);
        y1 = y1.max(s.y[i]);
    }
    if !(x1 > x0 && y1 > y0) {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let rho = raster(s, (x0, x1), (y0, y1), RASTER, RASTER);
    let idx = axis_indices(s, dx);
    let pick = |v: &Vec<f64>| idx.iter().map(|&i| v[i]).collect::<Vec<f64>>();
    View::Plane {
        width: RASTER,
        height: RASTER,
        x_range: (x0, x1),
        y_range: (y0, y1),
        rho,
        axis_x: pick(&s.x),
        axis_fields: [pick(&s.rho), pick(&s.u), pick(&s.p), pick(&s.e)],
    }
}

/// Density on a `w x h` raster over `[x0, x1] x [y0, y1]` (row-major, `y` up): the mean of
/// the particles in each bin, and in a bin no particle falls in (a lattice coarser than the
/// raster, a cavity) the density of the particle nearest the bin's centre, so the map has no
/// holes. NaN only when there are no particles.
pub fn raster(
    s: &Snapshot,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    w: usize,
    h: usize,
) -> Vec<f64> {
    let (bw, bh) = ((x1 - x0) / w as f64, (y1 - y0) / h as f64);
    let bin = |i: usize| {
        let cx = ((s.x[i] - x0) / bw).floor().clamp(0.0, (w - 1) as f64) as usize;
        let cy = ((s.y[i] - y0) / bh).floor().clamp(0.0, (h - 1) as f64) as usize;
        cy * w + cx
    };
    // The particles of each bin, contiguous (a counting sort by bin).
    let mut start = vec![0usize; w * h + 1];
    let bins: Vec<usize> = (0..s.len()).map(bin).collect();
    for &b in &bins {
        start[b + 1] += 1;
    }
    for k in 0..w * h {
        start[k + 1] += start[k];
    }
    let mut fill = start.clone();
    let mut order = vec![0usize; s.len()];
    for (i, &b) in bins.iter().enumerate() {
        order[fill[b]] = i;
        fill[b] += 1;
    }
    let members = |b: usize| &order[start[b]..start[b + 1]];
    let mut rho = vec![f64::NAN; w * h];
    for (b, r) in rho.iter_mut().enumerate() {
        let m = members(b);
        if !m.is_empty() {
            *r = m.iter().map(|&i| s.rho[i]).sum::<f64>() / m.len() as f64;
        }
    }
    if s.is_empty() {
        return rho;
    }
    for b in 0..w * h {
        if rho[b].is_finite() || !members(b).is_empty() {
            continue;
        }
        let (bx, by) = (b % w, b / w);
        let (cx, cy) = (x0 + (bx as f64 + 0.5) * bw, y0 + (by as f64 + 0.5) * bh);
        let mut best = (f64::INFINITY, f64::NAN);
        // Rings of bins around this one; a particle in ring r is at least (r - 1/2) bins away.
        for r in 1..w.max(h) {
            if best.0.is_finite() && ((r as f64 - 0.5) * bw.min(bh)).powi(2) > best.0 {
                break;
            }
            let (lo_x, hi_x) = (bx.saturating_sub(r), (bx + r).min(w - 1));
            let (lo_y, hi_y) = (by.saturating_sub(r), (by + r).min(h - 1));
            for y in lo_y..=hi_y {
                for x in lo_x..=hi_x {
                    if x.abs_diff(bx) != r && y.abs_diff(by) != r {
                        continue;
                    }
                    for &i in members(y * w + x) {
                        let d = (s.x[i] - cx).powi(2) + (s.y[i] - cy).powi(2);
                        if d < best.0 {
                            best = (d, s.rho[i]);
                        }
                    }
                }
            }
        }
        rho[b] = best.1;
    }
    rho
}

/// Records a headless run: frames at the case's cadence, metrics with each, the end state.
/// Sink errors are printed as they happen; the recording is closed before the outputs are
/// written, so that `summary.json` says how it came out.
pub struct RecordObserver {
    pub recorder: crate::recording::Recorder,
    /// How the recording came out, once closed.
    pub outcome: Option<RecordingOutcome>,
    case: Case,
    dx: f64,
    scaled: bool,
    every_steps: u64,
    every: std::time::Duration,
    last: Option<(u64, std::time::Instant)>,
    started: std::time::Instant,
    watch: FitWatch,
}

impl RecordObserver {
    pub fn new(recorder: crate::recording::Recorder, case: &Case) -> RecordObserver {
        RecordObserver {
            recorder,
            outcome: None,
            case: case.clone(),
            dx: case.dx(),
            scaled: case.validate.scaled,
            every_steps: case.output.frame_every_steps as u64,
            every: std::time::Duration::from_millis(case.output.frame_every_ms as u64),
            last: None,
            started: std::time::Instant::now(),
            watch: FitWatch::default(),
        }
    }

    fn frame(&mut self, sim: &mut AnySimulation, exact: Option<&Exact>) {
        let snap = sim.snapshot();
        self.recorder
            .try_frame(particle_frame(&snap, exact, self.dx));
        let l1 = exact.map(|e| l1_errors(&snap, e, self.dx, self.scaled).0);
        let speed = sim.steps() as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
        self.recorder.metrics(metrics(sim, l1, speed));
        self.last = Some((sim.steps(), std::time::Instant::now()));
        for e in self.recorder.take_errors() {
            eprintln!("error: {e}; the run goes on");
        }
        if self.recorder.error().is_none()
            && let Some(w) = self.watch.after_frame(
                sim.time(),
                sim.t_end(),
                self.recorder.files().last().map(|p| p.as_path()),
            )
        {
            eprintln!("warning: {w}");
        }
    }
}

impl crate::status::Observer for RecordObserver {
    fn on_start(&mut self, sim: &AnySimulation) {
        if let Some(w) = preflight(
            &self.case,
            sim.len(),
            sim.time(),
            sim.dt_next(),
            self.recorder.files(),
        ) {
            eprintln!("warning: {w}");
        }
    }

    fn on_step(&mut self, sim: &mut AnySimulation, exact: Option<&Exact>) {
        let due = match self.last {
            None => true,
            Some((s, at)) => sim.steps() - s >= self.every_steps && at.elapsed() >= self.every,
        };
        if due {
            self.frame(sim, exact);
        }
    }

    fn on_end(
        &mut self,
        sim: &mut AnySimulation,
        exact: Option<&Exact>,
        status: crate::status::Outcome,
        message: &str,
    ) {
        if self.last.is_none_or(|(s, _)| s < sim.steps()) {
            self.frame(sim, exact);
        }
        let level = match status {
            crate::status::Outcome::Finished => crate::recording::Level::Info,
            crate::status::Outcome::Interrupted => crate::recording::Level::Warn,
            crate::status::Outcome::BlowUp => crate::recording::Level::Error,
        };
        self.recorder
            .text(sim.steps(), sim.time(), level, message.to_string());
    }

    fn recording(&mut self) -> Option<RecordingOutcome> {
        let outcome = match self.recorder.close() {
            Ok(s) => s.outcome(),
            Err(e) => RecordingOutcome::not_started(e.to_string()),
        };
        self.outcome = Some(outcome.clone());
        Some(outcome)
    }
}

/// A headless run whose recording could not be started: nothing to record, but
/// `summary.json` says why.
pub struct FailedRecording(pub RecordingOutcome);

impl crate::status::Observer for FailedRecording {
    fn on_step(&mut self, _sim: &mut AnySimulation, _exact: Option<&Exact>) {}
    fn recording(&mut self) -> Option<RecordingOutcome> {
        Some(self.0.clone())
    }
}

// ---------------------------------------------------------------- will the recording fit?

/// Bytes an `.rrd` frame takes on disk per particle and plotted field (positions, colours and
/// values, LZ4-compressed), `[1D, 2D]`, and the bytes a frame takes whatever its particles
/// (exact profiles, axis plots, colour bars, metrics). Measured here: a frame's size (file size
/// over frames, a frame every 10 or 20 steps through the whole run) against its particles is a
/// line through the air-air tube at 416 and 1616 particles (32.7 and 72.7 kB, 5 fields) and the
/// chamber at 22,801 and 90,000 (0.65 and 2.49 MB, 4 fields). That was with every particle
/// in every frame. A 2D recording now logs its positions once for every field and a tile of the
/// plane only when something of it changed (`recording`): 2D is the bytes of a run whose tiles
/// all change at every frame, the worst case (the chamber at 15 per unit to t = 0.2: 1.10 MB for
/// 6 frames of about 10,400 particles and 4 fields, its layout included), and a run whose disturbance
/// covers part of the plane takes less (the chamber to t = 0.5 at 25 per unit: 0.6 of this, at
/// 50 per unit: a third).
pub const BYTES_PER_PARTICLE_FIELD: [f64; 2] = [6.7, 3.9];
/// See [`BYTES_PER_PARTICLE_FIELD`].
pub const BYTES_PER_FRAME: [f64; 2] = [19_000.0, 21_000.0];

/// What a run's recording should take on disk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SizeEstimate {
    pub particles: usize,
    pub frames: u64,
    pub fields: usize,
    pub bytes: f64,
}

/// The size of a run's recording from `t` on, at time step `dt`: particles x frames x bytes
/// per particle-frame. Frames are counted from `[output] frame_every_steps` alone (a run slower
/// than `frame_every_ms` a frame takes as many; a faster one, fewer).
pub fn estimate(case: &Case, particles: usize, t: f64, dt: f64) -> SizeEstimate {
    let dim = usize::from(case.dim >= 2);
    let steps = if dt > 0.0 && dt.is_finite() {
        ((case.time.t_end - t) / dt).ceil().clamp(0.0, 1e12)
    } else {
        0.0
    };
    let every = case.output.frame_every_steps.max(1) as f64;
    // The first frame, one per `every` steps, and the last.
    let frames = (steps / every).ceil() as u64 + 1;
    let fields = run_info(case).fields.len();
    let per_frame =
        particles as f64 * fields as f64 * BYTES_PER_PARTICLE_FIELD[dim] + BYTES_PER_FRAME[dim];
    SizeEstimate {
        particles,
        frames,
        fields,
        bytes: frames as f64 * per_frame,
    }
}

/// Room for a file on disk.
#[derive(Debug, Clone, PartialEq)]
pub struct Room {
    pub bytes: u64,
    /// What limits it, e.g. `the free space in runs`.
    pub what: String,
    /// A limit on each file's size (`ulimit -f`), not the space left on the disk.
    pub per_file: bool,
}

/// Room for a file at `path`: the free space of its folder (the nearest one that exists) to
/// unprivileged users, or this process's file size limit (`ulimit -f`) if that is less.
pub fn room_for(path: &std::path::Path) -> Option<Room> {
    let mut dir = path.parent().map(std::path::Path::to_path_buf);
    while let Some(d) = &dir {
        if d.as_os_str().is_empty() {
            dir = Some(".".into());
            break;
        }
        if d.is_dir() {
            break;
        }
        dir = d.parent().map(std::path::Path::to_path_buf);
    }
    let dir = dir.unwrap_or_else(|| ".".into());
    let c = std::ffi::CString::new(dir.as_os_str().as_encoded_bytes()).ok()?;
    // SAFETY: a valid C string and a zeroed struct for statvfs to fill.
    let free = unsafe {
        let mut st: libc::statvfs = std::mem::zeroed();
        (libc::statvfs(c.as_ptr(), &mut st) == 0).then(|| st.f_bavail as u64 * st.f_frsize as u64)
    };
    // SAFETY: getrlimit fills the struct it is given.
    let limit = unsafe {
        let mut rl: libc::rlimit = std::mem::zeroed();
        (libc::getrlimit(libc::RLIMIT_FSIZE, &mut rl) == 0 && rl.rlim_cur != libc::RLIM_INFINITY)
            .then_some(rl.rlim_cur as u64)
    };
    match (free, limit) {
        (_, Some(l)) if free.is_none_or(|f| l < f) => Some(Room {
            bytes: l,
            what: "the file size limit of this process (ulimit -f)".to_owned(),
            per_file: true,
        }),
        (Some(f), _) => Some(Room {
            bytes: f,
            what: format!("the free space in {}", dir.display()),
            per_file: false,
        }),
        _ => None,
    }
}

/// Watches a run's recording file as it grows, and warns once when, at the rate it has grown
/// so far, it will not fit: the pre-flight estimate takes the first time step, and a CFL step
/// can shrink several times as the flow speeds up.
#[derive(Debug, Default)]
pub struct FitWatch {
    start_t: Option<f64>,
    frames: u32,
    warned: bool,
}

impl FitWatch {
    /// After a frame at simulated time `t` of a run to `t_end` recorded to `file`.
    pub fn after_frame(
        &mut self,
        t: f64,
        t_end: f64,
        file: Option<&std::path::Path>,
    ) -> Option<String> {
        if self.warned {
            return None;
        }
        let t0 = *self.start_t.get_or_insert(t);
        self.frames += 1;
        let done = (t - t0) / (t_end - t0);
        if self.frames < 3 || !(0.05..1.0).contains(&done) {
            return None;
        }
        let file = file?;
        let bytes = std::fs::metadata(file).ok()?.len() as f64;
        let more = bytes * (1.0 - done) / done;
        let room = room_for(file)?;
        let left = if room.per_file {
            (room.bytes as f64 - bytes).max(0.0)
        } else {
            room.bytes as f64
        };
        if more <= left {
            return None;
        }
        self.warned = true;
        Some(format!(
            "at the rate so far the recording {} will not fit: {} written in {:.0} % of the run, \
             about {} more to come, but {} leaves {}. Record fewer frames ([output] \
             frame_every_steps) or fewer fields ([output] fields), or record elsewhere (--save)",
            file.display(),
            mb(bytes),
            done * 100.0,
            mb(more),
            room.what,
            mb(left)
        ))
    }
}

fn mb(bytes: f64) -> String {
    if bytes >= 1e9 {
        format!("{:.1} GB", bytes / 1e9)
    } else {
        format!("{:.1} MB", bytes / 1e6)
    }
}

/// A warning, before a run starts, when its recording to `files` will not fit, saying what to
/// change; `None` when it fits (or nothing can be told).
pub fn preflight(
    case: &Case,
    particles: usize,
    t: f64,
    dt: f64,
    files: &[std::path::PathBuf],
) -> Option<String> {
    let est = estimate(case, particles, t, dt);
    let file = files.last()?;
    let Room {
        bytes: room, what, ..
    } = room_for(file)?;
    if est.bytes <= room as f64 {
        return None;
    }
    let every = case.output.frame_every_steps;
    let factor = est.bytes / room.max(1) as f64;
    let fewer_frames = (every as f64 * factor * 1.25).ceil().min(1e6) as i64;
    let one_field = est.bytes / est.fields.max(1) as f64;
    let lighter = if est.fields > 1 {
        format!(
            ", or plot fewer fields ([output] fields = [\"rho\"] takes about {} of the {} \
             fields' {})",
            mb(one_field),
            est.fields,
            mb(est.bytes)
        )
    } else {
        String::new()
    };
    // A CFL step is counted at its first value, which it usually shrinks from as the flow
    // speeds up: the run may take more frames than that.
    let (least, at_first) = if case.time.dt.is_none() {
        ("at least ", " at the first time step")
    } else {
        ("", "")
    };
    Some(format!(
        "the recording {} will not fit: it should take {least}about {} ({} particles x {} frames{at_first} \
         x {} fields), but {what} is {}. Record fewer frames ([output] frame_every_steps = {every} \
         now; {fewer_frames} or more would fit{at_first}){lighter}, or record elsewhere (--save). The run goes \
         on; a failed write will be reported",
        file.display(),
        mb(est.bytes),
        est.particles,
        est.frames,
        est.fields,
        mb(room as f64)
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A lattice of `n x n` particles on the unit square, density `rho(x, y)`.
    fn lattice(n: usize, rho: impl Fn(f64, f64) -> f64) -> Snapshot {
        let mut s = Snapshot {
            dim: 2,
            ..Default::default()
        };
        for j in 0..n {
            for i in 0..n {
                let (x, y) = ((i as f64 + 0.5) / n as f64, (j as f64 + 0.5) / n as f64);
                s.x.push(x);
                s.y.push(y);
                s.rho.push(rho(x, y));
                s.boundary.push(false);
            }
        }
        s
    }

    #[test]
    fn a_lattice_coarser_than_the_raster_leaves_no_holes() {
        let s = lattice(10, |x, y| 1.0 + x + 10.0 * y);
        let r = raster(&s, (0.0, 1.0), (0.0, 1.0), 96, 96);
        assert_eq!(r.len(), 96 * 96);
        assert!(r.iter().all(|v| v.is_finite()), "a bin without a value");
        // Each bin holds the density of the particle nearest its centre.
        for (b, v) in r.iter().enumerate() {
            let (cx, cy) = (
                ((b % 96) as f64 + 0.5) / 96.0,
                ((b / 96) as f64 + 0.5) / 96.0,
            );
            let near = (0..s.len())
                .min_by(|&a, &c| {
                    let d = |i: usize| (s.x[i] - cx).powi(2) + (s.y[i] - cy).powi(2);
                    d(a).total_cmp(&d(c))
                })
                .unwrap();
            let d_near = (s.x[near] - cx).powi(2) + (s.y[near] - cy).powi(2);
            // Ties (a bin centre halfway between two particles) may take either.
            let ok = (0..s.len()).any(|i| {
                s.rho[i] == *v && ((s.x[i] - cx).powi(2) + (s.y[i] - cy).powi(2)) <= d_near + 1e-12
            });
            assert!(
                ok,
                "bin {b}: {v} is not the nearest particle's {}",
                s.rho[near]
            );
        }
    }

    #[test]
    fn bins_with_particles_keep_their_mean_and_a_cavity_is_filled() {
        // A fine lattice with a hole in the middle (a cavity).
        let mut s = lattice(192, |x, _| 1.0 + x);
        let keep: Vec<usize> = (0..s.len())
            .filter(|&i| (s.x[i] - 0.5).hypot(s.y[i] - 0.5) > 0.2)
            .collect();
        for f in [&mut s.x, &mut s.y, &mut s.rho] {
            *f = keep.iter().map(|&i| f[i]).collect();
        }
        s.boundary.truncate(keep.len());
        let r = raster(&s, (0.0, 1.0), (0.0, 1.0), 96, 96);
        assert!(r.iter().all(|v| v.is_finite()));
        // A corner bin holds 2 x 2 particles: their mean.
        let corner = [0, 1, 192, 193].iter().map(|&i| s.rho[i]).sum::<f64>() / 4.0;
        assert!((r[0] - corner).abs() < 1e-12, "{} against {corner}", r[0]);
        // The centre of the cavity takes the density of a particle on its rim.
        let centre = r[48 * 96 + 48];
        assert!(centre > 1.25 && centre < 1.75, "{centre}");
        assert!(
            raster(&Snapshot::default(), (0.0, 1.0), (0.0, 1.0), 4, 4)
                .iter()
                .all(|v| v.is_nan())
        );
    }
}
