//! The built-in presets: the files of `presets/`, embedded in the binary.

/// (name, TOML text) of every built-in preset, in listing order.
pub const BUILTIN: &[(&str, &str)] = &[
    ("quick", include_str!("../../presets/quick.toml")),
    ("demo", include_str!("../../presets/demo.toml")),
    ("teach", include_str!("../../presets/teach.toml")),
    ("teach-n1000", include_str!("../../presets/teach-n1000.toml")),
    ("fig1-frictional-presheared", include_str!("../../presets/fig1-frictional-presheared.toml")),
    ("fig1-frictional-random", include_str!("../../presets/fig1-frictional-random.toml")),
    (
        "fig1-frictionless-presheared",
        include_str!("../../presets/fig1-frictionless-presheared.toml"),
    ),
    ("fig1-frictionless-random", include_str!("../../presets/fig1-frictionless-random.toml")),
    (
        "osc-g0-0.01-frictional-presheared",
        include_str!("../../presets/osc-g0-0.01-frictional-presheared.toml"),
    ),
    (
        "osc-g0-0.01-frictionless-presheared",
        include_str!("../../presets/osc-g0-0.01-frictionless-presheared.toml"),
    ),
    (
        "osc-g0-1-frictional-presheared",
        include_str!("../../presets/osc-g0-1-frictional-presheared.toml"),
    ),
    (
        "osc-g0-1-frictionless-presheared",
        include_str!("../../presets/osc-g0-1-frictionless-presheared.toml"),
    ),
    (
        "osc-g0-10-frictional-presheared",
        include_str!("../../presets/osc-g0-10-frictional-presheared.toml"),
    ),
    (
        "osc-g0-10-frictionless-presheared",
        include_str!("../../presets/osc-g0-10-frictionless-presheared.toml"),
    ),
    ("steady-frictional-J0.1", include_str!("../../presets/steady-frictional-J0.1.toml")),
    ("steady-frictional-J0.01", include_str!("../../presets/steady-frictional-J0.01.toml")),
    ("steady-frictionless-J0.1", include_str!("../../presets/steady-frictionless-J0.1.toml")),
    ("steady-frictionless-J0.01", include_str!("../../presets/steady-frictionless-J0.01.toml")),
];

/// The preset `arrest run` uses when none is named.
pub const DEFAULT_PRESET: &str = "quick";

/// The TOML text of a built-in preset.
pub fn builtin(name: &str) -> Option<&'static str> {
    BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, text)| *text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Preset;

    #[test]
    fn every_builtin_parses_validates_and_is_named_after_its_file() {
        for (name, text) in BUILTIN {
            let p = Preset::from_toml(text, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(&p.name, name);
            assert!(!p.description.is_empty(), "{name} needs a description");
        }
    }

    #[test]
    fn every_file_in_presets_is_built_in() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/presets");
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let stem = path.file_stem().unwrap().to_string_lossy().to_string();
                assert!(builtin(&stem).is_some(), "presets/{stem}.toml is not in BUILTIN");
            }
        }
    }
}
