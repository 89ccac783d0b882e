//! What a step may not do, and what happens when it does: the [`Guards`] (overlap and wall-gap
//! limits, off by default), the [`PassReport`] every pass returns, and [`StepFailure`], the
//! structured error that names the step, the particle or pair and the quantity. The check after a
//! step and the rollback are in [`pipeline`](super::pipeline).

use super::error::CoreError;

/// Step guards (see [`System::set_guards`](super::System::set_guards)); all off by default.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Guards {
    /// Largest allowed δn/(b_i + b_j) of any contact.
    pub max_overlap_ratio: Option<f64>,
    /// Allowed range of the wall gap h.
    pub gap_range: Option<(f64, f64)>,
}

/// Reports of one pass, reduced over thread ranges with order-independent operations.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PassReport {
    /// Contacts found.
    pub contacts: u64,
    /// Largest δn/(b_i + b_j).
    pub max_overlap_ratio: f64,
    /// Largest squared displacement since the last rebuild.
    pub max_displacement2: f64,
    /// Whether a non-finite velocity appeared (where every non-finite contact force shows).
    pub nonfinite: bool,
}

impl Guards {
    /// Check the limits: a positive finite overlap ratio, a non-empty gap range.
    pub fn validate(&self) -> Result<(), CoreError> {
        if let Some(m) = self.max_overlap_ratio
            && !(m > 0.0 && m.is_finite())
        {
            return Err(CoreError::Parameter { field: "max_overlap", value: m, allowed: "> 0" });
        }
        if let Some((lo, hi)) = self.gap_range
            && !(lo >= 0.0 && hi > lo)
        {
            return Err(CoreError::Setup(format!("wall gap range [{lo}, {hi}] is empty")));
        }
        Ok(())
    }
}

impl PassReport {
    /// Combine two chunk reports.
    pub fn merge(a: PassReport, b: PassReport) -> PassReport {
        PassReport {
            contacts: a.contacts + b.contacts,
            max_overlap_ratio: a.max_overlap_ratio.max(b.max_overlap_ratio),
            max_displacement2: a.max_displacement2.max(b.max_displacement2),
            nonfinite: a.nonfinite || b.nonfinite,
        }
    }
}

/// A step that was undone: which step, at what time, and what went wrong.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("step {step} (t = {time:.6e}): {kind}")]
pub struct StepFailure {
    /// The number the step would have had (steps taken before it + 1).
    pub step: u64,
    /// The time the step started from (the system is back there).
    pub time: f64,
    /// What went wrong.
    pub kind: StepFailureKind,
}

/// What a failed step did.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StepFailureKind {
    /// A particle's position became non-finite.
    #[error("particle {particle}: non-finite position")]
    NonFinitePosition {
        /// The particle.
        particle: usize,
    },
    /// A particle's summed contact force or torque became non-finite.
    #[error("particle {particle}: non-finite contact force or torque")]
    NonFiniteForce {
        /// The particle.
        particle: usize,
    },
    /// A particle's velocity became non-finite.
    #[error("particle {particle}: non-finite velocity")]
    NonFiniteVelocity {
        /// The particle.
        particle: usize,
    },
    /// The top wall's position became non-finite.
    #[error("top wall: non-finite position")]
    NonFiniteWall,
    /// A pass reported a non-finite value that the check found in no particle's position,
    /// force or velocity and not in the top wall. The passes report only what those hold (the
    /// pair pass does not test its forces: a non-finite one reaches a velocity or the wall), so
    /// this is a defect of the core, reported rather than hidden.
    #[error("a non-finite value was reported but not found (an internal inconsistency)")]
    NonFiniteUnlocated,
    /// A contact overlapped beyond the guard's limit.
    #[error(
        "particles {i} and {j} overlap by δn/d = {ratio:.4} (d = b_i + b_j), above the limit {limit}"
    )]
    Overlap {
        /// Particle i of the pair.
        i: usize,
        /// Particle j of the pair.
        j: usize,
        /// δn/(b_i + b_j).
        ratio: f64,
        /// The guard's limit.
        limit: f64,
    },
    /// The wall gap left the guard's range.
    #[error("the top wall ran away: gap h = {gap:.6e}, outside the allowed [{lo:.4e}, {hi:.4e}]")]
    GapRunaway {
        /// The gap h reached.
        gap: f64,
        /// Lower end of the allowed range.
        lo: f64,
        /// Upper end of the allowed range.
        hi: f64,
    },
}
