//! The service's JSON logs: a line per request, with its method, path, status and request id
//! (the caller's `x-request-id`, or the one the service made and answered with). Its own test
//! binary: the log subscriber is the process's, installed once.

#[path = "service/postgres_db.rs"]
mod postgres_db;
// The service tests' harness; this binary uses only `spawn_app`.
#[allow(dead_code)]
#[path = "service/support.rs"]
mod support;

/// The storage `support` starts the service on.
const BACKEND: support::Backend = support::Backend::Sqlite;

use dmp_planner::server::config::init_logging_to;
use serde_json::Value;
use std::io::Write;
use std::sync::{Arc, Mutex};

/// Log lines collected in memory.
#[derive(Clone, Default)]
struct Lines(Arc<Mutex<Vec<u8>>>);

impl Write for Lines {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// The JSON line of the response to the request with `id`.
fn response_line(lines: &Lines, id: &str) -> Value {
    let text = String::from_utf8(lines.0.lock().unwrap().clone()).unwrap();
    text.lines()
        .map(|l| serde_json::from_str::<Value>(l).expect("every line is JSON"))
        .find(|v| v["span"]["request_id"] == id && v["fields"]["message"] == "response")
        .unwrap_or_else(|| panic!("no response line for {id} in:\n{text}"))
}

#[tokio::test]
async fn every_request_is_a_json_line_with_its_request_id() {
    // The default filter (`info`), whatever the environment running the tests says.
    std::env::remove_var("DMP_LOG");
    let lines = Lines::default();
    let sink = lines.clone();
    init_logging_to(true, move || sink.clone());
    let app = support::spawn_app().await;
    // The caller's id is kept.
    let res = app
        .anonymous("/healthz")
        .header("x-request-id", "log-probe-1")
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 200);
    // The service's own id, as it answered it.
    let res = app.anonymous("/v1/patients").send().await.unwrap();
    assert_eq!(res.status(), 401);
    let made = res.headers()["x-request-id"].to_str().unwrap().to_string();
    app.stop().await;

    let probe = response_line(&lines, "log-probe-1");
    assert_eq!(probe["level"], "INFO", "{probe}");
    assert_eq!(probe["fields"]["status"], 200, "{probe}");
    assert!(probe["fields"]["latency_ms"].as_f64().is_some(), "{probe}");
    assert_eq!(probe["span"]["method"], "GET", "{probe}");
    assert_eq!(probe["span"]["uri"], "/healthz", "{probe}");
    assert!(probe.get("spans").is_none(), "the span once: {probe}");
    let refused = response_line(&lines, &made);
    assert_eq!(refused["fields"]["status"], 401, "{refused}");
    assert_eq!(refused["span"]["uri"], "/v1/patients", "{refused}");
}
