//! Typed errors of the DMP core. Every message says what is wrong with the data and how to fix it,
//! because it ends up in front of a clinician or on a command line.

use thiserror::Error;

/// Errors raised while validating, learning or rolling out a movement primitive.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DmpError {
    /// Fewer samples than the learning scheme needs (the derivatives need at least three, the
    /// regression needs more samples than kernels).
    #[error("too few samples: {got}, at least {needed} are needed")]
    TooFewSamples { got: usize, needed: usize },
    /// A value is NaN or infinite.
    #[error("sample {sample} of '{column}' is not a finite number")]
    NotFinite { column: String, sample: usize },
    /// Timestamps must increase strictly.
    #[error("time does not increase strictly at sample {sample} ({previous} s then {current} s)")]
    TimeNotIncreasing {
        sample: usize,
        previous: f64,
        current: f64,
    },
    /// Columns of different lengths, or vectors of the wrong dimension.
    #[error("inconsistent dimensions: {0}")]
    Inconsistent(String),
    /// A parameter outside its valid range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// The linear system of the regression could not be solved.
    #[error("the regression is singular: {0}")]
    Singular(String),
    /// The caller asked a long computation to stop (through its progress callback).
    #[error("stopped before it finished")]
    Stopped,
}
