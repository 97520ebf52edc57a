//! The service: shared state, and [`run`], which serves the HTTP API on a listener until a
//! shutdown signal, then finishes the writes in flight and closes storage.

pub mod activities;
pub mod config;
pub mod fields;
pub mod healthcheck;
pub mod learn_jobs;
pub mod learning;
pub mod metrics;
pub mod migrate;
pub mod robot_link;
pub mod robots;
pub mod upload;

use crate::http::error::ApiError;
use crate::storage::Storage;
use std::future::Future;
use std::sync::Arc;
use tokio::sync::Semaphore;
use tokio_util::task::TaskTracker;

/// Limits and settings the handlers need.
#[derive(Debug, Clone)]
pub struct ServiceConfig {
    /// Largest request body in bytes.
    pub body_limit: usize,
    /// Largest plan in samples (duration / dt).
    pub max_plan_samples: usize,
    /// Learning jobs (and, separately, rollouts) run at once: one per core.
    pub learn_concurrency: usize,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        ServiceConfig {
            body_limit: 16 * 1024 * 1024,
            max_plan_samples: 200_000,
            learn_concurrency: 2,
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
            models: learning::ModelCache::default(),
            learn_jobs: learn_jobs::LearnJobs::default(),
        }))
    }

    /// Run a write to completion on its own task, whatever happens to the request.
    pub async fn write<T, F>(&self, f: F) -> Result<T, ApiError>
    where
        T: Send + 'static,
        F: Future<Output = Result<T, ApiError>> + Send + 'static,
    {
        self.writes
            .spawn(f)
            .await
            .map_err(|e| ApiError::Internal(format!("write task failed: {e}")))?
    }

    /// Run learning (CPU-bound) on the blocking pool, at most `learn_concurrency` at once.
    pub async fn compute<T, F>(&self, f: F) -> Result<T, ApiError>
    where
        T: Send + 'static,
        F: FnOnce() -> Result<T, ApiError> + Send + 'static,
    {
        on_blocking_pool(&self.learn_slots, f).await
    }

    /// Run a rollout on the blocking pool, at most one per core at once.
    pub async fn plan_compute<T, F>(&self, f: F) -> Result<T, ApiError>
    where
        T: Send + 'static,
        F: FnOnce() -> Result<T, ApiError> + Send + 'static,
    {
        on_blocking_pool(&self.plan_slots, f).await
    }
}

async fn on_blocking_pool<T, F>(slots: &Semaphore, f: F) -> Result<T, ApiError>
where
    T: Send + 'static,
    F: FnOnce() -> Result<T, ApiError> + Send + 'static,
{
    {
        let _slot = slots
            .acquire()
            .await
            .map_err(|_| ApiError::Unavailable("shutting down".into()))?;
        tokio::task::spawn_blocking(f)
            .await
            .map_err(|e| ApiError::Internal(format!("compute task failed: {e}")))?
    }
}

/// Serve until `shutdown` resolves; then stop accepting, let requests in flight finish,
/// wait for every write task, and close storage.
pub async fn run(
    listener: tokio::net::TcpListener,
    state: AppState,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    use axum::serve::ListenerExt;
    let app = crate::http::router(state.clone());
    // No Nagle delay on the connections: a response must not wait for the client's
    // acknowledgement of the previous one's last segment.
    let listener = listener.tap_io(|tcp| {
        if let Err(e) = tcp.set_nodelay(true) {
            tracing::warn!(error = %e, "cannot set TCP_NODELAY on a connection");
        }
    });
    let result = axum::serve(listener, app)
        .with_graceful_shutdown(shutdown)
        .await;
    state.writes.close();
    state.writes.wait().await;
    state.storage.close().await;
    tracing::info!("stopped");
    result
}
