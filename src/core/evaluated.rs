//! [`Evaluated`]: a read-only view of a system whose forces and velocities have been evaluated
//! at the current state. Measurements and observers take this view: they can read contacts,
//! forces and velocities but not step or change the system, so "a measured and an unmeasured run
//! are bit-identical" is a property of the types, not a comment. The evaluation it rests on is
//! the next step's first stage, which that step reuses.

use super::motion::{self, Advance};
use super::pipeline;
use super::state::{ContactView, Dof};
use super::system::System;

/// A system evaluated at its current state (see [`System::evaluated`]). Dereferences to the
/// [`System`] for its plain accessors (poses, walls, drive, time).
#[derive(Clone, Copy, Debug)]
pub struct Evaluated<'a> {
    system: &'a System,
}

impl std::ops::Deref for Evaluated<'_> {
    type Target = System;
    fn deref(&self) -> &System {
        self.system
    }
}

impl System {
    /// Evaluate contact forces and velocities at the current state if not already done (the
    /// next step reuses them), and return the read-only view of the result.
    pub fn evaluated(&mut self) -> Evaluated<'_> {
        if !self.buf.stage0_current {
            self.buf.stage0_report = pipeline::evaluate_stage(
                &mut self.model,
                &mut self.buf,
                &mut self.counters,
                0,
                Advance::None,
            );
            self.buf.stage0_current = true;
        }
        Evaluated { system: self }
    }
}

impl<'a> Evaluated<'a> {
    /// The system (also reachable through `Deref`).
    pub fn system(self) -> &'a System {
        self.system
    }

    /// Contacts at the current state.
    pub fn contacts(self) -> impl Iterator<Item = ContactView> + 'a {
        let s = self.system;
        let (pairs, pose, stage) = (&s.model.pairs, &s.model.pose, &s.buf.stage[0]);
        (0..pairs.len()).filter(|&k| stage.warm[k].in_contact()).map(move |k| {
            let i = pairs.i[k] as usize;
            let j = pairs.j[k] as usize;
            let (c, f) = (&stage.contact[k], &stage.force[k]);
            ContactView {
                i,
                j,
                force: (f.fx, f.fy),
                r: (c.rx, c.ry),
                point: (pose[i].x + c.cx, pose[i].y + c.cy),
                normal: (c.nx, c.ny),
                overlap: c.overlap,
                spring: c.spring,
            }
        })
    }

    /// Summed contact force and torque (F_x, F_y, τ) on each particle.
    pub fn contact_forces(self) -> Vec<Dof> {
        let s = self.system;
        let force = &s.buf.stage[0].force;
        (0..s.n_total()).map(|p| motion::gather(force, &s.model.pairs, p)).collect()
    }

    /// Velocities (u_x, u_y, ω) of all particles.
    pub fn velocities(self) -> &'a [Dof] {
        &self.system.buf.vel[0]
    }

    /// Velocity of the top wall, ẏ_w.
    pub fn top_wall_velocity(self) -> f64 {
        self.system.buf.wall_velocity[0].top_vy
    }

    /// Total contact force on the bottom and on the top wall.
    pub fn wall_forces(self) -> ((f64, f64), (f64, f64)) {
        let s = self.system;
        let sum = |range: std::ops::Range<usize>| {
            range.fold((0.0, 0.0), |(fx, fy), p| {
                (fx + s.buf.scratch[p].force.x, fy + s.buf.scratch[p].force.y)
            })
        };
        (sum(s.bottom_wall_range()), sum(s.top_wall_range()))
    }
}
