//! Handlers, one module per audience.

use crate::http::auth::Caller;
use crate::http::error::ApiResult;
use crate::service::AppState;
use uuid::Uuid;

pub mod activities;
pub mod admin;
pub mod ops;
pub mod patients;
pub mod plots;
pub mod robot_link;
pub mod robots;
pub mod tasks;
pub mod ui;

/// Record that `caller` read patient data of `clinic` (`action` on `resource`): every handler
/// that reads a patient's data says so through this (the read audit batches the rows).
pub(crate) async fn audited(
    state: &AppState,
    caller: &Caller,
    clinic: Uuid,
    action: &str,
    resource: &str,
) -> ApiResult<()> {
    Ok(state
        .storage
        .audit_read(&caller.actor(), clinic, action, resource)
        .await?)
}
