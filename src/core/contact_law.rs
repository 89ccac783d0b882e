//! The contact law (docs/MODEL.md, "Forces and torques"), evaluated over the pair list: the narrow
//! phase of the particle shape, then
//!
//! - the harmonic normal force f_n = k_n δn n on i (n from j to i), −f_n on j;
//! - a scalar tangential spring ξ per contact, force +k_t ξ t on i with t = n rotated by +90°,
//!   capped by Coulomb: k_t |ξ| ≤ μp k_n δn. The spring rate is the relative tangential
//!   velocity at the contact point, v_t = [(u_j + ω_j ẑ×(c−r_j)) − (u_i + ω_i ẑ×(c−r_i))]·t;
//! - torques (c − r_i) × f on i and (c − r_j) × (−f) on j: the normal force has a lever arm on
//!   an ellipse, which is what turns frictionless ellipses.
//!
//! A contact that forms inside a step starts its spring at the estimated moment of touching, not
//! at the step boundary: ξ = τ v_t with τ = δn/δ̇n (capped at δt) the time since the overlap
//! began. Starting it unstretched at the end of the step (the contact's actual age being anywhere
//! in [0, δt]) leaves an O(δt v_t) error in a state variable at every contact formation, which
//! made frictional Heun first order (docs/ACCURACY.md).
//!
//! A pass is a pure function of the configuration, the warm starts and the springs it is given;
//! results go to per-pair stage buffers. The frictionless law is a separate instantiation that
//! has no spring state at all.

use super::geometry::Ellipse;
use super::geometry::broad_phase::PairList;
#[cfg(target_arch = "x86_64")]
use super::geometry::narrow_phase::warm_normals_x4_avx2;
use super::geometry::narrow_phase::{
    ContactGeometry, PairWarmStart, WarmLanesIn, WarmLanesOut, apart_at, contact_discs,
    contact_ellipses, warm_normals_x4,
};
use super::guards::PassReport;
use super::lanes::LANES;
use super::parallel;
use super::state::Dof;

/// Contact force and torques of one pair at one evaluation: the force (f_x, f_y) on i (−f on j)
/// and the torques τ_i on i and τ_j on j. 32 bytes, a third less than the 48 of the layout
/// before it ([f_x, f_y, τ_i] and [−f_x, −f_y, τ_j]): the gather subtracts the force for the
/// pair's second particle, which is bit for bit adding its negation (IEEE 754: x − y is
/// x + (−y)), and reads a particle's pairs as the second and as the first in two loops
/// ([`PairList::as_second`], [`PairList::as_first`]), so that no entry needs a selection. With
/// it the memory-bound N = 10 000 step ran 12–15 % faster; a single loop that selects the
/// sign and the torque per entry cost 5–12 % more instructions (docs/BENCHMARKS.md).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct PairForce {
    /// Force on i, x.
    pub fx: f64,
    /// Force on i, y.
    pub fy: f64,
    /// Torque on i.
    pub torque_i: f64,
    /// Torque on j.
    pub torque_j: f64,
}

/// The forces of a pair not in contact (the gather subtracts +0 for j, which adds the −0 the
/// 48-byte layout stored).
pub const NO_FORCE: PairForce = PairForce { fx: 0.0, fy: 0.0, torque_i: 0.0, torque_j: 0.0 };

/// The pair force with (f_x, f_y) on i and torques τ_i, τ_j.
#[inline(always)]
pub fn pair_force(fx: f64, fy: f64, torque_i: f64, torque_j: f64) -> PairForce {
    PairForce { fx, fy, torque_i, torque_j }
}

/// Geometry of one contact at one evaluation; meaningful only when the pair's warm start says
/// it is in contact.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairContact {
    /// r_j − r_i through the periodic image, x.
    pub rx: f64,
    /// r_j − r_i, y.
    pub ry: f64,
    /// Normal overlap δn > 0.
    pub overlap: f64,
    /// Normal n (from j to i), x.
    pub nx: f64,
    /// Normal, y.
    pub ny: f64,
    /// Contact point relative to r_i, x.
    pub cx: f64,
    /// Contact point relative to r_i, y.
    pub cy: f64,
    /// Tangential spring ξ after the Coulomb cap (0 when frictionless).
    pub spring: f64,
}

