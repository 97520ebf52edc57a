//! Figures as `image/svg+xml`: a learned task's reproduction, error and kernel layout, a plan,
//! and an execution's tracking. Scoped like the data they show: a clinician's own clinic only,
//! and every figure of patient data is an audited read.

use super::audited_task;
use super::robots::{execution_of, job_path};
use super::tasks::PlanQuery;
use crate::http::error::{code, ApiError, ApiResult};
use crate::http::extract::{self, ApiQuery};
use crate::http::scope::{TaskItemScope, TaskScope};
use crate::plots::Figure;
use crate::service::figures::{self, Learned};
use crate::service::robots::{self, ExecutionTrace};
use crate::service::{plans, AppState};
use crate::storage::{Space, TaskRef};
use axum::extract::State;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use serde::Deserialize;

/// An SVG answer. Patient data: not cached; and no script or remote resource may run in it if
/// it is opened on its own.
pub fn svg(body: String) -> Response {
    let headers = [
        (header::CONTENT_TYPE, "image/svg+xml; charset=utf-8"),
        (header::CACHE_CONTROL, "no-store"),
        (
            header::CONTENT_SECURITY_POLICY,
            "default-src 'none'; style-src 'unsafe-inline'",
        ),
        (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
    ];
    (headers, body).into_response()
}

/// Draw on the blocking pool (a figure of a long recording takes a few milliseconds).
async fn draw<F>(state: &AppState, make: F) -> ApiResult<Response>
where
    F: FnOnce() -> ApiResult<Figure> + Send + 'static,
{
    // The pool's own errors (shutting down) outside, the figure's inside.
    let body = state
        .plan_compute(move || Ok(make().and_then(|f| Ok(f.render()?))))
        .await??;
    Ok(svg(body))
}

/// The `space` parameter of a figure; joint space when absent.
fn space(s: Option<&str>) -> ApiResult<Space> {
    s.map_or(Ok(Space::Joint), extract::space)
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SpaceQuery {
    space: Option<String>,
}

/// A figure of the task's model and its demonstration (`what`: its name under `/plots`) in
/// the `space` asked for: the read is audited once the model and demonstration are found,
/// then `make` draws.
async fn learned_figure<F>(
    state: &AppState,
    TaskScope(caller, clinic, pid, task): TaskScope,
    (what, space_asked): (&str, Option<String>),
    make: F,
) -> ApiResult<Response>
where
    F: FnOnce(&Learned, Space) -> ApiResult<Figure> + Send + 'static,
{
    let space = space(space_asked.as_deref())?;
    let (stored, compiled) = plans::current_model(state, clinic, pid, &task).await?;
    let demonstration = state
        .storage
        .latest_demonstration(TaskRef::new(clinic, pid, &task))
        .await?;
    let below = format!("/plots/{what}");
    audited_task(state, &caller, (clinic, pid, &task), "read", &below).await?;
    let learned = Learned {
        stored,
        compiled,
        demonstration,
    };
    draw(state, move || make(&learned, space)).await
}

/// Demonstration against learned primitive, per dimension, the error between them shaded.
pub async fn reproduction(
    State(state): State<AppState>,
    scope: TaskScope,
    ApiQuery(q): ApiQuery<SpaceQuery>,
) -> ApiResult<Response> {
    learned_figure(&state, scope, ("reproduction", q.space), |l, space| {
        Ok(figures::reproduction_figure(l, space)?.figure()?)
    })
    .await
}

/// The reproduction error over normalised time.
pub async fn error(
    State(state): State<AppState>,
    scope: TaskScope,
    ApiQuery(q): ApiQuery<SpaceQuery>,
) -> ApiResult<Response> {
    learned_figure(&state, scope, ("error", q.space), |l, space| {
        Ok(figures::error_figure(l, space)?.figure()?)
    })
    .await
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct KernelQuery {
    space: Option<String>,
    /// Subtask index, from 0.
    subtask: Option<usize>,
    /// Dimension name (`j1`, `x`...); the first by default.
    dimension: Option<String>,
}

/// Kernel centres and widths of one dimension, with the critical points; the layout in use
/// beside the other one with the same count.
pub async fn kernels(
    State(state): State<AppState>,
    scope: TaskScope,
    ApiQuery(q): ApiQuery<KernelQuery>,
) -> ApiResult<Response> {
    let KernelQuery {
        space: space_asked,
        subtask,
        dimension,
    } = q;
    learned_figure(&state, scope, ("kernels", space_asked), move |l, space| {
        let subtask = subtask.unwrap_or(0);
        Ok(figures::kernel_figure(l, space, subtask, dimension.as_deref())?.figure()?)
    })
    .await
}

/// A plan (the query of `GET .../plan`) against the recorded movement; with `objects`, from
/// the demonstration recorded nearest to them, as the plan route chooses.
pub async fn plan(
    State(state): State<AppState>,
    TaskScope(caller, clinic, pid, task): TaskScope,
    ApiQuery(q): ApiQuery<PlanQuery>,
) -> ApiResult<Response> {
    let spec = q.into_spec()?;
    let objects = spec.objects.as_ref();
    let (compiled, _) = plans::choose_model(&state, clinic, pid, &task, objects).await?;
    audited_task(&state, &caller, (clinic, pid, &task), "plan", "/plots/plan").await?;
    let max = plans::plan_samples(&state, caller.role, &compiled, &spec);
    draw(&state, move || {
        Ok(figures::plan_figure(&task, &compiled, &spec, max)?.figure()?)
    })
    .await
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FanQuery {
    /// Positions per side of the grid (odd, 3 to 11, default 5).
    size: Option<usize>,
    /// Distance between neighbouring positions, m (default 0.1 for an activity, 0.05 otherwise).
    spacing: Option<f64>,
    /// An activity's planning space (default cartesian).
    space: Option<String>,
}

/// Plans of the task for a grid of object positions (an activity) or of final positions.
pub async fn fan(
    State(state): State<AppState>,
    TaskScope(caller, clinic, pid, task): TaskScope,
    ApiQuery(q): ApiQuery<FanQuery>,
) -> ApiResult<Response> {
    let grid = figures::FanGrid {
        size: q.size.unwrap_or(5),
        spacing: q.spacing,
        space: q.space.as_deref().map(|s| space(Some(s))).transpose()?,
    };
    let (stored, compiled) = plans::current_model(&state, clinic, pid, &task).await?;
    audited_task(&state, &caller, (clinic, pid, &task), "plan", "/plots/fan").await?;
    let max = state.config.limits.of(caller.role).plan(true);
    draw(&state, move || {
        Ok(figures::fan_figure(&stored, &compiled, &grid, max)?.figure()?)
    })
    .await
}
/// What an execution commanded against what the robot measured, per joint.
pub async fn tracking(
    State(state): State<AppState>,
    TaskItemScope(caller, clinic, pid, task, execution_id): TaskItemScope,
) -> ApiResult<Response> {
    let job = execution_of(&state, (clinic, pid, &task), &execution_id)
        .await?
        .job_or(|| ApiError::invalid(
            code::FIGURE_UNAVAILABLE,
            "This execution was recorded by its outcome only, without a robot: there is no trace of what was commanded and measured to draw.",
        ))?;
    let below = format!("{}/tracking", job_path(job.kind, job.id));
    audited_task(&state, &caller, (clinic, pid, &task), "read", &below).await?;
    let trace: ExecutionTrace = match job.trace.as_deref() {
        None => {
            return Err(ApiError::invalid(
                code::FIGURE_UNAVAILABLE,
                "The bridge has not reported what this execution commanded and measured; it does when the execution ends.",
            ))
        }
        Some(t) => serde_json::from_str(t)
            .map_err(|e| ApiError::Internal(format!("stored trace: {e}")))?,
    };
    draw(&state, move || {
        Ok(robots::tracking_figure(&task, (&job.robot, job.state), &trace).figure()?)
    })
    .await
}
