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

/// Every string of a chunk's components.
pub(crate) fn strings_of(chunk: &Chunk, out: &mut Vec<String>) {
    for array in chunk.components().list_arrays() {
        if let Some(strings) = array
            .values()
            .as_any()
            .downcast_ref::<rerun::external::arrow::array::StringArray>()
        {
            out.extend(strings.iter().flatten().map(str::to_owned));
        }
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
