//! The cache of prepared states: a preset's starting state (random or pre-sheared packing from
//! [`core::preparation`](crate::core::preparation), or a loaded state file), stored under the hash
//! of what determines it, so a second run or viewer scene of the same preparation starts at once.

use crate::core::System;
use crate::core::hash::fnv1a;
use crate::core::preparation::{self, PreparationRecord, Progress as PrepProgress};
use crate::io::state_file::{self, StateFile};
use crate::scene::preset::{PreparationKind, Preset};
use anyhow::{Context, Result, bail};
use serde_json::json;
use std::path::Path;

/// Prepare the starting state of a preset, using the cache if given.
pub fn prepare(
    preset: &Preset,
    cache: Option<&Path>,
    progress: &mut dyn FnMut(&PrepProgress) -> bool,
) -> Result<(System, Option<PreparationRecord>)> {
    let target = preset.model_params();
    if preset.preparation.kind == PreparationKind::Load {
        let path = preset.preparation.path.as_ref().context("preparation.path is required")?;
        let file = state_file::load(path)?;
        let [n, _, _] = file.state.counts;
        if n != preset.particles.count {
            bail!(
                "preparation.path {} holds {n} particles, but particles.count = {}",
                path.display(),
                preset.particles.count
            );
        }
        if file.state.params.aspect_ratio != target.aspect_ratio {
            bail!(
                "preparation.path {} has aspect ratio {}, but particles.aspect_ratio = {}",
                path.display(),
                file.state.params.aspect_ratio,
                target.aspect_ratio
            );
        }
        // The configuration is continued under the preset's model: a state saved under one
        // drag law or fluid rotation may be sheared on under another (docs/MODEL-NOTES.md,
        // "The J scale"), and the mobilities are derived from the preset's choice.
        let mut state = file.state;
        state.params.drag_law = target.drag_law;
        state.params.fluid_rotation = target.fluid_rotation;
        let mut system = System::from_state(state)?;
        system.set_params(target)?;
        system.set_drive(crate::core::Drive::None)?;
        system.reset_clock();
        return Ok((system, file.preparation));
    }
    let key = cache_key(preset);
    let cached = cache.map(|dir| dir.join(format!("prep-{key:016x}.state")));
    if let Some(file) = cached.as_deref().and_then(state_file::load_cached) {
        let system = System::from_state(file.state)?;
        return Ok((system, file.preparation));
    }
    let packing = preset.packing();
    let opts = preset.schedule();
    let (system, record) = match preset.preparation.kind {
        PreparationKind::Random => preparation::prepare_random(&target, &packing, &opts, progress)?,
        PreparationKind::Presheared => preparation::prepare_presheared(
            &target,
            &packing,
            preset.preparation.presheared_viscous_number,
            preset.preshear_stop(),
            &opts,
            progress,
        )?,
        PreparationKind::Load => unreachable!("handled above"),
    };
    if let Some(path) = &cached {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        state_file::save(
            path,
            &StateFile { state: system.to_state(), preparation: Some(record.clone()), run: None },
        )?;
    }
    Ok((system, Some(record)))
}

/// The hash ([`fnv1a`]) of the parts of a preset that determine its preparation.
fn cache_key(preset: &Preset) -> u64 {
    let mut key = json!({
        "version": state_file::VERSION,
        "seed": preset.seed,
        "particles": preset.particles,
        "contact": preset.contact,
        "integrator": preset.integrator,
        "preparation": preset.preparation,
    });
    // Only a non-default model changes the key, so existing caches stay valid.
    if !preset.model.is_default() {
        key["model"] = json!(preset.model);
    }
    let text = key.to_string();
    fnv1a(text.as_bytes())
}
