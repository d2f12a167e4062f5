//! The viewer layout sent with each recording.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use rerun::blueprint::{
    Blueprint, ContainerLike, Grid, Horizontal, Spatial2DView, Tabs, TextLogView, TimePanel,
    TimeSeriesView, Vertical, VisualizableArchetype as _, VisualizerComponentMapping,
};
use rerun::external::re_log_types::BlueprintActivationCommand;
use rerun::log::LogMsg;
use rerun::sink::{CallbackSink, LogSink};
use rerun::{Points2D, StoreKind};

use super::encode::{PARTICLES, field_colors, sanitize};
use super::{RecordingError, RunInfo};

/// A layout as the messages that carry it.
#[derive(Clone)]
pub(super) struct Messages {
    pub msgs: Vec<LogMsg>,
    pub activation: BlueprintActivationCommand,
}

/// The blueprint of `info`'s layout as messages, for `RecordingStream::send_blueprint`, with
/// `tiles` the names of the 2D tile entities (under [`PARTICLES`]) each field's view maps its
/// colours onto. Made once per layout and application: the SDK turns a `Blueprint` into messages on a recording
/// stream of its own whose memory sink holds that same stream, so that stream and its two
/// threads are never freed (0.36.3: two threads and their memory lost with every
/// `with_blueprint`, seen as 400 threads after 200 restarts).
pub(super) fn messages(
    info: &RunInfo,
    app_id: &str,
    tiles: &[String],
) -> Result<Messages, RecordingError> {
    static MADE: OnceLock<Mutex<HashMap<String, Messages>>> = OnceLock::new();
    let key = format!(
        "{app_id} {} {} {:?} {tiles:?}",
        info.dim, info.has_exact, info.fields
    );
    let made = MADE.get_or_init(Default::default);
    if let Some(m) = made.lock().unwrap_or_else(|e| e.into_inner()).get(&key) {
        return Ok(m.clone());
    }
    let got: Arc<Mutex<Vec<LogMsg>>> = Arc::default();
    let sink = {
        let got = got.clone();
        CallbackSink::new(move |msgs: &[LogMsg]| {
            got.lock()
                .unwrap_or_else(|e| e.into_inner())
                .extend_from_slice(msgs)
        })
    };
    let rerun_err = |e: &dyn std::fmt::Display| RecordingError::Rerun(e.to_string());
    let app = rerun::ApplicationId::try_new(app_id.to_owned()).map_err(|e| rerun_err(&e))?;
    let rec = rerun::RecordingStreamBuilder::new(app)
        .enabled(true)
        .with_blueprint(build(info, tiles))
        .set_sinks(vec![Box::new(sink) as Box<dyn LogSink>])
        .map_err(|e| rerun_err(&e))?;
    rec.flush_blocking().map_err(|e| rerun_err(&e))?;
    drop(rec);
    let mut msgs = Vec::new();
    let mut activation = None;
    for m in std::mem::take(&mut *got.lock().unwrap_or_else(|e| e.into_inner())) {
        match m {
            LogMsg::BlueprintActivationCommand(cmd) => activation = Some(cmd),
            m if m.store_id().kind() == StoreKind::Blueprint => msgs.push(m),
            _ => {}
        }
    }
    let activation = activation
        .ok_or_else(|| RecordingError::Rerun("the blueprint was not activated".to_owned()))?;
    let m = Messages { msgs, activation };
    made.lock()
        .unwrap_or_else(|e| e.into_inner())
        .insert(key, m.clone());
    Ok(m)
}

/// Field views (left) and diagnostics (right):
///
/// * 1D: a grid with one Spatial2D view per field (`fields/{f}`: particles at `(x, value)` and
///   the exact solution as a line).
/// * 2D: tabs with one Spatial2D view of the plane per field (first: the first field, e.g.
///   rho), above tabs with the values along the x semi-axis (`axis/{f}`). The view of field `f`
///   has its origin at `plane/{f}` (its colour bar) and takes in the tiles of particles shared
///   by every field (under [`PARTICLES`]), with an override per tile that makes the `Points2D`
///   visualizer take its colours from `f`'s (a visualizer component mapping, which Rerun 0.36
///   marks unstable: its stored form may change in a later release).
/// * Both: time series of the L1 errors (if there is an exact solution), of the conservation
///   drift, of steps/s, of dt and of the fraction of fluid particles that took work, and the
///   text log. The time panel follows `step`.
fn build(info: &RunInfo, tiles: &[String]) -> Blueprint {
    let mut names: Vec<(String, String)> = Vec::new();
    for f in &info.fields {
        let p = sanitize(f);
        if !names.iter().any(|(_, q)| *q == p) {
            names.push((f.clone(), p));
        }
    }

    let main: ContainerLike = if info.dim >= 2 {
        let planes: Vec<ContainerLike> = names
            .iter()
            .map(|(f, p)| {
                let colors = || {
                    Points2D::update_fields().visualizer().with_mappings([
                        VisualizerComponentMapping::new_source_component(
                            Points2D::descriptor_colors().component,
                            field_colors(p).as_str(),
                        )
                        .into(),
                    ])
                };
                let view = Spatial2DView::new(format!("{f} (plane)"))
                    .with_origin(format!("/plane/{p}"))
                    .with_contents(["+ $origin/**".to_owned(), format!("+ /{PARTICLES}/**")]);
                tiles
                    .iter()
                    .fold(view, |view, tile| {
                        view.with_override(format!("/{PARTICLES}/{tile}"), colors())
                    })
                    .into()
            })
            .collect();
        let axes: Vec<ContainerLike> = names
            .iter()
            .map(|(f, p)| {
                Spatial2DView::new(format!("{f} along +x"))
                    .with_origin(format!("/axis/{p}"))
                    .into()
            })
            .collect();
        Vertical::new([
            Tabs::new(planes).with_name("plane").into(),
            Tabs::new(axes).with_name("x semi-axis").into(),
        ])
        .with_row_shares([2.0, 1.0])
        .into()
    } else {
        let views: Vec<ContainerLike> = names
            .iter()
            .map(|(f, p)| {
                Spatial2DView::new(f.as_str())
                    .with_origin(format!("/fields/{p}"))
                    .into()
            })
            .collect();
        Grid::new(views).with_name("fields").into()
    };

    let mut side: Vec<ContainerLike> = Vec::new();
    if info.has_exact {
        side.push(
            TimeSeriesView::new("L1 error")
                .with_origin("/metrics/l1")
                .into(),
        );
    }
    side.push(
        TimeSeriesView::new("conservation drift")
            .with_origin("/metrics/drift")
            .into(),
    );
    side.push(
        Horizontal::new([
            TimeSeriesView::new("steps/s")
                .with_origin("/metrics/perf/steps_per_s")
                .into(),
            TimeSeriesView::new("dt")
                .with_origin("/metrics/perf/dt")
                .into(),
            TimeSeriesView::new("active fraction")
                .with_origin("/metrics/perf/active_fraction")
                .into(),
        ])
        .with_name("performance")
        .into(),
    );
    side.push(TextLogView::new("log").with_origin("/log").into());

    Blueprint::new(
        Horizontal::new([main, Vertical::new(side).into()]).with_column_shares([2.5, 1.0]),
    )
    .with_time_panel(TimePanel::new().with_timeline("step"))
    .with_auto_views(false)
}
