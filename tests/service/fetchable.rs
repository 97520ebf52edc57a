//! Every id a list shows can be fetched: an execution recorded by its outcome only is listed
//! with the robot's, and its address answers with it (its tracking figure and cancel say why
//! they cannot apply), not 404.

use crate::support::{spawn_app, strings_of, Expect};
use serde_json::json;

#[tokio::test]
async fn an_execution_recorded_by_its_outcome_can_be_fetched() {
    let app = spawn_app().await;
    let s = app.learned_setup("Listed").await;
    let task = s.task("drinking");
    let created = app
        .post(&format!("{task}/executions"), &s.bridge)
        .json(&json!({"outcome": "succeeded", "notes": "all well"}))
        .expect_json(201)
        .await;
    let listed = app.json(&format!("{task}/executions"), &s.bridge).await;
    let ids = strings_of(&listed, "executions", "id");
    assert_eq!(ids, vec![created["id"].as_str().unwrap()]);
    for key in [&s.bridge, &s.clinician] {
        let fetched = app
            .get(&format!("{task}/executions/{}", ids[0]), key)
            .expect_json(200)
            .await;
        assert_eq!(fetched, listed["executions"][0]);
    }
    app.get(
        &format!("{task}/executions/{}/tracking.svg", ids[0]),
        &s.clinician,
    )
    .expect_problem(422, "figure_unavailable")
    .await;
    app.post(
        &format!("{task}/executions/{}/cancel", ids[0]),
        &s.clinician,
    )
    .expect_problem(409, "conflict")
    .await;
    // An id nobody gave is still not found.
    app.get(
        &format!("{task}/executions/00000000-0000-4000-8000-000000000000"),
        &s.bridge,
    )
    .expect_problem(404, "unknown_execution")
    .await;
}
