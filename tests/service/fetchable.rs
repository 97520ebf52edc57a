//! Every id a list shows can be fetched: an execution recorded by its outcome only is listed
//! with the robot's, and its address answers with it (its tracking figure and cancel say why
//! they cannot apply), not 404.

use crate::support::{problem, spawn_app};
use serde_json::{json, Value};

#[tokio::test]
async fn an_execution_recorded_by_its_outcome_can_be_fetched() {
    let app = spawn_app().await;
    let s = app.learned_setup("Listed").await;
    let task = format!("/v1/patients/{}/tasks/drinking", s.patient);
    let res = app
        .post(&format!("{task}/executions"), &s.bridge)
        .json(&json!({"outcome": "succeeded", "notes": "all well"}))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201);
    let created: Value = res.json().await.unwrap();
    let listed = app.json(&format!("{task}/executions"), &s.bridge).await;
    let ids: Vec<&str> = listed["executions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, vec![created["id"].as_str().unwrap()]);
    for key in [&s.bridge, &s.clinician] {
        let res = app
            .get(&format!("{task}/executions/{}", ids[0]), key)
            .send()
            .await
            .unwrap();
        assert_eq!(res.status(), 200);
        let fetched: Value = res.json().await.unwrap();
        assert_eq!(fetched, listed["executions"][0]);
    }
    let res = app
        .get(
            &format!("{task}/executions/{}/tracking.svg", ids[0]),
            &s.clinician,
        )
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 422).await, "figure_unavailable");
    let res = app
        .post(
            &format!("{task}/executions/{}/cancel", ids[0]),
            &s.clinician,
        )
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 409).await, "conflict");
    // An id nobody gave is still not found.
    let res = app
        .get(
            &format!("{task}/executions/00000000-0000-4000-8000-000000000000"),
            &s.bridge,
        )
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 404).await, "unknown_execution");
}
