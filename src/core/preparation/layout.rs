//! The particles of a preparation and where they start: the size distribution, the rough wall
//! rows, the random non-overlapping start between the walls, and side-by-side copies of a
//! prepared packing (for large benchmark packings).

use crate::core::drive::Drive;
use crate::core::error::CoreError;
use crate::core::geometry::Ellipse;
use crate::core::geometry::narrow_phase::perram_wertheim;
use crate::core::rng::Rng;
use crate::core::state::{Particle, WallRow, WallsSpec};
use crate::core::system::System;
use crate::core::units::mean_major_semi_axis;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Packing fraction of the random start (docs/MODEL.md: φ ≈ 0.3).
pub const INITIAL_PACKING_FRACTION: f64 = 0.3;
/// Target packing fraction used to size L_x so that the settled packing is roughly square.
pub const SQUARE_PACKING_FRACTION: f64 = 0.8;
/// Random sequential placement gives up after this many attempts per particle.
const PLACEMENT_ATTEMPTS: usize = 100_000;

/// What particles to make.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PackingSpec {
    /// Number of mobile particles N.
    pub count: usize,
    /// Aspect ratio α.
    pub aspect_ratio: f64,
    /// Polydispersity p: a uniform in [(1−p)ā, (1+p)ā].
    pub polydispersity: f64,
    /// Seed of the random placement.
    pub seed: u64,
}

impl PackingSpec {
    /// Reject impossible specs.
    pub fn validate(&self) -> Result<(), CoreError> {
        if self.count < 1 {
            return Err(CoreError::Parameter {
                field: "count",
                value: self.count as f64,
                allowed: "N ≥ 1",
            });
        }
        if !(self.polydispersity >= 0.0 && self.polydispersity < 1.0) {
            return Err(CoreError::Parameter {
                field: "polydispersity",
                value: self.polydispersity,
                allowed: "0 ≤ p < 1",
            });
        }
        if !(self.aspect_ratio >= 1.0 && self.aspect_ratio <= crate::core::params::MAX_ASPECT_RATIO)
        {
            return Err(CoreError::Parameter {
                field: "aspect_ratio",
                value: self.aspect_ratio,
                allowed: "1 ≤ α ≤ 10",
            });
        }
        Ok(())
    }
}

/// Draw a major semi-axis from the size distribution.
fn draw_major(rng: &mut Rng, spec: &PackingSpec) -> f64 {
    let a_mean = mean_major_semi_axis(spec.aspect_ratio);
    rng.range((1.0 - spec.polydispersity) * a_mean, (1.0 + spec.polydispersity) * a_mean)
}

/// A rigid wall row tiling [0, lx) without gaps: particles drawn from the size distribution
/// with random angles, placed so that their chords along the wall line cover it (the spacing is
/// shrunk uniformly to fit, so neighbouring chords overlap slightly).
pub fn wall_row(rng: &mut Rng, spec: &PackingSpec, lx: f64) -> WallRow {
    let mut row = WallRow::default();
    let mut chords = Vec::new();
    let mut total = 0.0;
    while total < lx {
        let a = draw_major(rng, spec);
        let b = a / spec.aspect_ratio;
        let theta = rng.range(0.0, PI);
        let (s, c) = theta.sin_cos();
        // Half-chord of the ellipse along the horizontal line through its centre.
        let half = 1.0 / ((c / a).powi(2) + (s / b).powi(2)).sqrt();
        chords.push(half);
        row.a.push(a);
        row.b.push(b);
        row.theta.push(theta);
        total += 2.0 * half;
    }
    let scale = lx / total;
    let mut start = 0.0;
    for half in chords {
        row.x.push(((start + half) * scale).min(lx.next_down()));
        start += 2.0 * half;
    }
    row
}