/// Everything one evaluation writes per pair.
#[derive(Clone, Debug, Default)]
pub struct StageBuffers {
    /// Forces and torques, per pair ([`PairForce`]).
    pub force: Vec<PairForce>,
    /// Contact geometry (valid where `warm[k].in_contact()`).
    pub contact: Vec<PairContact>,
    /// Warm starts for the next evaluation; `in_contact()` is the contact flag of this one.
    pub warm: Vec<PairWarmStart>,
    /// The second stage's copy of the first stage's capped spring ξ0 and slip rate v_t0, for
    /// the pairs in contact at both stages (the predictor ξ* = ξ0 + δt v_t0 computes them): the
    /// commit reads them here instead of the first stage's contact and velocities again. Empty
    /// in the buffers of any other pass (frictionless scenes, the first stage).
    pub start: Vec<[f64; 2]>,
}

impl StageBuffers {
    /// Size the buffers for `n` pairs; [`StageBuffers::start`] only if `with_start` (a pass
    /// with [`SpringInput::Predicted`], the only one that writes it), else empty.
    pub fn resize(&mut self, n: usize, with_start: bool) {
        self.force.resize(n, NO_FORCE);
        self.contact.resize(n, PairContact::default());
        self.warm.resize(n, PairWarmStart::COLD);
        self.start.resize(if with_start { n } else { 0 }, [0.0; 2]);
    }
}

/// The tangential springs a pass starts from.
pub enum SpringInput<'a> {
    /// No friction: no springs exist.
    None,
    /// The springs ξ_n of the state (first stage of a step).
    State(&'a [f64]),
    /// The Heun predictor ξ* = ξ0 + δt v_t0 from the first stage's contacts and velocities.
    Predicted {
        /// First-stage buffers.
        stage0: &'a StageBuffers,
        /// First-stage velocities (u_x, u_y, ω) of all particles.
        velocity: &'a [Dof],
        /// Time step.
        dt: f64,
    },
}

/// Inputs of a pair pass.
pub struct PairPass<'a> {
    /// Shapes at the evaluated configuration.
    pub bodies: &'a [Ellipse],
    /// The pair list.
    pub pairs: &'a PairList,
    /// Warm starts to start from.
    pub warm_in: &'a [PairWarmStart],
    /// Springs to start from.
    pub springs: SpringInput<'a>,
    /// k_n.
    pub normal_stiffness: f64,
    /// k_t.
    pub tangential_stiffness: f64,
    /// μp.
    pub friction: f64,
}

/// The narrow phase of one particle shape.
pub trait Shape {
    /// Contact of bodies i and j with r = r_j − r_i, given the pair's warm start.
    fn contact(
        bi: &Ellipse,
        bj: &Ellipse,
        rx: f64,
        ry: f64,
        warm: PairWarmStart,
    ) -> (PairWarmStart, Option<ContactGeometry>);

    /// Whether pairs already in contact are solved [`LANES`] at a time.
    const BATCH_WARM: bool;

    /// Groups of [`LANES`] pairs already in contact (the AVX2 build if `AVX2`); a lane of `out`
    /// that is not converged must be solved with [`Shape::contact`].
    #[inline(always)]
    fn warm_contacts<const AVX2: bool>(_inputs: &[WarmLanesIn], _out: &mut [WarmLanesOut]) {}

    /// Whether a pair out of contact at its last evaluation, which left `lambda` ∈ (0, 1), is
    /// proven apart at that λ ([`apart_at`]): then [`Shape::contact`] would return
    /// `(PairWarmStart::apart(lambda), None)`, and the caller writes that without solving.
    #[inline(always)]
    fn apart_at_last(_bi: &Ellipse, _bj: &Ellipse, _rx: f64, _ry: f64, _lambda: f64) -> bool {
        false
    }
}

/// Discs: δ = r_i + r_j − |r| exactly, no warm start needed.
pub struct Discs;
/// Ellipses: Perram–Wertheim detection, common-normal refinement.
pub struct Ellipses;

impl Shape for Discs {
    const BATCH_WARM: bool = false;

    #[inline(always)]
    fn contact(
        bi: &Ellipse,
        bj: &Ellipse,
        rx: f64,
        ry: f64,
        _warm: PairWarmStart,
    ) -> (PairWarmStart, Option<ContactGeometry>) {
        let g = contact_discs(bi.a, bj.a, rx, ry);
        (if g.is_some() { PairWarmStart::contact(0.0, 0.0) } else { PairWarmStart::COLD }, g)
    }
}

