//! Each kind of bad input is a 4xx problem with a stable code, and nothing is written.

use crate::support::{
    spawn_app_with, spawn_clinic, trial, trial_csv, upload_json, Expect, Setup, TestApp,
};
use dmp_planner::ServiceConfig;
use serde_json::{json, Value};

/// An upload of `body` as `ct` to the patient's `drinking`.
fn upload_raw(
    app: &TestApp,
    key: &str,
    patient: &str,
    ct: &str,
    body: impl Into<reqwest::Body>,
) -> reqwest::RequestBuilder {
    app.post(
        &format!("/v1/patients/{patient}/tasks/drinking/demonstrations"),
        key,
    )
    .header("content-type", ct)
    .body(body)
}

/// The CSV `lines` with the last cell of row `row` replaced by `cell`, or left out (`None`).
fn with_last_cell(lines: &[String], row: usize, cell: Option<&str>) -> String {
    let mut l = lines.to_vec();
    let kept = l[row].rsplit_once(',').unwrap().0;
    l[row] = match cell {
        Some(cell) => format!("{kept},{cell}"),
        None => kept.to_string(),
    };
    l.join("\n")
}

fn one_trial_with(edit: impl FnOnce(&mut Vec<f64>, &mut Vec<Vec<f64>>)) -> Value {
    let (mut t, q) = trial(100.0, 0.0);
    let mut q: Vec<Vec<f64>> = q.into_iter().map(|r| r.to_vec()).collect();
    edit(&mut t, &mut q);
    json!({ "trials": [ { "t": t, "joints": q } ] })
}

/// A refused upload leaves no task behind.
async fn nothing_written(app: &TestApp, s: &Setup) {
    let tasks = app.tasks(s).await;
    assert_eq!(tasks, json!([]), "a refused upload left a task behind");
}

