//! Executions and recordings on a named robot: clinicians start, follow and stop them under
//! the patient's task; the bridge polls `/v1/robots/{robot}/work` and reports back (why it
//! polls: [`crate::service::robots`]).

use super::audited_task;
use super::tasks;
use crate::http::auth::Caller;
use crate::http::error::{code, ApiError, ApiResult};
use crate::http::extract::{id, robot_name, ApiJson};
use crate::http::scope::{RobotItemScope, RobotScope, TaskItemScope, TaskScope};
use crate::service::error::{ServiceError, ServiceResult};
use crate::service::learning::{self, PlanSpec};
use crate::service::robots::{
    execution_transition, recording_boundaries, recording_transition, seconds_since, ExecutionMode,
    ExecutionReport, JobState, ObjectsUpdate, RecordingReport, StartExecution, StartRecording,
    MAX_RECORDING_S, MIN_MARK_INTERVAL_S,
};
use crate::service::{activities, plans, upload, AppState};
use crate::storage::robot_jobs::{JobKind, JobPatch, JobUpdate, ObjectAt, RobotJob};
use crate::storage::{now, Boundaries, Execution, Outcome, PatientRef, TaskRef};
use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use dmp_planning::live::{LiveError, LiveExecutor, LiveProgram, LiveSettings, LiveStart};
use serde::Serialize;
use uuid::Uuid;

/// A new job of `kind` on `robot` for the patient's task, as `request` asks for it, in its
/// first state: an execution `queued`, a recording `requested` (of the bridge).
fn new_job(
    kind: JobKind,
    robot: String,
    (patient, task): (Uuid, &str),
    request: &impl Serialize,
) -> ApiResult<RobotJob> {
    let request = serde_json::to_value(request).map_err(|e| ApiError::Internal(e.to_string()))?;
    Ok(RobotJob::new(kind, robot, (patient, task), request))
}

/// What a job of `kind` is called: `execution` or `recording`.
fn noun(kind: JobKind) -> &'static str {
    match kind {
        JobKind::Execution => "execution",
        JobKind::Recording => "recording",
    }
}

/// Where an execution or a recording lies under its patient's task (`/executions/{id}`,
/// `/recordings/{id}`): its address there and the resource its audit records name.
pub(super) fn job_path(kind: JobKind, id: Uuid) -> String {
    format!("/{}s/{id}", noun(kind))
}

/// The stored job `job_id` of `kind`, if it is the one the route names (`named`), or the
/// right 404: a job of another patient, task or robot is no such job.
async fn stored_job(
    state: &AppState,
    clinic: Uuid,
    job_id: &str,
    kind: JobKind,
    named: impl FnOnce(&RobotJob) -> bool,
) -> ApiResult<RobotJob> {
    let what = noun(kind);
    let jid = id(job_id, what)?;
    let job = state
        .storage
        .get_robot_job(clinic, jid)
        .await
        .map_err(|_| ApiError::not_found(what))?;
    if job.kind != kind || !named(&job) {
        return Err(ApiError::not_found(what));
    }
    Ok(job)
}

/// The job `job_id` of this patient's task and kind, or the right 404.
async fn job_of(
    state: &AppState,
    (clinic, pid, task): (Uuid, Uuid, &str),
    job_id: &str,
    kind: JobKind,
) -> ApiResult<RobotJob> {
    stored_job(state, clinic, job_id, kind, |j| {
        j.patient_id == pid && j.task == task
    })
    .await
}

/// The job `job_id` of `kind` on `robot` (the bridge's routes), or the right 404.
async fn robot_job(
    state: &AppState,
    (clinic, robot): (Uuid, &str),
    job_id: &str,
    kind: JobKind,
) -> ApiResult<RobotJob> {
    stored_job(state, clinic, job_id, kind, |j| j.robot == robot).await
}

/// Store a new job for the bridge to pick up (a write that finishes whatever happens to the
/// request) and answer 201 with its address under the patient's task.
///
/// A live execution's answer also carries its object-update secret (`update_key`), which
/// is not stored: it is derived again when the bridge asks for it.
async fn queue_job(
    state: &AppState,
    caller: &Caller,
    clinic: Uuid,
    job: RobotJob,
    update_key: Option<String>,
) -> ApiResult<Response> {
    let (actor, stored) = (caller.actor(), job.clone());
    state
        .write_storage(move |s| async move { s.create_robot_job(&actor, clinic, &stored).await })
        .await?;
    let location = format!(
        "/v1/patients/{}/tasks/{}{}",
        job.patient_id,
        job.task,
        job_path(job.kind, job.id)
    );
    let mut body = serde_json::to_value(&job).map_err(|e| ApiError::Internal(e.to_string()))?;
    if let Some(key) = update_key {
        body["update_key"] = key.into();
    }
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, location)],
        Json(body),
    )
        .into_response())
}

