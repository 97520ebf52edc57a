//! Input is read as the contract writes it, or refused with a problem: lists keep every item,
//! every rejection (axum's extractors' included) is problem+json, learn options are validated
//! the same whatever the upload's format, nulls and unknown members the schema does not allow
//! are refused, and `q=0` in `Accept` means "not this".

use crate::support::{problem, spawn_app, trial_csv, upload_json, Setup, TestApp};
use serde_json::{json, Value};

async fn learned(app: &TestApp) -> Setup {
    let s = app.clinic_setup("Strict").await;
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/drinking/demonstrations", s.patient),
            &s.clinician,
        )
        .json(&upload_json(2))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    s
}

async fn tasks_of(app: &TestApp, s: &Setup) -> Value {
    app.get(&format!("/v1/patients/{}/tasks", s.patient), &s.clinician)
        .send()
        .await
        .unwrap()
        .json::<Value>()
        .await
        .unwrap()["tasks"]
        .clone()
}

#[tokio::test]
async fn a_list_with_an_empty_item_or_a_trailing_comma_is_refused() {
    let app = spawn_app().await;
    let s = learned(&app).await;
    let plan = format!("/v1/patients/{}/tasks/drinking/plan", s.patient);
    // Eight items, one empty: joints 3-7 were planned shifted by one.
    for query in [
        "goal=0.1,0.3,,-1.2,0,0.6,0.5,0.2",
        "goal=0.1,0.3,0,-1.2,0,0.6,0.5,",
        "start=0,0.3,0,-1.2,0,0.6,0,",
        "start_joints=0,0.3,0,-1.2,0,0.6,0,",
        "start=,0,0.3,0,-1.2,0,0.6,0",
        "goal=0.1,0.3,0,-1.2,0,0.6,NaN",
        "goal=0.1, 0.3,0,-1.2,0,0.6,0.5",
        "objects=glass:0.5,0,-0.24;",
    ] {
        let res = app
            .get(&format!("{plan}?{query}"), &s.bridge)
            .send()
            .await
            .unwrap();
        assert_eq!(problem(res, 400).await, "invalid_parameter", "{query}");
    }
    // The same list without the empty item plans.
    let res = app
        .get(&format!("{plan}?goal=0.1,0.3,0,-1.2,0,0.6,0.5"), &s.bridge)
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 200, "{}", res.text().await.unwrap());

    let upload = format!("/v1/patients/{}/tasks/eating/demonstrations", s.patient);
    for boundaries in ["1,,2", "", ",", "1.5,", "1.5,abc"] {
        let res = app
            .post(&format!("{upload}?boundaries={boundaries}"), &s.clinician)
            .header("content-type", "text/csv")
            .body(trial_csv(100.0))
            .send()
            .await
            .unwrap();
        assert_eq!(
            problem(res, 400).await,
            "invalid_parameter",
            "boundaries={boundaries:?}"
        );
    }
    assert_eq!(
        tasks_of(&app, &s).await.as_array().unwrap().len(),
        1,
        "a refused upload was stored"
    );
}
