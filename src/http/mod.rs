//! The HTTP API. [`routes`] is the single table of every route with the role it admits; the
//! router is built from it and the contract test compares it with `openapi.yaml`.

pub mod auth;
pub mod error;
pub mod extract;
pub mod formats;
pub mod params;
mod routes;
pub mod scope;

use crate::service::AppState;
use auth::{authorize, Access};
use axum::extract::DefaultBodyLimit;
use axum::http::{Method, Request};
use axum::middleware::from_fn_with_state;
use axum::routing::{on, MethodFilter, MethodRouter};
use axum::Router;
use error::ApiError;
use std::time::Duration;
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::TraceLayer;

/// One route: method, OpenAPI-style path, who may call it, and its handler.
pub struct Route {
    pub method: Method,
    pub path: &'static str,
    pub access: Access,
    pub handler: MethodRouter<AppState>,
}

/// The route table, one route a line as `METHOD "path" Access => handler`: the method is named
/// once, for the table the contract test reads and for the router that calls the handler.
macro_rules! route_table {
    ($($method:ident $path:literal $access:ident => $handler:path,)*) => {
        vec![$(Route {
            method: Method::$method,
            path: $path,
            access: Access::$access,
            handler: on(MethodFilter::$method, $handler),
        }),*]
    };
}

/// Every route of the service.
pub fn routes() -> Vec<Route> {
    use routes::{activities, admin, ops, patients, plots, robot_link, robots, tasks, ui};
    route_table! {
        GET    "/" Public => ui::page,
        GET    "/ui/app.js" Public => ui::script,
        GET    "/ui/app.css" Public => ui::style,
        GET    "/healthz" Public => ops::healthz,
        GET    "/readyz" Public => ops::readyz,
        GET    "/metrics" Public => ops::metrics,
        GET    "/openapi.yaml" Public => ops::openapi,
        POST   "/v1/clinics" Admin => admin::create_clinic,
        GET    "/v1/clinics" Admin => admin::list_clinics,
        POST   "/v1/clinics/{clinic_id}/keys" Admin => admin::create_key,
        GET    "/v1/clinics/{clinic_id}/keys" Admin => admin::list_keys,
        DELETE "/v1/clinics/{clinic_id}/keys/{key_id}" Admin => admin::revoke_key,
        GET    "/v1/clinics/{clinic_id}/audit" Admin => admin::clinic_audit,
        GET    "/v1/audit" Clinician => patients::audit,
        GET    "/v1/activities" Clinician => activities::list,
        GET    "/v1/activities/{activity}" Clinician => activities::show,
        PUT    "/v1/activities/{activity}" Clinician => activities::put,
        POST   "/v1/patients" Clinician => patients::create,
        GET    "/v1/patients" Clinician => patients::list,
        GET    "/v1/patients/{patient_id}" Clinician => patients::show,
        DELETE "/v1/patients/{patient_id}" Clinician => patients::erase,
        GET    "/v1/patients/{patient_id}/export" Clinician => patients::export,
        GET    "/v1/patients/{patient_id}/tasks" Clinician => tasks::list,
        GET    "/v1/patients/{patient_id}/tasks/{task}" Clinician => tasks::summary,
        POST   "/v1/patients/{patient_id}/tasks/{task}/demonstrations" Clinician => tasks::upload,
        GET    "/v1/patients/{patient_id}/tasks/{task}/learn-jobs/{job_id}" Clinician => tasks::learn_job,
        GET    "/v1/patients/{patient_id}/tasks/{task}/plots/reproduction.svg" Clinician => plots::reproduction,
        GET    "/v1/patients/{patient_id}/tasks/{task}/plots/error.svg" Clinician => plots::error,
        GET    "/v1/patients/{patient_id}/tasks/{task}/plots/kernels.svg" Clinician => plots::kernels,
        GET    "/v1/patients/{patient_id}/tasks/{task}/plots/plan.svg" Clinician => plots::plan,
        GET    "/v1/patients/{patient_id}/tasks/{task}/plots/fan.svg" Clinician => plots::fan,
        POST   "/v1/patients/{patient_id}/tasks/{task}/relearn" Clinician => tasks::relearn,
        GET    "/v1/patients/{patient_id}/tasks/{task}/plan" Planning => tasks::plan_get,
        POST   "/v1/patients/{patient_id}/tasks/{task}/plan" Planning => tasks::plan_post,
        POST   "/v1/patients/{patient_id}/tasks/{task}/generalisation" Clinician => activities::generalisation,
        POST   "/v1/patients/{patient_id}/tasks/{task}/executions" Planning => robots::post_execution,
        GET    "/v1/patients/{patient_id}/tasks/{task}/executions" Planning => tasks::list_executions,
        GET    "/v1/patients/{patient_id}/tasks/{task}/executions/{execution_id}" Planning => robots::get_execution,
        GET    "/v1/patients/{patient_id}/tasks/{task}/executions/{execution_id}/tracking.svg" Clinician => plots::tracking,
        POST   "/v1/patients/{patient_id}/tasks/{task}/executions/{execution_id}/cancel" Planning => robots::cancel_execution,
        POST   "/v1/patients/{patient_id}/tasks/{task}/executions/{execution_id}/objects" Planning => robots::post_objects,
        POST   "/v1/patients/{patient_id}/tasks/{task}/recordings" Clinician => robots::post_recording,
        GET    "/v1/patients/{patient_id}/tasks/{task}/recordings/{recording_id}" Clinician => robots::get_recording,
        POST   "/v1/patients/{patient_id}/tasks/{task}/recordings/{recording_id}/stop" Clinician => robots::stop_recording,
        POST   "/v1/patients/{patient_id}/tasks/{task}/recordings/{recording_id}/marks" Clinician => robots::mark_recording,
        GET    "/v1/robots/{robot}/work" Bridge => robots::work,
        PUT    "/v1/robots/{robot}/executions/{execution_id}" Bridge => robots::report_execution,
        GET    "/v1/robots/{robot}/executions/{execution_id}/live" Bridge => robots::live_start,
        PUT    "/v1/robots/{robot}/recordings/{recording_id}" Bridge => robots::report_recording,
        PUT    "/v1/robots/{robot}/link" Bridge => robot_link::put_link,
        GET    "/v1/robots/{robot}/link" Planning => robot_link::get_link,
    }
}

