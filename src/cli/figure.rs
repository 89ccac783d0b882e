//! `arrest figure NAME --from DIR... [--out FILE] [--steady FITS]` (see [`crate::sweep::figure`]).

use crate::sweep::figure::{FigureName, draw};
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Options of `arrest figure`.
#[derive(Debug, Args)]
pub struct FigureArgs {
    /// Which figure.
    pub name: FigureName,
    /// Sweep directories to read (every finished point of each).
    #[arg(long, required = true, num_args = 1..)]
    pub from: Vec<PathBuf>,
    /// Output PNG (an SVG and a CSV of the plotted numbers are written beside it; default
    /// figures/NAME.png).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Steady-shear fits to draw as reference (docs/validation/steady_curves.fits.json).
    #[arg(long, value_name = "FITS")]
    pub steady: Option<PathBuf>,
}

/// Run `arrest figure`.
pub fn run(args: FigureArgs) -> Result<()> {
    let name = clap::ValueEnum::to_possible_value(&args.name)
        .map(|v| v.get_name().to_string())
        .unwrap_or_default();
    let out =
        args.out.clone().unwrap_or_else(|| PathBuf::from("figures").join(format!("{name}.png")));
    let report = draw(args.name, &args.from, &out, args.steady.as_deref())?;
    for line in &report.fits {
        println!("{line}");
    }
    eprintln!(
        "{} points; wrote {}",
        report.points,
        report.files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
    );
    Ok(())
}
