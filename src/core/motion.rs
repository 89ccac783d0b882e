//! Overdamped motion of the mobile particles (docs/MODEL.md, "Fluid and motion") and the integrator
//! updates (Heun's predictor and corrector, explicit Euler).
//!
//! Force balance gives the velocity directly:
//! u = u_f(y) + (1/(3π η_f)) [(e eᵀ)/c_fa + (I − e eᵀ)/c_fb] F,
//! ω = [(c_Ma e_x² + c_Mb e_y²) ω_f + τ/(4π η_f a b)] / c_Mr,
//! with the fluid u_f(y) = (γ̇ (y − y_mid), 0), ω_f = −γ̇/2 (`model.fluid_rotation`), and F, τ the
//! summed contact force and torque. The major-axis direction e = (cos θ, sin θ) is kept as a unit
//! vector next to θ and turned by the same angle increment (no trigonometry per step); it is
//! re-derived from θ at every pair-list rebuild. The formulas are written once, generic over
//! [`Lane`], for the scalar path and the lanes of four particles.

use super::contact_law::PairForce;
use super::drag::ChwangWu;
use super::geometry::Ellipse;
use super::geometry::broad_phase::PairList;
use super::geometry::ellipse::shape_matrix;
use super::geometry::narrow_phase::{rotate_unit, rotate_unit_x4};
use super::guards::PassReport;
use super::lanes::{F4, LANES, Lane};
use super::params::Derived;
use super::state::{Dof, Pose};
use super::units::FLUID_VISCOSITY;
use std::f64::consts::PI;
use std::ops::{Mul, Sub};

/// Per-particle scratch of a step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Scratch {
    /// Start-of-step pose (Heun).
    pub pose0: Pose,
    /// Contact force and torque (F_x, F_y, τ) at the last evaluation, for the wall particles
    /// (the top wall's F_y drives it); a mobile particle's is gathered when asked for
    /// ([`gather`]), not stored by the particle pass.
    pub force: Dof,
}

/// What the particle pass does after computing velocities.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Advance {
    /// Velocities only (an evaluation between steps).
    None,
    /// Save S_n, then S* = S_n + δt v0.
    Predictor,
    /// S_{n+1} = S_n + δt (v0 + v1)/2.
    Corrector,
    /// S_{n+1} = S_n + δt v0.
    Euler,
}

/// Overdamped mobilities.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mobility {
    /// 1/(3π η_f c_fa).
    pub major: f64,
    /// 1/(3π η_f c_fb).
    pub minor: f64,
    /// Chwang–Wu coefficients (c_Ma, c_Mb, c_Mr).
    pub drag: ChwangWu,
    /// 1/c_Mr.
    pub inv_c_mr: f64,
    /// ω_f/γ̇ (−1/2: half the flow's vorticity).
    pub rotation_per_shear_rate: f64,
}

impl Mobility {
    /// From the derived parameters.
    pub fn new(d: &Derived) -> Self {
        Mobility {
            major: d.mobility_major,
            minor: d.mobility_minor,
            drag: d.drag,
            inv_c_mr: 1.0 / d.drag.c_mr,
            rotation_per_shear_rate: d.fluid_rotation,
        }
    }

    /// Rotational mobility 1/(4π η_f a b c_Mr) of a particle with semi-axes a, b.
    pub fn rotational(&self, a: f64, b: f64) -> f64 {
        1.0 / (4.0 * PI * FLUID_VISCOSITY * a * b * self.drag.c_mr)
    }
}

/// The body of a particle at pose p.
#[inline]
pub fn body_of(p: &Pose, a: f64, b: f64) -> Ellipse {
    Ellipse::with_direction(p.x, p.y, a, b, p.cos, p.sin)
}

/// Sum of the contact forces and torques on particle p over its pairs, in pair order (the same
/// order whatever the thread count), from the pair pass's [`PairForce`]s: first the pairs (·, p),
/// whose force p receives negated (subtracted, which is bit for bit adding the negation), then
/// the run of pairs (p, ·). Pairs not in contact contribute exact zeros.
#[inline]
pub fn gather(force: &[PairForce], pairs: &PairList, p: usize) -> Dof {
    gather_entries(force, pairs.as_second(p), pairs.as_first(p))
}

