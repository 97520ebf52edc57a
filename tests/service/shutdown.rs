//! A shutdown is bounded: learns still running when its deadline passes are abandoned, and
//! nothing of them is stored.

use crate::support::{spawn_app_with, spawn_in, Expect};
use dmp_planner::ServiceConfig;
use serde_json::{json, Value};
use std::time::{Duration, Instant};

/// A learn that takes many seconds: one 40 s trial at 500 Hz (the 20,000 samples a clinician
/// may have learned), with a kernel search for an error no fit reaches, up to 500 kernels of
/// the optimized layout with global least squares.
fn slow_upload() -> Value {
    let hz = 500.0;
    let n = (40.0 * hz) as usize;
    let t: Vec<f64> = (0..n).map(|k| k as f64 / hz).collect();
    let joints: Vec<[f64; 7]> = t
        .iter()
        .map(|&s| {
            std::array::from_fn(|j| {
                let f = 0.1 + 0.07 * j as f64;
                0.4 * (std::f64::consts::TAU * f * s).sin() + 0.1 * (1.3 * s + j as f64).sin()
            })
        })
        .collect();
    json!({
        "trials": [{ "t": t, "joints": joints }],
        "options": {
            "layout": "optimized", "regression": "ls", "max_nde": 0.000001,
            "max_kernels": 500, "spaces": ["joint"], "keep_poor_fit": true
        }
    })
}

#[tokio::test]
async fn learns_running_at_the_deadline_are_abandoned_and_store_nothing() {
    let timeout = Duration::from_millis(300);
    let config = ServiceConfig {
        shutdown_timeout: timeout,
        ..ServiceConfig::default()
    };
    let app = spawn_app_with(config.clone()).await;
    let s = app.clinic_setup("Stopping").await;
    let tasks = format!("/v1/patients/{}/tasks", s.patient);
    let res = app
        .post(&format!("{tasks}/drinking/demonstrations"), &s.clinician)
        .header("prefer", "respond-async")
        .json(&slow_upload())
        .expect_status(202)
        .await;
    let location = res.headers()["location"].to_str().unwrap().to_string();
    // Wait until the learn is under way, and far from done.
    let started = Instant::now();
    loop {
        let j = app.json(&location, &s.clinician).await;
        assert_eq!(j["state"], "running", "{j}");
        let (done, total) = (j["done"].as_u64().unwrap(), j["total"].as_u64().unwrap());
        if total > 0 && done >= 1 {
            assert!(
                done + 2 < total,
                "the learn was too quick to test a shutdown: {j}"
            );
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "the learn never began: {j}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let stopping = Instant::now();
    let data = app.stop().await;
    let took = stopping.elapsed();
    // The deadline, then at most one unit of the learn (one joint's kernel search).
    assert!(
        took >= timeout && took < timeout + Duration::from_secs(15),
        "shutdown took {took:?} with a deadline of {timeout:?}"
    );

    let app = spawn_in(data, config).await;
    let listed = app.json(&tasks, &s.clinician).await;
    assert_eq!(listed["tasks"], json!([]), "an abandoned learn was stored");
    app.get(&format!("{tasks}/drinking"), &s.clinician)
        .expect_status(404)
        .await;
}
