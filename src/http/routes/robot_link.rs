//! A robot's FRI link: its bridge reports it, clinicians read it (what and why:
//! [`crate::service::robot_link`]).

use crate::http::error::{ApiError, ApiResult};
use crate::http::extract::ApiJson;
use crate::http::scope::RobotScope;
use crate::service::robot_link::{view, LinkReport, LinkView};
use crate::service::AppState;
use crate::storage::now;
use crate::storage::robot_links::StoredLink;
use axum::extract::State;
use axum::Json;

/// The bridge replaces its robot's link report.
pub async fn put_link(
    State(state): State<AppState>,
    RobotScope(_, clinic, robot): RobotScope,
    ApiJson(report): ApiJson<LinkReport>,
) -> ApiResult<Json<LinkView>> {
    report.check().map_err(|m| {
        ApiError::invalid(
            "invalid_field",
            format!("The link report is unusable: {m}."),
        )
    })?;
    let stored = StoredLink {
        report: serde_json::to_string(&report).map_err(|e| ApiError::Internal(e.to_string()))?,
        reported_at: now(),
    };
    let v = view(&robot, &stored, time::OffsetDateTime::now_utc()).map_err(ApiError::Internal)?;
    state
        .write_storage(move |s| async move { s.put_robot_link(clinic, &robot, &stored).await })
        .await?;
    Ok(Json(v))
}

/// The robot's link as its bridge last reported it (404 `unknown_robot` before any report).
pub async fn get_link(
    State(state): State<AppState>,
    RobotScope(_, clinic, robot): RobotScope,
) -> ApiResult<Json<LinkView>> {
    let stored = state
        .storage
        .get_robot_link(clinic, &robot)
        .await?
        .ok_or_else(|| ApiError::not_found("robot"))?;
    Ok(Json(
        view(&robot, &stored, time::OffsetDateTime::now_utc()).map_err(ApiError::Internal)?,
    ))
}