#[tokio::test]
async fn every_kind_of_bad_upload_is_a_4xx_problem_and_writes_nothing() {
    let (app, s) = spawn_clinic("Bad").await;
    let (k, p) = (s.clinician.as_str(), s.patient.as_str());

    let cases: Vec<(&str, Value, u16, &str)> = vec![
        (
            "ragged rows",
            one_trial_with(|_, q| {
                q[5].pop();
            }),
            422,
            "ragged_array",
        ),
        (
            "time and samples differ",
            one_trial_with(|t, _| {
                t.pop();
            }),
            422,
            "ragged_array",
        ),
        (
            "six joints",
            one_trial_with(|_, q| {
                for r in q.iter_mut() {
                    r.pop();
                }
            }),
            422,
            "wrong_joint_count",
        ),
        (
            "eight joints",
            one_trial_with(|_, q| {
                for r in q.iter_mut() {
                    r.push(0.0);
                }
            }),
            422,
            "wrong_joint_count",
        ),
        (
            "time not increasing",
            one_trial_with(|t, _| {
                t[20] = t[19];
            }),
            422,
            "time_not_increasing",
        ),
        (
            "time going back",
            one_trial_with(|t, _| {
                t[30] = 0.0;
            }),
            422,
            "time_not_increasing",
        ),
        (
            "too few samples",
            one_trial_with(|t, q| {
                t.truncate(5);
                q.truncate(5);
            }),
            422,
            "too_few_samples",
        ),
        (
            "j2 beyond 120 deg",
            one_trial_with(|_, q| {
                q[10][1] = 121f64.to_radians();
            }),
            422,
            "joint_limit_exceeded",
        ),
        (
            "j1 beyond -170 deg",
            one_trial_with(|_, q| {
                q[10][0] = -171f64.to_radians();
            }),
            422,
            "joint_limit_exceeded",
        ),
        (
            "degrees instead of radians",
            one_trial_with(|_, q| {
                q[0][3] = -90.0;
            }),
            422,
            "joint_limit_exceeded",
        ),
        (
            "times in milliseconds",
            one_trial_with(|t, _| {
                for v in t.iter_mut() {
                    *v *= 1000.0;
                }
            }),
            422,
            "sample_rate_out_of_range",
        ),
        ("no trials", json!({ "trials": [] }), 422, "no_trials"),
        (
            "unknown field",
            json!({ "trials": [], "colour": "red" }),
            400,
            "malformed_json",
        ),
        (
            "strings for numbers",
            json!({ "trials": [ { "t": ["a"], "joints": [] } ] }),
            400,
            "malformed_json",
        ),
        (
            "unknown layout",
            {
                let mut v = upload_json(1);
                v["options"] = json!({"layout": "spiral"});
                v
            },
            422,
            "invalid_options",
        ),
        (
            "zero kernels",
            {
                let mut v = upload_json(1);
                v["options"] = json!({"kernels": 0});
                v
            },
            422,
            "invalid_options",
        ),
        (
            "boundary outside",
            {
                let mut v = upload_json(1);
                v["boundaries"] = json!([99.0]);
                v
            },
            422,
            "invalid_boundaries",
        ),
        (
            "boundaries not increasing",
            {
                let mut v = upload_json(1);
                v["boundaries"] = json!([2.0, 1.0]);
                v
            },
            422,
            "invalid_boundaries",
        ),
    ];
    // One list per trial (two trials of 3.5 s at 100 Hz, resting from 1.5 to 2.0 s).
    let per_trial = |b: Value| {
        let mut v = upload_json(2);
        v["boundaries"] = b;
        v
    };
    let cases = cases.into_iter().chain([
        (
            "fewer lists than trials",
            per_trial(json!([[1.75]])),
            422,
            "invalid_boundaries",
        ),
        (
            "more lists than trials",
            per_trial(json!([[1.75], [1.75], [1.75]])),
            422,
            "invalid_boundaries",
        ),
        (
            "lists of different lengths",
            per_trial(json!([[1.75], [1.0, 2.0]])),
            422,
            "invalid_boundaries",
        ),
        (
            "a trial's list not increasing",
            per_trial(json!([[1.0, 2.0], [2.0, 1.0]])),
            422,
            "invalid_boundaries",
        ),
        (
            "a boundary outside its trial",
            per_trial(json!([[1.75], [3.6]])),
            422,
            "invalid_boundaries",
        ),
        (
            "a subtask too short",
            per_trial(json!([[1.7, 1.75], [1.75, 1.8]])),
            422,
            "invalid_boundaries",
        ),
        (
            "lists and numbers mixed",
            per_trial(json!([1.75, [1.75]])),
            422,
            "invalid_boundaries",
        ),
        (
            "not a list",
            per_trial(json!({ "trial 0": [1.75] })),
            422,
            "invalid_boundaries",
        ),
    ]);
    for (what, body, status, code) in cases {
        let res = upload_raw(&app, k, p, "application/json", body.to_string());
        assert_eq!(res.problem_code(status).await, code, "{what}");
    }

    let upload = format!("/v1/patients/{p}/tasks/drinking/demonstrations");
    assert_eq!(
        app.post(&format!("{upload}?kernels=5"), k)
            .json(&upload_json(1))
            .problem_code(400)
            .await,
        "invalid_parameter",
        "JSON upload with query options"
    );
    // CSV: one list per trial separated by ';', in the order the trials appear.
    let two_trials = {
        let one = trial_csv(100.0);
        let mut text = String::from("trial,t,j1,j2,j3,j4,j5,j6,j7\n");
        for name in ["a", "b"] {
            for line in one.lines().skip(1) {
                text.push_str(&format!("{name},{line}\n"));
            }
        }
        text
    };
    for (query, status, code) in [
        ("1.75;1.0,2.0", 422, "invalid_boundaries"),
        ("1.75;1.75;1.75", 422, "invalid_boundaries"),
        ("1.75;9", 422, "invalid_boundaries"),
        ("1.75;x", 400, "invalid_parameter"),
    ] {
        let res = app.post_csv(
            &format!("{upload}?boundaries={query}"),
            k,
            two_trials.clone(),
        );
        assert_eq!(
            res.problem_code(status).await,
            code,
            "CSV boundaries {query}"
        );
    }
    assert_eq!(
        app.post_csv(&format!("{upload}?colour=red"), k, trial_csv(100.0))
            .problem_code(400)
            .await,
        "invalid_parameter",
        "unknown query parameter"
    );

    // JSON has no NaN; an overflowing literal is infinite. CSV: NaN and inf parse as numbers
    // and are refused as such; text is malformed.
    let infinite = upload_json(1).to_string().replacen("0.3,", "1e999,", 1);
    let csv = trial_csv(100.0);
    let mut lines: Vec<String> = csv.lines().map(str::to_string).collect();
    let no_t = format!("a,b,c,d,e,f,g,h\n{}", lines[1..].join("\n"));
    let json = "application/json";
    let raw_cases = [
        (
            "infinite JSON number",
            json,
            infinite,
            400,
            "malformed_json",
        ),
        (
            "truncated JSON",
            json,
            "{\"trials\": [".into(),
            400,
            "malformed_json",
        ),
        (
            "XML",
            "application/xml",
            "<trials/>".into(),
            415,
            "unsupported_media_type",
        ),
        (
            "NaN in CSV",
            "text/csv",
            with_last_cell(&lines, 10, Some("NaN")),
            422,
            "not_finite",
        ),
        (
            "inf in CSV",
            "text/csv",
            with_last_cell(&lines, 12, Some("inf")),
            422,
            "not_finite",
        ),
        (
            "a word in CSV",
            "text/csv",
            with_last_cell(&lines, 12, Some("abc")),
            400,
            "malformed_csv",
        ),
        (
            "short CSV row",
            "text/csv",
            with_last_cell(&lines, 12, None),
            422,
            "ragged_array",
        ),
        ("no time column", "text/csv", no_t, 400, "malformed_csv"),
    ];
    for (what, ct, body, status, code) in raw_cases {
        let res = upload_raw(&app, k, p, ct, body);
        assert_eq!(res.problem_code(status).await, code, "{what}");
    }
    lines[0] = "t,j1,j2,j3,j4,j5,j6".into();
    let six: String = lines
        .iter()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                l.clone()
            } else {
                l.rsplit_once(',').unwrap().0.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    upload_raw(&app, k, p, "text/csv", six)
        .expect_problem(422, "wrong_joint_count")
        .await;

    nothing_written(&app, &s).await;
}

