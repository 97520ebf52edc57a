//! A patient's tasks: uploading demonstrations (learned on arrival), the learned summary,
//! relearning, plans, and the executions the bridge reports.

use super::{audited_patient, audited_plan, audited_task};
use crate::dmp::GoalScaling;
use crate::http::auth::Caller;
use crate::http::error::{ApiError, ApiResult};
use crate::http::extract::{self, id, ApiJson, ApiQuery, Body};
use crate::http::formats::{self, Format};
use crate::http::params::{number_list, object_list, UploadQuery};
use crate::http::scope::{PatientScope, TaskItemScope, TaskScope};
use crate::service::error::ServiceResult;
use crate::service::learning::plan::OnTooFast;
use crate::service::learning::{self, LearnSettings, PlanSpec};
use crate::service::{activities, fields, plans, upload, AppState};
use crate::storage::{
    now, Boundaries, Demonstration, Execution, ExecutionReport, ModelWrite, Outcome, PatientRef,
    Space, StoredModel, TaskListing, TaskRef,
};
use axum::extract::State;
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use uuid::Uuid;

#[derive(Serialize)]
pub struct Tasks {
    tasks: Vec<TaskListing>,
}

pub async fn list(
    State(state): State<AppState>,
    PatientScope(caller, p): PatientScope,
) -> ApiResult<Json<Tasks>> {
    let tasks = state.storage.list_tasks(p).await?;
    audited_patient(&state, &caller, p, "read", "/tasks").await?;
    Ok(Json(Tasks { tasks }))
}

#[derive(Serialize)]
pub struct DimensionSummary {
    space: Space,
    name: String,
    kernels: usize,
    nde_max: f64,
    nde_rms: f64,
    msi: Option<f64>,
    normaliser: String,
    /// Bytes of this DMP's parameters: 4 per kernel weight.
    bytes: u64,
}

#[derive(Serialize)]
pub struct SubtaskSummary {
    index: usize,
    t_start: f64,
    t_end: f64,
    /// Samples the subtask was learned on (the trials averaged onto this many).
    samples: Option<u64>,
    bytes: u64,
    dimensions: Vec<DimensionSummary>,
}

/// What was learned for a task: per subtask and dimension kernels, NDE, MSI and bytes.
#[derive(Serialize)]
pub struct TaskSummary {
    patient_id: Uuid,
    task: String,
    primitive_id: Uuid,
    demonstration_id: Uuid,
    learned_at: String,
    options: serde_json::Value,
    subtasks: Vec<SubtaskSummary>,
    /// Eq. 14: 4 bytes per stored parameter, over every subtask and dimension.
    parameter_bytes: u64,
    /// The patient's whole database file.
    database_bytes: u64,
}

fn build_summary(patient: Uuid, m: &StoredModel, database_bytes: u64) -> TaskSummary {
    let subtasks = m
        .model
        .subtasks
        .iter()
        .enumerate()
        .map(|(index, s)| {
            let dimensions: Vec<DimensionSummary> = s
                .dimensions
                .iter()
                .map(|d| DimensionSummary {
                    space: d.space,
                    name: d.name.clone(),
                    kernels: d.kernels,
                    nde_max: d.nde_max,
                    nde_rms: d.nde_rms,
                    msi: d.msi,
                    normaliser: d.normaliser.clone(),
                    bytes: 4 * d.weights.len() as u64,
                })
                .collect();
            SubtaskSummary {
                index,
                t_start: s.t_start,
                t_end: s.t_end,
                samples: s.spaces.first().and_then(|sp| match sp.space {
                    Space::Joint => sp.meta["samples"].as_u64(),
                    Space::Cartesian => sp.meta["position"]["samples"].as_u64(),
                }),
                bytes: dimensions.iter().map(|d| d.bytes).sum(),
                dimensions,
            }
        })
        .collect();
    TaskSummary {
        patient_id: patient,
        task: m.task.clone(),
        primitive_id: m.primitive_id,
        demonstration_id: m.demonstration_id,
        learned_at: m.created_at.clone(),
        options: m.model.options.clone(),
        subtasks,
        parameter_bytes: m.model.parameter_bytes(),
        database_bytes,
    }
}

pub async fn summary_get(
    state: &AppState,
    caller: &Caller,
    clinic: Uuid,
    pid: Uuid,
    task: &str,
) -> ApiResult<TaskSummary> {
    let t = TaskRef::new(clinic, pid, task);
    let m = state.storage.current_model(t).await?;
    let bytes = state.storage.patient_file_bytes(t.patient).await?;
    audited_task(state, caller, (clinic, pid, task), "read", "").await?;
    Ok(build_summary(pid, &m, bytes))
}

