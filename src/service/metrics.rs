//! Prometheus metrics: request counts and latencies by route, learn and plan durations.
//!
//! The `metrics` facade has one global recorder per process, so it is installed once and every
//! server in the process (tests start several) shares it.

use axum::extract::{MatchedPath, Request};
use axum::http::Method;
use axum::middleware::Next;
use axum::response::Response;
use metrics::{Counter, Histogram};
use metrics_exporter_prometheus::{PrometheusBuilder, PrometheusHandle};
use std::collections::HashMap;
use std::sync::{OnceLock, RwLock};
use std::time::{Duration, Instant};

const BUCKETS: &[f64] = &[
    0.0005, 0.001, 0.002, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0,
];

pub fn handle() -> PrometheusHandle {
    static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();
    HANDLE
        .get_or_init(|| {
            let recorder = PrometheusBuilder::new()
                .set_buckets(BUCKETS)
                .expect("buckets are not empty")
                .build_recorder();
            let handle = recorder.handle();
            spawn_upkeep(handle.clone(), UPKEEP);
            // Another recorder may already be installed (an embedding program's): then ours
            // still renders what it records through the handle, only the facade misses it.
            let _ = metrics::set_global_recorder(recorder);
            handle
        })
        .clone()
}

/// How often the recorded latencies are folded into the histograms' buckets: often enough
/// that each fold is short (a few thousand values under load), so that it takes a core from
/// the requests only briefly.
pub const UPKEEP: Duration = Duration::from_millis(100);

/// Folds what the histograms recorded into their buckets every `every`, on a thread of its own.
///
/// Why: the exporter keeps every recorded value in a list until the histograms are folded,
/// which it does only when it renders (a scrape of `/metrics`) or when its upkeep runs, and
/// a recorder built rather than installed has no upkeep of its own. Unscraped, the lists grew
/// with every request, on fresh memory, and a scrape then folded millions of values at once.
/// With the upkeep they hold the values of one [`UPKEEP`] interval. Measured over the whole
/// service benchmark (`perf stat -e page-faults` around `cargo bench --bench service`'s binary,
/// two runs each): 176,000-229,000 page faults without it, 76,000-82,000 with it;
/// `tests/metrics_upkeep.rs` shows the bound. A thread, not a task: the handle is made
/// wherever the first server or test asks for it, inside a runtime or not.
pub fn spawn_upkeep(handle: PrometheusHandle, every: Duration) {
    let upkeep = move || loop {
        std::thread::sleep(every);
        handle.run_upkeep();
    };
    if let Err(e) = std::thread::Builder::new()
        .name("metrics-upkeep".into())
        .spawn(upkeep)
    {
        tracing::warn!(error = %e, "no metrics upkeep thread: histograms fold only when scraped");
    }
}

/// Middleware: count and time every request by method, route template and status.
pub async fn track(req: Request, next: Next) -> Response {
    let route = req.extensions().get::<MatchedPath>().cloned();
    let method = req.method().clone();
    let started = Instant::now();
    let res = next.run(req).await;
    let route = route.as_ref().map_or("unmatched", MatchedPath::as_str);
    observe(route, &method, res.status().as_u16(), started.elapsed());
    res
}

/// One route's request counter and latency histogram for one method and status.
struct Series {
    method: Method,
    status: u16,
    requests: Counter,
    duration: Histogram,
}

/// Every series seen so far, by route.
type Registry = HashMap<String, Vec<Series>>;

/// The series of (route, method, status), if it has been seen.
fn find<'a>(all: &'a Registry, route: &str, method: &Method, status: u16) -> Option<&'a Series> {
    all.get(route)?
        .iter()
        .find(|s| s.method == *method && s.status == status)
}

/// Counts and times one request. The handles of each (route, method, status) are looked up in
/// the recorder once and kept: building the three labels and finding them in the recorder's
/// registry on every request was 2 % of the CPU of a 64-client plan load.
fn observe(route: &str, method: &Method, status: u16, took: Duration) {
    static SERIES: OnceLock<RwLock<Registry>> = OnceLock::new();
    let series = SERIES.get_or_init(Default::default);
    let record = |s: &Series| {
        s.requests.increment(1);
        s.duration.record(took.as_secs_f64());
    };
    if let Some(s) = find(&series.read().expect("lock"), route, method, status) {
        return record(s);
    }
    let mut all = series.write().expect("lock");
    if let Some(s) = find(&all, route, method, status) {
        return record(s);
    }
    let labels = [
        ("method", method.to_string()),
        ("route", route.to_string()),
        ("status", status.to_string()),
    ];
    let s = Series {
        method: method.clone(),
        status,
        requests: metrics::counter!("http_requests_total", &labels),
        duration: metrics::histogram!("http_request_duration_seconds", &labels),
    };
    record(&s);
    all.entry(route.to_string()).or_default().push(s);
}

pub fn record_learn(seconds: f64) {
    static LEARN: OnceLock<Histogram> = OnceLock::new();
    LEARN
        .get_or_init(|| metrics::histogram!("dmp_learn_duration_seconds"))
        .record(seconds);
}

pub fn record_plan(seconds: f64) {
    static PLAN: OnceLock<Histogram> = OnceLock::new();
    PLAN.get_or_init(|| metrics::histogram!("dmp_plan_duration_seconds"))
        .record(seconds);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The value of the first line of `text` that starts with `series`.
    fn value(text: &str, series: &str) -> Option<f64> {
        text.lines()
            .find_map(|l| l.strip_prefix(series))
            .and_then(|v| v.trim().parse().ok())
    }

    #[test]
    fn each_route_method_and_status_counts_its_own_requests() {
        let handle = handle();
        let route = "/test/{each_route_counts}";
        for _ in 0..3 {
            observe(route, &Method::GET, 200, Duration::from_millis(2));
        }
        observe(route, &Method::GET, 404, Duration::from_millis(1));
        observe(route, &Method::POST, 200, Duration::from_millis(1));
        let text = handle.render();
        let count = |method: &str, status: u16| {
            value(
                &text,
                &format!(
                    "http_requests_total{{method=\"{method}\",route=\"{route}\",status=\"{status}\"}}"
                ),
            )
        };
        assert_eq!(count("GET", 200), Some(3.0), "{text}");
        assert_eq!(count("GET", 404), Some(1.0), "{text}");
        assert_eq!(count("POST", 200), Some(1.0), "{text}");
        let seconds = value(
            &text,
            &format!(
                "http_request_duration_seconds_sum{{method=\"GET\",route=\"{route}\",status=\"200\"}}"
            ),
        )
        .expect("the histogram's sum");
        assert!((seconds - 0.006).abs() < 1e-9, "{seconds}");
    }
}
