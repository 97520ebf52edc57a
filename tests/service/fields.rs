//! Text and integer fields are refused the same way on either backend (this file runs on
//! SQLite here and on PostgreSQL in `tests/service_postgres`): NUL and the other control
//! characters, counts beyond a signed 64-bit integer. A 422 `invalid_field`, nothing written,
//! a job left as it was; what is accepted reads back as it was sent.

use crate::support::{
    spawn_app, spawn_clinic, text_of, trial_csv, upload_json, Expect, Setup, TestApp,
};
use serde_json::json;

const ROBOT: &str = "lwr-1";

/// A learned task (`drinking`) for the setup's patient.
async fn learned(app: &TestApp, name: &str) -> Setup {
    let s = app.clinic_setup(name).await;
    let mut upload = upload_json(2);
    upload["options"] = json!({ "kernels": 8 });
    app.upload(&s, "drinking", &upload).await;
    s
}

/// Queue a job on [`ROBOT`] for the setup's task (`executions` or `recordings`); its id.
async fn queue(app: &TestApp, s: &Setup, kind: &str) -> String {
    let path = format!("{}/{kind}", s.task("drinking"));
    let req = app
        .post(&path, &s.clinician)
        .json(&json!({ "robot": ROBOT }));
    text_of(&req.expect_json(201).await["id"])
}

#[tokio::test]
async fn execution_notes_keep_line_breaks_and_refuse_control_characters() {
    let app = spawn_app().await;
    let s = learned(&app, "Fields notes").await;
    let path = format!("{}/executions", s.task("drinking"));
    for bad in [
        "nul \u{0} inside",
        "escape \u{1b}[31m",
        "next line \u{85}",
        "bell \u{7}",
    ] {
        assert_eq!(
            app.post(&path, &s.bridge)
                .json(&json!({ "outcome": "succeeded", "notes": bad }))
                .problem_code(422)
                .await,
            "invalid_field",
            "{bad:?}"
        );
    }
    let good = "tired after 3 repetitions\n\tstopped at the glass\r\nrésumé: ok";
    app.post(&path, &s.clinician)
        .json(&json!({ "outcome": "aborted", "notes": good }))
        .expect_status(201)
        .await;
    let listed = app.get(&path, &s.clinician).expect_json(200).await;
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
    let jobs = s.task("drinking");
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
        assert_eq!(
            app.put(&report, &s.bridge)
                .json(body)
                .problem_code(422)
                .await,
            "invalid_field",
            "{body}"
        );
    }
    let get = || app.get(&format!("{jobs}/executions/{id}"), &s.clinician);
    let now = get().expect_json(200).await;
    assert_eq!(
        now["state"], "queued",
        "a refused report changed the job: {now}"
    );

    // The largest counts the schema states, and a multi-line detail, are kept as sent.
    let most = i64::MAX as u64;
    app.put(&report, &s.bridge)
        .json(
            &json!({ "state": "running", "missed_cycles": most, "krc_missed_answers": most,
                       "detail": "first line\nsecond line" }),
        )
        .expect_status(200)
        .await;
    let now = get().expect_json(200).await;
    assert_eq!(now["missed_cycles"].as_u64(), Some(most), "{now}");
    assert_eq!(now["krc_missed_answers"].as_u64(), Some(most), "{now}");
    assert_eq!(now["detail"], "first line\nsecond line");

    // A recording's report likewise.
    let rid = queue(&app, &s, "recordings").await;
    for body in [
        json!({ "state": "failed", "reason": "too \u{0} short" }),
        json!({ "state": "failed", "detail": "\u{0}" }),
    ] {
        assert_eq!(
            app.put(&format!("/v1/robots/{ROBOT}/recordings/{rid}"), &s.bridge)
                .json(&body)
                .problem_code(422)
                .await,
            "invalid_field",
            "{body}"
        );
    }
    let now = app
        .get(&format!("{jobs}/recordings/{rid}"), &s.clinician)
        .expect_json(200)
        .await;
    assert_eq!(now["state"], "requested", "{now}");
}

#[tokio::test]
async fn column_names_with_control_characters_are_refused_in_json_and_csv() {
    let (app, s) = spawn_clinic("Fields names").await;
    let path = format!("{}/demonstrations", s.task("drinking"));
    for names in [
        json!(["j1\u{0}", "j2", "j3", "j4", "j5", "j6", "j7"]),
        json!(["j1", "j2", "j3", "j4", "j5", "j6", "  "]),
        json!(["j1", "j2", "j3", "j4", "j5", "j6", "x".repeat(65)]),
    ] {
        let mut upload = upload_json(1);
        upload["trials"][0]["names"] = names.clone();
        assert_eq!(
            app.post(&path, &s.clinician)
                .json(&upload)
                .problem_code(422)
                .await,
            "invalid_field",
            "{names}"
        );
    }
    let csv = trial_csv(100.0).replacen("j3", "j3\u{0}", 1);
    app.post_csv(&path, &s.clinician, csv)
        .expect_problem(422, "invalid_field")
        .await;
    assert_eq!(
        app.tasks(&s).await,
        json!([]),
        "a refused upload was stored"
    );
}
