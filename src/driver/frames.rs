//! What a frame says about its scene: the caption data of a captured frame and the warning a
//! scene away from the paper's settings carries.

use crate::core::System;
use crate::measure::Sample;
use crate::measure::frame::FrameInfo;
use crate::scene::Preset;

/// The overlay numbers of a scene's frame: [`FrameInfo::of`] the system, with the preset's
/// fidelity note.
pub fn frame_info(preset: &Preset, label: &str, system: &System, s: &Sample) -> FrameInfo {
    FrameInfo { note: fidelity_note(preset), ..FrameInfo::of(system, label, s) }
}

/// A short warning when a scene is not at the paper's settings (k_n/P = 3×10⁴, δt = 0.1 t0, N ≈ 1000).
pub fn fidelity_note(preset: &Preset) -> Option<String> {
    let mut parts = Vec::new();
    if preset.contact.stiffness < 3e4 {
        parts.push(format!("k_n/P = {:.0e}", preset.contact.stiffness));
    }
    if preset.integrator.dt > 0.1 {
        parts.push(format!("δt = {} t0", preset.integrator.dt));
    }
    if preset.particles.count < 500 {
        parts.push(format!("N = {}", preset.particles.count));
    }
    (!parts.is_empty())
        .then(|| format!("demo fidelity: {} (paper: 3e4, 0.1 t0, 1000)", parts.join(", ")))
}
