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

/// [`audited`] for what lies under a patient's task: the resource is
/// `patients/{pid}/tasks/{task}` followed by `below` (empty, or starting with `/`).
pub(crate) async fn audited_task(
    state: &AppState,
    caller: &Caller,
    (clinic, pid, task): (Uuid, Uuid, &str),
    action: &str,
    below: &str,
) -> ApiResult<()> {
    let resource = format!("patients/{pid}/tasks/{task}{below}");
    audited(state, caller, clinic, action, &resource).await
}

/// The audit action of a plan, made or refused: the model was read either way.
pub(crate) fn plan_action<T, E>(planned: &Result<T, E>) -> &'static str {
    if planned.is_ok() {
        "plan"
    } else {
        "plan_refused"
    }
}
