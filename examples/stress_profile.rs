//! Diagnostic for docs/MODEL-NOTES.md ("The bulk σ_yy at high J"): the normal stress across
//! the gap, layer by layer, against the loads on the two walls, for a state sheared on under
//! its own model.
//!
//! For each of `LAYERS` bands of equal height spanning the whole gap it averages, over the
//! samples: σ_yy of the contacts whose contact point lies in the band (the reading of
//! `measure::instant::stress`), the net contact force F_y on the particles whose centres lie in
//! it (per unit length L_x: it is balanced by their drag), and the particles' mean y-velocity and
//! x-slip u_x − γ̇ (y − y_mid). It prints these with the wall loads F_y/L_x (the top wall's
//! contact force pushes it up, the bottom one's down; in units of P), so one sees where the
//! window's σ_yy goes between the window and the walls.
//!
//! Usage: `cargo run --release --example stress_profile -- STATE J STRAIN [LAYERS] [SAMPLES]`
//! (STATE an `arrest` state or checkpoint file, J the viscous number to shear at, STRAIN the
//! accumulated strain to average over; 8 layers and 2000 samples by default).

use anyhow::{Context, Result, bail};
use arrest::core::{Drive, System};
use arrest::io::state_file;
use arrest::measure::instant::{Window, stress};
use arrest::scene::preset::MeasureSection;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        bail!("usage: stress_profile STATE J STRAIN [LAYERS] [SAMPLES]");
    }
    let file =
        state_file::load(args[0].as_ref()).with_context(|| format!("loading {}", args[0]))?;
    let j: f64 = args[1].parse().context("J")?;
    let strain: f64 = args[2].parse().context("STRAIN")?;
    let layers: usize = args.get(3).map_or(Ok(8), |s| s.parse()).context("LAYERS")?;
    let samples: usize = args.get(4).map_or(Ok(2000), |s| s.parse()).context("SAMPLES")?;
    if !(j > 0.0 && strain > 0.0 && layers > 0 && samples > 0) {
        bail!("J, STRAIN, LAYERS and SAMPLES must be positive");
    }
    let mut system = System::from_state(file.state)?;
    system.set_drive(Drive::Steady { viscous_number: j })?;
    if system.wall_gap().is_none() {
        bail!("the state has no walls");
    }
    let n = system.n_mobile();
    let lx = system.lx();
    // σ_yy per band, net F_y per band (per L_x), mean v_y, mean x-slip, particle counts.
    let mut sigma = vec![0.0; layers];
    let mut net_fy = vec![0.0; layers];
    let mut vy = vec![0.0; layers];
    let mut slip = vec![0.0; layers];
    let mut count = vec![0.0_f64; layers];
    let (mut top, mut bottom, mut gap, mut window_syy) = (0.0, 0.0, 0.0, 0.0);
    let start = system.accumulated_strain();
    // The bulk window of every run (the preset's default wall exclusion, 5 d̄).
    let exclusion = MeasureSection::default().wall_exclusion;
    for k in 0..samples {
        let until = start + strain * (k + 1) as f64 / samples as f64;
        while system.accumulated_strain() < until {
            system.step()?;
        }
        let h = system.wall_gap().unwrap_or(f64::NAN);
        let rate = system.shear_rate();
        let band = |y: f64| ((y / h * layers as f64).floor().max(0.0) as usize).min(layers - 1);
        let poses: Vec<(f64, f64)> = system.positions()[..n].iter().map(|p| (p.x, p.y)).collect();
        let ev = system.evaluated();
        for (l, s) in sigma.iter_mut().enumerate() {
            let w = Window {
                y_lo: h * l as f64 / layers as f64,
                y_hi: h * (l + 1) as f64 / layers as f64,
                width: lx,
            };
            *s += stress(ev, &w).yy;
        }
        window_syy += stress(ev, &Window::new(ev.system(), exclusion)).yy;
        let forces = ev.contact_forces();
        let velocities = ev.velocities();
        for i in 0..n {
            let l = band(poses[i].1);
            net_fy[l] += forces[i].y / lx;
            vy[l] += velocities[i].y;
            slip[l] += velocities[i].x - rate * (poses[i].1 - 0.5 * h);
            count[l] += 1.0;
        }
        let ((_, fb), (_, ft)) = ev.wall_forces();
        top += ft / lx;
        bottom += -fb / lx;
        gap += h;
    }
    let m = samples as f64;
    println!(
        "# J {j}, strain {strain} from {start:.1}, {samples} samples; mean gap {:.3}",
        gap / m
    );
    println!(
        "# top wall load {:.4} P, bottom wall load {:.4} P; σ_yy in the {exclusion} d̄ window {:.4} P",
        top / m,
        bottom / m,
        window_syy / m
    );
    println!("band\ty_mid/h\tsigma_yy\tnet_Fy/Lx\tparticles\tmean_vy\tmean_x_slip");
    for l in 0..layers {
        let c = count[l].max(1.0);
        println!(
            "{l}\t{:.3}\t{:.4}\t{:.4}\t{:.1}\t{:.3e}\t{:.3e}",
            (l as f64 + 0.5) / layers as f64,
            sigma[l] / m,
            net_fy[l] / m,
            count[l] / m,
            vy[l] / c,
            slip[l] / c
        );
    }
    Ok(())
}
