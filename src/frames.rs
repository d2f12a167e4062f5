//! Turning a snapshot into what the outside sees: a recording frame (every particle), its
//! metrics (errors, drift, speed), and the small view the terminal draws. Shared by the TUI's
//! solver thread and headless recording, so both record the same thing.

use crate::recording::{ExactProfile, Metrics, ParticleFrame, RunInfo};
use crate::sph::{AnySimulation, Snapshot};
use crate::validation::{self, Exact, FIELDS};
use crate::worker::View;

/// Points of the exact solution drawn as a line.
const EXACT_POINTS: usize = 801;
/// Side of the 2D density raster sent to the terminal.
const RASTER: usize = 96;

/// The fields a recording plots. In 2D each plotted field repeats every position (about
/// 0.55 MB a frame at 90,000 particles), so only five are plotted there (`active`: 1 where a
/// fluid particle took work in the last step, `sph::activity`).
pub fn frame_fields(dim: usize) -> Vec<String> {
    let f: &[&str] = if dim == 1 {
        &["rho", "u", "p", "e", "n_minus_nsum"]
    } else {
        &["rho", "p", "e", "n_minus_nsum", "active"]
    };
    f.iter().map(|s| s.to_string()).collect()
}

/// What a recording of a case (with its current parameters) is called and shows.
pub fn run_info(case: &crate::case::Case) -> RunInfo {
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
        fields: frame_fields(case.dim as usize),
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

/// L1 errors of rho, u, p, e (scaled by each field's maximum when `scaled`) and whether the
/// comparison is still valid.
pub fn l1_errors(s: &Snapshot, exact: &Exact, dx: f64, scaled: bool) -> ([f64; 4], bool) {
    let rep = validation::compare(s, exact, dx);
    let mut out = [f64::NAN; 4];
    for (k, f) in FIELDS.iter().enumerate() {
        out[k] = rep.l1(f, scaled).unwrap_or(f64::NAN);
    }
    (out, rep.valid)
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
    let (w, h) = (RASTER, RASTER);
    let mut sum = vec![0.0; w * h];
    let mut count = vec![0u32; w * h];
    for i in 0..s.len() {
        let cx = (((s.x[i] - x0) / (x1 - x0)) * w as f64)
            .floor()
            .clamp(0.0, (w - 1) as f64) as usize;
        let cy = (((s.y[i] - y0) / (y1 - y0)) * h as f64)
            .floor()
            .clamp(0.0, (h - 1) as f64) as usize;
        sum[cy * w + cx] += s.rho[i];
        count[cy * w + cx] += 1;
    }
    let rho = sum
        .iter()
        .zip(&count)
        .map(|(s, &c)| if c > 0 { s / c as f64 } else { f64::NAN })
        .collect();
    let idx = axis_indices(s, dx);
    let pick = |v: &Vec<f64>| idx.iter().map(|&i| v[i]).collect::<Vec<f64>>();
    View::Plane {
        width: w,
        height: h,
        x_range: (x0, x1),
        y_range: (y0, y1),
        rho,
        axis_x: pick(&s.x),
        axis_fields: [pick(&s.rho), pick(&s.u), pick(&s.p), pick(&s.e)],
    }
}

/// Records a headless run: frames at the case's cadence, metrics with each, the end state.
pub struct RecordObserver {
    pub recorder: crate::recording::Recorder,
    dx: f64,
    scaled: bool,
    every_steps: u64,
    every: std::time::Duration,
    last: Option<(u64, std::time::Instant)>,
    started: std::time::Instant,
}

impl RecordObserver {
    pub fn new(recorder: crate::recording::Recorder, case: &crate::case::Case) -> RecordObserver {
        RecordObserver {
            recorder,
            dx: case.dx(),
            scaled: case.validate.scaled,
            every_steps: case.output.frame_every_steps as u64,
            every: std::time::Duration::from_millis(case.output.frame_every_ms as u64),
            last: None,
            started: std::time::Instant::now(),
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
    }
}

impl crate::headless::Observer for RecordObserver {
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
        status: crate::headless::Status,
        message: &str,
    ) {
        if self.last.is_none_or(|(s, _)| s < sim.steps()) {
            self.frame(sim, exact);
        }
        let level = match status {
            crate::headless::Status::Finished => crate::recording::Level::Info,
            crate::headless::Status::Interrupted => crate::recording::Level::Warn,
            crate::headless::Status::BlowUp => crate::recording::Level::Error,
        };
        self.recorder
            .text(sim.steps(), sim.time(), level, message.to_string());
    }
}
