//! From what a user typed to a validated preset: a built-in name or a file path, plus
//! `--set section.key=value` overrides. Every failure is a [`UsageError`] (exit code 2) that
//! names the preset, the key and the allowed range.

use super::Preset;
use super::builtin::{DEFAULT_PRESET, builtin};
use std::path::PathBuf;

/// A user input error (a bad preset, spec, option or input file): reported with exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// Resolve a preset name or path (the default preset if None), apply overrides and validate.
pub fn resolve_preset(name: Option<&str>, overrides: &[String]) -> Result<Preset, UsageError> {
    let name = name.unwrap_or(DEFAULT_PRESET);
    let (text, origin) = match builtin(name) {
        Some(text) => (text.to_string(), format!("built-in preset `{name}`")),
        None => {
            let path = PathBuf::from(name);
            if !path.exists() {
                return Err(UsageError(format!(
                    "no built-in preset or file named `{name}` (`arrest presets` lists the built-in ones)"
                )));
            }
            let text = std::fs::read_to_string(&path)
                .map_err(|e| UsageError(format!("cannot read preset {}: {e}", path.display())))?;
            (text, format!("preset file {}", path.display()))
        }
    };
    Preset::from_toml(&text, overrides).map_err(|e| UsageError(format!("{origin}: {e}")))
}