impl Shape for Ellipses {
    const BATCH_WARM: bool = true;

    #[inline(always)]
    fn apart_at_last(bi: &Ellipse, bj: &Ellipse, rx: f64, ry: f64, lambda: f64) -> bool {
        apart_at(bi, bj, rx, ry, lambda)
    }

    #[inline(always)]
    fn warm_contacts<const AVX2: bool>(inputs: &[WarmLanesIn], out: &mut [WarmLanesOut]) {
        #[cfg(target_arch = "x86_64")]
        if AVX2 {
            // SAFETY: AVX2 is set only on the path that checked `lanes::avx2()`.
            #[allow(unsafe_code)]
            unsafe {
                warm_normals_x4_avx2(inputs, out)
            };
            return;
        }
        warm_normals_x4(inputs, out);
    }

    #[inline(always)]
    fn contact(
        bi: &Ellipse,
        bj: &Ellipse,
        rx: f64,
        ry: f64,
        warm: PairWarmStart,
    ) -> (PairWarmStart, Option<ContactGeometry>) {
        contact_ellipses(bi, bj, rx, ry, warm)
    }
}

/// Velocity of j's material point at the contact relative to i's: (u_j + ω_j ẑ×(c − r_j)) −
/// (u_i + ω_i ẑ×(c − r_i)), with ẑ×(x, y) = (−y, x).
#[inline]
fn relative_contact_velocity(c: &PairContact, vi: &Dof, vj: &Dof) -> (f64, f64) {
    let (ljx, ljy) = (c.cx - c.rx, c.cy - c.ry);
    let vix = vi.x - vi.theta * c.cy;
    let viy = vi.y + vi.theta * c.cx;
    let vjx = vj.x - vj.theta * ljy;
    let vjy = vj.y + vj.theta * ljx;
    (vjx - vix, vjy - viy)
}

/// Relative tangential velocity v_t at a contact (along t = n rotated by +90°), from the
/// velocities of i and j.
#[inline]
pub fn slip_rate(c: &PairContact, vi: &Dof, vj: &Dof) -> f64 {
    let (dx, dy) = relative_contact_velocity(c, vi, vj);
    -dx * c.ny + dy * c.nx
}

/// Rate of change of the overlap, δ̇n = (v_j − v_i)·n at the contact point (n from j to i;
/// length per time): positive while the bodies approach. Exact to O(δn) for ellipses (the
/// support points, not the midpoint, carry the rotational part).
#[inline]
pub fn approach_rate(c: &PairContact, vi: &Dof, vj: &Dof) -> f64 {
    let (dx, dy) = relative_contact_velocity(c, vi, vj);
    dx * c.nx + dy * c.ny
}

/// The spring ξ capped by Coulomb, clamped to [−cap, cap] with cap = μp k_n δn/k_t, i.e.
/// k_t |ξ| ≤ μp k_n δn (docs/MODEL.md; ξ and cap are lengths): `f64::clamp`'s
/// operations without its check of the bounds, which panics on a NaN cap — the overlap of a
/// step that has already gone non-finite at its first stage, whose second stage must run on to
/// the particles' test of their velocities and the step's clean refusal.
#[inline(always)]
pub fn coulomb_cap(xi: f64, cap: f64) -> f64 {
    let xi = if xi < -cap { -cap } else { xi };
    if xi > cap { cap } else { xi }
}

/// Age τ of a contact first seen at the end of a step of length δt: δn/δ̇n, at most δt. A pair
/// whose overlap is not growing at the end of the step touched at an unknown moment; the middle
/// of the step is the unbiased guess.
#[inline]
pub fn contact_age(overlap: f64, approach_rate: f64, dt: f64) -> f64 {
    if approach_rate > 0.0 { (overlap / approach_rate).min(dt) } else { 0.5 * dt }
}

