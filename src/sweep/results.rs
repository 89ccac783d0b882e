//! `results.csv`: one row per point — index, name, the varied parameters, seed and state, then
//! every number of the point's `summary.json` under its path (`steady.packing_fraction`,
//! `steady.packing_fraction_stderr`, …, `relaxation.nematic_order.kappa_inv`, its error and
//! `…resolved`, `run.steps`, `run.wall_secs`, …). The summary columns are the union over the
//! finished points, sorted; a point without a value has an empty cell, never an invented one.
//! Rows depend only on the runs' files, so the same sweep gives the same table locally and
//! through Slurm except for the timing columns ([`TIMING_COLUMNS`]).

use super::{Manifest, PointState};
use anyhow::{Context, Result};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Columns that measure the machine, not the physics (they differ between two executions).
pub const TIMING_COLUMNS: &[&str] = &["run.wall_secs", "run.particle_steps_per_sec", "run.threads"];

/// Sections of summary.json that go into the table.
const SECTIONS: &[&str] = &["steady", "relaxation", "run"];

fn flatten(prefix: &str, v: &Value, out: &mut BTreeMap<String, String>) {
    match v {
        Value::Object(m) => {
            for (k, v) in m {
                flatten(&format!("{prefix}.{k}"), v, out);
            }
        }
        Value::Number(n) => {
            out.insert(prefix.to_string(), n.to_string());
        }
        Value::Bool(b) => {
            out.insert(prefix.to_string(), b.to_string());
        }
        Value::String(s) => {
            out.insert(prefix.to_string(), s.clone());
        }
        Value::Null | Value::Array(_) => {}
    }
}

/// A CSV cell (quoted when it holds a comma, quote or newline).
fn cell(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// Write `dir/results.csv` from the points' directories.
pub fn write(dir: &Path, manifest: &Manifest) -> Result<()> {
    let mut rows = Vec::new();
    let mut columns = BTreeSet::new();
    for (p, state) in manifest.points.iter().zip(&manifest.states) {
        let mut values = BTreeMap::new();
        if *state == PointState::Done {
            let path = manifest.point_dir(dir, p).join("summary.json");
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("reading {}", path.display()))?;
            let summary: Value = serde_json::from_str(&text)
                .with_context(|| format!("parsing {}", path.display()))?;
            for section in SECTIONS {
                if let Some(v) = summary.get(section) {
                    flatten(section, v, &mut values);
                }
            }
        }
        columns.extend(values.keys().cloned());
        rows.push((p, state, values));
    }
    let params: Vec<&String> = manifest
        .points
        .first()
        .map(|p| p.params.iter().map(|(k, _)| k).collect())
        .unwrap_or_default();
    let mut out = String::new();
    let mut header: Vec<String> = vec!["index".into(), "name".into()];
    header.extend(params.iter().map(|k| (*k).clone()));
    header.extend(["seed".into(), "state".into()]);
    header.extend(columns.iter().cloned());
    out.push_str(&header.iter().map(|h| cell(h)).collect::<Vec<_>>().join(","));
    out.push('\n');
    for (p, state, values) in rows {
        let mut line = vec![p.index.to_string(), cell(&p.name)];
        line.extend(p.params.iter().map(|(_, v)| cell(v)));
        line.extend([p.seed.to_string(), state.name().to_string()]);
        line.extend(columns.iter().map(|c| values.get(c).map(|v| cell(v)).unwrap_or_default()));
        out.push_str(&line.join(","));
        out.push('\n');
    }
    crate::io::state_file::write_atomic(&dir.join("results.csv"), out.as_bytes())
}