pub async fn summary(
    State(state): State<AppState>,
    TaskScope(caller, clinic, pid, task): TaskScope,
) -> ApiResult<Json<TaskSummary>> {
    Ok(Json(
        summary_get(&state, &caller, clinic, pid, &task).await?,
    ))
}

/// An upload as received: the body and what its headers and query say about it.
struct UploadInput {
    body: Body,
    query: UploadQuery,
    raw: bool,
    time_step: Option<String>,
    columns: Option<String>,
}

impl UploadInput {
    fn new(query: UploadQuery, headers: &HeaderMap, body: Body) -> ApiResult<UploadInput> {
        let raw = body.media_type.as_deref() == Some("application/octet-stream");
        if !(body.is_json() || body.is_csv() || raw) {
            return Err(ApiError::UnsupportedMediaType(
                "Upload a demonstration as application/json, text/csv (header t,j1..j7) or application/octet-stream (f32 rows, header x-time-step).".into(),
            ));
        }
        if body.is_json() && query != UploadQuery::default() {
            return Err(ApiError::InvalidParameter(
                "A JSON upload carries its options and boundaries in the body (\"options\", \"boundaries\"), not in the query.".into(),
            ));
        }
        let header = |name: &str| {
            headers
                .get(name)
                .and_then(|v| v.to_str().ok())
                .map(str::to_string)
        };
        Ok(UploadInput {
            body,
            query,
            raw,
            time_step: header("x-time-step"),
            columns: header("x-columns"),
        })
    }

    /// The query's boundaries and settings (a JSON upload carries its own in the body).
    fn query_parts(&self) -> ApiResult<Option<(Option<Boundaries>, LearnSettings)>> {
        if self.body.is_json() {
            return Ok(None);
        }
        self.query.clone().into_parts().map(Some)
    }

    /// Reads the body (CPU-bound: on the learning pool), with what [`Self::query_parts`] read.
    fn parse(
        self,
        query: Option<(Option<Boundaries>, LearnSettings)>,
    ) -> ServiceResult<upload::Upload> {
        let Some((boundaries, settings)) = query else {
            return upload::from_json(&self.body.bytes);
        };
        if self.raw {
            upload::from_f32(
                &self.body.bytes,
                self.time_step.as_deref(),
                self.columns.as_deref(),
                boundaries,
                settings,
            )
        } else {
            upload::from_csv(&self.body.bytes, boundaries, settings)
        }
    }
}

/// Does the client ask for `202 Accepted` and a learn job (RFC 7240 `Prefer: respond-async`)?
fn prefers_async(headers: &HeaderMap) -> bool {
    headers
        .get_all("prefer")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|p| p.trim().eq_ignore_ascii_case("respond-async"))
}

/// Learn (reporting progress) a parsed upload and store it as a new demonstration of the task,
/// with its model: the demonstration's id and the stored model. Uploads and recordings both
/// end here.
pub(super) async fn learn_demonstration(
    state: &AppState,
    caller: &Caller,
    (clinic, pid, task): (Uuid, Uuid, &str),
    upload: upload::Upload,
    activity: Option<learning::ActivityContext>,
    progress: impl Fn(usize, usize) + Send + Sync + 'static,
) -> ApiResult<(Uuid, StoredModel)> {
    let (upload, model) = state.learn(caller.role, upload, activity, progress).await?;
    let demo = Demonstration {
        id: Uuid::new_v4(),
        task: task.to_string(),
        created_at: now(),
        boundaries: upload.boundaries,
        objects: upload.objects,
        trials: upload.trials,
    };
    let demo_id = demo.id;
    let actor = caller.actor();
    let patient = PatientRef::new(clinic, pid);
    let stored = state
        .write_storage(move |s| async move {
            let write = ModelWrite::upload(patient, &demo, &model);
            s.store_model(&actor, write).await
        })
        .await?;
    Ok((demo_id, stored))
}

/// The summary of a model just stored for patient `pid`, with the patient's file as large as
/// it is now.
async fn summary_of(
    state: &AppState,
    clinic: Uuid,
    pid: Uuid,
    stored: &StoredModel,
) -> ApiResult<TaskSummary> {
    let bytes = state
        .storage
        .patient_file_bytes(PatientRef::new(clinic, pid))
        .await?;
    Ok(build_summary(pid, stored, bytes))
}

