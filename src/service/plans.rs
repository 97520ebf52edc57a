//! What a plan request plans from and how: the paper's lookup table (with objects, the model
//! of the demonstration recorded nearest to them) and the rollout, on the request's task when
//! it is light and on the blocking pool when it is not. The plan route, the plan figure and a
//! robot execution all choose and plan through here, so they agree.

use crate::service::error::ServiceResult;
use crate::service::learning::select::{self, Candidate};
use crate::service::learning::{self, PlanSpec, Selection};
use crate::service::{metrics, AppState};
use crate::storage::{Role, StoredModel, TaskRef};
use std::sync::Arc;
use std::time::Instant;
use uuid::Uuid;

/// The task's current model, as stored and rebuilt.
pub async fn current_model(
    state: &AppState,
    clinic: Uuid,
    pid: Uuid,
    task: &str,
) -> ServiceResult<(Arc<StoredModel>, Arc<learning::Compiled>)> {
    let stored = state
        .storage
        .current_model(TaskRef::new(clinic, pid, task))
        .await?;
    let compiled = state.models.get(&stored)?;
    Ok((stored, compiled))
}

/// The most samples `role` may have planned of `model` for `spec`: fewer when every one is
/// solved by inverse kinematics.
pub fn plan_samples(
    state: &AppState,
    role: Role,
    model: &learning::Compiled,
    spec: &PlanSpec,
) -> usize {
    let every_sample_solved = learning::plan::request::solves_every_sample(model, spec);
    state.config.limits.of(role).plan(every_sample_solved)
}

/// The model to plan from: with objects, the demonstration recorded nearest to them (the
/// lookup table); without, the task's current one.
pub async fn choose_model(
    state: &AppState,
    clinic: Uuid,
    pid: Uuid,
    task: &str,
    objects: Option<&std::collections::BTreeMap<String, Vec<f64>>>,
) -> ServiceResult<(Arc<learning::Compiled>, Selection)> {
    let recorded = |c: &learning::Compiled| {
        c.binding
            .as_ref()
            .map(|b| {
                b.objects
                    .iter()
                    .map(|(k, v)| (k.clone(), [v.x, v.y, v.z]))
                    .collect()
            })
            .unwrap_or_default()
    };
    match objects {
        Some(objects) => {
            let objects = learning::plan::request::objects_of(objects)?;
            let all = state
                .storage
                .task_models(TaskRef::new(clinic, pid, task))
                .await?;
            let candidates = all
                .iter()
                .map(|m| {
                    Ok(Candidate {
                        stored: m.clone(),
                        compiled: state.models.get(m)?,
                    })
                })
                .collect::<ServiceResult<Vec<_>>>()?;
            let choice = select::select(&candidates, &objects)?;
            let c = &candidates[choice.index];
            Ok((
                c.compiled.clone(),
                Selection {
                    demonstration_id: c.stored.demonstration_id,
                    primitive_id: c.stored.primitive_id,
                    recorded_objects: recorded(&c.compiled),
                    distance_m: Some(choice.distance_m),
                    candidates: choice.positions,
                },
            ))
        }
        None => {
            let (stored, model) = current_model(state, clinic, pid, task).await?;
            let selection = Selection {
                demonstration_id: stored.demonstration_id,
                primitive_id: stored.primitive_id,
                recorded_objects: recorded(&model),
                distance_m: None,
                candidates: 1,
            };
            Ok((model, selection))
        }
    }
}

/// The plan `spec` asks of `model`: light plans are rolled out on the request's task, the
/// rest (IK, long rollouts) on the blocking pool.
pub async fn roll_out(
    state: &AppState,
    role: Role,
    model: Arc<learning::Compiled>,
    spec: &PlanSpec,
) -> ServiceResult<learning::Plan> {
    let max_samples = plan_samples(state, role, &model, spec);
    let request = learning::plan::request::check(&model, spec, max_samples)?;
    let request_is_light = request.is_light(&model);
    let compute = move || {
        let started = Instant::now();
        let plan = learning::plan_checked(&model, &request);
        metrics::record_plan(started.elapsed().as_secs_f64());
        Ok(plan?)
    };
    Ok(if request_is_light {
        compute()?
    } else {
        state.plan_compute(compute).await?
    })
}
