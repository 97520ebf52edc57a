//! Which activity a task is, and where its objects stood: the built-in templates (drinking,
//! eating, pouring) and the clinic's own definitions, and the `objects` of an upload as
//! positions. With both, learning binds the demonstration to its activity.

use super::learning::ActivityContext;
use super::AppState;
use crate::activities::{builtin, is_builtin, ActivityTemplate, SubtaskTemplate};
use crate::service::error::{code, ServiceError, ServiceResult};
use crate::storage::StorageError;
use nalgebra::Vector3;
use serde::Deserialize;
use std::collections::BTreeMap;
use uuid::Uuid;

/// A clinic's definition as the API states it (the name is the path's).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Definition {
    pub subtasks: Vec<SubtaskTemplate>,
}

/// The checked template of `name` defined as `definition`.
pub fn template_from(name: &str, definition: Definition) -> ServiceResult<ActivityTemplate> {
    if is_builtin(name) {
        return Err(ServiceError::Conflict(format!(
            "{name} is a built-in activity and cannot be redefined; choose another name."
        )));
    }
    let t = ActivityTemplate {
        name: name.to_string(),
        subtasks: definition.subtasks,
    };
    t.validate()?;
    Ok(t)
}

/// The template of `task`: built in, or the clinic's own; `None` if it is neither.
pub async fn template(
    state: &AppState,
    clinic: Uuid,
    task: &str,
) -> ServiceResult<Option<ActivityTemplate>> {
    if let Some(t) = builtin(task) {
        return Ok(Some(t));
    }
    match state.storage.get_activity(clinic, task).await {
        Ok(record) => {
            let d: Definition = serde_json::from_value(record.definition).map_err(|e| {
                ServiceError::Internal(format!("stored activity {task} is malformed: {e}"))
            })?;
            Ok(Some(ActivityTemplate {
                name: task.to_string(),
                subtasks: d.subtasks,
            }))
        }
        Err(StorageError::NotFound(_)) => Ok(None),
        Err(e) => Err(e.into()),
    }
}

/// The positions in an upload's `objects`: name to 3 finite numbers.
pub fn positions(objects: &serde_json::Value) -> ServiceResult<BTreeMap<String, Vector3<f64>>> {
    let bad = |name: &str| {
        ServiceError::invalid(
            code::INVALID_OBJECTS,
            format!("objects.{name} must be 3 finite numbers: x, y, z in metres, base frame."),
        )
    };
    let map = objects.as_object().ok_or_else(|| {
        ServiceError::invalid(
            code::INVALID_OBJECTS,
            "objects maps each object's name to its position, e.g. {\"glass\": [0.5, 0.0, -0.24]}.",
        )
    })?;
    map.iter()
        .map(|(name, v)| {
            let p: Vec<f64> = serde_json::from_value(v.clone()).map_err(|_| bad(name))?;
            if p.len() != 3 || !p.iter().all(|x| x.is_finite()) {
                return Err(bad(name));
            }
            Ok((name.clone(), Vector3::new(p[0], p[1], p[2])))
        })
        .collect()
}

/// What learning needs to bind an upload of `task` with `objects` to its activity: `None`
/// without objects (a plain task, as before activities existed); an error when objects are
/// given for a task that is no activity.
pub async fn context(
    state: &AppState,
    clinic: Uuid,
    task: &str,
    objects: Option<&serde_json::Value>,
) -> ServiceResult<Option<ActivityContext>> {
    let Some(objects) = objects else {
        return Ok(None);
    };
    let objects = positions(objects)?;
    let template = template(state, clinic, task).await?.ok_or_else(|| {
        ServiceError::invalid(
            code::NOT_AN_ACTIVITY,
            format!("objects were given, but {task} is neither a built-in activity (drinking, eating, pouring) nor one of your clinic's; define it first (PUT /v1/activities/{task}), or upload without objects."),
        )
    })?;
    Ok(Some(ActivityContext { template, objects }))
}
