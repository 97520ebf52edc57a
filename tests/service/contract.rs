//! `openapi.yaml` and the router describe the same routes: every path and method in the file
//! is routed (probed on the live server), and every route in the table is in the file.

use crate::support::spawn_app;
use dmp_planner::http::routes;
use std::collections::BTreeSet;

const METHODS: &[&str] = &[
    "get", "put", "post", "delete", "patch", "head", "options", "trace",
];

fn spec() -> serde_yaml::Value {
    serde_yaml::from_str(include_str!("../../openapi.yaml")).expect("openapi.yaml parses")
}

fn spec_routes() -> BTreeSet<(String, String)> {
    let spec = spec();
    let paths = spec["paths"].as_mapping().expect("paths");
    let mut out = BTreeSet::new();
    for (path, item) in paths {
        let item = item.as_mapping().unwrap();
        for (k, _) in item {
            let k = k.as_str().unwrap();
            if METHODS.contains(&k) {
                out.insert((k.to_uppercase(), path.as_str().unwrap().to_string()));
            }
        }
    }
    out
}

#[test]
fn spec_is_openapi_3_1() {
    assert_eq!(spec()["openapi"].as_str(), Some("3.1.0"));
}

#[test]
fn every_route_is_in_the_spec_and_every_spec_route_is_in_the_table() {
    let table: BTreeSet<(String, String)> = routes()
        .iter()
        .map(|r| (r.method.to_string(), r.path.to_string()))
        .collect();
    let spec = spec_routes();
    let missing_in_spec: Vec<_> = table.difference(&spec).collect();
    let missing_in_code: Vec<_> = spec.difference(&table).collect();
    assert!(
        missing_in_spec.is_empty(),
        "routes not in openapi.yaml: {missing_in_spec:?}"
    );
    assert!(
        missing_in_code.is_empty(),
        "openapi.yaml paths not routed: {missing_in_code:?}"
    );
}

#[tokio::test]
async fn every_spec_route_is_served() {
    let app = spawn_app().await;
    for (method, path) in spec_routes() {
        let concrete = path
            .replace("{clinic_id}", "00000000-0000-4000-8000-000000000000")
            .replace("{patient_id}", "00000000-0000-4000-8000-000000000001")
            .replace("{key_id}", "0000000000000000")
            .replace("{task}", "drinking");
        let m = reqwest::Method::from_bytes(method.as_bytes()).unwrap();
        let res = app
            .client
            .request(m, app.url(&concrete))
            .send()
            .await
            .unwrap();
        let status = res.status().as_u16();
        assert_ne!(status, 405, "{method} {path} is not routed");
        if status == 404 {
            let body: serde_json::Value = res.json().await.unwrap();
            assert_ne!(body["code"], "no_route", "{method} {path} is not routed");
        }
    }
}

#[tokio::test]
async fn the_served_spec_is_the_file() {
    let app = spawn_app().await;
    assert_eq!(
        app.text("/openapi.yaml").await,
        include_str!("../../openapi.yaml")
    );
}

/// Unknown routes and methods pass through the same middleware as routed requests: a problem
/// body, the request id (the caller's, when it sent one), and a metrics series.
#[tokio::test]
async fn unknown_route_and_method_are_problems() {
    let app = spawn_app().await;
    let res = app
        .anonymous("/nope")
        .header("x-request-id", "probe-404")
        .send()
        .await
        .unwrap();
    assert_eq!(res.headers()["x-request-id"], "probe-404");
    assert_eq!(crate::support::problem(res, 404).await, "no_route");
    let res = app
        .client
        .put(app.url("/v1/patients"))
        .send()
        .await
        .unwrap();
    assert!(res.headers().get("x-request-id").is_some());
    assert_eq!(
        crate::support::problem(res, 405).await,
        "method_not_allowed"
    );
    let text = app.text("/metrics").await;
    for series in [
        r#"route="unmatched",status="404""#,
        r#"route="/v1/patients",status="405""#,
    ] {
        assert!(
            text.lines()
                .any(|l| l.starts_with("http_requests_total") && l.contains(series)),
            "no {series} in {text}"
        );
    }
}

#[tokio::test]
async fn health_readiness_metrics() {
    let app = spawn_app().await;
    for p in ["/healthz", "/readyz"] {
        let res = app.anonymous(p).send().await.unwrap();
        assert_eq!(res.status(), 200, "{p}");
        assert!(res.headers().get("x-request-id").is_some());
    }
    let text = app.text("/metrics").await;
    assert!(text.contains("http_requests_total"), "{text}");
    assert!(text.contains("route=\"/healthz\""), "{text}");
}
