//! The one error type of the HTTP layer and its one mapping to `application/problem+json`
//! (RFC 9457): `{type, title, status, code, detail}`. `code` is stable (clients branch on it);
//! `detail` says what to fix, in words a clinician can act on.

use crate::activities::{BindError, GridError, TemplateError};
use crate::service::learning::{PoorFit, Refusal, RefusalFields};
use crate::storage::StorageError;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

/// Codes of 422 problems about the data itself (the body parsed, but its numbers cannot be used).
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
}

#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    #[error("{0}")]
    MalformedJson(String),
    #[error("{0}")]
    MalformedCsv(String),
    #[error("{0}")]
    MalformedBody(String),
    /// A query or path parameter that cannot be parsed.
    #[error("{0}")]
    InvalidParameter(String),
    /// Well-formed input whose content cannot be used; `code` is one of [`code`].
    #[error("{detail}")]
    Invalid { code: &'static str, detail: String },
    /// A well-formed plan the robot cannot or must not execute (422, with the subtask, what is
    /// exceeded and by how much as extension members).
    #[error("{0}")]
    Refused(Box<Refusal>),
    /// A learn that reproduces its demonstration worse than its own threshold (422, with the
    /// threshold and every such dimension as extension members).
    #[error("{0}")]
    PoorFit(Box<PoorFit>),
    #[error("{0}")]
    Unauthorized(String),
    #[error("{0}")]
    Forbidden(String),
    /// `what` is `patient`, `task`, `clinic`, `key`, `demonstration`, `route`.
    #[error("{what} not found")]
    NotFound { what: &'static str, detail: String },
    #[error("method not allowed")]
    MethodNotAllowed,
    #[error("{0}")]
    NotAcceptable(String),
    #[error("{0}")]
    Conflict(String),
    #[error("body larger than {limit} bytes")]
    PayloadTooLarge { limit: usize },
    #[error("{0}")]
    UnsupportedMediaType(String),
    #[error("{0}")]
    Unavailable(String),
    /// Logged in full; the client sees only a generic message.
    #[error("{0}")]
    Internal(String),
}

#[derive(Serialize)]
struct Problem<'a> {
    #[serde(rename = "type")]
    kind: String,
    title: &'a str,
    status: u16,
    code: &'a str,
    detail: String,
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    refusal: Option<RefusalFields>,
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    poor_fit: Option<&'a PoorFit>,
}

impl ApiError {
    pub fn not_found(what: &'static str) -> ApiError {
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
        ApiError::NotFound { what, detail }
    }

    pub fn invalid(code: &'static str, detail: impl Into<String>) -> ApiError {
        ApiError::Invalid {
            code,
            detail: detail.into(),
        }
    }

    /// Status, stable code and title.
    pub fn parts(&self) -> (StatusCode, &'static str, &'static str) {
        use ApiError::*;
        match self {
            MalformedJson(_) => (StatusCode::BAD_REQUEST, "malformed_json", "Malformed JSON"),
            MalformedCsv(_) => (StatusCode::BAD_REQUEST, "malformed_csv", "Malformed CSV"),
            MalformedBody(_) => (StatusCode::BAD_REQUEST, "malformed_body", "Malformed body"),
            InvalidParameter(_) => (
                StatusCode::BAD_REQUEST,
                "invalid_parameter",
                "Invalid parameter",
            ),
            Invalid { code, .. } => (StatusCode::UNPROCESSABLE_ENTITY, code, "Unusable data"),
            Refused(r) => (StatusCode::UNPROCESSABLE_ENTITY, r.code(), "Plan refused"),
            PoorFit(_) => (
                StatusCode::UNPROCESSABLE_ENTITY,
                code::FIT_ABOVE_THRESHOLD,
                "Learned too poorly",
            ),
            Unauthorized(_) => (StatusCode::UNAUTHORIZED, "unauthorized", "Unauthorized"),
            Forbidden(_) => (StatusCode::FORBIDDEN, "forbidden", "Forbidden"),
            NotFound { what, .. } => (
                StatusCode::NOT_FOUND,
                match *what {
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
                },
                "Not found",
            ),
            MethodNotAllowed => (
                StatusCode::METHOD_NOT_ALLOWED,
                "method_not_allowed",
                "Method not allowed",
            ),
            NotAcceptable(_) => (
                StatusCode::NOT_ACCEPTABLE,
                "not_acceptable",
                "Not acceptable",
            ),
            Conflict(_) => (StatusCode::CONFLICT, "conflict", "Conflict"),
            PayloadTooLarge { .. } => (
                StatusCode::PAYLOAD_TOO_LARGE,
                "body_too_large",
                "Body too large",
            ),
            UnsupportedMediaType(_) => (
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "unsupported_media_type",
                "Unsupported media type",
            ),
            Unavailable(_) => (
                StatusCode::SERVICE_UNAVAILABLE,
                "unavailable",
                "Service unavailable",
            ),
            Internal(_) => (
                StatusCode::INTERNAL_SERVER_ERROR,
                "internal",
                "Internal error",
            ),
        }
    }

