//! Plan latency as a clinic grows: one clinic per size (10, 100, 1000 and 10,000 stored
//! primitives by default, `DMP_BENCH_PRIMITIVES` to change), filled through the storage the
//! service runs on, then the bridge's plan of the same kind of task in each, one request at
//! a time from the lean client.
//!
//! A clinic of N primitives has 10 patients with N/10 each: one upload through the API (one 4 s
//! trial at 100 Hz, default options), then that demonstration relearned N/10 - 1 times, each
//! relearn a primitive (the same learned model stored again, as `Storage::store_model` stores
//! any relearn). The planned patient's task `drinking` holds N/10 of them, the other patients'
//! tasks the rest. The clinics are measured in turns (10 rounds of a tenth of the level's
//! seconds each), so that what else the shared machine does falls on every size alike.

use crate::raw_http;
use dmp_planner::storage::{Actor, ModelWrite, Role, TaskRef};
use dmp_planner::AppState;
use serde_json::json;
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use uuid::Uuid;

const PATIENTS: usize = 10;
const ROUNDS: usize = 10;

/// One size's plans.
pub struct SizeRow {
    pub primitives: usize,
    pub plans: usize,
    pub p50_ms: f64,
    pub p99_ms: f64,
}

pub fn sizes() -> Vec<usize> {
    std::env::var("DMP_BENCH_PRIMITIVES")
        .ok()
        .map(|s| s.split(',').filter_map(|n| n.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![10, 100, 1000, 10_000])
}

/// Fills a clinic with `primitives` and returns the plan request of its first patient.
async fn fill(
    state: &AppState,
    client: &reqwest::Client,
    base: &str,
    addr: SocketAddr,
    primitives: usize,
) -> Vec<u8> {
    let (clinic, clinician, bridge) =
        crate::clinic_with_keys(client, base, &format!("{primitives} primitives")).await;
    let clinic = Uuid::parse_str(&clinic).unwrap();
    let per = (primitives / PATIENTS).max(1);
    let upload = json!({ "trials": [crate::trial(100.0, 0.0)] });
    let mut fills = Vec::new();
    let mut planned = None;
    for p in 0..PATIENTS {
        let patient = crate::new_patient(client, base, &clinician).await;
        let task = if p == 0 {
            "drinking".to_string()
        } else {
            format!("task-{p}")
        };
        crate::post_json(
            client,
            format!("{base}/v1/patients/{patient}/tasks/{task}/demonstrations"),
            &clinician,
            &upload,
        )
        .await;
        planned.get_or_insert(patient.clone());
        let state = state.clone();
        fills.push(tokio::spawn(async move {
            let patient = Uuid::parse_str(&patient).unwrap();
            let task = TaskRef::new(clinic, patient, &task);
            let stored = state.storage.current_model(task).await.unwrap();
            let actor = Actor {
                key_id: "benchmark-fill".into(),
                role: Role::Clinician,
                request_id: None,
            };
            for _ in 1..per {
                let write = ModelWrite::relearn(task, stored.demonstration_id, &stored.model);
                state.storage.store_model(&actor, write).await.unwrap();
            }
        }));
    }
    for f in fills {
        f.await.unwrap();
    }
    let auth = format!("Bearer {bridge}");
    let path = format!("/v1/patients/{}/{}", planned.unwrap(), crate::PLAN);
    raw_http::get(
        addr,
        &path,
        &[
            ("authorization", auth.as_str()),
            ("accept", "application/octet-stream"),
        ],
    )
}

/// Fill a clinic per size, then plan in each, in turns, for `secs` per size in all.
pub async fn run(
    state: &AppState,
    client: &reqwest::Client,
    base: &str,
    secs: f64,
) -> Vec<SizeRow> {
    let addr: SocketAddr = base.trim_start_matches("http://").parse().unwrap();
    let sizes = sizes();
    let started = Instant::now();
    let mut requests = Vec::new();
    for &n in &sizes {
        requests.push(fill(state, client, base, addr, n).await);
    }
    println!(
        "clinics of {sizes:?} primitives filled in {:.1} s (10 patients each; one upload and relearns per patient)",
        started.elapsed().as_secs_f64()
    );
    let mut latencies: Vec<Vec<Duration>> = vec![Vec::new(); sizes.len()];
    for _ in 0..ROUNDS {
        for (lat, request) in latencies.iter_mut().zip(&requests) {
            let run = raw_http::closed_loop(addr, 1, secs / ROUNDS as f64, request.clone()).await;
            lat.extend(run.lat);
        }
    }
    println!("primitives in the clinic  plans  p50 ms  p99 ms  p50 / p50 at the smallest");
    let mut rows = Vec::new();
    for (&primitives, mut lat) in sizes.iter().zip(latencies) {
        lat.sort();
        rows.push(SizeRow {
            primitives,
            plans: lat.len(),
            p50_ms: crate::ms(crate::percentile(&lat, 0.5)),
            p99_ms: crate::ms(crate::percentile(&lat, 0.99)),
        });
    }
    for r in &rows {
        println!(
            "{:>24}  {:>5}  {:>6.3}  {:>6.3}  {:>6.3}",
            r.primitives,
            r.plans,
            r.p50_ms,
            r.p99_ms,
            r.p50_ms / rows[0].p50_ms
        );
    }
    rows
}
