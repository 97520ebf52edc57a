//! Extractors whose every rejection is an [`ApiError`], so malformed input always gets a
//! problem+json answer (axum's own rejections are plain text).

use super::error::ApiError;
use crate::service::AppState;
use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, FailedToBufferBody};
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::header::CONTENT_TYPE;
use axum::http::request::Parts;
use serde::de::DeserializeOwned;
use uuid::Uuid;

/// The body's media type, lower-cased, without parameters.
fn media_type(req: &Request) -> Option<String> {
    req.headers()
        .get(CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .map(|v| {
            v.split(';')
                .next()
                .unwrap_or("")
                .trim()
                .to_ascii_lowercase()
        })
}

/// The raw body (bounded by the configured limit) with its media type.
pub struct Body {
    pub bytes: Bytes,
    pub media_type: Option<String>,
}

impl FromRequest<AppState> for Body {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &AppState) -> Result<Self, Self::Rejection> {
        let media_type = media_type(&req);
        let bytes = Bytes::from_request(req, state).await.map_err(|e| match e {
            BytesRejection::FailedToBufferBody(FailedToBufferBody::LengthLimitError(_)) => {
                ApiError::PayloadTooLarge {
                    limit: state.config.body_limit,
                }
            }
            other => ApiError::MalformedBody(format!("The body could not be read: {other}")),
        })?;
        Ok(Body { bytes, media_type })
    }
}

impl Body {
    pub fn is_json(&self) -> bool {
        matches!(&self.media_type, Some(m) if m == "application/json" || m.ends_with("+json"))
    }

    pub fn is_csv(&self) -> bool {
        matches!(&self.media_type, Some(m) if m == "text/csv")
    }

    /// Parse as JSON; the media type must say JSON.
    pub fn json<T: DeserializeOwned>(&self) -> Result<T, ApiError> {
        if !self.is_json() {
            return Err(ApiError::UnsupportedMediaType(
                "Send this body as JSON with 'Content-Type: application/json'.".into(),
            ));
        }
        Ok(parse_json(&self.bytes)?)
    }
}

pub use crate::service::json::{non_null, parse_json};

/// A JSON body with a problem+json rejection.
pub struct ApiJson<T>(pub T);

impl<T: DeserializeOwned> FromRequest<AppState> for ApiJson<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &AppState) -> Result<Self, Self::Rejection> {
        let body = Body::from_request(req, state).await?;
        Ok(ApiJson(body.json()?))
    }
}

/// Query parameters with a problem+json rejection.
pub struct ApiQuery<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequestParts<S> for ApiQuery<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        let q = parts.uri.query().unwrap_or("");
        serde_urlencoded::from_str(q)
            .map(ApiQuery)
            .map_err(|e| ApiError::InvalidParameter(format!("Query parameters: {e}.")))
    }
}

/// Path parameters with a problem+json rejection (axum's `Path` answers `400 text/plain`, for
/// instance to a segment that is not UTF-8 once percent-decoded, such as `%C0%AE`). Every handler
/// takes its path through this or a scope ([`super::scope`], which reads it the same way), so no
/// route can answer a path it cannot read with plain text.
pub struct ApiPath<T>(pub T);

impl<T: DeserializeOwned + Send, S: Send + Sync> FromRequestParts<S> for ApiPath<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        match axum::extract::Path::<T>::from_request_parts(parts, state).await {
            Ok(axum::extract::Path(v)) => Ok(ApiPath(v)),
            Err(e) => Err(ApiError::InvalidParameter(format!(
                "The path could not be read ({}). Ids are the UUIDs the service gave, names letters, digits, '-' and '_'.",
                e.body_text()
            ))),
        }
    }
}

/// A `space` query parameter: `joint` or `cartesian`.
pub fn space(s: &str) -> Result<crate::storage::Space, ApiError> {
    crate::storage::Space::parse(s).ok_or_else(|| {
        ApiError::InvalidParameter(format!("space {s:?} is unknown; use joint or cartesian."))
    })
}

/// Parse a path id; an id that is not a UUID names nothing, so it is a 404 of that kind.
pub fn id(s: &str, what: &'static str) -> Result<Uuid, ApiError> {
    Uuid::try_parse(s).map_err(|_| ApiError::not_found(what))
}

/// Task names: what a clinic calls an activity (drinking, eating, pouring, ...).
pub fn task_name(s: &str) -> Result<String, ApiError> {
    let ok = !s.is_empty()
        && s.len() <= 64
        && s.bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-' || b == b'_');
    if !ok {
        return Err(ApiError::InvalidParameter(
            "Task names are 1 to 64 characters: lower-case letters, digits, '-' and '_' (e.g. drinking).".into(),
        ));
    }
    Ok(s.to_string())
}

/// Robot names: what a clinic calls the arm its bridge drives (lwr-1, ...).
pub fn robot_name(s: &str) -> Result<String, ApiError> {
    if !crate::service::robots::valid_robot_name(s) {
        return Err(ApiError::InvalidParameter(
            "Robot names are 1 to 64 characters: lower-case letters, digits, '-' and '_' (e.g. lwr-1).".into(),
        ));
    }
    Ok(s.to_string())
}
