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
use axum::routing::{delete, get, post, put, MethodRouter};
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

fn r(method: Method, path: &'static str, access: Access, handler: MethodRouter<AppState>) -> Route {
    Route {
        method,
        path,
        access,
        handler,
    }
}

/// Every route of the service.
pub fn routes() -> Vec<Route> {
    use routes::{activities, admin, ops, patients, plots, robot_link, robots, tasks, ui};
    use Access::*;
    vec![
        r(Method::GET, "/", Public, get(ui::page)),
        r(Method::GET, "/ui/app.js", Public, get(ui::script)),
        r(Method::GET, "/ui/app.css", Public, get(ui::style)),
        r(Method::GET, "/healthz", Public, get(ops::healthz)),
        r(Method::GET, "/readyz", Public, get(ops::readyz)),
        r(Method::GET, "/metrics", Public, get(ops::metrics)),
        r(Method::GET, "/openapi.yaml", Public, get(ops::openapi)),
        r(
            Method::POST,
            "/v1/clinics",
            Admin,
            post(admin::create_clinic),
        ),
        r(Method::GET, "/v1/clinics", Admin, get(admin::list_clinics)),
        r(
            Method::POST,
            "/v1/clinics/{clinic_id}/keys",
            Admin,
            post(admin::create_key),
        ),
        r(
            Method::GET,
            "/v1/clinics/{clinic_id}/keys",
            Admin,
            get(admin::list_keys),
        ),
        r(
            Method::DELETE,
            "/v1/clinics/{clinic_id}/keys/{key_id}",
            Admin,
            delete(admin::revoke_key),
        ),
        r(
            Method::GET,
            "/v1/clinics/{clinic_id}/audit",
            Admin,
            get(admin::clinic_audit),
        ),
        r(Method::GET, "/v1/audit", Clinician, get(patients::audit)),
        r(
            Method::GET,
            "/v1/activities",
            Clinician,
            get(activities::list),
        ),
        r(
            Method::GET,
            "/v1/activities/{activity}",
            Clinician,
            get(activities::show),
        ),
        r(
            Method::PUT,
            "/v1/activities/{activity}",
            Clinician,
            put(activities::put),
        ),
        r(
            Method::POST,
            "/v1/patients",
            Clinician,
            post(patients::create),
        ),
        r(Method::GET, "/v1/patients", Clinician, get(patients::list)),
        r(
            Method::GET,
            "/v1/patients/{patient_id}",
            Clinician,
            get(patients::show),
        ),
        r(
            Method::DELETE,
            "/v1/patients/{patient_id}",
            Clinician,
            delete(patients::erase),
        ),
        r(
            Method::GET,
            "/v1/patients/{patient_id}/export",
            Clinician,
            get(patients::export),
        ),
        r(
            Method::GET,
            "/v1/patients/{patient_id}/tasks",
            Clinician,
            get(tasks::list),
        ),
        r(
            Method::GET,
            "/v1/patients/{patient_id}/tasks/{task}",
            Clinician,
            get(tasks::summary),
        ),
        r(
            Method::POST,
            "/v1/patients/{patient_id}/tasks/{task}/demonstrations",
            Clinician,
            post(tasks::upload),
        ),
        r(
            Method::GET,
            "/v1/patients/{patient_id}/tasks/{task}/learn-jobs/{job_id}",
            Clinician,
            get(tasks::learn_job),
        ),
        r(
            Method::GET,
            "/v1/patients/{patient_id}/tasks/{task}/plots/reproduction.svg",
            Clinician,
            get(plots::reproduction),
        ),
        r(
            Method::GET,
            "/v1/patients/{patient_id}/tasks/{task}/plots/error.svg",
            Clinician,
            get(plots::error),
        ),
        r(
            Method::GET,
            "/v1/patients/{patient_id}/tasks/{task}/plots/kernels.svg",
            Clinician,
            get(plots::kernels),
        ),
        r(
            Method::GET,
            "/v1/patients/{patient_id}/tasks/{task}/plots/plan.svg",
            Clinician,
            get(plots::plan),
        ),
        r(
            Method::GET,
            "/v1/patients/{patient_id}/tasks/{task}/plots/fan.svg",
            Clinician,
            get(plots::fan),
        ),
        r(
            Method::POST,
            "/v1/patients/{patient_id}/tasks/{task}/relearn",
            Clinician,
            post(tasks::relearn),
        ),
        r(
            Method::GET,
            "/v1/patients/{patient_id}/tasks/{task}/plan",
            Planning,
            get(tasks::plan_get),
        ),
        r(
            Method::POST,
            "/v1/patients/{patient_id}/tasks/{task}/plan",
            Planning,
            post(tasks::plan_post),
        ),
        r(
            Method::POST,
            "/v1/patients/{patient_id}/tasks/{task}/generalisation",
            Clinician,
            post(activities::generalisation),
        ),
        r(
            Method::POST,
            "/v1/patients/{patient_id}/tasks/{task}/executions",
            Planning,
            post(robots::post_execution),
        ),
        r(
            Method::GET,
            "/v1/patients/{patient_id}/tasks/{task}/executions",
            Planning,
            get(tasks::list_executions),
        ),
        r(
            Method::GET,
            "/v1/patients/{patient_id}/tasks/{task}/executions/{execution_id}",
            Planning,
            get(robots::get_execution),
        ),
        r(
            Method::GET,
            "/v1/patients/{patient_id}/tasks/{task}/executions/{execution_id}/tracking.svg",
            Clinician,
            get(plots::tracking),
        ),
        r(
            Method::POST,
            "/v1/patients/{patient_id}/tasks/{task}/executions/{execution_id}/cancel",
            Planning,
            post(robots::cancel_execution),
        ),
        r(
            Method::POST,
            "/v1/patients/{patient_id}/tasks/{task}/executions/{execution_id}/objects",
            Planning,
            post(robots::post_objects),
        ),
        r(
            Method::POST,
            "/v1/patients/{patient_id}/tasks/{task}/recordings",
            Clinician,
            post(robots::post_recording),
        ),
        r(
            Method::GET,
            "/v1/patients/{patient_id}/tasks/{task}/recordings/{recording_id}",
            Clinician,
            get(robots::get_recording),
        ),
        r(
            Method::POST,
            "/v1/patients/{patient_id}/tasks/{task}/recordings/{recording_id}/stop",
            Clinician,
            post(robots::stop_recording),
        ),
        r(
            Method::POST,
            "/v1/patients/{patient_id}/tasks/{task}/recordings/{recording_id}/marks",
            Clinician,
            post(robots::mark_recording),
        ),
        r(
            Method::GET,
            "/v1/robots/{robot}/work",
            Bridge,
            get(robots::work),
        ),
        r(
            Method::PUT,
            "/v1/robots/{robot}/executions/{execution_id}",
            Bridge,
            put(robots::report_execution),
        ),
        r(
            Method::GET,
            "/v1/robots/{robot}/executions/{execution_id}/live",
            Bridge,
            get(robots::live_start),
        ),
        r(
            Method::PUT,
            "/v1/robots/{robot}/recordings/{recording_id}",
            Bridge,
            put(robots::report_recording),
        ),
        r(
            Method::PUT,
            "/v1/robots/{robot}/link",
            Bridge,
            put(robot_link::put_link),
        ),
        r(
            Method::GET,
            "/v1/robots/{robot}/link",
            Planning,
            get(robot_link::get_link),
        ),
    ]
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