/// Upload a demonstration (JSON, CSV or raw f32), learn it, store trials and model: 201 with
/// the summary; or, with `Prefer: respond-async`, 202 with a learn job to poll for progress.
///
/// **Decision: an asynchronous upload is read and validated before the 202**, like a
/// synchronous one: a body that cannot be read or used is refused at once with its problem,
/// and the job only ever reports what learning found.
pub async fn upload(
    State(state): State<AppState>,
    TaskScope(caller, clinic, pid, task): TaskScope,
    ApiQuery(query): ApiQuery<UploadQuery>,
    headers: HeaderMap,
    body: Body,
) -> ApiResult<Response> {
    let input = UploadInput::new(query, &headers, body)?;
    // Unknown patient before any work (and no work for another clinic's ids).
    state
        .storage
        .get_patient(PatientRef::new(clinic, pid))
        .await?;
    let query = input.query_parts()?;
    let upload = state.compute(move || input.parse(query)).await?;
    // Object positions make the upload a demonstration of an activity (only JSON has them).
    let activity = activities::context(&state, clinic, &task, upload.objects.as_ref()).await?;
    let location = format!("/v1/patients/{pid}/tasks/{task}");
    if prefers_async(&headers) {
        let job = state.learn_jobs.start(clinic, pid, &task)?;
        let view = job.view();
        let job_location = format!("{location}/learn-jobs/{}", job.id);
        let state2 = state.clone();
        state.writes.spawn(async move {
            let reporter = job.clone();
            let result = async {
                let progress = move |d: usize, t: usize| reporter.report(d, t);
                let scope = (clinic, pid, task.as_str());
                let (_, stored) =
                    learn_demonstration(&state2, &caller, scope, upload, activity, progress)
                        .await?;
                let summary = summary_of(&state2, clinic, pid, &stored).await?;
                serde_json::to_value(summary)
                    .map_err(|e| ApiError::Internal(format!("summary: {e}")))
            }
            .await
            .map_err(|e| e.failure("background learn failed"));
            job.finish(result);
        });
        return Ok((
            StatusCode::ACCEPTED,
            [
                (header::LOCATION, job_location),
                (
                    header::HeaderName::from_static("preference-applied"),
                    "respond-async".into(),
                ),
            ],
            Json(view),
        )
            .into_response());
    }
    let scope = (clinic, pid, task.as_str());
    let (_, stored) =
        learn_demonstration(&state, &caller, scope, upload, activity, |_, _| {}).await?;
    let summary = summary_of(&state, clinic, pid, &stored).await?;
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, location)],
        Json(summary),
    )
        .into_response())
}

/// A background learn's progress, and its summary or problem once it has finished.
pub async fn learn_job(
    State(state): State<AppState>,
    TaskItemScope(caller, clinic, pid, task, job_id): TaskItemScope,
) -> ApiResult<Json<crate::service::learn_jobs::JobView>> {
    let jid = id(&job_id, "learn job")?;
    // A finished job holds the whole summary: reading it is a read like the summary's.
    let view = state.learn_jobs.get(clinic, pid, &task, jid)?.view();
    audited_task(
        &state,
        &caller,
        (clinic, pid, &task),
        "read",
        &format!("/learn-jobs/{jid}"),
    )
    .await?;
    Ok(Json(view))
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RelearnBody {
    #[serde(default)]
    options: LearnSettings,
    /// New subtask boundaries (one list, or one per trial); absent keeps the demonstration's.
    #[serde(default)]
    boundaries: Option<serde_json::Value>,
}

/// Learn the newest demonstration of the task again with other settings.
pub async fn relearn(
    State(state): State<AppState>,
    TaskScope(caller, clinic, pid, task): TaskScope,
    body: Body,
) -> ApiResult<(StatusCode, Json<TaskSummary>)> {
    let body: RelearnBody = if body.bytes.is_empty() {
        RelearnBody::default()
    } else {
        body.json()?
    };
    let demo = state
        .storage
        .latest_demonstration(TaskRef::new(clinic, pid, &task))
        .await?;
    let activity = activities::context(&state, clinic, &task, demo.objects.as_ref()).await?;
    let demo_id = demo.id;
    let boundaries = body
        .boundaries
        .map(upload::boundaries_from_json)
        .transpose()?;
    let upload = state
        .compute(move || {
            let upload = upload::Upload {
                trials: demo.trials,
                boundaries: boundaries.or(demo.boundaries),
                objects: demo.objects,
                options: body.options,
            };
            upload::validate(&upload)?;
            Ok(upload)
        })
        .await?;
    let (_, model) = state
        .learn(caller.role, upload, activity, |_, _| {})
        .await?;
    let actor = caller.actor();
    let stored = state
        .write_storage(move |s| async move {
            let write = ModelWrite::relearn(TaskRef::new(clinic, pid, &task), demo_id, &model);
            s.store_model(&actor, write).await
        })
        .await?;
    let summary = summary_of(&state, clinic, pid, &stored).await?;
    Ok((StatusCode::CREATED, Json(summary)))
}

/// Plan parameters in a query string: vectors comma-separated.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct PlanQuery {
    space: Option<String>,
    start: Option<String>,
    start_joints: Option<String>,
    goal: Option<String>,
    /// `name:x,y,z`, several separated by `;`.
    objects: Option<String>,
    joint_setpoints: Option<bool>,
    duration: Option<f64>,
    dt: Option<f64>,
    /// `similarity`, `offset` or `paper`.
    generalisation: Option<GoalScaling>,
    /// `slow` or `refuse`.
    on_too_fast: Option<OnTooFast>,
}