/// Change job `id` as `patch` says, if `check` (given the job as stored, inside the write)
/// allows it: a write that finishes whatever happens to the request.
async fn update_job(
    state: &AppState,
    caller: &Caller,
    clinic: Uuid,
    id: Uuid,
    patch: JobPatch,
    check: impl Fn(&RobotJob) -> Result<(), String> + Send + Sync + 'static,
    history: Option<(Outcome, Option<String>)>,
) -> ApiResult<RobotJob> {
    let actor = caller.actor();
    Ok(state
        .write_storage(move |s| async move {
            let update = JobUpdate {
                clinic,
                id,
                patch,
                check: &check,
                history,
            };
            s.update_robot_job(&actor, update).await
        })
        .await?)
}

/// The two bodies of `POST .../executions`, told apart by `robot`.
pub enum ExecutionBody {
    Start(StartExecution),
    Report(tasks::NewExecution),
}

impl<'de> serde::Deserialize<'de> for ExecutionBody {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let value = serde_json::Value::deserialize(d)?;
        if value.get("robot").is_some() {
            serde_json::from_value(value)
                .map(ExecutionBody::Start)
                .map_err(D::Error::custom)
        } else {
            serde_json::from_value(value)
                .map(ExecutionBody::Report)
                .map_err(D::Error::custom)
        }
    }
}

/// `POST .../executions`: with `robot`, start the task's plan on that robot (201, state
/// `queued`); without, record how an execution went (the earlier report form).
pub async fn post_execution(
    State(state): State<AppState>,
    scope: TaskScope,
    ApiJson(body): ApiJson<ExecutionBody>,
) -> ApiResult<Response> {
    let start = match body {
        ExecutionBody::Report(report) => {
            return Ok(tasks::record_execution(&state, scope, report)
                .await?
                .into_response())
        }
        ExecutionBody::Start(start) => start,
    };
    let TaskScope(caller, clinic, pid, task) = scope;
    let robot = robot_name(&start.robot)?;
    let live = start.mode == ExecutionMode::Live;
    if live {
        start.check_live()?;
    }
    // The plan must be possible before a robot is told about it: plan once, as the bridge
    // will ask for it, from the requested start (the robot's joints) or the recorded one. A
    // live execution is planned too: the offline plan judges the same targets and limits.
    let (model, _) = planned(&state, &caller, clinic, (pid, &task), &start).await?;
    if live {
        let (start_joints, objects) = (start.start.clone(), start.objects.clone());
        state
            .plan_compute(move || {
                live_start_check(&model, start_joints.as_deref(), objects.as_ref())
            })
            .await?;
    }
    let job = new_job(JobKind::Execution, robot, (pid, &task), &start)?;
    let key = live.then(|| state.config.update_master_key.secret_of(job.id).to_hex());
    queue_job(&state, &caller, clinic, job, key).await
}

/// The task's model for `start` (chosen by its objects), planned once as the bridge will ask
/// for it: the plan (for its time scales) or the reason it cannot be planned.
async fn planned(
    state: &AppState,
    caller: &Caller,
    clinic: Uuid,
    (pid, task): (Uuid, &str),
    start: &StartExecution,
) -> ApiResult<(std::sync::Arc<learning::Compiled>, learning::Plan)> {
    let (model, _) = plans::choose_model(state, clinic, pid, task, start.objects.as_ref()).await?;
    let spec = PlanSpec {
        start_joints: start.start.clone(),
        goal: start.goal.clone(),
        goals: start.goals.clone(),
        objects: start.objects.clone(),
        duration: start.duration,
        ..Default::default()
    };
    let max = plans::plan_samples(state, caller.role, &model, &spec);
    let planning = model.clone();
    let plan = state
        .plan_compute(move || Ok(learning::plan(&planning, &spec, max)?))
        .await?;
    Ok((model, plan))
}

/// Can the task run live from `start` with the objects at `objects`: its program built, and
/// the executor started (every subtask's target solved) where a start is given.
fn live_start_check(
    model: &learning::Compiled,
    start: Option<&[f64]>,
    objects: Option<&std::collections::BTreeMap<String, Vec<f64>>>,
) -> ServiceResult<()> {
    let program = LiveProgram::from_compiled(model).map_err(live_unavailable)?;
    let Some(start) = start else {
        return Ok(());
    };
    let start: [f64; 7] = start.try_into().map_err(|_| {
        ServiceError::invalid(
            code::INVALID_PLAN_REQUEST,
            "start needs 7 joint angles (rad).",
        )
    })?;
    let objects = match objects {
        Some(o) => learning::plan::request::objects_of(o)?,
        None => Default::default(),
    };
    let settings = LiveSettings {
        coupling: model.coupling,
        ..LiveSettings::default()
    };
    LiveExecutor::new(program, settings, start, objects).map_err(live_unavailable)?;
    Ok(())
}