impl PairPass<'_> {
    /// Evaluate all pairs into `out`, choosing the shape and the friction law.
    pub fn run(&self, discs: bool, out: &mut StageBuffers) -> PassReport {
        out.resize(self.pairs.len(), matches!(self.springs, SpringInput::Predicted { .. }));
        match (discs, &self.springs) {
            (true, SpringInput::None) => self.run_as::<Discs, NO_SPRINGS>(out),
            (true, SpringInput::State(_)) => self.run_as::<Discs, STATE_SPRINGS>(out),
            (true, SpringInput::Predicted { .. }) => self.run_as::<Discs, PREDICTED_SPRINGS>(out),
            (false, SpringInput::None) => self.run_as::<Ellipses, NO_SPRINGS>(out),
            (false, SpringInput::State(_)) => self.run_as::<Ellipses, STATE_SPRINGS>(out),
            (false, SpringInput::Predicted { .. }) => {
                self.run_as::<Ellipses, PREDICTED_SPRINGS>(out)
            }
        }
    }

    fn run_as<S: Shape, const SPRINGS: u8>(&self, out: &mut StageBuffers) -> PassReport {
        let cap_per_overlap = self.friction * self.normal_stiffness / self.tangential_stiffness;
        let springs = SpringView::of(&self.springs);
        parallel::map_reduce4(
            &mut out.force,
            &mut out.contact,
            &mut out.warm,
            &mut out.start,
            |base, force, contact, warm_out, start| {
                let out = PairOut { force, contact, warm_out, start, cap_per_overlap, springs };
                self.chunk::<S, SPRINGS>(base, out)
            },
            PassReport::merge,
        )
        .unwrap_or_default()
    }

    /// One thread's range of pairs, in the AVX2 build of the same code when the processor has
    /// it (the results are identical: see [`lanes`](super::lanes)).
    fn chunk<S: Shape, const SPRINGS: u8>(&self, base: usize, out: PairOut<'_>) -> PassReport {
        #[cfg(target_arch = "x86_64")]
        if super::lanes::avx2() {
            // SAFETY: `avx2()` checked that this processor runs AVX2.
            #[allow(unsafe_code)]
            return unsafe { self.chunk_avx2::<S, SPRINGS>(base, out) };
        }
        self.chunk_body::<S, SPRINGS, false>(base, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn chunk_avx2<S: Shape, const SPRINGS: u8>(&self, base: usize, out: PairOut<'_>) -> PassReport {
        self.chunk_body::<S, SPRINGS, true>(base, out)
    }

    /// The pairs of a range in blocks of [`BLOCK`]: each pair is classified in order (far apart,
    /// warm contact, or the rest); the rest are solved at once, the block's warm contacts after
    /// it, [`LANES`] at a time through [`Shape::warm_contacts`]. Every pair's result depends on
    /// its own inputs only, so the order changes nothing.
    #[inline(always)]
    fn chunk_body<S: Shape, const SPRINGS: u8, const AVX2: bool>(
        &self,
        base: usize,
        mut out: PairOut<'_>,
    ) -> PassReport {
        // A local, not a field of `out`: stores through the output slices could alias a field
        // for all the compiler knows, so it would load and store it at every contact.
        let mut report = PassReport::default();
        let mut queue = [0_u32; BLOCK];
        let mut queue_scale = [0.0_f64; BLOCK];
        let mut inputs = [WarmLanesIn::default(); BLOCK / LANES];
        let mut solved = [WarmLanesOut::default(); BLOCK / LANES];
        let len = out.force.len();
        // This range's part of the pair list, indexed by the offset in the range.
        let (pi, pj) = (&self.pairs.i[base..base + len], &self.pairs.j[base..base + len]);
        let shift = &self.pairs.shift[base..base + len];
        let warm_in = &self.warm_in[base..base + len];
        let mut start = 0;
        while start < len {
            let end = (start + BLOCK).min(len);
            let mut queued = 0;
            for off in start..end {
                let (i, j) = (pi[off] as usize, pj[off] as usize);
                let (bi, bj) = (&self.bodies[i], &self.bodies[j]);
                let rx = bj.x + shift[off] - bi.x;
                let ry = bj.y - bi.y;
                let warm = warm_in[off];
                let reach = bi.a + bj.a;
                if rx * rx + ry * ry >= reach * reach {
                    // Bounding circles apart.
                    out.force[off] = NO_FORCE;
                    out.warm_out[off] = warm.opened();
                    continue;
                }
                let scale = bi.b + bj.b;
                if S::BATCH_WARM && warm.in_contact() {
                    // Its lane of the block's warm contacts, filled while the bodies are at hand.
                    inputs[queued / LANES].set(queued % LANES, bi, bj, rx, ry, warm.normal());
                    queue[queued] = off as u32;
                    queue_scale[queued] = scale;
                    queued += 1;
                    continue;
                }
                // Out of contact at the last evaluation and still apart at its λ: the common
                // case for a listed pair out of contact, decided by one evaluation of F.
                let lambda = warm.lambda();
                if lambda > 0.0 && lambda < 1.0 && S::apart_at_last(bi, bj, rx, ry, lambda) {
                    out.force[off] = NO_FORCE;
                    out.warm_out[off] = PairWarmStart::apart(lambda);
                    continue;
                }
                let (warm, geometry) = S::contact(bi, bj, rx, ry, warm);
                let at = PairAt { k: base + off, off, i, j, rx, ry, scale };
                self.finish::<SPRINGS>(at, warm, geometry, &mut out, &mut report);
            }
            // The block's warm contacts, LANES at a time; a short last group repeats its
            // first pair in the spare lanes (computed, never used).
            let groups = queued.div_ceil(LANES);
            if queued % LANES != 0 {
                inputs[groups - 1].fill_from_first(queued % LANES);
            }
            S::warm_contacts::<AVX2>(&inputs[..groups], &mut solved[..groups]);
            for q in 0..queued {
                let off = queue[q] as usize;
                let (rx, ry) = inputs[q / LANES].centre_offset(q % LANES);
                let (i, j) = (pi[off] as usize, pj[off] as usize);
                let at = PairAt { k: base + off, off, i, j, rx, ry, scale: queue_scale[q] };
                // Each outcome finishes on its own path, so no result is carried between them.
                if let Some((warm, geometry)) = solved[q / LANES].lane(q % LANES) {
                    self.finish::<SPRINGS>(at, warm, geometry, &mut out, &mut report);
                } else {
                    let (warm, geometry) =
                        S::contact(&self.bodies[i], &self.bodies[j], rx, ry, warm_in[off]);
                    self.finish::<SPRINGS>(at, warm, geometry, &mut out, &mut report);
                }
            }
            start = end;
        }
        report
    }

    /// The forces, spring, torques and outputs of pair k (at `off` in the range) from its
    /// narrow-phase result.
    #[inline(always)]
    fn finish<const SPRINGS: u8>(
        &self,
        at: PairAt,
        warm: PairWarmStart,
        geometry: Option<ContactGeometry>,
        out: &mut PairOut<'_>,
        report: &mut PassReport,
    ) {
        let PairAt { k, off, i, j, rx, ry, scale } = at;
        out.warm_out[off] = warm;
        let Some(g) = geometry else {
            out.force[off] = NO_FORCE;
            return;
        };
        let kn = self.normal_stiffness;
        let kt = self.tangential_stiffness;
        report.contacts += 1;
        let fn_mag = kn * g.overlap;
        let mut fx = fn_mag * g.nx;
        let mut fy = fn_mag * g.ny;
        let mut c = PairContact {
            rx,
            ry,
            overlap: g.overlap,
            nx: g.nx,
            ny: g.ny,
            cx: g.cx,
            cy: g.cy,
            spring: 0.0,
        };
        if SPRINGS != NO_SPRINGS {
            let SpringView { state, stage0, velocity, dt } = out.springs;
            let xi = if SPRINGS == STATE_SPRINGS {
                state[k]
            } else if stage0.warm[k].in_contact() {
                let c0 = &stage0.contact[k];
                let slip0 = slip_rate(c0, &velocity[i], &velocity[j]);
                out.start[off] = [c0.spring, slip0];
                c0.spring + dt * slip0
            } else {
                // New at this stage: stretched since it began, at the first stage's velocities.
                let (vi, vj) = (&velocity[i], &velocity[j]);
                contact_age(c.overlap, approach_rate(&c, vi, vj), dt) * slip_rate(&c, vi, vj)
            };
            let cap = out.cap_per_overlap * g.overlap;
            c.spring = coulomb_cap(xi, cap);
            let ft = kt * c.spring;
            fx -= ft * g.ny;
            fy += ft * g.nx;
        }
        // (c − r_i) × f on i; (c − r_j) × (−f) on j with c − r_j = (c − r_i) − r.
        let torque_i = g.cx * fy - g.cy * fx;
        let torque_j = (g.cy - ry) * fx - (g.cx - rx) * fy;
        out.force[off] = pair_force(fx, fy, torque_i, torque_j);
        out.contact[off] = c;
        // Largest δn/(b_i + b_j), dividing only when it grows.
        if g.overlap > report.max_overlap_ratio * scale {
            report.max_overlap_ratio = g.overlap / scale;
        }
        // No finiteness test here: a non-finite force or torque makes the gathered sum of every
        // mobile particle it acts on non-finite (±∞ and NaN survive addition), hence its
        // velocity, which the particle pass tests; on a top-wall particle F_y reaches the
        // wall's velocity, which the step tests. What escapes both moves nothing (a wall
        // particle's x-force and torque). The test cost about 3 % of an ellipse step and 5–7 %
        // of a disc step (`bench --ab`, docs/BENCHMARKS.md).
    }
}

/// Where a pair's result goes and what its finish needs of the classification: pair k, at `off`
/// in the range, of particles i and j, with r = r_j − r_i and b_i + b_j.
#[derive(Clone, Copy)]
struct PairAt {
    k: usize,
    off: usize,
    i: usize,
    j: usize,
    rx: f64,
    ry: f64,
    scale: f64,
}

/// The pass's [`SpringInput`] as a compile-time case ([`NO_SPRINGS`], [`STATE_SPRINGS`],
/// [`PREDICTED_SPRINGS`]) and its data as plain slices ([`SpringView`]), so that the contact
/// finish does not match the enum at every contact.
const NO_SPRINGS: u8 = 0;
/// [`SpringInput::State`].
const STATE_SPRINGS: u8 = 1;
/// [`SpringInput::Predicted`].
const PREDICTED_SPRINGS: u8 = 2;

/// No stage buffers (what a [`SpringView`] holds when its pass starts from the state's springs).
static NO_STAGE: StageBuffers =
    StageBuffers { force: Vec::new(), contact: Vec::new(), warm: Vec::new(), start: Vec::new() };

/// The data of a [`SpringInput`], empty where its case has none.
#[derive(Clone, Copy)]
struct SpringView<'a> {
    state: &'a [f64],
    stage0: &'a StageBuffers,
    velocity: &'a [Dof],
    dt: f64,
}

