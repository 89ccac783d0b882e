//! The demo's two scenes: the built-in `demo` preset, frictionless and frictional side by side
//! (the paper's contrast: orientational arrest without friction, relaxation with it). Shared by
//! `arrest demo` and the viewer's default comparison.

use super::Preset;
use super::builtin::builtin;
use anyhow::{Context, Result, anyhow};

/// The two scenes: (directory name, label, friction).
pub const SCENES: [(&str, &str, f64); 2] = [
    ("frictionless", "frictionless, μp = 0 (pre-sheared)", 0.0),
    ("frictional", "frictional, μp = 0.4 (pre-sheared)", 0.4),
];

/// The presets of the two scenes.
pub fn demo_presets(sets: &[String]) -> Result<[Preset; 2]> {
    let text = builtin("demo").context("the built-in demo preset is missing")?;
    let make = |friction: f64| {
        let mut all = sets.to_vec();
        all.push(format!("particles.friction={friction}"));
        Preset::from_toml(text, &all).map_err(|e| anyhow!("demo preset: {e}"))
    };
    Ok([make(SCENES[0].2)?, make(SCENES[1].2)?])
}