    /// What the client is told (internal errors are not described to it).
    pub fn client_detail(&self) -> String {
        self.detail()
    }

    fn detail(&self) -> String {
        match self {
            ApiError::NotFound { detail, .. } => detail.clone(),
            ApiError::MethodNotAllowed => "This path does not accept that method; see /openapi.yaml.".into(),
            ApiError::PayloadTooLarge { limit } => format!(
                "The body is larger than this deployment accepts ({limit} bytes). Upload fewer trials at once, or downsample them."
            ),
            ApiError::Internal(_) => {
                "Something went wrong on our side; nothing was changed. Quote the x-request-id header when reporting it.".into()
            }
            other => other.to_string(),
        }
    }
}

impl From<StorageError> for ApiError {
    fn from(e: StorageError) -> Self {
        match e {
            StorageError::NotFound(what) => ApiError::not_found(what.as_str()),
            StorageError::Conflict(m) => ApiError::Conflict(m),
            StorageError::Invalid(m) => ApiError::invalid(
                crate::service::fields::INVALID_FIELD,
                format!("A value of the request cannot be stored: {m}."),
            ),
            StorageError::Unavailable(m) => ApiError::Unavailable(m),
            StorageError::Internal(m) => ApiError::Internal(m),
        }
    }
}

impl From<crate::plots::PlotError> for ApiError {
    fn from(e: crate::plots::PlotError) -> Self {
        match e {
            crate::plots::PlotError::Empty(m) => ApiError::invalid(
                code::FIGURE_UNAVAILABLE,
                format!("There is nothing to plot: {m}."),
            ),
            crate::plots::PlotError::Drawing(m) => ApiError::Internal(format!("figure: {m}")),
        }
    }
}

impl From<Refusal> for ApiError {
    fn from(r: Refusal) -> Self {
        ApiError::Refused(Box::new(r))
    }
}

impl From<BindError> for ApiError {
    fn from(e: BindError) -> Self {
        let code = match e {
            BindError::SubtaskCount { .. } => code::INVALID_BOUNDARIES,
            BindError::MissingObject { .. } | BindError::InvalidPosition(_) => {
                code::INVALID_OBJECTS
            }
        };
        ApiError::invalid(code, format!("{e}."))
    }
}

impl From<TemplateError> for ApiError {
    fn from(e: TemplateError) -> Self {
        ApiError::invalid(code::INVALID_ACTIVITY, format!("{e}."))
    }
}

impl From<GridError> for ApiError {
    fn from(e: GridError) -> Self {
        ApiError::invalid(code::INVALID_GRID, format!("{e}."))
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let (status, code, title) = self.parts();
        if status.is_server_error() {
            tracing::error!(code, error = %self, "request failed");
        } else {
            tracing::debug!(code, error = %self, "request refused");
        }
        let body = Problem {
            kind: format!("urn:dmp-planner:problem:{code}"),
            title,
            status: status.as_u16(),
            code,
            detail: self.detail(),
            refusal: match &self {
                ApiError::Refused(r) => Some(r.fields()),
                _ => None,
            },
            poor_fit: match &self {
                ApiError::PoorFit(p) => Some(p),
                _ => None,
            },
        };
        let mut res = (status, axum::Json(body)).into_response();
        res.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/problem+json"),
        );
        if status == StatusCode::UNAUTHORIZED {
            res.headers_mut()
                .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        res
    }
}

pub type ApiResult<T> = Result<T, ApiError>;
