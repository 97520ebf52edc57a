//! A robot's FRI link as its bridge reports it: who may report and read it, what is refused,
//! and that one clinic never sees another's.

use crate::support::{spawn_app, spawn_clinic, Expect, TestApp};
use serde_json::{json, Value};

fn report(state: &str) -> Value {
    let live = state != "no_measurements";
    json!({
        "state": state,
        "quality": if live { json!("perfect") } else { Value::Null },
        "krc": if live { json!("192.168.0.20:49938") } else { Value::Null },
        "cycle_s": if live { json!(0.001) } else { Value::Null },
        "report_every_s": 1.0,
        "counters": {
            "measurements": 12000, "stale": 0, "missed": 3, "off_stream": 1, "implausible": 2,
            "foreign": 7, "rejected": 0, "sessions": 1, "resyncs": 0, "timeouts": 0
        }
    })
}

/// The link of robot `lwr-1` as `key` reads it.
async fn link(app: &TestApp, key: &str) -> Value {
    app.get("/v1/robots/lwr-1/link", key).expect_json(200).await
}

/// A report of `robot`'s link, to send.
fn put(app: &TestApp, robot: &str, key: &str, body: &Value) -> reqwest::RequestBuilder {
    app.put(&format!("/v1/robots/{robot}/link"), key).json(body)
}

#[tokio::test]
async fn the_bridge_reports_and_clinicians_read_the_newest() {
    let (app, s) = spawn_clinic("Link").await;
    assert_eq!(
        app.get("/v1/robots/lwr-1/link", &s.clinician)
            .problem_code(404)
            .await,
        "unknown_robot",
        "nothing reported yet"
    );
    put(&app, "lwr-1", &s.bridge, &report("command"))
        .expect_status(200)
        .await;
    let v = link(&app, &s.clinician).await;
    assert_eq!(v["robot"], "lwr-1");
    assert_eq!(
        (v["state"].as_str(), v["quality"].as_str()),
        (Some("command"), Some("perfect"))
    );
    assert_eq!(v["counters"]["foreign"], 7);
    assert_eq!(v["current"], true, "{v}");
    assert!(v["age_s"].as_f64().unwrap() < 5.0);
    // The next report replaces it; the bridge may read it too.
    put(&app, "lwr-1", &s.bridge, &report("no_measurements"))
        .expect_status(200)
        .await;
    let v = link(&app, &s.bridge).await;
    assert_eq!(
        (v["state"].as_str(), v["quality"].is_null()),
        (Some("no_measurements"), true)
    );
}

#[tokio::test]
async fn link_routes_check_roles_input_and_clinics() {
    let app = spawn_app().await;
    let a = app.clinic_setup("A").await;
    let b = app.clinic_setup("B").await;
    // Only a bridge reports.
    put(&app, "lwr-1", &a.clinician, &report("monitor"))
        .expect_problem(403, "forbidden")
        .await;
    // Inconsistent, unknown or malformed reports are refused, and nothing is stored.
    let mut no_quality = report("command");
    no_quality["quality"] = Value::Null;
    let mut quality_without_session = report("no_measurements");
    quality_without_session["quality"] = json!("ok");
    let mut bad_krc = report("command");
    bad_krc["krc"] = json!("the robot");
    let mut slow = report("command");
    slow["cycle_s"] = json!(2.0);
    for body in [no_quality, quality_without_session, bad_krc, slow] {
        assert_eq!(
            put(&app, "lwr-1", &a.bridge, &body).problem_code(422).await,
            "invalid_field",
            "{body}"
        );
    }
    let mut unknown = report("command");
    unknown["counters"]["extra"] = json!(1);
    let mut negative = report("command");
    negative["counters"]["missed"] = json!(-1);
    let mut state = report("command");
    state["state"] = json!("dancing");
    for body in [unknown, negative, state, json!({})] {
        let res = put(&app, "lwr-1", &a.bridge, &body).send().await.unwrap();
        assert!(res.status().is_client_error(), "{body}: {}", res.status());
    }
    app.get("/v1/robots/lwr-1/link", &a.clinician)
        .expect_problem(404, "unknown_robot")
        .await;
    put(&app, "LWR 1", &a.bridge, &report("command"))
        .expect_problem(400, "invalid_parameter")
        .await;
    // One clinic's robot is not another's, even by the same name.
    put(&app, "lwr-1", &a.bridge, &report("command"))
        .expect_status(200)
        .await;
    app.get("/v1/robots/lwr-1/link", &b.clinician)
        .expect_problem(404, "unknown_robot")
        .await;
    put(&app, "lwr-1", &b.bridge, &report("off"))
        .expect_status(200)
        .await;
    for (s, state) in [(&a, "command"), (&b, "off")] {
        assert_eq!(link(&app, &s.clinician).await["state"], state);
    }
}