/// [`gather`] over a particle's pairs as the second particle (`second`) and as the first
/// (`first`).
#[inline(always)]
fn gather_entries(force: &[PairForce], second: &[u32], first: std::ops::Range<usize>) -> Dof {
    let mut f = Dof::default();
    for &k in second {
        let o = &force[k as usize];
        f.x -= o.fx;
        f.y -= o.fy;
        f.theta += o.torque_j;
    }
    for o in &force[first] {
        f.x += o.fx;
        f.y += o.fy;
        f.theta += o.torque_i;
    }
    f
}

/// Inputs of a particle pass over the mobile particles.
pub struct ParticlePass<'a> {
    /// Pair forces of the evaluated stage
    /// ([`StageBuffers::force`](super::contact_law::StageBuffers)).
    pub force: &'a [PairForce],
    /// Pair list (for its incidence).
    pub pairs: &'a PairList,
    /// External forces and torques (tests).
    pub external: Option<&'a [Dof]>,
    /// Major semi-axes.
    pub a: &'a [f64],
    /// Rotational mobility of each particle, 1/(4π η_f a b c_Mr).
    pub rotational_mobility: &'a [f64],
    /// Factor on each particle's printed translational mobility (the drag law's; 1 as printed).
    pub translational_scale: &'a [f64],
    /// Positions at the last rebuild (skin criterion).
    pub ref_pos: &'a [(f64, f64)],
    /// Angles at the last rebuild (skin criterion of the pruned ellipse list).
    pub ref_theta: &'a [f64],
    /// Fluid shear rate γ̇ at this stage.
    pub shear_rate: f64,
    /// Middle line y_mid of the fluid profile.
    pub y_mid: f64,
    /// The fluid's y-velocity gradient ẏ_w/h (u_f,y = ẏ_w y/h, the bottom wall line at y = 0)
    /// when it dilates with the cell ([`FluidDilation::Affine`](super::params::FluidDilation));
    /// 0 in the model (u_f,y = 0, and no term is added).
    pub fluid_dilation: f64,
    /// Mobilities.
    pub mobility: Mobility,
    /// Time step.
    pub dt: f64,
    /// What to do after the velocities.
    pub advance: Advance,
    /// First-stage velocities (for the corrector).
    pub vel0: &'a [Dof],
    /// Discs (α = 1): isotropic, the direction need not be integrated.
    pub discs: bool,
}