/// Why the task cannot run live, for the clinician.
fn live_unavailable(e: LiveError) -> ServiceError {
    ServiceError::invalid(
        code::LIVE_UNAVAILABLE,
        format!("This task cannot run live: {e}."),
    )
}

/// What an execution id of a task names: a job on a robot, or an execution recorded by its
/// outcome only (`POST .../executions` without `robot`); the list of the task's executions
/// shows both.
pub(super) enum ExecutionOf {
    Job(Box<RobotJob>),
    Recorded(Execution),
}

impl ExecutionOf {
    /// The job on a robot, or `refused` for an execution recorded by its outcome only (what
    /// there is not to act on or draw).
    pub(super) fn job_or(self, refused: impl FnOnce() -> ApiError) -> ApiResult<RobotJob> {
        match self {
            ExecutionOf::Job(job) => Ok(*job),
            ExecutionOf::Recorded(_) => Err(refused()),
        }
    }
}

/// The execution `execution_id` of this patient's task, of either kind, or the right 404.
pub(super) async fn execution_of(
    state: &AppState,
    scope: (Uuid, Uuid, &str),
    execution_id: &str,
) -> ApiResult<ExecutionOf> {
    match job_of(state, scope, execution_id, JobKind::Execution).await {
        Ok(job) => Ok(ExecutionOf::Job(Box::new(job))),
        Err(ApiError::NotFound { .. }) => recorded_execution(state, scope, execution_id)
            .await
            .map(ExecutionOf::Recorded),
        Err(e) => Err(e),
    }
}

/// The execution job `execution_id` of this patient's task that a clinician acts on (`act`:
/// cancel it, move its objects), or a conflict for one recorded by its outcome only.
async fn execution_job(
    state: &AppState,
    scope: (Uuid, Uuid, &str),
    execution_id: &str,
    act: &str,
) -> ApiResult<RobotJob> {
    execution_of(state, scope, execution_id)
        .await?
        .job_or(|| ApiError::Conflict(format!(
            "This execution was recorded after it had ended (by its outcome); there is nothing to {act}."
        )))
}

/// An execution as the list of the task's executions shows it, when it is not a job on a
/// robot.
async fn recorded_execution(
    state: &AppState,
    (clinic, pid, task): (Uuid, Uuid, &str),
    execution_id: &str,
) -> ApiResult<Execution> {
    let eid = id(execution_id, "execution")?;
    state
        .storage
        .list_executions(TaskRef::new(clinic, pid, task))
        .await?
        .into_iter()
        .find(|e| e.id == eid)
        .ok_or_else(|| ApiError::not_found("execution"))
}

/// An execution: the robot job with its progress and figures, or, for one recorded by its
/// outcome only, the recorded execution (every id the list shows can be fetched).
pub async fn get_execution(
    State(state): State<AppState>,
    TaskItemScope(caller, clinic, pid, task, execution_id): TaskItemScope,
) -> ApiResult<Response> {
    let scope = (clinic, pid, task.as_str());
    let (eid, body) = match execution_of(&state, scope, &execution_id).await? {
        ExecutionOf::Job(job) => (job.id, Json(with_trace_events(&job)?).into_response()),
        ExecutionOf::Recorded(e) => (e.id, Json(e).into_response()),
    };
    let below = job_path(JobKind::Execution, eid);
    audited_task(&state, &caller, scope, "read", &below).await?;
    Ok(body)
}

/// A job as the clinician sees it: with a live execution's events and update counts from its
/// trace, once the bridge has reported it (the samples stay for the tracking figure).
fn with_trace_events(job: &RobotJob) -> ApiResult<serde_json::Value> {
    /// The parts of a stored trace read here; the samples are skipped unparsed.
    #[derive(serde::Deserialize)]
    struct Events {
        #[serde(default)]
        events: Vec<serde_json::Value>,
        #[serde(default)]
        updates: Option<serde_json::Value>,
    }
    let mut body = serde_json::to_value(job).map_err(|e| ApiError::Internal(e.to_string()))?;
    if let Some(text) = job.trace.as_deref() {
        let trace: Events = serde_json::from_str(text)
            .map_err(|e| ApiError::Internal(format!("stored trace: {e}")))?;
        if !trace.events.is_empty() {
            body["events"] = trace.events.into();
        }
        if let Some(u) = trace.updates {
            body["updates"] = u;
        }
    }
    Ok(body)
}

