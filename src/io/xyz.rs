//! Trajectory dump as extended XYZ, the format OVITO (and ASE) read: one frame per block,
//!
//! ```text
//! N
//! Lattice="L_x 0 0 0 h 0 0 0 1" Origin="0 0 -0.5" pbc="T F F" Properties=species:S:1:pos:R:3:orientation:R:4:aspherical_shape:R:3:contacts:I:1 Timestep=… Time=… Strain=… AccumulatedStrain=… ShearRate=…
//! mobile x y 0 q_x q_y q_z q_w a b b contacts
//! …
//! ```
//!
//! - species: `mobile`, `bottom_wall` or `top_wall` (OVITO's particle types);
//! - pos: the centre in units of d̄, x wrapped into [0, L_x), z = 0;
//! - orientation: the rotation by θ about z as a quaternion (x, y, z, w) = (0, 0, sin θ/2,
//!   cos θ/2), OVITO's `Orientation`;
//! - aspherical_shape: the semi-axes (a, b, b), OVITO's `Aspherical Shape`, so that ellipses are
//!   drawn as ellipsoids seen from above;
//! - contacts: the particle's contact count;
//! - the cell spans the periodic length L_x in x (periodic) and the wall gap h in y (not
//!   periodic), the frame's step, time (η_f/P), strain γ, γ_acc and γ̇ are in the comment line.
//!
//! Written with 10 significant digits, so positions and angles survive to ~10⁻⁹.

use crate::core::Evaluated;
use crate::core::geometry::broad_phase::Group;
use anyhow::{Context, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The `Properties` of every frame.
pub const PROPERTIES: &str =
    "species:S:1:pos:R:3:orientation:R:4:aspherical_shape:R:3:contacts:I:1";

/// An extended-XYZ trajectory being written.
pub struct XyzDump {
    path: PathBuf,
    out: BufWriter<File>,
}

impl XyzDump {
    /// Create (or truncate) the dump at `path`.
    pub fn create(path: &Path) -> Result<XyzDump> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        Ok(XyzDump { path: path.to_path_buf(), out: BufWriter::new(file) })
    }

    /// Append the current state of `system` as one frame.
    pub fn write_frame(&mut self, system: Evaluated<'_>) -> Result<()> {
        let counts = crate::measure::instant::contact_counts(system);
        let lx = system.lx();
        let h = system.wall_gap().unwrap_or(0.0);
        let (a, b) = (system.major_semi_axes(), system.minor_semi_axes());
        let pos = system.positions();
        let groups = system.groups();
        let w = &mut self.out;
        let io = |e: std::io::Error| anyhow::anyhow!("writing {}: {e}", self.path.display());
        writeln!(w, "{}", pos.len()).map_err(io)?;
        writeln!(
            w,
            "Lattice=\"{lx:.10e} 0 0 0 {h:.10e} 0 0 0 1\" Origin=\"0 0 -0.5\" pbc=\"T F F\" \
             Properties={PROPERTIES} Timestep={} Time={:.10e} Strain={:.10e} \
             AccumulatedStrain={:.10e} ShearRate={:.10e}",
            system.steps(),
            system.time(),
            system.strain(),
            system.accumulated_strain(),
            system.shear_rate()
        )
        .map_err(io)?;
        for (k, p) in pos.iter().enumerate() {
            let species = match groups[k] {
                Group::Mobile => "mobile",
                Group::BottomWall => "bottom_wall",
                Group::TopWall => "top_wall",
            };
            let x = p.x.rem_euclid(lx);
            let (s, c) = (0.5 * p.theta).sin_cos();
            writeln!(
                w,
                "{species} {x:.10e} {:.10e} 0 0 0 {s:.10e} {c:.10e} {:.10e} {:.10e} {:.10e} {}",
                p.y, a[k], b[k], b[k], counts[k]
            )
            .map_err(io)?;
        }
        Ok(())
    }

    /// Flush and close.
    pub fn finish(mut self) -> Result<()> {
        self.out.flush().with_context(|| format!("writing {}", self.path.display()))
    }
}
