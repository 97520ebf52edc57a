//! The service's one error type: what learning, planning, uploads and the stores can refuse,
//! in the domain's words, with no HTTP in it. `code` is the stable name a client branches on;
//! the detail says what to fix, in words a clinician can act on. The HTTP layer maps each
//! variant to a status in one place (`From<ServiceError> for ServiceError` in `http::error`); the
//! CLI prints the detail.

use crate::activities::{BindError, GridError, TemplateError};
use crate::plots::PlotError;
use crate::service::learning::{PlanError, Refusal};
use crate::storage::StorageError;

/// The stable codes of problems about the data itself, shared with the planner.
pub use crate::service::learning::code;

/// Which kind of body could not be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyFormat {
    Json,
    Csv,
    /// Any other (a binary trial, a form).
    Other,
}

/// Why the service did not do what it was asked.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// The body could not be read at all in its format.
    #[error("{detail}")]
    Malformed { format: BodyFormat, detail: String },
    /// A parameter that cannot be parsed.
    #[error("{0}")]
    InvalidParameter(String),
    /// What the planner cannot use (data it cannot learn, a plan the robot must not execute,
    /// a learn above its threshold): the planner's own error, whole.
    #[error("{0}")]
    Unusable(PlanError),
    /// `what` is `patient`, `task`, `clinic`, `key`, `demonstration`, ...
    #[error("{what} not found")]
    NotFound { what: &'static str, detail: String },
    #[error("{0}")]
    Conflict(String),
    #[error("{0}")]
    Unavailable(String),
    /// Logged in full; a client sees only a generic message.
    #[error("{0}")]
    Internal(String),
}

pub type ServiceResult<T> = Result<T, ServiceError>;

impl ServiceError {
    pub fn not_found(what: &'static str) -> ServiceError {
        let detail = match what {
            "patient" => "No such patient in your clinic. Check the patient id (GET /v1/patients lists them).".into(),
            "task" => "This patient has no learned primitive for that task yet. Upload a demonstration first (GET /v1/patients/{patient_id}/tasks lists the learned ones).".into(),
            "clinic" => "No such clinic. GET /v1/clinics lists them.".into(),
            "key" => "No such key in that clinic, or it is already revoked.".into(),
            "demonstration" => "No such demonstration for this task.".into(),
            "activity" => "Your clinic has no activity by that name (GET /v1/activities lists the built-in ones and yours).".into(),
            "learn job" => "No such learn job for this task. Jobs are kept for 10 minutes after they finish.".into(),
            "robot" => "No bridge has reported this robot's link yet. Check the robot's name, and that its bridge runs with that name (--robot) and can reach the service.".into(),
            other => format!("No such {other}."),
        };
        ServiceError::NotFound { what, detail }
    }

    pub fn invalid(code: &'static str, detail: impl Into<String>) -> ServiceError {
        ServiceError::Unusable(PlanError::invalid(code, detail))
    }

    pub fn malformed(format: BodyFormat, detail: impl Into<String>) -> ServiceError {
        ServiceError::Malformed {
            format,
            detail: detail.into(),
        }
    }

    /// The stable code a client reads (`code` of the problem the HTTP layer answers).
    pub fn code(&self) -> &'static str {
        match self {
            ServiceError::Malformed { format, .. } => match format {
                BodyFormat::Json => "malformed_json",
                BodyFormat::Csv => "malformed_csv",
                BodyFormat::Other => "malformed_body",
            },
            ServiceError::InvalidParameter(_) => "invalid_parameter",
            ServiceError::Unusable(e) => e.code(),
            ServiceError::NotFound { what, .. } => not_found_code(what),
            ServiceError::Conflict(_) => "conflict",
            ServiceError::Unavailable(_) => "unavailable",
            ServiceError::Internal(_) => "internal",
        }
    }
}

/// The stable code of a "not found" about `what` (`no_route` for anything else).
pub fn not_found_code(what: &str) -> &'static str {
    match what {
        "patient" => "unknown_patient",
        "task" => "unknown_task",
        "clinic" => "unknown_clinic",
        "key" => "unknown_key",
        "demonstration" => "unknown_demonstration",
        "activity" => "unknown_activity",
        "execution" => "unknown_execution",
        "recording" => "unknown_recording",
        "robot" => "unknown_robot",
        "learn job" => "unknown_learn_job",
        _ => "no_route",
    }
}

impl From<StorageError> for ServiceError {
    fn from(e: StorageError) -> Self {
        match e {
            StorageError::NotFound(what) => ServiceError::not_found(what.as_str()),
            StorageError::Conflict(m) => ServiceError::Conflict(m),
            StorageError::Invalid(m) => ServiceError::invalid(
                code::INVALID_FIELD,
                format!("A value of the request cannot be stored: {m}."),
            ),
            StorageError::Unavailable(m) => ServiceError::Unavailable(m),
            StorageError::Internal(m) => ServiceError::Internal(m),
        }
    }
}

impl From<PlotError> for ServiceError {
    fn from(e: PlotError) -> Self {
        match e {
            PlotError::Empty(m) => ServiceError::invalid(
                code::FIGURE_UNAVAILABLE,
                format!("There is nothing to plot: {m}."),
            ),
            PlotError::Drawing(m) => ServiceError::Internal(format!("figure: {m}")),
        }
    }
}

impl From<PlanError> for ServiceError {
    fn from(e: PlanError) -> Self {
        match e {
            PlanError::Unavailable(m) => ServiceError::Unavailable(m),
            PlanError::Internal(m) => ServiceError::Internal(m),
            unusable => ServiceError::Unusable(unusable),
        }
    }
}

/// `From` conversions of errors into `$to` that go through the meaning `$via` gives them, for
/// code that meets errors of the layers below directly: `convert_through!(To, via Via: A, B)`.
macro_rules! convert_through {
    ($to:ty, via $via:ty: $($t:ty),*) => {$(
        impl From<$t> for $to {
            fn from(e: $t) -> Self {
                <$via>::from(e).into()
            }
        }
    )*};
}
pub(crate) use convert_through;

// What the planner's own conversions say about these, for the service's code that meets them
// directly.
convert_through!(ServiceError, via PlanError: Refusal, BindError, TemplateError, GridError);
