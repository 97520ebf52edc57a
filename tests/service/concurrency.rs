//! 32 clients uploading and planning at once against one clinic for a bounded time
//! (`DMP_SOAK_SECS`, default 3 s; the required figure is 10): no 5xx, no "database is locked",
//! and every acknowledged upload is readable afterwards, also after a restart.

use crate::support::{spawn_clinic, spawn_in, trial_json, Expect, TestApp};
use dmp_planner::ServiceConfig;
use serde_json::{json, Value};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

const CLIENTS: usize = 32;
const PATIENTS: usize = 4;

fn soak() -> Duration {
    let secs = std::env::var("DMP_SOAK_SECS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(3.0);
    Duration::from_secs_f64(secs)
}

fn small_upload(i: usize) -> Value {
    json!({
        "trials": [trial_json(100.0, 0.01 * (i % 5) as f64)],
        "options": { "kernels": 8, "spaces": ["joint"] }
    })
}

#[derive(Default)]
struct Tally {
    uploads: usize,
    plans: usize,
    acknowledged: Vec<(String, String, String)>,
    failures: Vec<String>,
}

async fn client(
    app: Arc<TestApp>,
    id: usize,
    clinician: String,
    bridge: String,
    patients: Arc<Vec<String>>,
    until: Instant,
) -> Tally {
    let mut t = Tally::default();
    let mut n = 0;
    while Instant::now() < until {
        n += 1;
        let patient = &patients[(id + n) % patients.len()];
        // A quarter of the clients upload; the rest plan the task every patient has.
        let res = if id % 4 == 0 {
            let task = format!("t{id}-{n}");
            let r = app
                .post(
                    &format!("/v1/patients/{patient}/tasks/{task}/demonstrations"),
                    &clinician,
                )
                .json(&small_upload(n))
                .send()
                .await;
            match r {
                Ok(r) if r.status() == 201 => {
                    let body: Value = r.json().await.unwrap();
                    t.uploads += 1;
                    t.acknowledged.push((
                        patient.clone(),
                        task,
                        body["primitive_id"].as_str().unwrap().to_string(),
                    ));
                    continue;
                }
                other => other,
            }
        } else {
            let r = app
                .get(
                    &format!("/v1/patients/{patient}/tasks/drinking/plan?dt=0.01"),
                    &bridge,
                )
                .send()
                .await;
            match r {
                Ok(r) if r.status() == 200 => {
                    let _ = r.bytes().await.unwrap();
                    t.plans += 1;
                    continue;
                }
                other => other,
            }
        };
        match res {
            Ok(r) => {
                let status = r.status();
                let body = r.text().await.unwrap_or_default();
                // Every answer but the success is a failure here: a 5xx or "database is
                // locked" most of all, but no request of this load should be refused either.
                let what = if status.is_server_error() || body.contains("locked") {
                    "server failure"
                } else {
                    "unexpected refusal"
                };
                t.failures.push(format!("{what} {status}: {body}"));
            }
            Err(e) => t.failures.push(format!("transport: {e}")),
        }
    }
    t
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn thirty_two_clients_upload_and_plan_at_once() {
    let (app, s) = spawn_clinic("Busy").await;
    let mut patients = vec![s.patient.clone()];
    for _ in 1..PATIENTS {
        patients.push(app.create_patient(&s.clinician).await);
    }
    for p in &patients {
        app.post(
            &format!("/v1/patients/{p}/tasks/drinking/demonstrations"),
            &s.clinician,
        )
        .json(&small_upload(0))
        .expect_status(201)
        .await;
    }
    let app = Arc::new(app);
    let patients = Arc::new(patients);
    let until = Instant::now() + soak();
    let handles: Vec<_> = (0..CLIENTS)
        .map(|i| {
            tokio::spawn(client(
                app.clone(),
                i,
                s.clinician.clone(),
                s.bridge.clone(),
                patients.clone(),
                until,
            ))
        })
        .collect();
    let mut total = Tally::default();
    for h in handles {
        let t = h.await.unwrap();
        total.uploads += t.uploads;
        total.plans += t.plans;
        total.acknowledged.extend(t.acknowledged);
        total.failures.extend(t.failures);
    }
    assert!(
        total.failures.is_empty(),
        "{} failures, first: {:?}",
        total.failures.len(),
        total.failures.first()
    );
    assert!(
        total.uploads > 0 && total.plans > 0,
        "uploads {} plans {}",
        total.uploads,
        total.plans
    );
    eprintln!(
        "soak: {} uploads, {} plans in {:?}",
        total.uploads,
        total.plans,
        soak()
    );

    let check = |app: Arc<TestApp>,
                 acknowledged: Vec<(String, String, String)>,
                 clinician: String| async move {
        for (patient, task, primitive) in acknowledged {
            let res = app
                .get(&format!("/v1/patients/{patient}/tasks/{task}"), &clinician)
                .send()
                .await
                .unwrap();
            assert_eq!(
                res.status(),
                200,
                "acknowledged upload {patient}/{task} is not readable"
            );
            let body: Value = res.json().await.unwrap();
            assert_eq!(body["primitive_id"], primitive.as_str());
        }
    };
    check(app.clone(), total.acknowledged.clone(), s.clinician.clone()).await;

    // And after a graceful restart over the same data directory.
    let app = Arc::try_unwrap(app).ok().expect("clients are done");
    let dir = app.stop().await;
    let app = Arc::new(spawn_in(dir, ServiceConfig::default()).await);
    check(app, total.acknowledged, s.clinician).await;
}

#[tokio::test]
async fn shutdown_finishes_the_upload_in_flight() {
    let (app, s) = spawn_clinic("Shutdown").await;
    let path = format!("/v1/patients/{}/tasks/eating/demonstrations", s.patient);
    let body = serde_json::to_vec(&crate::support::upload_json(5)).unwrap();
    // The request by hand, asking `Expect: 100-continue`: the server answers `100 Continue`
    // only once a handler reads the body, so when it comes the request is known to be in
    // flight (no sleep guessing how long arriving takes).
    let addr = app.base.trim_start_matches("http://").to_string();
    let mut tcp = tokio::net::TcpStream::connect(&addr).await.unwrap();
    let head = format!(
        "POST {path} HTTP/1.1\r\nhost: {addr}\r\nauthorization: Bearer {}\r\n\
         content-type: application/json\r\ncontent-length: {}\r\n\
         expect: 100-continue\r\nconnection: close\r\n\r\n",
        s.clinician,
        body.len()
    );
    tcp.write_all(head.as_bytes()).await.unwrap();
    let mut interim = Vec::new();
    while !interim.ends_with(b"\r\n\r\n") {
        let mut byte = [0u8; 1];
        let n = tokio::time::timeout(Duration::from_secs(30), tcp.read(&mut byte))
            .await
            .expect("the server reads the body within 30 s")
            .unwrap();
        assert_eq!(n, 1, "closed before 100 Continue: {:?}", interim);
        interim.push(byte[0]);
    }
    assert!(
        interim.starts_with(b"HTTP/1.1 100"),
        "{}",
        String::from_utf8_lossy(&interim)
    );
    // The server is told to stop while the body is still on its way; the request in flight
    // is finished and answered, and what it acknowledged is there after a restart.
    let stopping = tokio::spawn(app.stop());
    tcp.write_all(&body).await.unwrap();
    let mut response = Vec::new();
    tokio::time::timeout(Duration::from_secs(120), tcp.read_to_end(&mut response))
        .await
        .expect("the request in flight is answered")
        .unwrap();
    let response = String::from_utf8_lossy(&response);
    assert!(response.starts_with("HTTP/1.1 201"), "{response}");
    let dir = stopping.await.unwrap();
    let app = spawn_in(dir, ServiceConfig::default()).await;
    app.get(&s.task("eating"), &s.clinician)
        .expect_status(200)
        .await;
}
