//! In-process A/B experiments (feature `ab`; benchmark builds only, never a build for users).
//!
//! On a shared host the speed of one core moves by tens of per cent within seconds (presumably
//! another tenant on the same physical core or cache), so two binaries timed one after the
//! other, or side by side on the two cores, differ by more than most changes to the core are
//! worth (docs/BENCHMARKS.md, "Issue 13, thirteenth step"). An experiment instead builds both
//! code paths into one binary, selected by [`variant`], and `arrest bench --ab` alternates them
//! over the repetitions of one run on one core (A B B A …): both see the same host, and the ratio
//! of their mean times per repetition is the change's effect. Both paths must give the same
//! trajectory (check with `scripts/bit_identity.sh` on two builds), so alternating them does not
//! change the run.

use std::sync::atomic::{AtomicU8, Ordering};

static VARIANT: AtomicU8 = AtomicU8::new(0);

/// The code path to take: 0 (A, the reference) or 1 (B, the change).
#[inline(always)]
pub fn variant() -> u8 {
    VARIANT.load(Ordering::Relaxed)
}

/// Select the code path for what follows.
pub fn set_variant(v: u8) {
    VARIANT.store(v, Ordering::Relaxed);
}
