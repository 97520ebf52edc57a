//! The one error type of the HTTP layer and its one mapping to `application/problem+json`
//! (RFC 9457): `{type, title, status, code, detail}`. `code` is stable (clients branch on it);
//! `detail` says what to fix, in words a clinician can act on. The domain's errors
//! ([`ServiceError`]) become a status here and nowhere else.

use crate::service::error::{not_found_code, BodyFormat, ServiceError};
use crate::service::learning::{PlanError, PoorFit, RefusalFields};
use crate::storage::StorageError;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

/// The stable codes of 422 problems: the domain's (see [`crate::service::error::code`]).
pub use crate::service::error::code;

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
    /// What the planner cannot use: data it cannot learn, a plan the robot must not execute,
    /// a poor fit (422; a refusal's subtask, what is exceeded and by how much, or a poor fit's
    /// threshold and dimensions, as extension members).
    #[error("{0}")]
    Unusable(PlanError),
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
        ServiceError::not_found(what).into()
    }

    pub fn invalid(code: &'static str, detail: impl Into<String>) -> ApiError {
        ApiError::Unusable(PlanError::invalid(code, detail))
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
            Unusable(e) => unusable_parts(e),
            Unauthorized(_) => (StatusCode::UNAUTHORIZED, "unauthorized", "Unauthorized"),
            Forbidden(_) => (StatusCode::FORBIDDEN, "forbidden", "Forbidden"),
            NotFound { what, .. } => (StatusCode::NOT_FOUND, not_found_code(what), "Not found"),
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

    /// The problem as a background job keeps it, to answer later what a synchronous request
    /// would have answered now; a server error is logged here, once, with `context`.
    pub fn failure(&self, context: &'static str) -> crate::service::learn_jobs::Failure {
        let (status, code, _) = self.parts();
        if status.is_server_error() {
            tracing::error!(code, error = %self, "{context}");
        }
        crate::service::learn_jobs::Failure {
            status: status.as_u16(),
            code: code.to_string(),
            detail: self.client_detail(),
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
            ApiError::Internal(_) | ApiError::Unusable(PlanError::Internal(_)) => {
                "Something went wrong on our side; nothing was changed. Quote the x-request-id header when reporting it.".into()
            }
            other => other.to_string(),
        }
    }
}

/// The one mapping of the domain's errors to HTTP.
impl From<ServiceError> for ApiError {
    fn from(e: ServiceError) -> Self {
        match e {
            ServiceError::Malformed { format, detail } => match format {
                BodyFormat::Json => ApiError::MalformedJson(detail),
                BodyFormat::Csv => ApiError::MalformedCsv(detail),
                BodyFormat::Other => ApiError::MalformedBody(detail),
            },
            ServiceError::InvalidParameter(m) => ApiError::InvalidParameter(m),
            ServiceError::NotFound { what, detail } => ApiError::NotFound { what, detail },
            ServiceError::Conflict(m) => ApiError::Conflict(m),
            ServiceError::Unavailable(m) => ApiError::Unavailable(m),
            ServiceError::Internal(m) => ApiError::Internal(m),
            ServiceError::Unusable(e) => ApiError::Unusable(e),
        }
    }
}

/// Status, code and title of what the planner cannot use.
fn unusable_parts(e: &PlanError) -> (StatusCode, &'static str, &'static str) {
    let title = match e {
        PlanError::Invalid { .. } => "Unusable data",
        PlanError::Refused(_) => "Plan refused",
        PlanError::PoorFit(_) => "Learned too poorly",
        // `From<PlanError>` sends these to the service's own kinds; built by hand, they are
        // what they say.
        PlanError::Unavailable(_) => {
            return (
                StatusCode::SERVICE_UNAVAILABLE,
                e.code(),
                "Service unavailable",
            )
        }
        PlanError::Internal(_) => {
            return (
                StatusCode::INTERNAL_SERVER_ERROR,
                e.code(),
                "Internal error",
            )
        }
    };
    (StatusCode::UNPROCESSABLE_ENTITY, e.code(), title)
}

// Errors of the modules below the service that handlers meet directly: each goes through
// the service's meaning of it.
crate::service::error::convert_through!(
    ApiError,
    via ServiceError:
    crate::service::learning::PlanError,
    StorageError,
    crate::plots::PlotError,
    crate::service::learning::Refusal,
    crate::activities::BindError,
    crate::activities::TemplateError,
    crate::activities::GridError
);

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
                ApiError::Unusable(PlanError::Refused(r)) => Some(r.fields()),
                _ => None,
            },
            poor_fit: match &self {
                ApiError::Unusable(PlanError::PoorFit(p)) => Some(p),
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
