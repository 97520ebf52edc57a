//! The service: what a request can ask of dmp-planner, without HTTP. Shared state
//! ([`AppState`]: storage, limits, the blocking pools, the learn jobs), uploads, learning and
//! planning, robots and their links, and the one error type ([`error::ServiceError`]). The
//! HTTP layer (`crate::http`) translates requests into calls here and errors into problems;
//! `crate::server` runs both.

pub mod activities;
pub mod error;
pub mod fields;
/// Learning and planning: the `dmp-planning` crate.
pub use dmp_planning as learning;
pub mod figures;
pub mod json;
pub mod learn_jobs;
pub mod limits;
pub mod metrics;
pub mod plans;
pub mod robot_link;
pub mod robots;
pub mod upload;

use crate::service::error::ServiceError;
use crate::storage::{LearnedModel, Role, Storage, StorageError};
use learning::{ActivityContext, LearnControl};
pub use limits::{CostLimits, RoleLimits};
use std::future::Future;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::Semaphore;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// Limits and settings the handlers need.
#[derive(Debug, Clone)]
pub struct ServiceConfig {
    /// Largest request body in bytes.
    pub body_limit: usize,
    /// What one request of each role may ask to compute.
    pub limits: CostLimits,
    /// Learning jobs (and, separately, rollouts) run at once: one per core.
    pub learn_concurrency: usize,
    /// How long a shutdown waits for requests in flight before it abandons the learns still
    /// running (they store nothing) and stops. Under the container's stop grace period
    /// (`docker/compose.yaml`, 30 s), so that the service closes its databases itself.
    pub shutdown_timeout: Duration,
    /// The key every live execution's object-update secret is derived from
    /// ([`dmp_wire::object_update::UpdateKey::derive`]). Replicas of one deployment must share
    /// it (`--update-key-file`), or a secret handed out by one is not the one another gives the
    /// bridge.
    pub update_master_key: UpdateMasterKey,
}

/// The service's update master key: 32 bytes, never logged.
#[derive(Clone, PartialEq, Eq)]
pub struct UpdateMasterKey(pub [u8; 32]);

impl UpdateMasterKey {
    /// A fresh random key (the default: secrets handed out then hold until the service
    /// restarts).
    pub fn random() -> Self {
        Self(rand::random())
    }

    /// The update secret of execution `id`.
    pub fn secret_of(&self, id: uuid::Uuid) -> dmp_wire::object_update::UpdateKey {
        dmp_wire::object_update::UpdateKey::derive(&self.0, id.as_bytes())
    }
}

impl std::fmt::Debug for UpdateMasterKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("UpdateMasterKey(..)")
    }
}

/// The default shutdown deadline.
pub const SHUTDOWN_TIMEOUT: Duration = Duration::from_secs(20);

impl Default for ServiceConfig {
    fn default() -> Self {
        ServiceConfig {
            body_limit: 16 * 1024 * 1024,
            limits: CostLimits::default(),
            learn_concurrency: 2,
            shutdown_timeout: SHUTDOWN_TIMEOUT,
            update_master_key: UpdateMasterKey::random(),
        }
    }
}

/// What every handler shares. One `Arc` around all of it (the parts themselves are not
/// reference counted): each request clones the state a few times (extractors, middleware), and
/// one reference count is cheaper to bump from both cores than one per part.
#[derive(Clone)]
pub struct AppState(Arc<Shared>);

/// The parts of [`AppState`].
pub struct Shared {
    pub storage: Arc<dyn Storage>,
    pub config: ServiceConfig,
    pub metrics: metrics_exporter_prometheus::PrometheusHandle,
    /// Bounds CPU-heavy learning so plans keep their latency while uploads are learned.
    pub learn_slots: Semaphore,
    /// Rollouts at once: one per core, so a burst of plans queues instead of thrashing.
    pub plan_slots: Semaphore,
    /// Writes run as tracked tasks: they finish even if the client goes away, and shutdown
    /// waits for them.
    pub writes: TaskTracker,
    /// Stored models rebuilt into the core's primitives, by primitive id.
    pub models: learning::ModelCache,
    /// Uploads learned in the background (`Prefer: respond-async`), with their progress.
    pub learn_jobs: learn_jobs::LearnJobs,
    /// Cancelled when a shutdown's deadline passes: learns stop at their next unit of work,
    /// and work still waiting for a slot does not start.
    pub abandon: CancellationToken,
}

