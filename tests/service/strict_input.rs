//! Input is read as the contract writes it, or refused with a problem: lists keep every item,
//! every rejection (axum's extractors' included) is problem+json, learn options are validated
//! the same whatever the upload's format, nulls and unknown members the schema does not allow
//! are refused, and `q=0` in `Accept` means "not this".

use crate::support::{f32_rows, problem, spawn_app, spawn_clinic, trial_csv, upload_json, Expect};
use serde_json::{json, Value};

#[tokio::test]
async fn a_list_with_an_empty_item_or_a_trailing_comma_is_refused() {
    let app = spawn_app().await;
    let s = app.learned_setup("Strict").await;
    let plan = format!("{}/plan", s.task("drinking"));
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
        assert_eq!(
            app.get(&format!("{plan}?{query}"), &s.bridge)
                .problem_code(400)
                .await,
            "invalid_parameter",
            "{query}"
        );
    }
    // The same list without the empty item plans.
    app.get(&format!("{plan}?goal=0.1,0.3,0,-1.2,0,0.6,0.5"), &s.bridge)
        .expect_status(200)
        .await;

    let upload = format!("{}/demonstrations", s.task("eating"));
    for boundaries in ["1,,2", "", ",", "1.5,", "1.5,abc"] {
        assert_eq!(
            app.post_csv(
                &format!("{upload}?boundaries={boundaries}"),
                &s.clinician,
                trial_csv(100.0)
            )
            .problem_code(400)
            .await,
            "invalid_parameter",
            "boundaries={boundaries:?}"
        );
    }
    assert_eq!(
        app.tasks(&s).await.as_array().unwrap().len(),
        1,
        "a refused upload was stored"
    );
}

/// Every route with a path parameter, called by a key its role admits (so that the request
/// reaches the handler's extractors) with a segment that is not UTF-8 once decoded: a problem.
#[tokio::test]
async fn a_path_that_cannot_be_read_is_a_problem_on_every_route() {
    use dmp_planner::http::auth::Access;
    let (app, s) = spawn_clinic("Paths").await;
    let mut probed = 0;
    for route in dmp_planner::http::routes() {
        if !route.path.contains('{') {
            continue;
        }
        let key = match route.access {
            Access::Admin => crate::support::ADMIN_KEY,
            Access::Clinician | Access::Planning => s.clinician.as_str(),
            Access::Bridge => s.bridge.as_str(),
            Access::Public => "",
        };
        let mut path = String::new();
        for (k, part) in route.path.split('{').enumerate() {
            match part.split_once('}') {
                Some((_, rest)) if k > 0 => {
                    path.push_str("%C0%AE%C0%AE");
                    path.push_str(rest);
                }
                _ => path.push_str(part),
            }
        }
        let method = reqwest::Method::from_bytes(route.method.as_str().as_bytes()).unwrap();
        let res = app
            .client
            .request(method, app.url(&path))
            .bearer_auth(key)
            .header("content-type", "application/json")
            .body("{}")
            .send()
            .await
            .unwrap();
        let status = res.status().as_u16();
        assert!(
            (400..500).contains(&status),
            "{} {}: {status}",
            route.method,
            route.path
        );
        problem(res, status).await;
        probed += 1;
    }
    assert!(probed > 30, "only {probed} routes have path parameters");
}

/// The same options are refused the same way whether they come in a JSON body or in the query
/// of a CSV or raw f32 upload (which used to turn `cutoff_hz=-1` or `NaN` into "no filter").
#[tokio::test]
async fn learn_options_are_validated_alike_for_every_upload_format() {
    let (app, s) = spawn_clinic("Options").await;
    let url = format!("{}/demonstrations", s.task("drinking"));
    let (t, q) = crate::support::trial(100.0, 0.0);
    let f32_body = f32_rows(&q);
    let dt = (t[1] - t[0]).to_string();
    // (query, the same as JSON options; None where JSON cannot say it)
    let cases: Vec<(&str, Option<Value>)> = vec![
        ("cutoff_hz=-1", Some(json!({"cutoff_hz": -1}))),
        ("cutoff_hz=NaN", None),
        ("cutoff_hz=inf", None),
        ("max_nde=NaN", None),
        ("max_nde=0", Some(json!({"max_nde": 0}))),
        ("kernels=1", Some(json!({"kernels": 1}))),
        ("layout=spiral", Some(json!({"layout": "spiral"}))),
        ("samples=5", Some(json!({"samples": 5}))),
    ];
    for (query, options) in cases {
        let with_query = format!("{url}?{query}");
        let csv = app.post_csv(&with_query, &s.clinician, trial_csv(100.0));
        assert_eq!(
            csv.problem_code(422).await,
            "invalid_options",
            "CSV {query}"
        );
        let raw = app.post_f32(&with_query, &s.clinician, Some(&dt), f32_body.clone());
        assert_eq!(
            raw.problem_code(422).await,
            "invalid_options",
            "f32 {query}"
        );
        if let Some(options) = options {
            let mut body = upload_json(1);
            body["options"] = options;
            assert_eq!(
                app.post(&url, &s.clinician)
                    .json(&body)
                    .problem_code(422)
                    .await,
                "invalid_options",
                "JSON {query}"
            );
        }
    }
    assert_eq!(app.tasks(&s).await, json!([]));
    // cutoff_hz=0 is the query's way of saying "no filter" (JSON's null): accepted.
    let summary = app
        .post_csv(
            &format!("{url}?cutoff_hz=0"),
            &s.clinician,
            trial_csv(100.0),
        )
        .expect_json(201)
        .await;
    assert_eq!(summary["options"]["settings"]["cutoff_hz"], Value::Null);
}

