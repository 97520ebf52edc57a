//! The process around the service: [`run`] serves the HTTP API on a listener until a shutdown
//! signal, then finishes the requests and writes in flight (learns that have not finished by
//! the shutdown deadline are abandoned, storing nothing) and closes storage; [`config`] turns
//! the command line into storage and state; the operator commands beside `serve`.
//!
//! | file | contents |
//! |---|---|
//! | [`config`] | `serve`'s options, opening SQLite or PostgreSQL, logging, the signals |
//! | [`healthcheck`] | `dmp-planner healthcheck` |
//! | [`migrate`] | `dmp-planner migrate`: SQLite data directory to PostgreSQL |
//! | [`audit`] | `dmp-planner audit verify`: the audit logs' hash chains |

pub mod audit;
pub mod config;
pub mod healthcheck;
pub mod migrate;

use crate::service::AppState;
use std::future::{Future, IntoFuture};
use std::sync::Arc;
use tokio_util::sync::CancellationToken;

/// Serve until `shutdown` resolves; then stop accepting and let requests in flight finish, for
/// at most the configured shutdown timeout: past it, learns still running are abandoned
/// (each at its next unit of work, storing nothing; its client gets 503) and the requests left
/// are dropped. Then wait for every write task (a write is one short transaction: it is never
/// cut) and close storage.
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
    let stopping = CancellationToken::new();
    let signalled = stopping.clone();
    let signalled_at = Arc::new(std::sync::OnceLock::new());
    let at = signalled_at.clone();
    let server = axum::serve(listener, app).with_graceful_shutdown(async move {
        shutdown.await;
        let _ = at.set(tokio::time::Instant::now());
        signalled.cancel();
    });
    let timeout = state.config.shutdown_timeout;
    let abandon = || {
        tracing::warn!(
            timeout_s = timeout.as_secs_f64(),
            "shutdown deadline passed: abandoning the learns still running (they store nothing) and the requests left"
        );
        state.abandon.cancel();
    };
    let result = tokio::select! {
        r = server.into_future() => r,
        () = async {
            stopping.cancelled().await;
            tokio::time::sleep(timeout).await;
        } => {
            abandon();
            Ok(())
        }
    };
    // Requests are done (or dropped); background learns and writes get what is left of the
    // deadline, then learns are abandoned and the writes in flight finish.
    state.writes.close();
    let deadline = signalled_at
        .get()
        .copied()
        .unwrap_or_else(tokio::time::Instant::now)
        + timeout;
    if tokio::time::timeout_at(deadline, state.writes.wait())
        .await
        .is_err()
    {
        abandon();
    }
    state.abandon.cancel();
    state.writes.wait().await;
    state.storage.close().await;
    tracing::info!("stopped");
    result
}