/// Cancel: a queued execution ends at once; a running one is flagged and the bridge, on
/// its next poll, holds position and reports it `cancelled`.
pub async fn cancel_execution(
    State(state): State<AppState>,
    TaskItemScope(caller, clinic, pid, task, execution_id): TaskItemScope,
) -> ApiResult<Json<RobotJob>> {
    let job = execution_job(&state, (clinic, pid, &task), &execution_id, "cancel").await?;
    let stop = Stop {
        waiting: JobState::Queued,
        ended: JobState::Cancelled,
        reason: "cancelled",
        history: Some((Outcome::Aborted, Some("cancelled before it started".into()))),
        taken_up: "the bridge started it meanwhile; cancel again",
    };
    stop_job(&state, &caller, clinic, job, stop).await
}

/// How a job stops when a clinician asks: one still `waiting` for the bridge ends at once as
/// `ended`, for `reason`; one under way is flagged, and the bridge stops it on its next poll.
struct Stop {
    waiting: JobState,
    ended: JobState,
    reason: &'static str,
    /// What the task's history records of a job that ends at once.
    history: Option<(Outcome, Option<String>)>,
    /// The conflict when the bridge took the job up between the read and the write.
    taken_up: &'static str,
}

async fn stop_job(
    state: &AppState,
    caller: &Caller,
    clinic: Uuid,
    job: RobotJob,
    stop: Stop,
) -> ApiResult<Json<RobotJob>> {
    let waiting = job.state == stop.waiting;
    let patch = JobPatch {
        stop_requested: Some(true),
        state: waiting.then_some(stop.ended),
        reason: waiting.then(|| stop.reason.to_string()),
        ..JobPatch::default()
    };
    let history = stop.history.filter(|_| waiting);
    let (what, from, taken_up) = (noun(job.kind), stop.waiting, stop.taken_up);
    let check = move |j: &RobotJob| {
        if j.state.is_terminal() {
            Err(format!("{what} already {}", j.state))
        } else if waiting && j.state != from {
            Err(taken_up.into())
        } else {
            Ok(())
        }
    };
    let updated = update_job(state, caller, clinic, job.id, patch, check, history).await?;
    Ok(Json(updated))
}

/// The one list of boundaries of a recording (one trial), checked as far as it can be before
/// the trial exists: a list, or a list holding one list; increasing and positive; as many as
/// the activity needs.
fn recording_list(
    value: Option<&serde_json::Value>,
    subtasks: Option<usize>,
) -> ApiResult<Option<Vec<f64>>> {
    let Some(v) = value else {
        return Ok(None);
    };
    let list = match upload::boundaries_from_json(v.clone())? {
        Boundaries::Shared(list) => list,
        Boundaries::PerTrial(mut lists) if lists.len() == 1 => lists.remove(0),
        Boundaries::PerTrial(lists) => {
            return Err(ApiError::invalid(
                code::INVALID_BOUNDARIES,
                format!(
                    "boundaries has {} lists, but a recording is one trial: give one list.",
                    lists.len()
                ),
            ))
        }
    };
    let mut prev = 0.0;
    for (k, &x) in list.iter().enumerate() {
        if !(x.is_finite() && x > prev) {
            return Err(ApiError::invalid(
                code::INVALID_BOUNDARIES,
                format!("Boundary {k} ({x} s) must come after the previous one (or the recording's start); boundaries are seconds from the first recorded sample, in increasing order."),
            ));
        }
        prev = x;
    }
    if let Some(n) = subtasks.filter(|n| list.len() + 1 != *n) {
        return Err(ApiError::invalid(
            code::INVALID_BOUNDARIES,
            format!(
                "The activity has {n} subtasks, so a recording of it needs {} boundaries, not {}.",
                n - 1,
                list.len()
            ),
        ));
    }
    Ok(Some(list))
}