impl ParticlePass<'_> {
    /// Process the chunk of mobile particles starting at `base`: [`LANES`] particles at a time
    /// (in the AVX2 build when the processor has it), the rest and any run with external forces
    /// one by one. Each lane performs the scalar path's operations in its order, so the results
    /// are the same bit for bit
    /// (`run_command::the_avx2_baseline_and_scalar_paths_give_byte_identical_results`).
    pub fn run(
        &self,
        base: usize,
        pose: &mut [Pose],
        scratch: &mut [Scratch],
        vel: &mut [Dof],
        bodies: &mut [Ellipse],
    ) -> PassReport {
        let mut report = PassReport::default();
        let lanes = if self.external.is_none() && lanes_enabled() { pose.len() / LANES } else { 0 };
        #[cfg(target_arch = "x86_64")]
        if lanes > 0 && super::lanes::avx2() {
            // SAFETY: `avx2()` checked that this processor runs AVX2.
            #[allow(unsafe_code)]
            unsafe {
                self.groups_avx2(base, lanes, pose, scratch, vel, bodies, &mut report)
            };
        } else {
            self.groups(base, lanes, pose, scratch, vel, bodies, &mut report);
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.groups(base, lanes, pose, scratch, vel, bodies, &mut report);
        for off in lanes * LANES..pose.len() {
            self.one(base, off, pose, scratch, vel, bodies, &mut report);
        }
        report
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    fn groups_avx2(
        &self,
        base: usize,
        groups: usize,
        pose: &mut [Pose],
        scratch: &mut [Scratch],
        vel: &mut [Dof],
        bodies: &mut [Ellipse],
        report: &mut PassReport,
    ) {
        self.groups(base, groups, pose, scratch, vel, bodies, report)
    }

    /// The first `groups` × [`LANES`] particles of the chunk, [`LANES`] at a time.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn groups(
        &self,
        base: usize,
        groups: usize,
        pose: &mut [Pose],
        scratch: &mut [Scratch],
        vel: &mut [Dof],
        bodies: &mut [Ellipse],
        report: &mut PassReport,
    ) {
        let dt = self.dt;
        let turn = !self.discs;
        let load = |f: &dyn Fn(usize) -> f64| F4(std::array::from_fn(f));
        for g in 0..groups {
            let o = g * LANES;
            let mut force = [Dof::default(); LANES];
            for (f, (second, first)) in
                force.iter_mut().zip(self.pairs.incidence_run(base + o, LANES))
            {
                *f = gather_entries(self.force, second, first);
            }
            let q = &pose[o..o + LANES];
            let (ux, uy, omega) = self.velocity(
                F4::load(&self.translational_scale[base + o..]),
                (load(&|l| force[l].x), load(&|l| force[l].y), load(&|l| force[l].theta)),
                (load(&|l| q[l].y), load(&|l| q[l].cos), load(&|l| q[l].sin)),
                F4::load(&self.rotational_mobility[base + o..]),
            );
            for l in 0..LANES {
                vel[o + l] = Dof { x: ux.0[l], y: uy.0[l], theta: omega.0[l] };
            }
            if !F4::all_finite([ux, uy, omega]) {
                report.nonfinite = true;
            }
            // The velocity the step moves with, and whether it starts from the saved `pose0`
            // (the corrector) or from the current pose (the predictor and Euler, which save it;
            // reading it back from `pose0` instead measured 10 % slower).
            let (from_saved, v) = match self.advance {
                Advance::None => continue,
                Advance::Predictor | Advance::Euler => {
                    for l in 0..LANES {
                        scratch[o + l].pose0 = pose[o + l];
                    }
                    (false, (ux, uy, omega))
                }
                Advance::Corrector => {
                    let v0 = &self.vel0[base + o..base + o + LANES];
                    let mean = (
                        0.5 * (load(&|l| v0[l].x) + ux),
                        0.5 * (load(&|l| v0[l].y) + uy),
                        0.5 * (load(&|l| v0[l].theta) + omega),
                    );
                    (true, mean)
                }
            };
            let start = |l: usize| if from_saved { scratch[o + l].pose0 } else { pose[o + l] };
            let p0: [Pose; LANES] = std::array::from_fn(start);
            let Coords { x, y, theta, cos, sin } = advance(
                Coords {
                    x: load(&|l| p0[l].x),
                    y: load(&|l| p0[l].y),
                    theta: load(&|l| p0[l].theta),
                    cos: load(&|l| p0[l].cos),
                    sin: load(&|l| p0[l].sin),
                },
                v,
                dt,
                turn,
            );
            for l in 0..LANES {
                pose[o + l] =
                    Pose { x: x.0[l], y: y.0[l], theta: theta.0[l], cos: cos.0[l], sin: sin.0[l] };
            }
            let a = F4::load(&self.a[base + o..]);
            if self.discs {
                for l in 0..LANES {
                    bodies[o + l].x = x.0[l];
                    bodies[o + l].y = y.0[l];
                }
            } else {
                let b = load(&|l| bodies[o + l].b);
                let (m11, m12, m22) = shape_matrix(a, b, cos, sin);
                // The semi-axes and tr M = a² + b² do not change.
                for l in 0..LANES {
                    let body = &mut bodies[o + l];
                    (body.x, body.y) = (x.0[l], y.0[l]);
                    (body.m11, body.m12, body.m22) = (m11.0[l], m12.0[l], m22.0[l]);
                }
            }
            if matches!(self.advance, Advance::Corrector | Advance::Euler) {
                let (dx, dy) = (
                    x - load(&|l| self.ref_pos[base + o + l].0),
                    y - load(&|l| self.ref_pos[base + o + l].1),
                );
                let turned = (theta - F4::load(&self.ref_theta[base + o..])).abs();
                let d2 = boundary_displacement2(dx * dx + dy * dy, turned, a, self.discs);
                for l in 0..LANES {
                    if d2.0[l] > report.max_displacement2 {
                        report.max_displacement2 = d2.0[l];
                    }
                }
            }
        }
    }

    /// The overdamped velocity (u_x, u_y, ω) of particles (one or a lane of them) at height y
    /// with direction e = (cos, sin), from the summed force and torque (F_x, F_y, τ), the drag
    /// law's size factor k on the force (exactly 1 for the printed law) and the rotational
    /// mobility 1/(4π η_f a b c_Mr): u = u_f(y) + k [(e eᵀ)/c_fa + (I − e eᵀ)/c_fb] F/(3π η_f),
    /// ω = (c_Ma e_x² + c_Mb e_y²) ω_f/c_Mr + τ/(4π η_f a b c_Mr) (docs/MODEL.md); plus
    /// u_f,y = (ẏ_w/h) y when the fluid dilates with the cell.
    #[inline(always)]
    fn velocity<T: Lane + Sub<f64, Output = T>>(
        &self,
        k: T,
        (fx, fy, torque): (T, T, T),
        (y, c, s): (T, T, T),
        rotational_mobility: T,
    ) -> (T, T, T)
    where
        f64: Mul<T, Output = T>,
    {
        let m = &self.mobility;
        let dm = m.major - m.minor;
        // ω_f = (ω_f/γ̇) γ̇, an f64 product (spelled out: `f64: Mul<T>` is in scope).
        let fluid_rotation = <f64 as Mul<f64>>::mul(m.rotation_per_shear_rate, self.shear_rate);
        let (fx, fy) = (k * fx, k * fy);
        let ef = c * fx + s * fy;
        let ux = self.shear_rate * (y - self.y_mid) + m.minor * fx + dm * ef * c;
        let mut uy = m.minor * fy + dm * ef * s;
        if self.fluid_dilation != 0.0 {
            uy = uy + self.fluid_dilation * y;
        }
        let coupling = (m.drag.c_ma * c * c + m.drag.c_mb * s * s) * m.inv_c_mr;
        (ux, uy, coupling * fluid_rotation + torque * rotational_mobility)
    }

    /// Particle `off` of the chunk on its own.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn one(
        &self,
        base: usize,
        off: usize,
        pose: &mut [Pose],
        scratch: &mut [Scratch],
        vel: &mut [Dof],
        bodies: &mut [Ellipse],
        report: &mut PassReport,
    ) {
        let dt = self.dt;
        let p = base + off;
        let mut f = gather(self.force, self.pairs, p);
        if let Some(ext) = self.external {
            f.x += ext[p].x;
            f.y += ext[p].y;
            f.theta += ext[p].theta;
        }
        let q = pose[off];
        let (ux, uy, omega) = self.velocity(
            self.translational_scale[p],
            (f.x, f.y, f.theta),
            (q.y, q.cos, q.sin),
            self.rotational_mobility[p],
        );
        let v = Dof { x: ux, y: uy, theta: omega };
        vel[off] = v;
        if !(ux.is_finite() && uy.is_finite() && omega.is_finite()) {
            report.nonfinite = true;
        }
        let turn = !self.discs;
        let next = match self.advance {
            Advance::None => return,
            Advance::Predictor | Advance::Euler => {
                scratch[off].pose0 = q;
                advance_pose(&q, (ux, uy, omega), dt, turn)
            }
            Advance::Corrector => {
                let v0 = self.vel0[p];
                let mean = (0.5 * (v0.x + v.x), 0.5 * (v0.y + v.y), 0.5 * (v0.theta + v.theta));
                advance_pose(&scratch[off].pose0, mean, dt, turn)
            }
        };
        pose[off] = next;
        if self.discs {
            // A disc's shape matrix a²I does not turn.
            bodies[off].x = next.x;
            bodies[off].y = next.y;
        } else {
            bodies[off] = body_of(&next, self.a[p], bodies[off].b);
        }
        if matches!(self.advance, Advance::Corrector | Advance::Euler) {
            let (rx, ry) = self.ref_pos[p];
            let moved = (next.x - rx) * (next.x - rx) + (next.y - ry) * (next.y - ry);
            let turned = (next.theta - self.ref_theta[p]).abs();
            let d2 = boundary_displacement2(moved, turned, self.a[p], self.discs);
            if d2 > report.max_displacement2 {
                report.max_displacement2 = d2;
            }
        }
    }
}

