//! Scenes as data: presets (`presets/*.toml`, embedded in the binary) parsed with serde,
//! overridden from the command line (`--set section.key=value`) and validated with messages that
//! name the key, the value and the allowed range.

pub mod builtin;
pub mod demo;
pub mod preset;
pub mod resolve;

pub use preset::{ColourMode, Preset, PresetError};
pub use resolve::{UsageError, resolve_preset};