impl PlanQuery {
    pub(super) fn into_spec(self) -> ApiResult<PlanSpec> {
        Ok(PlanSpec {
            space: self.space.as_deref().map(extract::space).transpose()?,
            start: self.start.map(|s| number_list(&s, "start")).transpose()?,
            start_joints: self
                .start_joints
                .map(|s| number_list(&s, "start_joints"))
                .transpose()?,
            goal: self.goal.map(|s| number_list(&s, "goal")).transpose()?,
            goals: None,
            objects: self.objects.map(|s| object_list(&s)).transpose()?,
            joint_setpoints: self.joint_setpoints,
            duration: self.duration,
            dt: self.dt,
            generalisation: self.generalisation,
            on_too_fast: self.on_too_fast,
        })
    }
}

async fn plan(
    state: AppState,
    TaskScope(caller, clinic, pid, task): TaskScope,
    format: Format,
    spec: PlanSpec,
) -> ApiResult<Response> {
    let (model, selection) =
        plans::choose_model(&state, clinic, pid, &task, spec.objects.as_ref()).await?;
    let planned = plans::roll_out(&state, caller.role, model, &spec).await;
    let mut planned = audited_plan(&state, &caller, (clinic, pid, &task), "", planned).await?;
    planned.selection = Some(selection);
    Ok(formats::render(&planned, format))
}

pub async fn plan_get(
    State(state): State<AppState>,
    scope: TaskScope,
    ApiQuery(q): ApiQuery<PlanQuery>,
    format: Format,
) -> ApiResult<Response> {
    let spec = q.into_spec()?;
    plan(state, scope, format, spec).await
}

pub async fn plan_post(
    State(state): State<AppState>,
    scope: TaskScope,
    format: Format,
    ApiJson(spec): ApiJson<PlanSpec>,
) -> ApiResult<Response> {
    plan(state, scope, format, spec).await
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NewExecution {
    outcome: Outcome,
    #[serde(default)]
    notes: Option<String>,
}

/// Longest notes of an execution, characters.
pub const MAX_NOTES: usize = 2000;

/// Records how an execution went, when it ran without the bridge's reports (`POST
/// .../executions` without `robot`).
pub(super) async fn record_execution(
    state: &AppState,
    TaskScope(caller, clinic, pid, task): TaskScope,
    body: NewExecution,
) -> ApiResult<(StatusCode, Json<Execution>)> {
    fields::optional(body.notes.as_deref(), fields::text, "notes", MAX_NOTES)?;
    let e = state
        .write_storage(move |s| async move {
            let report = ExecutionReport {
                task: TaskRef::new(clinic, pid, &task),
                outcome: body.outcome,
                notes: body.notes,
            };
            s.record_execution(&caller.actor(), report).await
        })
        .await?;
    Ok((StatusCode::CREATED, Json(e)))
}

#[derive(Serialize)]
pub struct Executions {
    executions: Vec<Execution>,
}

pub async fn list_executions(
    State(state): State<AppState>,
    TaskScope(caller, clinic, pid, task): TaskScope,
) -> ApiResult<Json<Executions>> {
    let executions = state
        .storage
        .list_executions(TaskRef::new(clinic, pid, &task))
        .await?;
    audited_task(&state, &caller, (clinic, pid, &task), "read", "/executions").await?;
    Ok(Json(Executions { executions }))
}