pub async fn post_recording(
    State(state): State<AppState>,
    TaskScope(caller, clinic, pid, task): TaskScope,
    ApiJson(mut start): ApiJson<StartRecording>,
) -> ApiResult<Response> {
    let robot = robot_name(&start.robot)?;
    if start
        .max_seconds
        .is_some_and(|s| !(s.is_finite() && s > 0.0 && s <= MAX_RECORDING_S))
    {
        return Err(ApiError::invalid(
            "invalid_field",
            format!("max_seconds must be in (0, {MAX_RECORDING_S}]."),
        ));
    }
    if let Some(o) = &start.options {
        // Refuse options now rather than when the recording is uploaded.
        let settings: learning::LearnSettings = serde_json::from_value(o.clone())
            .map_err(|e| ApiError::invalid("invalid_options", format!("options: {e}")))?;
        settings.validate()?;
    }
    // Objects make the recording a demonstration of the task's activity: refuse now what
    // could not be bound later.
    let objects = start.objects.clone().map(serde_json::Value::Object);
    let activity = activities::context(&state, clinic, &task, objects.as_ref()).await?;
    if let Some(a) = &activity {
        if let Some(missing) = a
            .template
            .objects()
            .into_iter()
            .find(|o| !a.objects.contains_key(*o))
        {
            return Err(ApiError::invalid(
                code::INVALID_OBJECTS,
                format!("{task} moves with the {missing}, but objects gives no position for '{missing}'; give where it stands while recording."),
            ));
        }
    }
    let subtasks = activity.as_ref().map(|a| a.template.subtasks.len());
    if let Some(list) = recording_list(start.boundaries.as_ref(), subtasks)? {
        start.boundaries = Some(serde_json::json!(list));
    }
    state
        .storage
        .get_patient(PatientRef::new(clinic, pid))
        .await?;
    let job = new_job(JobKind::Recording, robot, (pid, &task), &start)?;
    queue_job(&state, &caller, clinic, job, None).await
}

/// The recording `recording_id` of this patient's task, or the right 404.
async fn recording_of(
    state: &AppState,
    scope: (Uuid, Uuid, &str),
    recording_id: &str,
) -> ApiResult<RobotJob> {
    job_of(state, scope, recording_id, JobKind::Recording).await
}

/// How many subtasks the recording's activity has, if it records one (it was started with
/// objects).
async fn recording_subtasks(
    state: &AppState,
    clinic: Uuid,
    job: &RobotJob,
) -> ApiResult<Option<usize>> {
    if job.request.get("objects").is_none() {
        return Ok(None);
    }
    Ok(activities::template(state, clinic, &job.task)
        .await?
        .map(|t| t.subtasks.len()))
}

/// `POST .../recordings/{id}/marks`: the clinician marks that a subtask ends now (and the next
/// begins). The mark is timed on the service's clock from when the bridge reported that the
/// recording began, which is within the bridge's event interval (20 ms) and one network
/// delay of its first sample; the uploaded trial is then cut at the marks. Only while
/// recording, never for a recording started with boundaries, no closer than
/// [`MIN_MARK_INTERVAL_S`] to the previous mark, and no more than the activity's subtasks
/// allow.
pub async fn mark_recording(
    State(state): State<AppState>,
    TaskItemScope(caller, clinic, pid, task, recording_id): TaskItemScope,
) -> ApiResult<Json<RobotJob>> {
    let at = time::OffsetDateTime::now_utc();
    let job = recording_of(&state, (clinic, pid, &task), &recording_id).await?;
    if job.state != JobState::Recording {
        return Err(ApiError::Conflict(match job.state {
            JobState::Requested => "The robot has not begun to record yet; marks are set while it records (state recording).".into(),
            s => format!("The recording is {s} already; marks are set while it records."),
        }));
    }
    if job.request.get("boundaries").is_some() {
        return Err(ApiError::Conflict(
            "This recording was started with its boundaries; marks cannot be added to them.".into(),
        ));
    }
    let t = job
        .began_at
        .as_deref()
        .and_then(|b| seconds_since(b, at))
        .ok_or_else(|| ApiError::Internal("a recording in progress without a start time".into()))?
        .max(0.0);
    if let Some(last) = job.marks.last().filter(|m| t - **m < MIN_MARK_INTERVAL_S) {
        return Err(ApiError::Conflict(format!(
            "The previous mark was {:.2} s ago (at {last:.2} s); marks less than {MIN_MARK_INTERVAL_S} s apart are one press.",
            t - last
        )));
    }
    if let Some(n) = recording_subtasks(&state, clinic, &job).await? {
        if job.marks.len() + 1 >= n {
            return Err(ApiError::Conflict(format!(
                "{task} has {n} subtasks, and its {} marks are set already.",
                n - 1
            )));
        }
    }
    let before = job.marks.clone();
    let mut marks = job.marks.clone();
    marks.push(t);
    let patch = JobPatch {
        marks: Some(marks),
        ..JobPatch::default()
    };
    let check = move |j: &RobotJob| {
        if j.state != JobState::Recording {
            Err(format!("the recording is {} now", j.state))
        } else if j.marks != before {
            Err("another mark was set meanwhile; set this one again".into())
        } else {
            Ok(())
        }
    };
    let updated = update_job(&state, &caller, clinic, job.id, patch, check, None).await?;
    Ok(Json(updated))
}