impl<'a> SpringView<'a> {
    fn of(springs: &SpringInput<'a>) -> Self {
        let none = SpringView { state: &[], stage0: &NO_STAGE, velocity: &[], dt: 0.0 };
        match *springs {
            SpringInput::None => none,
            SpringInput::State(state) => SpringView { state, ..none },
            SpringInput::Predicted { stage0, velocity, dt } => {
                SpringView { stage0, velocity, dt, ..none }
            }
        }
    }
}

/// Pairs per block of a pair range (the warm contacts of a block are batched).
const BLOCK: usize = 64;

/// One thread's outputs of a pair pass, the constant of the Coulomb cap and the springs.
struct PairOut<'o> {
    force: &'o mut [PairForce],
    contact: &'o mut [PairContact],
    warm_out: &'o mut [PairWarmStart],
    start: &'o mut [[f64; 2]],
    /// μp k_n/k_t: the cap on |ξ| per unit overlap.
    cap_per_overlap: f64,
    /// The springs the pass starts from.
    springs: SpringView<'o>,
}

/// ξ0 and v_t0 of pair k (particles i, j) from the first stage's contact; (0, 0) for a pair not
/// in contact there (`in_contact0`, its warm start's flag).
#[inline(always)]
fn first_stage_spring(
    in_contact0: bool,
    stage0: &StageBuffers,
    velocity0: &[Dof],
    k: usize,
    i: usize,
    j: usize,
) -> (f64, f64) {
    if in_contact0 {
        let c = &stage0.contact[k];
        (c.spring, slip_rate(c, &velocity0[i], &velocity0[j]))
    } else {
        (0.0, 0.0)
    }
}