#[tokio::test]
async fn unknown_patient_task_and_bad_ids() {
    let (app, s) = spawn_clinic("Unknown").await;
    let ghost = "00000000-0000-4000-8000-00000000abcd";
    app.post(
        &format!("/v1/patients/{ghost}/tasks/drinking/demonstrations"),
        &s.clinician,
    )
    .json(&upload_json(1))
    .expect_problem(404, "unknown_patient")
    .await;
    app.get("/v1/patients/not-a-uuid", &s.clinician)
        .expect_problem(404, "unknown_patient")
        .await;
    app.get(&s.task("drinking"), &s.clinician)
        .expect_problem(404, "unknown_task")
        .await;
    app.get(
        &format!("/v1/patients/{}/tasks/drinking/plan", s.patient),
        &s.bridge,
    )
    .expect_problem(404, "unknown_task")
    .await;
    app.post(
        &format!("/v1/patients/{}/tasks/Bad%20Name/demonstrations", s.patient),
        &s.clinician,
    )
    .json(&upload_json(1))
    .expect_problem(400, "invalid_parameter")
    .await;
}

/// A request wrong in its path and in its body is answered about its path, on every kind of
/// route that reads a scope: a patient's task, a robot, an activity.
#[tokio::test]
async fn a_wrong_path_is_reported_before_a_wrong_body() {
    let (app, s) = spawn_clinic("Path first").await;
    let cases = [
        (
            app.post("/v1/patients/not-a-uuid/tasks/drinking/plan", &s.bridge),
            404,
            "unknown_patient",
        ),
        (
            app.put("/v1/activities/Bad%20Name", &s.clinician),
            400,
            "invalid_parameter",
        ),
        (
            app.put("/v1/robots/Bad%20Name/link", &s.bridge),
            400,
            "invalid_parameter",
        ),
        // The same body on a right path is refused for what it is.
        (
            app.put("/v1/activities/wiping", &s.clinician),
            400,
            "malformed_json",
        ),
    ];
    for (request, status, code) in cases {
        request
            .header("content-type", "application/json")
            .body("{")
            .expect_problem(status, code)
            .await;
    }
}

#[tokio::test]
async fn bodies_over_the_limit_are_413() {
    let app = spawn_app_with(ServiceConfig {
        body_limit: 64 * 1024,
        ..ServiceConfig::default()
    })
    .await;
    let s = app.clinic_setup("Limit").await;
    let body = upload_json(3).to_string();
    assert!(body.len() > 64 * 1024);
    app.post(
        &format!("/v1/patients/{}/tasks/drinking/demonstrations", s.patient),
        &s.clinician,
    )
    .header("content-type", "application/json")
    .body(body)
    .expect_problem(413, "body_too_large")
    .await;
    nothing_written(&app, &s).await;
}