pub async fn get_recording(
    State(state): State<AppState>,
    TaskItemScope(caller, clinic, pid, task, recording_id): TaskItemScope,
) -> ApiResult<Json<RobotJob>> {
    let scope = (clinic, pid, task.as_str());
    let job = recording_of(&state, scope, &recording_id).await?;
    audited_task(&state, &caller, scope, "read", &job_path(job.kind, job.id)).await?;
    Ok(Json(job))
}

/// Stop: a recording not yet begun fails at once; a running one is flagged and the bridge
/// uploads what it has.
pub async fn stop_recording(
    State(state): State<AppState>,
    TaskItemScope(caller, clinic, pid, task, recording_id): TaskItemScope,
) -> ApiResult<Json<RobotJob>> {
    let job = recording_of(&state, (clinic, pid, &task), &recording_id).await?;
    let stop = Stop {
        waiting: JobState::Requested,
        ended: JobState::Failed,
        reason: "stopped_before_start",
        history: None,
        taken_up: "the recording began meanwhile; stop again",
    };
    stop_job(&state, &caller, clinic, job, stop).await
}

#[derive(Serialize)]
pub struct Work {
    executions: Vec<RobotJob>,
    recordings: Vec<RobotJob>,
}

/// The robot's unfinished jobs, oldest first: what the bridge polls.
pub async fn work(
    State(state): State<AppState>,
    RobotScope(_, clinic, robot): RobotScope,
) -> ApiResult<Json<Work>> {
    let jobs = state.storage.robot_work(clinic, &robot).await?;
    let (executions, recordings) = jobs.into_iter().partition(|j| j.kind == JobKind::Execution);
    Ok(Json(Work {
        executions,
        recordings,
    }))
}

fn outcome_of(state: JobState) -> Option<Outcome> {
    match state {
        JobState::Succeeded => Some(Outcome::Succeeded),
        JobState::Failed => Some(Outcome::Failed),
        JobState::Aborted | JobState::Cancelled => Some(Outcome::Aborted),
        _ => None,
    }
}

/// The bridge reports an execution's state and figures.
pub async fn report_execution(
    State(state): State<AppState>,
    RobotItemScope(caller, clinic, robot, execution_id): RobotItemScope,
    ApiJson(r): ApiJson<ExecutionReport>,
) -> ApiResult<Json<RobotJob>> {
    let jid = id(&execution_id, "execution")?;
    r.check_fields()?;
    for (name, v) in [
        ("progress", r.progress),
        ("tracking_error", r.tracking_error),
        ("tracking_error_max", r.tracking_error_max),
    ] {
        if v.is_some_and(|v| !(v.is_finite() && v >= 0.0)) {
            return Err(ApiError::invalid(
                "invalid_field",
                format!("{name} must be a finite number >= 0."),
            ));
        }
    }
    let trace = match &r.trace {
        None => None,
        Some(t) => {
            t.check().map_err(|m| {
                ApiError::invalid(
                    code::INVALID_TRACE,
                    format!("The execution trace is unusable: {m}."),
                )
            })?;
            Some(serde_json::to_string(t).map_err(|e| ApiError::Internal(format!("trace: {e}")))?)
        }
    };
    let history = outcome_of(r.state).map(|o| {
        let notes = match (&r.reason, &r.detail) {
            (Some(a), Some(b)) => Some(format!("{a}: {b}")),
            (Some(a), None) => Some(a.clone()),
            (None, d) => d.clone(),
        };
        (o, notes)
    });
    let patch = JobPatch {
        state: Some(r.state),
        progress: r.progress.map(|p| p.min(1.0)),
        tracking_error: r.tracking_error,
        tracking_error_max: r.tracking_error_max,
        missed_cycles: r.missed_cycles,
        krc_missed_answers: r.krc_missed_answers,
        reason: r.reason.clone(),
        detail: r.detail.clone(),
        trace,
        ..JobPatch::default()
    };
    let to = r.state;
    let check = move |j: &RobotJob| {
        if j.kind != JobKind::Execution || j.robot != robot {
            return Err("no such execution for this robot".into());
        }
        execution_transition(j.state, to)
    };
    let updated = update_job(&state, &caller, clinic, jid, patch, check, history).await?;
    Ok(Json(updated))
}