/// End-of-step springs: ξ_{n+1} = ξ0 + δt (v_t0 + v_t1)/2 (Heun, `stage1` given) or ξ0 + δt v_t0
/// (Euler), where ξ0 is the capped spring of the first stage. A pair that touches only at the
/// second stage gets ξ = τ v_t1 with τ its estimated age ([`contact_age`]), so that the spring
/// is second order in δt. A pair in contact at neither stage ends with ξ = 0: the spring is
/// deleted when the contact has opened.
///
/// `stage1` must come from a pass with [`SpringInput::Predicted`] from `stage0` and `velocity0`
/// (the Heun step's second stage): its [`StageBuffers::start`] holds their ξ0 and v_t0 for the
/// pairs in contact at both stages, which are read from there.
pub fn commit_springs(
    springs: &mut [f64],
    pairs: &PairList,
    stage0: &StageBuffers,
    velocity0: &[Dof],
    stage1: Option<(&StageBuffers, &[Dof])>,
    dt: f64,
) {
    let commit = Commit { pairs, stage0, velocity0, stage1, dt };
    parallel::for_each(springs, |base, springs| {
        #[cfg(target_arch = "x86_64")]
        if super::lanes::avx2() {
            // SAFETY: `avx2()` checked that this processor runs AVX2.
            #[allow(unsafe_code)]
            unsafe {
                commit.range_avx2(base, springs)
            };
            return;
        }
        commit.range(base, springs);
    });
}

