//! Errors of the simulation core: bad parameters, impossible set-ups, and numerical failures
//! caught by the step guard.

use super::guards::StepFailure;

/// An error from the simulation core.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CoreError {
    /// A parameter outside its allowed range.
    #[error("invalid {field} = {value}: allowed {allowed}")]
    Parameter {
        /// The parameter's name.
        field: &'static str,
        /// The rejected value.
        value: f64,
        /// The allowed range, in words.
        allowed: &'static str,
    },
    /// A set-up the core cannot simulate (e.g. a periodic box too short for unique images).
    #[error("invalid set-up: {0}")]
    Setup(String),
    /// A step produced a state that is not physical (non-finite or runaway values); the step
    /// was undone.
    #[error("numerical failure: {0}")]
    Step(StepFailure),
}