impl std::ops::Deref for AppState {
    type Target = Shared;
    fn deref(&self) -> &Shared {
        &self.0
    }
}

impl AppState {
    pub fn new(storage: Arc<dyn Storage>, config: ServiceConfig) -> AppState {
        AppState(Arc::new(Shared {
            storage,
            learn_slots: Semaphore::new(config.learn_concurrency.max(1)),
            plan_slots: Semaphore::new(config.learn_concurrency.max(1)),
            config,
            metrics: metrics::handle(),
            writes: TaskTracker::new(),
            models: learning::ModelCache,
            learn_jobs: learn_jobs::LearnJobs::default(),
            abandon: CancellationToken::new(),
        }))
    }

    /// Run a write to completion on its own task, whatever happens to the request.
    pub async fn write<T, F>(&self, f: F) -> Result<T, ServiceError>
    where
        T: Send + 'static,
        F: Future<Output = Result<T, ServiceError>> + Send + 'static,
    {
        self.writes
            .spawn(f)
            .await
            .map_err(|e| ServiceError::Internal(format!("write task failed: {e}")))?
    }

    /// Run a write to storage to completion like [`Self::write`]: `f` is given the storage
    /// (its own handle, since the write outlives the request) and returns the write.
    pub async fn write_storage<T, F, Fut>(&self, f: F) -> Result<T, ServiceError>
    where
        T: Send + 'static,
        F: FnOnce(Arc<dyn Storage>) -> Fut,
        Fut: Future<Output = Result<T, StorageError>> + Send + 'static,
    {
        let write = f(self.storage.clone());
        self.write(async move { Ok(write.await?) }).await
    }

    /// Run learning (CPU-bound) on the blocking pool, at most `learn_concurrency` at once.
    pub async fn compute<T, F>(&self, f: F) -> Result<T, ServiceError>
    where
        T: Send + 'static,
        F: FnOnce() -> Result<T, ServiceError> + Send + 'static,
    {
        on_blocking_pool(&self.learn_slots, &self.abandon, f).await
    }

    /// Run a rollout on the blocking pool, at most one per core at once.
    pub async fn plan_compute<T, F>(&self, f: F) -> Result<T, ServiceError>
    where
        T: Send + 'static,
        F: FnOnce() -> Result<T, ServiceError> + Send + 'static,
    {
        on_blocking_pool(&self.plan_slots, &self.abandon, f).await
    }

    /// Learn an upload's trials (on the learning pool) within the limits of `role`, calling
    /// `progress(done, total)` as it goes; abandoned if the shutdown deadline passes first.
    pub async fn learn(
        &self,
        role: Role,
        upload: upload::Upload,
        activity: Option<ActivityContext>,
        progress: impl Fn(usize, usize) + Send + Sync + 'static,
    ) -> Result<(upload::Upload, LearnedModel), ServiceError> {
        let started = Instant::now();
        let abandon = self.abandon.clone();
        let max_samples = self.config.limits.of(role).learn_samples;
        let learned = self
            .compute(move || {
                let model = learning::learn_reporting(
                    &upload.trials,
                    upload.boundaries.as_ref(),
                    &upload.options,
                    activity.as_ref(),
                    &LearnControl {
                        progress: &progress,
                        stop: &|| abandon.is_cancelled(),
                        max_samples: Some(max_samples),
                    },
                )?;
                Ok((upload, model))
            })
            .await?;
        metrics::record_learn(started.elapsed().as_secs_f64());
        Ok(learned)
    }
}

fn shutting_down() -> ServiceError {
    ServiceError::Unavailable(
        "The service is shutting down; nothing was done. Try again once it is back.".into(),
    )
}

async fn on_blocking_pool<T, F>(
    slots: &Semaphore,
    abandon: &CancellationToken,
    f: F,
) -> Result<T, ServiceError>
where
    T: Send + 'static,
    F: FnOnce() -> Result<T, ServiceError> + Send + 'static,
{
    let _slot = tokio::select! {
        slot = slots.acquire() => slot.map_err(|_| shutting_down())?,
        () = abandon.cancelled() => return Err(shutting_down()),
    };
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| ServiceError::Internal(format!("compute task failed: {e}")))?
}