/// The bridge reports a recording: started, failed, or uploaded with its trial, which is
/// then learned and stored as a demonstration like an upload.
pub async fn report_recording(
    State(state): State<AppState>,
    RobotItemScope(caller, clinic, robot, recording_id): RobotItemScope,
    ApiJson(r): ApiJson<RecordingReport>,
) -> ApiResult<Json<RobotJob>> {
    r.check_fields()?;
    let job = robot_job(&state, (clinic, &robot), &recording_id, JobKind::Recording).await?;
    let jid = job.id;
    recording_transition(job.state, r.state).map_err(ApiError::Conflict)?;
    let mut patch = JobPatch {
        state: Some(r.state),
        reason: r.reason.clone(),
        detail: r.detail.clone(),
        // The clock the clinician's marks are timed on.
        began_at: (r.state == JobState::Recording && job.began_at.is_none()).then(now),
        ..JobPatch::default()
    };
    if r.state == JobState::Uploaded {
        let trial = r.trial.clone().ok_or_else(|| {
            ApiError::invalid("invalid_field", "An uploaded recording carries its trial.")
        })?;
        match learn_recording(&state, &caller, clinic, &job, trial).await {
            Ok((demo, left_out)) => {
                patch.demonstration_id = Some(demo);
                if left_out > 0 {
                    patch.detail = Some(format!(
                        "{left_out} mark(s) set after the recording's last sample were left out"
                    ));
                }
            }
            Err(e) => {
                let failed = JobPatch {
                    state: Some(JobState::Failed),
                    reason: Some("learning_failed".into()),
                    detail: Some(e.to_string()),
                    ..JobPatch::default()
                };
                let to_check = |j: &RobotJob| recording_transition(j.state, JobState::Failed);
                let update = JobUpdate {
                    clinic,
                    id: jid,
                    patch: failed,
                    check: &to_check,
                    history: None,
                };
                state
                    .storage
                    .update_robot_job(&caller.actor(), update)
                    .await?;
                return Err(e);
            }
        }
    }
    let to = r.state;
    let check = move |j: &RobotJob| recording_transition(j.state, to);
    let updated = update_job(&state, &caller, clinic, jid, patch, check, None).await?;
    Ok(Json(updated))
}

/// Validates and learns the recorded trial with the recording's options, boundaries (or
/// marks) and objects, and stores it as a demonstration of the task: with objects, of its
/// activity. Returns its id and how many marks were left out.
async fn learn_recording(
    state: &AppState,
    caller: &Caller,
    clinic: Uuid,
    job: &RobotJob,
    trial: serde_json::Value,
) -> ApiResult<(Uuid, usize)> {
    let mut body = serde_json::json!({ "trials": [trial] });
    for key in ["options", "objects"] {
        if let Some(v) = job.request.get(key) {
            body[key] = v.clone();
        }
    }
    let given = job
        .request
        .get("boundaries")
        .cloned()
        .map(upload::boundaries_from_json)
        .transpose()?;
    let activity = activities::context(state, clinic, &job.task, body.get("objects")).await?;
    let bytes = serde_json::to_vec(&body).map_err(|e| ApiError::Internal(e.to_string()))?;
    let marks = job.marks.clone();
    let (upload, left_out) = state
        .compute(move || {
            let mut upload = upload::from_json(&bytes)?;
            let times = &upload.trials[0].times;
            let duration = times[times.len() - 1] - times[0];
            let (boundaries, left_out) = recording_boundaries(given, &marks, duration);
            upload.boundaries = boundaries;
            upload::validate(&upload)?;
            Ok((upload, left_out))
        })
        .await?;
    let scope = (clinic, job.patient_id, job.task.as_str());
    let (demo_id, _) =
        tasks::learn_demonstration(state, caller, scope, upload, activity, |_, _| {}).await?;
    Ok((demo_id, left_out))
}

/// The start request of an execution job, as it was queued.
fn start_of(job: &RobotJob) -> ApiResult<StartExecution> {
    serde_json::from_value(job.request.clone())
        .map_err(|e| ApiError::Internal(format!("stored execution request: {e}")))
}

/// Why objects of `job` cannot move now, if they cannot: it must be a live execution that
/// has not ended.
fn check_movable(job: &RobotJob, start: &StartExecution) -> Result<(), String> {
    if start.mode != ExecutionMode::Live {
        return Err("This execution streams a plan made before it started, so it does not follow moved objects; start one with \"mode\": \"live\" for that.".into());
    }
    if job.state.is_terminal() {
        return Err(format!("The execution has already ended ({}).", job.state));
    }
    Ok(())
}

/// Where the objects of a live execution stand now: as its start request gave them (checked
/// when it was queued), with every update since; and the newest update's sequence (0: none).
fn current_objects(
    start: &StartExecution,
    job: &RobotJob,
) -> ApiResult<(
    std::collections::BTreeMap<String, nalgebra::Vector3<f64>>,
    u64,
)> {
    let mut objects = match &start.objects {
        Some(o) => learning::plan::request::objects_of(o)?,
        None => Default::default(),
    };
    let mut newest = 0;
    for (name, at) in &job.objects {
        objects.insert(name.clone(), at.position.into());
        newest = newest.max(at.sequence);
    }
    Ok((objects, newest))
}

