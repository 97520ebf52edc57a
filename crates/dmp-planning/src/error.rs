//! What learning and planning refuse, typed: data that cannot be learned or a request that
//! cannot be planned ([`PlanError::Invalid`], with a stable code from [`code`]), a plan the
//! robot must not execute ([`Refusal`]), a learn above its own threshold ([`PoorFit`]), a learn
//! stopped before it finished, and a stored model that no longer reads. The service maps these
//! to its own error, and its HTTP layer to statuses.

use crate::learn::PoorFit;
use crate::refusal::Refusal;
use dmp_core::activities::{BindError, GridError, TemplateError};

/// Codes of problems about the data itself (the body parsed, but its numbers cannot be used).
pub mod code {
    pub const NOT_FINITE: &str = "not_finite";
    pub const RAGGED_ARRAY: &str = "ragged_array";
    pub const TIME_NOT_INCREASING: &str = "time_not_increasing";
    pub const TOO_FEW_SAMPLES: &str = "too_few_samples";
    pub const WRONG_JOINT_COUNT: &str = "wrong_joint_count";
    pub const JOINT_LIMIT_EXCEEDED: &str = "joint_limit_exceeded";
    pub const SAMPLE_RATE: &str = "sample_rate_out_of_range";
    pub const NO_TRIALS: &str = "no_trials";
    pub const INVALID_BOUNDARIES: &str = "invalid_boundaries";
    pub const INVALID_OPTIONS: &str = "invalid_options";
    pub const INVALID_POSE: &str = "invalid_pose";
    pub const LEARNING_FAILED: &str = "learning_failed";
    pub const INVALID_PLAN_REQUEST: &str = "invalid_plan_request";
    pub const PLAN_FAILED: &str = "plan_failed";
    pub const PLAN_OUTSIDE_JOINT_LIMITS: &str = "plan_outside_joint_limits";
    pub const PLAN_TOO_LARGE: &str = "plan_too_large";
    pub const PLAN_TOO_FAST: &str = "plan_too_fast";
    pub const INVALID_OBJECTS: &str = "invalid_objects";
    pub const INVALID_ACTIVITY: &str = "invalid_activity";
    pub const INVALID_GRID: &str = "invalid_grid";
    pub const NOT_AN_ACTIVITY: &str = "not_an_activity";
    pub const FIGURE_UNAVAILABLE: &str = "figure_unavailable";
    pub const INVALID_TRACE: &str = "invalid_trace";
    pub const FIT_ABOVE_THRESHOLD: &str = "fit_above_threshold";
    pub const OVER_COST_LIMIT: &str = "over_cost_limit";
    /// A free-text or integer field that cannot be stored (control characters, out of range).
    pub const INVALID_FIELD: &str = "invalid_field";
    /// A live execution that cannot be made: the task is no activity learned in Cartesian
    /// space, or the request asks what a live movement does not do.
    pub const LIVE_UNAVAILABLE: &str = "live_unavailable";
}

/// Why a learn or a plan did not happen.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// Well-formed input whose content cannot be used; `code` is one of [`code`].
    #[error("{detail}")]
    Invalid { code: &'static str, detail: String },
    /// A well-formed plan the robot cannot or must not execute.
    #[error("{0}")]
    Refused(Box<Refusal>),
    /// A learn that reproduces its demonstration worse than its own threshold.
    #[error("{0}")]
    PoorFit(Box<PoorFit>),
    /// Stopped from outside before it finished (the service shutting down); nothing was made.
    #[error("{0}")]
    Unavailable(String),
    /// A stored model that cannot be rebuilt, or a bug.
    #[error("{0}")]
    Internal(String),
}

pub type PlanResult<T> = Result<T, PlanError>;

impl PlanError {
    pub fn invalid(code: &'static str, detail: impl Into<String>) -> PlanError {
        PlanError::Invalid {
            code,
            detail: detail.into(),
        }
    }

    /// The stable code a client reads.
    pub fn code(&self) -> &'static str {
        match self {
            PlanError::Invalid { code, .. } => code,
            PlanError::Refused(r) => r.code(),
            PlanError::PoorFit(_) => code::FIT_ABOVE_THRESHOLD,
            PlanError::Unavailable(_) => "unavailable",
            PlanError::Internal(_) => "internal",
        }
    }

    /// The refusal, if this is one.
    pub fn refusal(&self) -> Option<&Refusal> {
        match self {
            PlanError::Refused(r) => Some(r),
            _ => None,
        }
    }
}

impl From<Refusal> for PlanError {
    fn from(r: Refusal) -> Self {
        PlanError::Refused(Box::new(r))
    }
}

impl From<BindError> for PlanError {
    fn from(e: BindError) -> Self {
        let code = match e {
            BindError::SubtaskCount { .. } => code::INVALID_BOUNDARIES,
            BindError::MissingObject { .. } | BindError::InvalidPosition(_) => {
                code::INVALID_OBJECTS
            }
        };
        PlanError::invalid(code, format!("{e}."))
    }
}

impl From<TemplateError> for PlanError {
    fn from(e: TemplateError) -> Self {
        PlanError::invalid(code::INVALID_ACTIVITY, format!("{e}."))
    }
}

impl From<GridError> for PlanError {
    fn from(e: GridError) -> Self {
        PlanError::invalid(code::INVALID_GRID, format!("{e}."))
    }
}
