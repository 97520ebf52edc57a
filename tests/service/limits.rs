//! What one request may cost: per-role limits on plans (fewer samples when every one is solved
//! by inverse kinematics) and on the samples a learn fits; and a learn that misses its own
//! error threshold is refused with its figures unless the upload asks to keep it.

use crate::support::{spawn_app, spawn_app_with, spawn_clinic, trial, upload_json, Expect};
use dmp_planner::ServiceConfig;
use serde_json::{json, Value};

#[tokio::test]
async fn default_limits_refuse_the_plans_that_cost_seconds() {
    let app = spawn_app().await;
    let s = app.learned_setup("Costly").await;
    let plan = format!("{}/plan", s.task("drinking"));
    let start = "0,0.3,0,-1.2,0,0.6,0";
    // 200,000 samples solved one by one by inverse kinematics: refused to either role.
    let ik = format!(
        "{plan}?space=cartesian&joint_setpoints=true&start_joints={start}&duration=2000&dt=0.01"
    );
    for key in [&s.bridge, &s.clinician] {
        app.get(&ik, key)
            .expect_problem(422, "plan_too_large")
            .await;
    }
    // 100,000 plain samples: the bridge's limit is 60,000, the clinician's 200,000.
    let long = format!("{plan}?duration=1000&dt=0.01");
    app.get(&long, &s.bridge)
        .expect_problem(422, "plan_too_large")
        .await;
    let res = app
        .get(&long, &s.clinician)
        .header("accept", "application/octet-stream")
        .expect_status(200)
        .await;
    assert_eq!(res.headers()["x-rows"], "100001");
}

#[tokio::test]
async fn limits_are_per_role_and_configurable() {
    let mut config = ServiceConfig::default();
    for setting in [
        "bridge.plan_samples=500",
        "clinician.plan_samples=1000",
        "clinician.ik_plan_samples=300",
        "clinician.learn_samples=300",
    ] {
        config.limits.set(setting).unwrap();
    }
    let app = spawn_app_with(config).await;
    let s = app.learned_setup("Configured").await;
    let plan = format!("{}/plan", s.task("drinking"));
    let ask = |url: String, key: &str| app.get(&url, key);
    // 600 samples: over the bridge's 500, under the clinician's 1000.
    ask(format!("{plan}?duration=6&dt=0.01"), &s.bridge)
        .expect_problem(422, "plan_too_large")
        .await;
    ask(format!("{plan}?duration=6&dt=0.01"), &s.clinician)
        .expect_status(200)
        .await;
    // 400 samples with inverse kinematics of each: over the clinician's 300.
    let ik = format!(
        "{plan}?space=cartesian&joint_setpoints=true&start_joints=0,0.3,0,-1.2,0,0.6,0&duration=4&dt=0.01"
    );
    ask(ik, &s.clinician)
        .expect_problem(422, "plan_too_large")
        .await;
    // A Cartesian plan's joint setpoints are solved whether the response gives them or not.
    let without = format!(
        "{plan}?space=cartesian&joint_setpoints=false&start_joints=0,0.3,0,-1.2,0,0.6,0&duration=4&dt=0.01"
    );
    ask(without, &s.clinician)
        .expect_problem(422, "plan_too_large")
        .await;
    // 100 samples asked (0.3 s at 3 ms), but too fast for the robot: slowed to the pace its
    // limits allow (over a second), it would be more than the clinician's 300.
    let fast =
        format!("{plan}?space=cartesian&start_joints=0,0.3,0,-1.2,0,0.6,0&duration=0.3&dt=0.003");
    let body = ask(fast.clone(), &s.clinician).expect_json(422).await;
    assert_eq!(body["code"], "plan_too_large", "{body}");
    assert!(
        body["detail"].as_str().unwrap().contains("Slowed"),
        "{body}"
    );
    ask(format!("{fast}&on_too_fast=refuse"), &s.clinician)
        .expect_problem(422, "plan_too_fast")
        .await;

    // The upload (two trials of 351 samples, two subtasks) was averaged onto 300 samples.
    let summary = app.json(&s.task("drinking"), &s.clinician).await;
    let learned: u64 = summary["subtasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|st| st["samples"].as_u64().unwrap())
        .sum();
    assert!(learned <= 300 && learned > 250, "{summary}");
    assert_eq!(summary["options"]["max_samples"], 300);
    // Asking for more samples than the limit is refused, naming it.
    let mut body = upload_json(1);
    body["options"] = json!({"samples": 200});
    app.post(
        &format!("{}/demonstrations", s.task("eating")),
        &s.clinician,
    )
    .json(&body)
    .expect_problem(422, "over_cost_limit")
    .await;
}

/// A trial of its first `n` samples (at 100 Hz) as one subtask.
fn short_upload(n: usize) -> Value {
    let (t, q) = trial(100.0, 0.0);
    json!({ "trials": [{ "t": &t[..n], "joints": &q[..n] }], "boundaries": [] })
}

#[tokio::test]
async fn a_learn_that_misses_its_threshold_is_refused_with_its_figures() {
    let (app, s) = spawn_clinic("Poor").await;
    let url = format!("{}/demonstrations", s.task("drinking"));
    // 35 subtasks of 10 or 11 samples each.
    let (t, q) = trial(100.0, 0.0);
    let many_boundaries: Vec<f64> = (1..35).map(|k| k as f64 * 0.1).collect();
    let cases = [
        ("10 samples", short_upload(10)),
        (
            "34 boundaries",
            json!({ "trials": [{ "t": t, "joints": q }], "boundaries": many_boundaries }),
        ),
    ];
    for (what, body) in &cases {
        let p = app
            .post(&url, &s.clinician)
            .json(body)
            .expect_json(422)
            .await;
        assert_eq!(p["code"], "fit_above_threshold", "{what}: {p}");
        assert_eq!(p["max_nde"], 0.05, "{what}");
        let dims = p["dimensions"].as_array().unwrap();
        assert!(!dims.is_empty(), "{what}");
        for d in dims {
            assert!(d["nde_max"].as_f64().unwrap() > 0.05, "{what}: {d}");
            assert!(d["name"].is_string() && d["kernels"].is_u64(), "{d}");
        }
    }
    assert_eq!(app.tasks(&s).await, json!([]), "a refused learn was stored");
    // Asked to keep it, the same upload is stored, with the figures that say how poor it is.
    let mut keep = short_upload(10);
    keep["options"] = json!({"keep_poor_fit": true});
    let summary = app
        .post(&url, &s.clinician)
        .json(&keep)
        .expect_json(201)
        .await;
    assert!(summary["subtasks"][0]["dimensions"]
        .as_array()
        .unwrap()
        .iter()
        .any(|d| d["nde_max"].as_f64().unwrap() > 0.05));
}
