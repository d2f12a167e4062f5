//! The viewer layout sent with each recording.

use rerun::blueprint::{
    Blueprint, ContainerLike, Grid, Horizontal, Spatial2DView, Tabs, TextLogView, TimePanel,
    TimeSeriesView, Vertical,
};

use super::RunInfo;
use super::encode::sanitize;

/// Field views (left) and diagnostics (right):
///
/// * 1D: a grid with one Spatial2D view per field (`fields/{f}`: particles at `(x, value)` and
///   the exact solution as a line).
/// * 2D: tabs with one Spatial2D view of the plane per field (`plane/{f}`, first: the first
///   field, e.g. rho), above tabs with the values along the x semi-axis (`axis/{f}`).
/// * Both: time series of the L1 errors (if there is an exact solution), of the conservation
///   drift, of steps/s and of dt, and the text log. The time panel follows `step`.
pub(super) fn build(info: &RunInfo) -> Blueprint {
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
                Spatial2DView::new(format!("{f} (plane)"))
                    .with_origin(format!("/plane/{p}"))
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