/// Whether the particle pass takes [`LANES`] particles at a time: yes unless
/// `ARREST_SCALAR_PARTICLES` is set (the test that the two paths agree, and benchmarks).
fn lanes_enabled() -> bool {
    use std::sync::OnceLock;
    static LANES_ON: OnceLock<bool> = OnceLock::new();
    *LANES_ON.get_or_init(|| std::env::var_os("ARREST_SCALAR_PARTICLES").is_none())
}

/// The square of how far any boundary point of a particle can have moved since the last
/// rebuild: (|Δr| + a |Δθ|)² for an ellipse (a point at distance ≤ a from the centre turns by
/// at most a |Δθ|), |Δr|² for a disc, whose turning moves no boundary. `moved` is |Δr|², `turned`
/// |Δθ|. The pair list stays valid while this is below (skin/2)² for every particle
/// (docs/MODEL.md, "Broad phase").
#[inline(always)]
pub fn boundary_displacement2<T: Lane>(moved: T, turned: T, a: T, disc: bool) -> T {
    if disc {
        moved
    } else {
        let reach = moved.sqrt() + a * turned;
        reach * reach
    }
}

/// A pose's coordinates: centre, angle and direction e = (cos θ, sin θ), of one particle (`f64`)
/// or of a lane of them ([`F4`]).
#[derive(Clone, Copy)]
struct Coords<T> {
    x: T,
    y: T,
    theta: T,
    cos: T,
    sin: T,
}

