//! The comparison's two scenes: one preset run frictionless and frictional side by side (the
//! paper's contrast: orientational arrest without friction, relaxation with it). `arrest demo`
//! runs it on the built-in `demo` preset; the viewer's default comparison on `teach`, the same
//! scene with softer contacts and a longer step so that the contrast shows live within a minute
//! on a laptop (docs/ACCURACY.md, "The teaching scene").

use super::Preset;
use super::builtin::builtin;
use anyhow::{Context, Result, anyhow};

/// The two scenes: (directory name, label, friction).
pub const SCENES: [(&str, &str, f64); 2] = [
    ("frictionless", "frictionless, μp = 0 (pre-sheared)", 0.0),
    ("frictional", "frictional, μp = 0.4 (pre-sheared)", 0.4),
];

/// The built-in preset of `arrest demo`.
pub const DEMO_SCENE: &str = "demo";
/// The built-in preset of the viewer's default comparison.
pub const TEACHING_SCENE: &str = "teach";

/// The presets of the two scenes of `arrest demo` ([`DEMO_SCENE`]).
pub fn demo_presets(sets: &[String]) -> Result<[Preset; 2]> {
    comparison_presets(DEMO_SCENE, sets)
}

/// The presets of the two scenes on the built-in preset `base`, with `sets` applied to both.
pub fn comparison_presets(base: &str, sets: &[String]) -> Result<[Preset; 2]> {
    let text = builtin(base).with_context(|| format!("the built-in {base} preset is missing"))?;
    let make = |friction: f64| {
        let mut all = sets.to_vec();
        all.push(format!("particles.friction={friction}"));
        Preset::from_toml(text, &all).map_err(|e| anyhow!("{base} preset: {e}"))
    };
    Ok([make(SCENES[0].2)?, make(SCENES[1].2)?])
}
