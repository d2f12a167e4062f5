//! Reading a recording back with rerun's own decoder: what a colleague's viewer will find in
//! the file (recordings, blueprint, footer, entities and their frames).

use std::collections::{BTreeMap, BTreeSet};
use std::io::BufReader;
use std::path::Path;

use rerun::StoreKind;
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};

/// One entity of a recording.
#[derive(Debug, Default, Clone)]
pub struct EntityContents {
    /// Rows logged.
    pub rows: usize,
    /// Distinct values of the `step` timeline it was logged at.
    pub steps: BTreeSet<i64>,
}

/// What a `.rrd` file holds.
#[derive(Debug, Default, Clone)]
pub struct Contents {
    /// Distinct recording stores in the file.
    pub recordings: usize,
    /// Distinct blueprint stores in the file.
    pub blueprints: usize,
    /// A footer (manifest) was found: the file was closed properly.
    pub has_footer: bool,
    /// Every entity path of the recording store.
    pub entities: BTreeMap<String, EntityContents>,
    /// Every string logged under the text log entity `log`.
    pub log_lines: Vec<String>,
}

impl Contents {
    /// Number of distinct steps an entity was logged at (0 if absent).
    pub fn steps(&self, entity: &str) -> usize {
        self.entities.get(entity).map_or(0, |e| e.steps.len())
    }
}

/// Every string of a chunk's components (and of the fields of struct components).
pub(crate) fn strings_of(chunk: &Chunk, out: &mut Vec<String>) {
    use rerun::external::arrow::array::{Array, StringArray, StructArray};
    fn strings(array: &dyn Array, out: &mut Vec<String>) {
        if let Some(s) = array.as_any().downcast_ref::<StringArray>() {
            out.extend(s.iter().flatten().map(str::to_owned));
        } else if let Some(s) = array.as_any().downcast_ref::<StructArray>() {
            for column in s.columns() {
                strings(column.as_ref(), out);
            }
        }
    }
    for array in chunk.components().list_arrays() {
        strings(array.values().as_ref(), out);
    }
}

/// Decodes a whole `.rrd` file.
pub fn inspect(path: &Path) -> Result<Contents, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut it = DecoderApp::decode_lazy(BufReader::new(file));
    let mut out = Contents::default();
    // The SDK may announce a store more than once: count distinct stores.
    let mut stores: BTreeSet<(bool, String)> = BTreeSet::new();
    for msg in &mut it {
        match msg.map_err(|e| format!("{}: decode error: {e}", path.display()))? {
            LogMsg::SetStoreInfo(info) => {
                let id = &info.info.store_id;
                if stores.insert((id.kind() == StoreKind::Recording, format!("{id:?}"))) {
                    match id.kind() {
                        StoreKind::Recording => out.recordings += 1,
                        StoreKind::Blueprint => out.blueprints += 1,
                    }
                }
            }
            LogMsg::ArrowMsg(store_id, arrow) => {
                if store_id.kind() != StoreKind::Recording {
                    continue;
                }
                let chunk = Chunk::from_arrow_msg(&arrow)
                    .map_err(|e| format!("{}: bad chunk: {e}", path.display()))?;
                let entity = chunk.entity_path().to_string();
                if entity == "/log" {
                    strings_of(&chunk, &mut out.log_lines);
                }
                let e = out.entities.entry(entity).or_default();
                e.rows += chunk.num_rows();
                if let Some(col) = chunk.timelines().get(&"step".into()) {
                    e.steps.extend(col.times_raw().iter().copied());
                }
            }
            LogMsg::BlueprintActivationCommand(_) => {}
        }
    }
    out.has_footer = it.rrd_manifests().map(|m| !m.is_empty()).unwrap_or(false);
    Ok(out)
}

/// The points of one entity as a field's view shows them at some time (empty: never logged).
#[derive(Debug, Default, Clone, PartialEq)]
pub struct LatestPoints {
    /// `Points2D` positions.
    pub positions: Vec<[f32; 2]>,
    /// The field's colours, `0xRRGGBBAA` (what its view maps onto the points).
    pub colors: Vec<u32>,
    /// `Points2D` radii (one for all, as logged).
    pub radii: Vec<f32>,
    /// The raw field value of each point.
    pub values: Vec<f32>,
}

