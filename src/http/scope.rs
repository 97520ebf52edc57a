//! What a route under `/v1/patients/{patient_id}[/tasks/{task}]` is about, read once for every
//! handler: the caller (for the audit), its clinic, the patient's id and the task's name. The
//! checks come in the order every handler made them by hand: a clinic key (403 for an operator
//! key), then the patient's id (404 when it is not a UUID: no such patient), then the task's
//! name (400). A handler then only translates the request into a call to the service.

use super::auth::Caller;
use super::error::ApiError;
use super::extract::{id, task_name};
use axum::extract::{FromRequestParts, RawPathParams};
use axum::http::request::Parts;
use uuid::Uuid;

/// The patient a route is about, in the caller's clinic: (caller, clinic, patient), so that a
/// handler names them in one line (`PatientScope(caller, clinic, pid): PatientScope`).
pub struct PatientScope(pub Caller, pub Uuid, pub Uuid);

/// The task of a patient a route is about, in the caller's clinic: (caller, clinic, patient,
/// task), named in one line as `TaskScope(caller, clinic, pid, task): TaskScope`.
pub struct TaskScope(pub Caller, pub Uuid, pub Uuid, pub String);

/// The caller, its clinic, the patient and (with `with_task`) the task, checked in that order,
/// reading the matched path once.
async fn read<S: Send + Sync>(
    parts: &mut Parts,
    state: &S,
    with_task: bool,
) -> Result<(Caller, Uuid, Uuid, Option<String>), ApiError> {
    let caller = Caller::from_request_parts(parts, state).await?;
    let clinic = caller.clinic()?;
    let params = RawPathParams::from_request_parts(parts, state)
        .await
        .map_err(|e| {
            ApiError::InvalidParameter(format!(
                "The path could not be read ({}). Ids are the UUIDs the service gave, names letters, digits, '-' and '_'.",
                e.body_text()
            ))
        })?;
    let param = |name: &str| {
        params
            .iter()
            .find(|(k, _)| *k == name)
            .map(|(_, v)| v)
            .ok_or_else(|| ApiError::Internal(format!("route has no {{{name}}} parameter")))
    };
    let patient = id(param("patient_id")?, "patient")?;
    let task = if with_task {
        Some(task_name(param("task")?)?)
    } else {
        None
    };
    Ok((caller, clinic, patient, task))
}

impl<S: Send + Sync> FromRequestParts<S> for PatientScope {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        let (caller, clinic, patient, _) = read(parts, state, false).await?;
        Ok(PatientScope(caller, clinic, patient))
    }
}

impl<S: Send + Sync> FromRequestParts<S> for TaskScope {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        let (caller, clinic, patient, task) = read(parts, state, true).await?;
        let task = task.ok_or_else(|| ApiError::Internal("task scope without a task".into()))?;
        Ok(TaskScope(caller, clinic, patient, task))
    }
}
