//! Handlers, one module per audience.

use crate::http::auth::Caller;
use crate::http::error::{ApiError, ApiResult};
use crate::service::AppState;
use crate::storage::{AuditedRead, PatientRef};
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
    let read = AuditedRead { action, resource };
    Ok(state
        .storage
        .audit_read(&caller.actor(), clinic, read)
        .await?)
}

/// [`audited`] for what lies under patient `p`: the resource is `patients/{id}` followed by
/// `below` (empty, or starting with `/`).
pub(crate) async fn audited_patient(
    state: &AppState,
    caller: &Caller,
    p: PatientRef,
    action: &str,
    below: &str,
) -> ApiResult<()> {
    let resource = format!("patients/{}{below}", p.id);
    audited(state, caller, p.clinic, action, &resource).await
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
    let below = format!("/tasks/{task}{below}");
    audited_patient(state, caller, PatientRef::new(clinic, pid), action, &below).await
}

/// A plan of the patient's task, made or refused, audited either way (the model was read
/// either way: `plan` or `plan_refused` on what lies at `below`); then the plan, or why it
/// was refused.
pub(crate) async fn audited_plan<T, E>(
    state: &AppState,
    caller: &Caller,
    scope: (Uuid, Uuid, &str),
    below: &str,
    planned: Result<T, E>,
) -> ApiResult<T>
where
    ApiError: From<E>,
{
    let action = if planned.is_ok() {
        "plan"
    } else {
        "plan_refused"
    };
    audited_task(state, caller, scope, action, below).await?;
    Ok(planned?)
}