/// Latest-at on the `step` timeline, as Rerun's viewer resolves it for the view of field
/// `field` (its name as in the entity paths, e.g. `rho`): for every entity at or under
/// `prefix` (e.g. `/particles/xy`, the 2D tiles) that logged points, each of its positions and
/// radii and of `field`'s colours and values from the last row at or before `step` that holds
/// it (a static row counts as before every step; rows at one step in the order they were
/// logged). Clears are not applied.
pub fn latest_points(
    path: &Path,
    prefix: &str,
    field: &str,
    step: i64,
) -> Result<BTreeMap<String, LatestPoints>, String> {
    use rerun::external::arrow::array::ArrayRef;
    use rerun::external::arrow::array::{
        Array as _, FixedSizeListArray, Float32Array, UInt32Array,
    };
    use rerun::{ComponentIdentifier, Points2D};

    let comps: [ComponentIdentifier; 4] = [
        Points2D::descriptor_positions().component,
        super::encode::field_colors(field),
        Points2D::descriptor_radii().component,
        super::encode::field_values(field),
    ];
    let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    // Per entity and component: the (step, row id) of the row chosen so far, and its array.
    type Latest = [Option<((i64, rerun::log::RowId), ArrayRef)>; 4];
    let mut found: BTreeMap<String, Latest> = BTreeMap::new();
    for msg in DecoderApp::decode_lazy(BufReader::new(file)) {
        let LogMsg::ArrowMsg(store_id, arrow) =
            msg.map_err(|e| format!("{}: decode error: {e}", path.display()))?
        else {
            continue;
        };
        if store_id.kind() != StoreKind::Recording {
            continue;
        }
        let chunk = Chunk::from_arrow_msg(&arrow)
            .map_err(|e| format!("{}: bad chunk: {e}", path.display()))?;
        let entity = chunk.entity_path().to_string();
        if !(entity == prefix || entity.starts_with(&format!("{prefix}/"))) {
            continue;
        }
        let times: Vec<i64> = if chunk.is_static() {
            vec![i64::MIN; chunk.num_rows()]
        } else {
            match chunk.timelines().get(&"step".into()) {
                Some(col) => col.times_raw().to_vec(),
                None => continue,
            }
        };
        let row_ids: Vec<rerun::log::RowId> = chunk.row_ids().collect();
        for (row, (&t, &id)) in times.iter().zip(&row_ids).enumerate() {
            if t > step {
                continue;
            }
            for (k, &c) in comps.iter().enumerate() {
                let Some(Ok(array)) = chunk.component_batch_raw(c, row) else {
                    continue;
                };
                let slot = &mut found.entry(entity.clone()).or_default()[k];
                if slot.as_ref().is_none_or(|(at, _)| *at <= (t, id)) {
                    *slot = Some(((t, id), array));
                }
            }
        }
    }
    let f32s = |a: &ArrayRef| -> Vec<f32> {
        a.as_any()
            .downcast_ref::<Float32Array>()
            .map(|v| v.values().to_vec())
            .unwrap_or_default()
    };
    Ok(found
        .into_iter()
        .map(|(entity, [pos, col, rad, val])| {
            let positions = pos.map_or_else(Vec::new, |(_, a)| {
                a.as_any()
                    .downcast_ref::<FixedSizeListArray>()
                    .map(|l| f32s(l.values()))
                    .unwrap_or_default()
                    .chunks_exact(2)
                    .map(|p| [p[0], p[1]])
                    .collect()
            });
            let colors = col.map_or_else(Vec::new, |(_, a)| {
                a.as_any()
                    .downcast_ref::<UInt32Array>()
                    .map(|v| v.values().to_vec())
                    .unwrap_or_default()
            });
            let points = LatestPoints {
                positions,
                colors,
                radii: rad.map_or_else(Vec::new, |(_, a)| f32s(&a)),
                values: val.map_or_else(Vec::new, |(_, a)| f32s(&a)),
            };
            (entity, points)
        })
        .collect())
}