/// Members the schema does not make nullable refuse `null` (serde alone read it as absent),
/// and unknown members are refused at every depth.
#[tokio::test]
async fn nulls_and_unknown_members_the_schema_forbids_are_refused() {
    let app = spawn_app().await;
    let s = app.learned_setup("Strict").await;
    let admin = crate::support::ADMIN_KEY;
    let patient = s.patient_path();
    let cases: Vec<(&str, String, &str, Value)> = vec![
        (
            "patient label",
            "/v1/patients".into(),
            &s.clinician,
            json!({"label": null}),
        ),
        (
            "key label",
            format!("/v1/clinics/{}/keys", s.clinic),
            admin,
            json!({"role": "clinician", "label": null}),
        ),
        (
            "recording options",
            format!("{patient}/tasks/drinking/recordings"),
            &s.clinician,
            json!({"robot": "lwr-1", "options": null}),
        ),
        (
            "upload options",
            format!("{patient}/tasks/drinking/demonstrations"),
            &s.clinician,
            {
                let mut u = upload_json(1);
                u["options"] = Value::Null;
                u
            },
        ),
        (
            "trial pose",
            format!("{patient}/tasks/drinking/demonstrations"),
            &s.clinician,
            {
                let mut u = upload_json(1);
                u["trials"][0]["pose"] = Value::Null;
                u
            },
        ),
        (
            "trial names",
            format!("{patient}/tasks/drinking/demonstrations"),
            &s.clinician,
            {
                let mut u = upload_json(1);
                u["trials"][0]["names"] = Value::Null;
                u
            },
        ),
        (
            "relearn options",
            format!("{patient}/tasks/drinking/relearn"),
            &s.clinician,
            json!({"options": null}),
        ),
        // serde reads a struct from an array of its fields; the schema allows only objects
        (
            "relearn as an empty array",
            format!("{patient}/tasks/drinking/relearn"),
            &s.clinician,
            json!([]),
        ),
        (
            "patient as an array",
            "/v1/patients".into(),
            &s.clinician,
            json!(["Ann"]),
        ),
        (
            "plan request as an array",
            format!("{patient}/tasks/drinking/plan"),
            &s.clinician,
            json!([]),
        ),
    ];
    for (what, url, key, body) in cases {
        assert_eq!(
            app.post(&url, key).json(&body).problem_code(400).await,
            "malformed_json",
            "{what}"
        );
    }
    let unknown_in_goal = json!({"subtasks": [
        {"name": "reach", "goal": {"kind": "object", "object": "sponge", "colour": "red"}}
    ]});
    let unknown_in_subtask = json!({"subtasks": [
        {"name": "reach", "goal": {"kind": "object", "object": "sponge"}, "speed": 1}
    ]});
    for (what, body) in [
        ("an unknown member in goal", unknown_in_goal),
        ("an unknown member in a subtask", unknown_in_subtask),
    ] {
        let put = app.put("/v1/activities/wiping", &s.clinician).json(&body);
        assert_eq!(put.problem_code(400).await, "malformed_json", "{what}");
    }
    // Nothing was created by any of them.
    let patients = app.json("/v1/patients", &s.clinician).await;
    assert_eq!(patients["patients"].as_array().unwrap().len(), 1);
    assert_eq!(app.tasks(&s).await.as_array().unwrap().len(), 1);
    // Leaving the members out is what null used to mean.
    app.post("/v1/patients", &s.clinician)
        .json(&json!({}))
        .expect_status(201)
        .await;
}

/// `q=0` says "not this": a plan request weighing every format 0 is 406, not JSON.
#[tokio::test]
async fn accept_weights_of_zero_are_refusals() {
    let app = spawn_app().await;
    let s = app.learned_setup("Strict").await;
    let plan = format!("{}/plan", s.task("drinking"));
    let ask = |accept: &'static str| app.get(&plan, &s.bridge).header("accept", accept);
    ask("application/json;q=0, text/csv;q=0, application/octet-stream;q=0")
        .expect_problem(406, "not_acceptable")
        .await;
    let res = ask("application/json;q=0, */*;q=0.5")
        .expect_status(200)
        .await;
    assert_eq!(res.headers()["content-type"], "text/csv");
    let res = ask("text/csv;q=0.3, application/octet-stream;q=0.9")
        .expect_status(200)
        .await;
    assert_eq!(res.headers()["content-type"], "application/octet-stream");
}
