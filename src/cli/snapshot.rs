//! `arrest snapshot STATE --out FILE.png`: render a saved state (a preparation, a checkpoint or a
//! final `state.bin`) to a PNG with the off-screen renderer.

use super::{ColourArg, UsageError};
use crate::core::System;
use crate::io::{png, state_file};
use crate::measure::frame::{CaptureOptions, FrameInfo, FrameSnapshot};
use crate::measure::instant::{MeasureSet, Window, sample};
use crate::render::{ColourMode, Offscreen, SceneStyle};
use crate::scene::preset::parse_size;
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;

/// Options of `arrest snapshot`.
#[derive(Debug, Args)]
pub struct SnapshotArgs {
    /// State file to draw.
    pub state: PathBuf,
    /// PNG to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Frame size WxH.
    #[arg(long, default_value = "1280x720")]
    pub size: String,
    /// Colour by: orientation, contacts or none.
    #[arg(long, value_enum, default_value = "orientation")]
    pub colour: ColourArg,
    /// Draw the force network.
    #[arg(long)]
    pub forces: bool,
    /// Label shown above the scene (default: the file name).
    #[arg(long)]
    pub label: Option<String>,
}

/// Run `arrest snapshot`.
pub fn run(args: SnapshotArgs) -> Result<()> {
    let size = parse_size(&args.size)
        .map_err(|allowed| UsageError(format!("--size {}: expected {allowed}", args.size)))?;
    let file = state_file::load(&args.state).map_err(|e| UsageError(format!("{e:#}")))?;
    let mut system = System::from_state(file.state).context("restoring the state")?;
    let label = args.label.clone().unwrap_or_else(|| args.state.display().to_string());
    // docs/MODEL.md's measurement window, the presets' default (a state file does not carry one).
    let wall_exclusion = crate::scene::preset::MeasureSection::default().wall_exclusion;
    let ev = system.evaluated();
    let window = Window::new(&ev, wall_exclusion);
    let s = sample(ev, &window, MeasureSet { stress: false, ..MeasureSet::ALL });
    let info = FrameInfo::of(&ev, label, &s);
    let style = SceneStyle { colour: args.colour.into(), forces: args.forces };
    let options =
        CaptureOptions { contacts: style.colour == ColourMode::Contacts, forces: args.forces };
    let frame = FrameSnapshot::capture(ev, options, info);
    let mut renderer = Offscreen::new([size.0, size.1])?;
    let pixels = renderer.render(&[(&frame, style)])?;
    png::write_png(&args.out, pixels, [size.0, size.1])?;
    eprintln!("wrote {} ({}x{}, {})", args.out.display(), size.0, size.1, renderer.adapter());
    Ok(())
}