/// The sequence of the newest update of `job`'s objects (0: none).
fn newest_update(job: &RobotJob) -> u64 {
    job.objects
        .values()
        .map(|at| at.sequence)
        .max()
        .unwrap_or(0)
}

/// Microseconds since the Unix epoch: the sequence of an update that gives none.
fn now_micros() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(0)
}

/// `POST .../executions/{id}/objects`: where objects of a running (or queued) live execution
/// stand now. Stored with a sequence number newer than every earlier update's; the bridge
/// forwards it to its loop on its next poll, and the subtasks whose goal follows the object
/// re-target. A target out of the arm's reach stops the execution there (with its reason).
pub async fn post_objects(
    State(state): State<AppState>,
    TaskItemScope(caller, clinic, pid, task, execution_id): TaskItemScope,
    ApiJson(update): ApiJson<ObjectsUpdate>,
) -> ApiResult<Json<RobotJob>> {
    let job = execution_job(&state, (clinic, pid, &task), &execution_id, "move").await?;
    let start = start_of(&job)?;
    check_movable(&job, &start).map_err(ApiError::Conflict)?;
    let objects = start.objects.as_ref();
    let (model, _) = plans::choose_model(&state, clinic, pid, &task, objects).await?;
    // Moving an object no goal follows changes nothing, so naming one is a mistake worth
    // saying.
    let known = model
        .binding
        .as_ref()
        .map(|b| b.followed_objects())
        .unwrap_or_default();
    let positions = update.positions(&known)?;
    let sequence = update
        .sequence
        .unwrap_or_else(|| now_micros().max(newest_update(&job) + 1));
    let objects = positions
        .into_iter()
        .map(|(name, p)| {
            let position = [p.x, p.y, p.z];
            (name, ObjectAt { position, sequence })
        })
        .collect();
    let patch = JobPatch {
        objects: Some(objects),
        ..JobPatch::default()
    };
    // Judged on the job as stored, inside the write: an update that raced another is judged
    // against it.
    let check = move |j: &RobotJob| {
        let start = start_of(j).map_err(|e| e.to_string())?;
        check_movable(j, &start)?;
        let newest = newest_update(j);
        if sequence <= newest {
            return Err(format!(
                "A stale update: sequence {sequence} is not newer than the last update's ({newest}); number updates in increasing order (microseconds since the Unix epoch, say)."
            ));
        }
        Ok(())
    };
    let updated = update_job(&state, &caller, clinic, job.id, patch, check, None).await?;
    let below = format!("{}/objects", job_path(job.kind, job.id));
    audited_task(&state, &caller, (clinic, pid, &task), "update", &below).await?;
    Ok(Json(updated))
}

/// `GET /v1/robots/{robot}/executions/{id}/live`: what the bridge needs to start a live
/// execution ([`LiveStart`]): the task's program, the patient's coupling constants, where
/// the objects stand now, and the execution's update secret.
///
/// **Choice: the live movement keeps the plan's pace.** The program's subtasks last what the
/// service's plan of the same request makes them last: a subtask the patient demonstrated
/// faster than the robot's limits allow is slowed by the plan's `time_scale`, so the live
/// movement does not run into the velocity limit its executor stops at (one default: the
/// streamed plan and the live movement are equally fast). The plan starts where the request
/// says (or the recorded start), not at the measured pose the bridge starts from, which it
/// does not know yet; the executor's own rate bound and limit checks still hold every cycle.
pub async fn live_start(
    State(state): State<AppState>,
    RobotItemScope(caller, clinic, robot, execution_id): RobotItemScope,
) -> ApiResult<Json<LiveStart>> {
    let job = robot_job(&state, (clinic, &robot), &execution_id, JobKind::Execution).await?;
    let start = start_of(&job)?;
    check_movable(&job, &start).map_err(ApiError::Conflict)?;
    let (model, plan) =
        planned(&state, &caller, clinic, (job.patient_id, &job.task), &start).await?;
    let program = LiveProgram::from_compiled(&model)
        .and_then(|p| p.slowed(&plan.time_scale))
        .map_err(live_unavailable)?;
    let (objects, objects_sequence) = current_objects(&start, &job)?;
    Ok(Json(LiveStart {
        program,
        coupling: model.coupling,
        objects,
        objects_sequence,
        update_key: state.config.update_master_key.secret_of(job.id).to_hex(),
    }))
}
