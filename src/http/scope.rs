//! What a route is about, read once for every handler: the caller (for the audit), its clinic
//! and what the path names in it (a patient, a task and what lies under it, a robot and its
//! jobs, an activity). The checks come in the order every handler made them by hand: a clinic
//! key (403 for an operator key), then the path (a patient's id: 404 when it is not a UUID, no
//! such patient; a name: 400). A handler then only translates the request into a call to the
//! service.
//!
//! **Choice: the path before the rest of the request.** A scope is an extractor of the
//! request's parts, so it runs before the query, the `Accept` header and the body are read: a
//! request wrong in its path and in its body is answered about its path, on every route that
//! takes a scope (some routes read their body first when each parsed its path by hand).

use super::auth::Caller;
use super::error::ApiError;
use super::extract::{id, robot_name, task_name};
use crate::storage::PatientRef;
use axum::extract::{FromRequestParts, RawPathParams};
use axum::http::request::Parts;
use uuid::Uuid;

/// The patient a route is about, in the caller's clinic: (caller, patient), so that a handler
/// names them in one line (`PatientScope(caller, p): PatientScope`) and hands the patient to
/// the storage as it takes it.
pub struct PatientScope(pub Caller, pub PatientRef);

/// The task of a patient a route is about, in the caller's clinic: (caller, clinic, patient,
/// task), named in one line as `TaskScope(caller, clinic, pid, task): TaskScope`.
pub struct TaskScope(pub Caller, pub Uuid, pub Uuid, pub String);

/// What a route under a patient's task is about (an execution, a recording, a learn job), in
/// the caller's clinic: the task's scope and the id the path gives it (the path's last
/// parameter), as written, for each kind to read with its own 404. Named in one line as
/// `TaskItemScope(caller, clinic, pid, task, id): TaskItemScope`.
pub struct TaskItemScope(pub Caller, pub Uuid, pub Uuid, pub String, pub String);

/// The robot a route is about, in the caller's clinic: (caller, clinic, robot), named in one
/// line as `RobotScope(caller, clinic, robot): RobotScope`.
pub struct RobotScope(pub Caller, pub Uuid, pub String);

/// What a bridge's route under its robot is about (an execution, a recording), in the
/// caller's clinic: the robot and the id the path gives it (its last parameter), as written.
/// Named in one line as `RobotItemScope(caller, clinic, robot, id): RobotItemScope`.
pub struct RobotItemScope(pub Caller, pub Uuid, pub String, pub String);

/// The activity a route is about, in the caller's clinic: (caller, clinic, activity), named in
/// one line as `ActivityScope(caller, clinic, name): ActivityScope`.
pub struct ActivityScope(pub Caller, pub Uuid, pub String);

/// The matched path of a request, read once: its parameters by name.
struct Path(RawPathParams);

impl Path {
    /// The parameter `name`, which the route's template has.
    fn get(&self, name: &str) -> Result<&str, ApiError> {
        self.0
            .iter()
            .find(|(k, _)| *k == name)
            .map(|(_, v)| v)
            .ok_or_else(|| ApiError::Internal(format!("route has no {{{name}}} parameter")))
    }

    /// The last parameter: what a route names below what the others name.
    fn last(&self) -> Result<&str, ApiError> {
        self.0
            .iter()
            .last()
            .map(|(_, v)| v)
            .ok_or_else(|| ApiError::Internal("route has no parameter".into()))
    }
}

/// The caller and its clinic, then the matched path.
async fn read<S: Send + Sync>(
    parts: &mut Parts,
    state: &S,
) -> Result<(Caller, Uuid, Path), ApiError> {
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
    Ok((caller, clinic, Path(params)))
}

impl PatientScope {
    fn of(caller: Caller, clinic: Uuid, path: &Path) -> Result<Self, ApiError> {
        let patient = id(path.get("patient_id")?, "patient")?;
        Ok(PatientScope(caller, PatientRef::new(clinic, patient)))
    }
}

impl TaskScope {
    fn of(caller: Caller, clinic: Uuid, path: &Path) -> Result<Self, ApiError> {
        let patient = id(path.get("patient_id")?, "patient")?;
        let task = task_name(path.get("task")?)?;
        Ok(TaskScope(caller, clinic, patient, task))
    }
}

impl TaskItemScope {
    fn of(caller: Caller, clinic: Uuid, path: &Path) -> Result<Self, ApiError> {
        let TaskScope(caller, clinic, patient, task) = TaskScope::of(caller, clinic, path)?;
        let item = path.last()?.to_string();
        Ok(TaskItemScope(caller, clinic, patient, task, item))
    }
}

impl RobotScope {
    fn of(caller: Caller, clinic: Uuid, path: &Path) -> Result<Self, ApiError> {
        Ok(RobotScope(caller, clinic, robot_name(path.get("robot")?)?))
    }
}

impl RobotItemScope {
    fn of(caller: Caller, clinic: Uuid, path: &Path) -> Result<Self, ApiError> {
        let RobotScope(caller, clinic, robot) = RobotScope::of(caller, clinic, path)?;
        let item = path.last()?.to_string();
        Ok(RobotItemScope(caller, clinic, robot, item))
    }
}

impl ActivityScope {
    fn of(caller: Caller, clinic: Uuid, path: &Path) -> Result<Self, ApiError> {
        Ok(ActivityScope(
            caller,
            clinic,
            task_name(path.get("activity")?)?,
        ))
    }
}

/// Each scope is an extractor: the caller and clinic first, then what its `of` reads from
/// the path.
macro_rules! scope_extractors {
    ($($scope:ty),*) => {$(
        impl<S: Send + Sync> FromRequestParts<S> for $scope {
            type Rejection = ApiError;

            async fn from_request_parts(
                parts: &mut Parts,
                state: &S,
            ) -> Result<Self, Self::Rejection> {
                let (caller, clinic, path) = read(parts, state).await?;
                <$scope>::of(caller, clinic, &path)
            }
        }
    )*};
}
scope_extractors!(
    PatientScope,
    TaskScope,
    TaskItemScope,
    RobotScope,
    RobotItemScope,
    ActivityScope
);
