//! Each kind of bad input is a 4xx problem with a stable code, and nothing is written.

use crate::support::{problem, spawn_app, spawn_app_with, trial, trial_csv, upload_json, TestApp};
use dmp_planner::ServiceConfig;
use serde_json::{json, Value};

async fn upload_raw(
    app: &TestApp,
    key: &str,
    patient: &str,
    ct: &str,
    body: impl Into<reqwest::Body>,
) -> reqwest::Response {
    app.post(
        &format!("/v1/patients/{patient}/tasks/drinking/demonstrations"),
        key,
    )
    .header("content-type", ct)
    .body(body)
    .send()
    .await
    .unwrap()
}

fn one_trial_with(edit: impl FnOnce(&mut Vec<f64>, &mut Vec<Vec<f64>>)) -> Value {
    let (mut t, q) = trial(100.0, 0.0);
    let mut q: Vec<Vec<f64>> = q.into_iter().map(|r| r.to_vec()).collect();
    edit(&mut t, &mut q);
    json!({ "trials": [ { "t": t, "joints": q } ] })
}

async fn nothing_written(app: &TestApp, key: &str, patient: &str) {
    let tasks: Value = app
        .get(&format!("/v1/patients/{patient}/tasks"), key)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(
        tasks["tasks"],
        json!([]),
        "a refused upload left a task behind"
    );
}

#[tokio::test]
async fn every_kind_of_bad_upload_is_a_4xx_problem_and_writes_nothing() {
    let app = spawn_app().await;
    let s = app.clinic_setup("Bad").await;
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
        let res = upload_raw(&app, k, p, "application/json", body.to_string()).await;
        assert_eq!(problem(res, status).await, code, "{what}");
    }

    let res = app
        .post(
            &format!("/v1/patients/{p}/tasks/drinking/demonstrations?kernels=5"),
            k,
        )
        .json(&upload_json(1))
        .send()
        .await
        .unwrap();
    assert_eq!(
        problem(res, 400).await,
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
        let res = app
            .post(
                &format!("/v1/patients/{p}/tasks/drinking/demonstrations?boundaries={query}"),
                k,
            )
            .header("content-type", "text/csv")
            .body(two_trials.clone())
            .send()
            .await
            .unwrap();
        assert_eq!(problem(res, status).await, code, "CSV boundaries {query}");
    }
    let res = app
        .post(
            &format!("/v1/patients/{p}/tasks/drinking/demonstrations?colour=red"),
            k,
        )
        .header("content-type", "text/csv")
        .body(trial_csv(100.0))
        .send()
        .await
        .unwrap();
    assert_eq!(
        problem(res, 400).await,
        "invalid_parameter",
        "unknown query parameter"
    );

    // JSON has no NaN; an overflowing literal is infinite.
    let mut text = upload_json(1).to_string();
    text = text.replacen("0.3,", "1e999,", 1);
    let res = upload_raw(&app, k, p, "application/json", text).await;
    assert_eq!(
        problem(res, 400).await,
        "malformed_json",
        "infinite JSON number"
    );
    let res = upload_raw(&app, k, p, "application/json", "{\"trials\": [".to_string()).await;
    assert_eq!(problem(res, 400).await, "malformed_json", "truncated JSON");
    let res = upload_raw(&app, k, p, "application/xml", "<trials/>".to_string()).await;
    assert_eq!(problem(res, 415).await, "unsupported_media_type");

    // CSV: NaN and inf parse as numbers and are refused as such; text is malformed.
    let csv = trial_csv(100.0);
    let mut lines: Vec<String> = csv.lines().map(str::to_string).collect();
    let nan = {
        let mut l = lines.clone();
        l[10] = format!("{},NaN", l[10].rsplit_once(',').unwrap().0);
        l.join("\n")
    };
    let res = upload_raw(&app, k, p, "text/csv", nan).await;
    assert_eq!(problem(res, 422).await, "not_finite", "NaN in CSV");
    let inf = {
        let mut l = lines.clone();
        l[12] = format!("{},inf", l[12].rsplit_once(',').unwrap().0);
        l.join("\n")
    };
    let res = upload_raw(&app, k, p, "text/csv", inf).await;
    assert_eq!(problem(res, 422).await, "not_finite", "inf in CSV");
    let word = {
        let mut l = lines.clone();
        l[12] = format!("{},abc", l[12].rsplit_once(',').unwrap().0);
        l.join("\n")
    };
    let res = upload_raw(&app, k, p, "text/csv", word).await;
    assert_eq!(problem(res, 400).await, "malformed_csv", "a word in CSV");
    let ragged = {
        let mut l = lines.clone();
        l[12] = l[12].rsplit_once(',').unwrap().0.to_string();
        l.join("\n")
    };
    let res = upload_raw(&app, k, p, "text/csv", ragged).await;
    assert_eq!(problem(res, 422).await, "ragged_array", "short CSV row");
    let no_t = lines[1..].join("\n");
    let res = upload_raw(&app, k, p, "text/csv", format!("a,b,c,d,e,f,g,h\n{no_t}")).await;
    assert_eq!(problem(res, 400).await, "malformed_csv", "no time column");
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
    let res = upload_raw(&app, k, p, "text/csv", six).await;
    assert_eq!(
        problem(res, 422).await,
        "wrong_joint_count",
        "six CSV joints"
    );

    nothing_written(&app, k, p).await;
}

#[tokio::test]
async fn unknown_patient_task_and_bad_ids() {
    let app = spawn_app().await;
    let s = app.clinic_setup("Unknown").await;
    let ghost = "00000000-0000-4000-8000-00000000abcd";
    let res = app
        .post(
            &format!("/v1/patients/{ghost}/tasks/drinking/demonstrations"),
            &s.clinician,
        )
        .json(&upload_json(1))
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 404).await, "unknown_patient");
    let res = app
        .get("/v1/patients/not-a-uuid", &s.clinician)
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 404).await, "unknown_patient");
    let res = app
        .get(
            &format!("/v1/patients/{}/tasks/drinking", s.patient),
            &s.clinician,
        )
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 404).await, "unknown_task");
    let res = app
        .get(
            &format!("/v1/patients/{}/tasks/drinking/plan", s.patient),
            &s.bridge,
        )
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 404).await, "unknown_task");
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/Bad%20Name/demonstrations", s.patient),
            &s.clinician,
        )
        .json(&upload_json(1))
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 400).await, "invalid_parameter");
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
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/drinking/demonstrations", s.patient),
            &s.clinician,
        )
        .header("content-type", "application/json")
        .body(body)
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 413).await, "body_too_large");
    nothing_written(&app, &s.clinician, &s.patient).await;
}
