//! Errors of the simulation core: bad parameters, impossible set-ups, and numerical failures
//! caught by the step guard.

use std::fmt;

/// An error from the simulation core.
#[derive(Clone, Debug, PartialEq)]
pub enum CoreError {
    /// A parameter outside its allowed range.
    Parameter {
        /// The parameter's name.
        field: &'static str,
        /// The rejected value.
        value: f64,
        /// The allowed range, in words.
        allowed: &'static str,
    },
    /// A set-up the core cannot simulate (e.g. a periodic box too short for unique images).
    Setup(String),
    /// A step produced a state that is not physical (non-finite or runaway values).
    Numerical(String),
}

impl fmt::Display for CoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CoreError::Parameter { field, value, allowed } => {
                write!(f, "invalid {field} = {value}: allowed {allowed}")
            }
            CoreError::Setup(msg) => write!(f, "invalid set-up: {msg}"),
            CoreError::Numerical(msg) => write!(f, "numerical failure: {msg}"),
        }
    }
}

impl std::error::Error for CoreError {}
