//! `arrest compare DIR... [--out FILE.png]`: the steady values of several finished runs side by
//! side — a Markdown table on stdout (value ± standard error) and a figure of μ, φ, Z and S2
//! against the viscous number, one line per particle friction. This is how
//! docs/VALIDATION.md's steady-shear table and figure are made.

use super::UsageError;
use crate::io::plot::{PALETTE, Panel, Series, plot_png, plot_svg};
use anyhow::{Context, Result};
use clap::Args;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Options of `arrest compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Run directories (each with a summary.json).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Figure to write (PNG; an SVG is written next to it).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The steady quantities compared, with their column titles.
const QUANTITIES: [(&str, &str); 6] = [
    ("viscous_number", "J"),
    ("stress_ratio", "μ"),
    ("packing_fraction", "φ"),
    ("contact_number", "Z"),
    ("nematic_order", "S2"),
    ("mean_angle_deg", "θ (deg)"),
];

struct RunSummary {
    name: String,
    count: u64,
    stiffness: f64,
    friction: f64,
    strain: f64,
    after: f64,
    values: Vec<(f64, f64)>,
}

fn read(dir: &Path) -> Result<RunSummary> {
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| UsageError(format!("cannot read {}: {e}", path.display())))?;
    let s: Value = serde_json::from_str(&text).with_context(|| format!("in {}", path.display()))?;
    let num = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    let p = &s["preset"];
    let values = QUANTITIES
        .iter()
        .map(|(k, _)| (num(&s["steady"][k]), num(&s["steady"][format!("{k}_stderr")])))
        .collect();
    Ok(RunSummary {
        name: dir
            .file_name()
            .map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into()),
        count: p["particles"]["count"].as_u64().unwrap_or(0),
        stiffness: num(&p["contact"]["stiffness"]),
        friction: num(&p["particles"]["friction"]),
        strain: num(&p["run"]["strain"]),
        after: num(&p["measure"]["steady_after"]),
        values,
    })
}

fn estimate(v: (f64, f64)) -> String {
    match (v.0.is_finite(), v.1.is_finite()) {
        (true, true) => format!("{:.3} ± {:.3}", v.0, v.1),
        (true, false) => format!("{:.3}", v.0),
        _ => "–".into(),
    }
}

/// Run `arrest compare`.
pub fn run(args: CompareArgs) -> Result<()> {
    let runs = args.runs.iter().map(|d| read(d)).collect::<Result<Vec<_>>>()?;
    let mut header = "| run | N | k_n/P | μp | strain (avg after) |".to_string();
    for (_, t) in QUANTITIES {
        header.push_str(&format!(" {t} |"));
    }
    println!("{header}");
    println!("|{}", "---|".repeat(5 + QUANTITIES.len()));
    for r in &runs {
        let mut line = format!(
            "| {} | {} | {:e} | {} | {} ({}) |",
            r.name, r.count, r.stiffness, r.friction, r.strain, r.after
        );
        for v in &r.values {
            line.push_str(&format!(" {} |", estimate(*v)));
        }
        println!("{line}");
    }
    if let Some(out) = &args.out {
        let mut frictions: Vec<f64> = runs.iter().map(|r| r.friction).collect();
        frictions.sort_by(f64::total_cmp);
        frictions.dedup();
        let panels: Vec<Panel> = QUANTITIES[1..5]
            .iter()
            .enumerate()
            .map(|(qi, (_, title))| {
                let series = frictions
                    .iter()
                    .enumerate()
                    .map(|(fi, &mu)| {
                        let mut pts: Vec<(f64, f64)> = runs
                            .iter()
                            .filter(|r| r.friction == mu)
                            .map(|r| (r.values[0].0, r.values[qi + 1].0))
                            .filter(|p| p.0 > 0.0 && p.1.is_finite())
                            .collect();
                        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                        let (x, y) = pts.into_iter().unzip();
                        Series {
                            label: format!("μp = {mu}"),
                            x,
                            y,
                            colour: PALETTE[fi % PALETTE.len()],
                            markers: true,
                            ..Default::default()
                        }
                    })
                    .collect();
                Panel {
                    title: format!("{title} against J"),
                    x_label: "J".into(),
                    y_label: (*title).into(),
                    log_x: true,
                    log_y: false,
                    series,
                    legend_upper_right: false,
                }
            })
            .collect();
        plot_png(out, (1400, 1000), &panels, (2, 2))?;
        plot_svg(&out.with_extension("svg"), (1400, 1000), &panels, (2, 2))?;
        eprintln!("figure written to {} (and .svg)", out.display());
    }
    Ok(())
}