/// The inputs of [`commit_springs`].
#[derive(Clone, Copy)]
struct Commit<'a> {
    pairs: &'a PairList,
    stage0: &'a StageBuffers,
    velocity0: &'a [Dof],
    stage1: Option<(&'a StageBuffers, &'a [Dof])>,
    dt: f64,
}

impl Commit<'_> {
    /// [`Commit::range`] compiled for AVX2 (the same operations; see [`lanes`](super::lanes)).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn range_avx2(&self, base: usize, springs: &mut [f64]) {
        self.range(base, springs)
    }

    /// The springs of the pairs from `base` on.
    #[inline(always)]
    fn range(&self, base: usize, springs: &mut [f64]) {
        let Commit { pairs, stage0, velocity0, stage1, dt } = *self;
        // This range's part of the pair list and the stage buffers, indexed by the offset.
        let range = base..base + springs.len();
        let (pi, pj) = (&pairs.i[range.clone()], &pairs.j[range.clone()]);
        let warm0 = &stage0.warm[range.clone()];
        let stage1 = stage1.map(|(s1, v1)| {
            let r = range.clone();
            ((&s1.warm[r.clone()], &s1.contact[r.clone()], &s1.start[r]), v1)
        });
        for (off, xi) in springs.iter_mut().enumerate() {
            let k = base + off;
            let i = pi[off] as usize;
            let j = pj[off] as usize;
            let in_contact0 = warm0[off].in_contact();
            let start = || first_stage_spring(in_contact0, stage0, velocity0, k, i, j);
            *xi = match stage1 {
                None => {
                    let (xi0, vt0) = start();
                    xi0 + dt * vt0
                }
                Some(((warm1, contact1, start1), v1)) if warm1[off].in_contact() => {
                    let c1 = &contact1[off];
                    let vt1 = slip_rate(c1, &v1[i], &v1[j]);
                    if in_contact0 {
                        // The predictor's ξ0, v_t0 (the same values as `start()`).
                        let [xi0, vt0] = start1[off];
                        xi0 + 0.5 * dt * (vt0 + vt1)
                    } else {
                        contact_age(c1.overlap, approach_rate(c1, &v1[i], &v1[j]), dt) * vt1
                    }
                }
                Some(_) => {
                    let (xi0, vt0) = start();
                    xi0 + 0.5 * dt * vt0
                }
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_coulomb_cap_is_clamp_without_its_panic() {
        // Bit for bit `f64::clamp` wherever clamp is defined (signed zeros, infinities, a NaN
        // spring), and no panic on a NaN or negative cap: the spring passes through where a
        // bound is NaN, and a negative cap (min > max) gives clamp's two comparisons' answer.
        let values = [-2.5, -1.0, -0.0, 0.0, 1e-300, 0.75, 1.0, 3.0, f64::INFINITY, f64::NAN];
        for &cap in &[0.0, -0.0, 1e-300, 0.75, 1.0, 2.0, f64::INFINITY] {
            for &xi in &values {
                let (got, want) = (coulomb_cap(xi, cap), xi.clamp(-cap, cap));
                assert_eq!(got.to_bits(), want.to_bits(), "ξ = {xi}, cap = {cap}");
                let neg = coulomb_cap(-xi, cap);
                assert_eq!(neg.to_bits(), (-xi).clamp(-cap, cap).to_bits(), "ξ = {}", -xi);
            }
        }
        for &xi in &[-1.0, 0.0, 2.0] {
            assert_eq!(coulomb_cap(xi, f64::NAN), xi, "a NaN cap leaves ξ = {xi}");
        }
        assert_eq!(coulomb_cap(0.5, -1.0), -1.0);
    }
}