/// A random non-overlapping start at packing fraction φ0 between two walls, with L_x sized for a
/// roughly square settled packing (and long enough for unique periodic images).
pub fn random_layout(
    spec: &PackingSpec,
    phi0: f64,
    skin: f64,
) -> Result<(f64, Vec<Particle>, WallsSpec), CoreError> {
    spec.validate()?;
    let mut rng = Rng::new(spec.seed);
    let n = spec.count;
    let mut sizes = Vec::with_capacity(n);
    for _ in 0..n {
        let a = draw_major(&mut rng, spec);
        sizes.push((a, a / spec.aspect_ratio));
    }
    let area: f64 = sizes.iter().map(|(a, b)| PI * a * b).sum();
    let a_max = (1.0 + spec.polydispersity) * mean_major_semi_axis(spec.aspect_ratio);
    let lx_min = 2.0 * (2.0 * a_max + skin) * (1.0 + 1e-9);
    let lx = (area / SQUARE_PACKING_FRACTION).sqrt().max(lx_min);
    let margin = 2.0 * a_max;
    let height = area / (phi0 * lx);
    let gap = height + 2.0 * margin;
    let bottom = wall_row(&mut rng, spec, lx);
    let top = wall_row(&mut rng, spec, lx);
    // Obstacles: wall particles (top ones at y = gap), then placed particles.
    let mut placed: Vec<Ellipse> = Vec::with_capacity(n + bottom.len() + top.len());
    for (row, y) in [(&bottom, 0.0), (&top, gap)] {
        for k in 0..row.len() {
            placed.push(Ellipse::new(row.x[k], y, row.a[k], row.b[k], row.theta[k]));
        }
    }
    // A coarse grid over centres for the overlap checks.
    let cell = 2.0 * a_max;
    let ncx = ((lx / cell).floor() as usize).max(1);
    let ncy = ((gap / cell).floor() as usize + 2).max(1);
    let mut grid: Vec<Vec<usize>> = vec![Vec::new(); ncx * ncy];
    let cell_of = |x: f64, y: f64| {
        let cx = ((x / lx * ncx as f64) as usize).min(ncx - 1);
        let cy = ((y / cell).max(0.0) as usize).min(ncy - 1);
        (cx, cy)
    };
    for (k, e) in placed.iter().enumerate() {
        let (cx, cy) = cell_of(e.x, e.y);
        grid[cy * ncx + cx].push(k);
    }
    let mut particles = Vec::with_capacity(n);
    for &(a, b) in &sizes {
        let mut ok = false;
        for _ in 0..PLACEMENT_ATTEMPTS {
            let x = rng.range(0.0, lx);
            let y = rng.range(margin, margin + height);
            let theta = rng.range(0.0, PI);
            let e = Ellipse::new(x, y, a, b, theta);
            let (cx, cy) = cell_of(x, y);
            let mut overlaps = false;
            'search: for dy in -1i64..=1 {
                let gy = cy as i64 + dy;
                if gy < 0 || gy >= ncy as i64 {
                    continue;
                }
                for dx in -1i64..=1 {
                    let gx = (cx as i64 + dx).rem_euclid(ncx as i64) as usize;
                    for &k in &grid[gy as usize * ncx + gx] {
                        let o = &placed[k];
                        let mut rx = o.x - x;
                        rx -= lx * (rx / lx).round();
                        let ry = o.y - y;
                        let reach = a + o.a;
                        if rx * rx + ry * ry >= reach * reach {
                            continue;
                        }
                        if perram_wertheim(&e, o, rx, ry, 0.5).overlap {
                            overlaps = true;
                            break 'search;
                        }
                    }
                }
            }
            if !overlaps {
                let k = placed.len();
                placed.push(e);
                grid[cy * ncx + cx].push(k);
                particles.push(Particle { x, y, theta, a, b });
                ok = true;
                break;
            }
        }
        if !ok {
            return Err(CoreError::Setup(format!(
                "could not place particle {} of {n} without overlaps at φ = {phi0}",
                particles.len() + 1
            )));
        }
    }
    // Index particles by height: the packing is sheared along x, so neighbours stay close in
    // index for the whole run, which keeps each thread's pairs and particles in its own cache.
    particles.sort_by(|p, q| p.y.total_cmp(&q.y).then(p.x.total_cmp(&q.x)));
    Ok((lx, particles, WallsSpec { bottom, top, gap }))
}

/// A packing made of `copies` side-by-side copies of `system` along the periodic x direction
/// (positions x + k L_x, walls likewise), with a fresh contact history and the clock at zero.
/// Used to make large benchmark packings from a prepared small one.
pub fn replicate_x(system: &System, copies: usize) -> Result<System, CoreError> {
    if copies == 0 {
        return Err(CoreError::Setup("cannot replicate zero copies".into()));
    }
    let lx = system.lx();
    let pos = system.positions();
    let (a, b) = (system.major_semi_axes(), system.minor_semi_axes());
    let mut particles = Vec::with_capacity(system.n_mobile() * copies);
    let mut bottom = WallRow::default();
    let mut top = WallRow::default();
    for k in 0..copies {
        let shift = k as f64 * lx;
        for i in 0..system.n_mobile() {
            let p = pos[i];
            particles.push(Particle {
                x: p.x.rem_euclid(lx) + shift,
                y: p.y,
                theta: p.theta,
                a: a[i],
                b: b[i],
            });
        }
        for (range, row) in
            [(system.bottom_wall_range(), &mut bottom), (system.top_wall_range(), &mut top)]
        {
            for i in range {
                row.x.push(pos[i].x.rem_euclid(lx) + shift);
                row.a.push(a[i]);
                row.b.push(b[i]);
                row.theta.push(pos[i].theta);
            }
        }
    }
    let walls = system.wall_gap().map(|gap| WallsSpec { bottom, top, gap });
    particles.sort_by(|p, q| p.y.total_cmp(&q.y).then(p.x.total_cmp(&q.x)));
    System::new(system.params().clone(), lx * copies as f64, &particles, walls, Drive::None)
}