/// Turning a unit vector by an angle: [`rotate_unit`] for one particle, [`rotate_unit_x4`] (the
/// same bit for bit in each lane) for a lane of them.
trait Turn: Lane {
    fn rotate_unit(ux: Self, uy: Self, angle: Self) -> (Self, Self);
}

impl Turn for f64 {
    #[inline(always)]
    fn rotate_unit(ux: f64, uy: f64, angle: f64) -> (f64, f64) {
        rotate_unit(ux, uy, angle)
    }
}

impl Turn for F4 {
    #[inline(always)]
    fn rotate_unit(ux: F4, uy: F4, angle: F4) -> (F4, F4) {
        rotate_unit_x4(ux, uy, angle)
    }
}

/// Coordinates q moved by velocity (u_x, u_y, ω) over dt — the one update of every integrator
/// stage (the corrector passes the mean of its two velocities): x += dt u, θ += dt ω, and e
/// turned by dt ω (not for discs, whose direction is irrelevant; it is re-derived from θ at the
/// next rebuild).
#[inline(always)]
fn advance<T: Turn>(
    q: Coords<T>,
    (ux, uy, omega): (T, T, T),
    dt: f64,
    turn_direction: bool,
) -> Coords<T>
where
    f64: Mul<T, Output = T>,
{
    let turn = dt * omega;
    let (cos, sin) =
        if turn_direction { T::rotate_unit(q.cos, q.sin, turn) } else { (q.cos, q.sin) };
    Coords { x: q.x + dt * ux, y: q.y + dt * uy, theta: q.theta + turn, cos, sin }
}

/// [`advance`] of one particle's pose.
#[inline]
fn advance_pose(q: &Pose, v: (f64, f64, f64), dt: f64, turn_direction: bool) -> Pose {
    let c = Coords { x: q.x, y: q.y, theta: q.theta, cos: q.cos, sin: q.sin };
    let Coords { x, y, theta, cos, sin } = advance(c, v, dt, turn_direction);
    Pose { x, y, theta, cos, sin }
}
