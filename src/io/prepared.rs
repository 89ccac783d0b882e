//! The cache of prepared states: a preset's starting state (random or pre-sheared packing from
//! [`core::preparation`](crate::core::preparation), or a loaded state file), stored under the hash
//! of what determines it, so a second run or viewer scene of the same preparation starts at once.
//! The key includes the git revision of the binary: a packing prepared by other code is not
//! reused, because the preparation's long, chaotic shear amplifies any change of the arithmetic
//! (docs/PAPER.md, "paper-lite-fig3": a stale entry gave results its own commit did not reproduce).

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

/// The git revision `build.rs` found (empty outside a checkout; then the crate version stands
/// in for it in the cache key).
pub const GIT_REVISION: &str = env!("ARREST_GIT_REVISION");

/// The hash ([`fnv1a`]) of the parts of a preset that determine its preparation, and of the
/// code that prepares it.
fn cache_key(preset: &Preset) -> u64 {
    let code = if GIT_REVISION.is_empty() { env!("CARGO_PKG_VERSION") } else { GIT_REVISION };
    cache_key_for(preset, code)
}

/// [`cache_key`] for the code revision `code`.
fn cache_key_for(preset: &Preset, code: &str) -> u64 {
    let key = json!({
        "code": code,
        "version": state_file::VERSION,
        "seed": preset.seed,
        "particles": preset.particles,
        "contact": preset.contact,
        "integrator": preset.integrator,
        "preparation": preset.preparation,
        "model": preset.model,
    });
    let text = key.to_string();
    fnv1a(text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cache_key_changes_with_the_code_revision_and_the_preparation() {
        let text = crate::scene::builtin::builtin("demo").unwrap();
        let preset = Preset::parse(text).unwrap();
        let key = cache_key_for(&preset, "0123abc");
        assert_eq!(key, cache_key_for(&preset, "0123abc"));
        assert_ne!(key, cache_key_for(&preset, "4567def"), "another revision reused the entry");
        let mut other = preset.clone();
        other.seed += 1;
        assert_ne!(key, cache_key_for(&other, "0123abc"));
    }
}
