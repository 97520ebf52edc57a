//! Text and integer fields are refused the same way on either backend (this file runs on
//! SQLite here and on PostgreSQL in `tests/service_postgres`): NUL and the other control
//! characters, counts beyond a signed 64-bit integer. A 422 `invalid_field`, nothing written,
//! a job left as it was; what is accepted reads back as it was sent.

use crate::support::{problem, spawn_app, trial_csv, upload_json, Setup, TestApp};
use serde_json::{json, Value};

const ROBOT: &str = "lwr-1";

/// A learned task (`drinking`) for the setup's patient.
async fn learned(app: &TestApp, name: &str) -> Setup {
    let s = app.clinic_setup(name).await;
    let mut upload = upload_json(2);
    upload["options"] = json!({ "kernels": 8 });
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/drinking/demonstrations", s.patient),
            &s.clinician,
        )
        .json(&upload)
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    s
}

async fn json_of(res: reqwest::Response, status: u16) -> Value {
    let got = res.status().as_u16();
    let body: Value = res.json().await.unwrap();
    assert_eq!(got, status, "{body}");
    body
}

/// Queue a job on [`ROBOT`] for the setup's task (`executions` or `recordings`); its id.
async fn queue(app: &TestApp, s: &Setup, kind: &str) -> String {
    let path = format!("/v1/patients/{}/tasks/drinking/{kind}", s.patient);
    let req = app
        .post(&path, &s.clinician)
        .json(&json!({ "robot": ROBOT }));
    let job = json_of(req.send().await.unwrap(), 201).await;
    job["id"].as_str().unwrap().to_string()
}

#[tokio::test]
async fn execution_notes_keep_line_breaks_and_refuse_control_characters() {
    let app = spawn_app().await;
    let s = learned(&app, "Fields notes").await;
    let path = format!("/v1/patients/{}/tasks/drinking/executions", s.patient);
    for bad in [
        "nul \u{0} inside",
        "escape \u{1b}[31m",
        "next line \u{85}",
        "bell \u{7}",
    ] {
        let res = app
            .post(&path, &s.bridge)
            .json(&json!({ "outcome": "succeeded", "notes": bad }))
            .send()
            .await
            .unwrap();
        assert_eq!(problem(res, 422).await, "invalid_field", "{bad:?}");
    }
    let good = "tired after 3 repetitions\n\tstopped at the glass\r\nrésumé: ok";
    let res = app
        .post(&path, &s.clinician)
        .json(&json!({ "outcome": "aborted", "notes": good }))
        .send()
        .await
        .unwrap();
    json_of(res, 201).await;
    let listed = json_of(app.get(&path, &s.clinician).send().await.unwrap(), 200).await;
    let executions = listed["executions"].as_array().unwrap();
    assert_eq!(
        executions.len(),
        1,
        "a refused execution was written: {listed}"
    );
    assert_eq!(executions[0]["notes"], good);
}

#[tokio::test]
async fn a_bridge_report_with_bad_text_or_counts_is_refused_and_the_job_kept() {
    let app = spawn_app().await;
    let s = learned(&app, "Fields reports").await;
    let jobs = format!("/v1/patients/{}/tasks/drinking", s.patient);
    let id = queue(&app, &s, "executions").await;
    let report = format!("/v1/robots/{ROBOT}/executions/{id}");
    let too_big = i64::MAX as u64 + 1;
    let cases = [
        json!({ "state": "running", "reason": "guard \u{0} tripped" }),
        json!({ "state": "failed", "reason": "two\nlines" }),
        json!({ "state": "failed", "detail": "KRC said \u{0}" }),
        json!({ "state": "running", "missed_cycles": too_big }),
        json!({ "state": "running", "krc_missed_answers": u64::MAX }),
        json!({ "state": "aborted", "reason": "x".repeat(201) }),
    ];
    for body in &cases {
        let res = app
            .client
            .put(app.url(&report))
            .bearer_auth(&s.bridge)
            .json(body)
            .send()
            .await
            .unwrap();
        assert_eq!(problem(res, 422).await, "invalid_field", "{body}");
    }
    let get = || app.get(&format!("{jobs}/executions/{id}"), &s.clinician);
    let now = json_of(get().send().await.unwrap(), 200).await;
    assert_eq!(
        now["state"], "queued",
        "a refused report changed the job: {now}"
    );

    // The largest counts the schema states, and a multi-line detail, are kept as sent.
    let most = i64::MAX as u64;
    let res = app
        .client
        .put(app.url(&report))
        .bearer_auth(&s.bridge)
        .json(
            &json!({ "state": "running", "missed_cycles": most, "krc_missed_answers": most,
                       "detail": "first line\nsecond line" }),
        )
        .send()
        .await
        .unwrap();
    json_of(res, 200).await;
    let now = json_of(get().send().await.unwrap(), 200).await;
    assert_eq!(now["missed_cycles"].as_u64(), Some(most), "{now}");
    assert_eq!(now["krc_missed_answers"].as_u64(), Some(most), "{now}");
    assert_eq!(now["detail"], "first line\nsecond line");

    // A recording's report likewise.
    let rid = queue(&app, &s, "recordings").await;
    for body in [
        json!({ "state": "failed", "reason": "too \u{0} short" }),
        json!({ "state": "failed", "detail": "\u{0}" }),
    ] {
        let res = app
            .client
            .put(app.url(&format!("/v1/robots/{ROBOT}/recordings/{rid}")))
            .bearer_auth(&s.bridge)
            .json(&body)
            .send()
            .await
            .unwrap();
        assert_eq!(problem(res, 422).await, "invalid_field", "{body}");
    }
    let now = json_of(
        app.get(&format!("{jobs}/recordings/{rid}"), &s.clinician)
            .send()
            .await
            .unwrap(),
        200,
    )
    .await;
    assert_eq!(now["state"], "requested", "{now}");
}

#[tokio::test]
async fn column_names_with_control_characters_are_refused_in_json_and_csv() {
    let app = spawn_app().await;
    let s = app.clinic_setup("Fields names").await;
    let path = format!("/v1/patients/{}/tasks/drinking/demonstrations", s.patient);
    for names in [
        json!(["j1\u{0}", "j2", "j3", "j4", "j5", "j6", "j7"]),
        json!(["j1", "j2", "j3", "j4", "j5", "j6", "  "]),
        json!(["j1", "j2", "j3", "j4", "j5", "j6", "x".repeat(65)]),
    ] {
        let mut upload = upload_json(1);
        upload["trials"][0]["names"] = names.clone();
        let res = app
            .post(&path, &s.clinician)
            .json(&upload)
            .send()
            .await
            .unwrap();
        assert_eq!(problem(res, 422).await, "invalid_field", "{names}");
    }
    let csv = trial_csv(100.0).replacen("j3", "j3\u{0}", 1);
    let res = app
        .post(&path, &s.clinician)
        .header("content-type", "text/csv")
        .body(csv)
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 422).await, "invalid_field");
    let tasks = json_of(
        app.get(&format!("/v1/patients/{}/tasks", s.patient), &s.clinician)
            .send()
            .await
            .unwrap(),
        200,
    )
    .await;
    assert_eq!(tasks["tasks"], json!([]), "a refused upload was stored");
}
