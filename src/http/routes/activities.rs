//! Activities: the built-in templates and the clinic's own definitions (ordered subtasks, each
//! ending at a fixed place or at a named object), and the generalisation check of a patient's
//! learned activity over a grid of object positions.

use super::audited_plan;
use crate::activities::{builtin, template::BUILTIN, ActivityTemplate, SubtaskTemplate};
use crate::http::auth::Caller;
use crate::http::error::{ApiError, ApiResult};
use crate::http::extract::Body;
use crate::http::scope::{ActivityScope, TaskScope};
use crate::service::activities::{self, Definition};
use crate::service::learning::generalise::{self, CheckReport, CheckSpec};
use crate::service::{plans, AppState};
use crate::storage::{ActivityRecord, ActivityWrite};
use axum::extract::State;
use axum::http::StatusCode;
use axum::Json;
use serde::Serialize;

/// An activity as the API shows it.
#[derive(Debug, Serialize)]
pub struct Activity {
    name: String,
    /// True for drinking, eating and pouring, which cannot be redefined.
    builtin: bool,
    subtasks: Vec<SubtaskTemplate>,
    /// The objects whose positions move the goals.
    objects: Vec<String>,
    created_at: Option<String>,
    updated_at: Option<String>,
}

fn from_template(t: &ActivityTemplate, record: Option<&ActivityRecord>) -> Activity {
    Activity {
        name: t.name.clone(),
        builtin: record.is_none(),
        objects: t.objects().into_iter().map(String::from).collect(),
        subtasks: t.subtasks.clone(),
        created_at: record.map(|r| r.created_at.clone()),
        updated_at: record.map(|r| r.updated_at.clone()),
    }
}

fn from_record(r: &ActivityRecord) -> ApiResult<Activity> {
    let d: Definition = serde_json::from_value(r.definition.clone())
        .map_err(|e| ApiError::Internal(format!("stored activity {} is malformed: {e}", r.name)))?;
    let t = ActivityTemplate {
        name: r.name.clone(),
        subtasks: d.subtasks,
    };
    Ok(from_template(&t, Some(r)))
}

#[derive(Serialize)]
pub struct Activities {
    activities: Vec<Activity>,
}

/// The built-in activities, then the clinic's own, by name.
pub async fn list(State(state): State<AppState>, caller: Caller) -> ApiResult<Json<Activities>> {
    let clinic = caller.clinic()?;
    let mut activities: Vec<Activity> = BUILTIN
        .iter()
        .filter_map(|n| builtin(n))
        .map(|t| from_template(&t, None))
        .collect();
    for r in state.storage.list_activities(clinic).await? {
        activities.push(from_record(&r)?);
    }
    Ok(Json(Activities { activities }))
}

pub async fn show(
    State(state): State<AppState>,
    ActivityScope(_, clinic, name): ActivityScope,
) -> ApiResult<Json<Activity>> {
    if let Some(t) = builtin(&name) {
        return Ok(Json(from_template(&t, None)));
    }
    let r = state.storage.get_activity(clinic, &name).await?;
    Ok(Json(from_record(&r)?))
}

/// Defines (or redefines) one of the clinic's activities. Demonstrations learned before keep
/// the definition they were learned with.
pub async fn put(
    State(state): State<AppState>,
    ActivityScope(caller, clinic, name): ActivityScope,
    body: Body,
) -> ApiResult<(StatusCode, Json<Activity>)> {
    let definition: Definition = body.json()?;
    let template = activities::template_from(&name, definition)?;
    let write = ActivityWrite {
        clinic,
        name,
        definition: serde_json::json!({ "subtasks": template.subtasks }),
    };
    let actor = caller.actor();
    let (record, created) = state
        .write_storage(move |s| async move { s.put_activity(&actor, write).await })
        .await?;
    let status = if created {
        StatusCode::CREATED
    } else {
        StatusCode::OK
    };
    Ok((status, Json(from_template(&template, Some(&record)))))
}

/// The generalisation check of the paper's second session for the patient's current model of
/// the task (an empty body checks the default 5 x 5 grid in joint space).
pub async fn generalisation(
    State(state): State<AppState>,
    TaskScope(caller, clinic, pid, task): TaskScope,
    body: Body,
) -> ApiResult<Json<CheckReport>> {
    let spec: CheckSpec = if body.bytes.is_empty() {
        CheckSpec::default()
    } else {
        body.json()?
    };
    let (_, model) = plans::current_model(&state, clinic, pid, &task).await?;
    // Every plan of the check is solved sample by sample.
    let max_samples = state.config.limits.of(caller.role).plan(true);
    let report = state
        .plan_compute(move || Ok(generalise::check(&model, &spec, max_samples)?))
        .await;
    let scope = (clinic, pid, task.as_str());
    let report = audited_plan(&state, &caller, scope, "/generalisation", report).await?;
    Ok(Json(report))
}