/// The service's router with its middleware: request ids, tracing, metrics, panics as 500
/// problems, the body limit, problem+json for unknown routes and methods.
///
/// **Choice: the middleware wraps the router once, not every route.** `Router::layer` wraps
/// each route's boxed service in every layer, one box per layer, and a request clones its
/// route's whole chain of boxes. Only what needs the matched route (the metrics, which label
/// by route template, and the role check) is applied per route; the rest wraps the routed
/// service as one unboxed stack (request id outermost, then propagation, tracing, panics, the
/// body limit).
pub fn router(state: AppState) -> Router {
    let mut routed = Router::new();
    for route in routes() {
        let layered = route
            .handler
            .route_layer(from_fn_with_state((state.clone(), route.access), authorize));
        routed = routed.route(route.path, layered);
    }
    let body_limit = state.config.body_limit;
    let routed = routed
        .fallback(|| async { ApiError::not_found("route") })
        .method_not_allowed_fallback(|| async { ApiError::MethodNotAllowed })
        .layer(axum::middleware::from_fn(crate::service::metrics::track))
        .with_state(state);
    let stack = tower::ServiceBuilder::new()
        .layer(SetRequestIdLayer::x_request_id(MakeRequestUuid))
        .layer(PropagateRequestIdLayer::x_request_id())
        .layer(
            TraceLayer::new_for_http()
                .make_span_with(|req: &Request<_>| {
                    let id = req
                        .headers()
                        .get("x-request-id")
                        .and_then(|v| v.to_str().ok())
                        .unwrap_or("-");
                    tracing::info_span!("request", method = %req.method(), uri = %req.uri().path(), request_id = %id)
                })
                .on_response(
                    |res: &axum::http::Response<_>, latency: Duration, _span: &tracing::Span| {
                        tracing::info!(status = res.status().as_u16(), latency_ms = latency.as_secs_f64() * 1e3, "response");
                    },
                ),
        )
        .layer(CatchPanicLayer::custom(|_| {
            axum::response::IntoResponse::into_response(ApiError::Internal(
                "handler panicked".into(),
            ))
        }))
        .layer(DefaultBodyLimit::max(body_limit))
        .service(routed);
    Router::new().fallback_service(stack)
}
