//! What one request may cost: per-role limits on plans (fewer samples when every one is solved
//! by inverse kinematics) and on the samples a learn fits; and a learn that misses its own
//! error threshold is refused with its figures unless the upload asks to keep it.

use crate::support::{problem, spawn_app, spawn_app_with, trial, upload_json};
use dmp_planner::ServiceConfig;
use serde_json::{json, Value};

#[tokio::test]
async fn default_limits_refuse_the_plans_that_cost_seconds() {
    let app = spawn_app().await;
    let s = app.learned_setup("Costly").await;
    let plan = format!("/v1/patients/{}/tasks/drinking/plan", s.patient);
    let start = "0,0.3,0,-1.2,0,0.6,0";
    // 200,000 samples solved one by one by inverse kinematics: refused to either role.
    for key in [&s.bridge, &s.clinician] {
        let res = app
            .get(
                &format!("{plan}?space=cartesian&joint_setpoints=true&start_joints={start}&duration=2000&dt=0.01"),
                key,
            )
            .send()
            .await
            .unwrap();
        assert_eq!(problem(res, 422).await, "plan_too_large");
    }
    // 100,000 plain samples: the bridge's limit is 60,000, the clinician's 200,000.
    let long = format!("{plan}?duration=1000&dt=0.01");
    let res = app.get(&long, &s.bridge).send().await.unwrap();
    assert_eq!(problem(res, 422).await, "plan_too_large");
    let res = app
        .get(&long, &s.clinician)
        .header("accept", "application/octet-stream")
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 200);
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
    let plan = format!("/v1/patients/{}/tasks/drinking/plan", s.patient);
    let ask = |url: String, key: &str| app.get(&url, key).send();
    // 600 samples: over the bridge's 500, under the clinician's 1000.
    let res = ask(format!("{plan}?duration=6&dt=0.01"), &s.bridge)
        .await
        .unwrap();
    assert_eq!(problem(res, 422).await, "plan_too_large");
    let res = ask(format!("{plan}?duration=6&dt=0.01"), &s.clinician)
        .await
        .unwrap();
    assert_eq!(res.status(), 200);
    // 400 samples with inverse kinematics of each: over the clinician's 300.
    let ik = format!(
        "{plan}?space=cartesian&joint_setpoints=true&start_joints=0,0.3,0,-1.2,0,0.6,0&duration=4&dt=0.01"
    );
    let res = ask(ik, &s.clinician).await.unwrap();
    assert_eq!(problem(res, 422).await, "plan_too_large");
    // A Cartesian plan's joint setpoints are solved whether the response gives them or not.
    let without = format!(
        "{plan}?space=cartesian&joint_setpoints=false&start_joints=0,0.3,0,-1.2,0,0.6,0&duration=4&dt=0.01"
    );
    let res = ask(without, &s.clinician).await.unwrap();
    assert_eq!(problem(res, 422).await, "plan_too_large");
    // 100 samples asked (0.3 s at 3 ms), but too fast for the robot: slowed to the pace its
    // limits allow (over a second), it would be more than the clinician's 300.
    let fast =
        format!("{plan}?space=cartesian&start_joints=0,0.3,0,-1.2,0,0.6,0&duration=0.3&dt=0.003");
    let res = ask(fast.clone(), &s.clinician).await.unwrap();
    let body: Value = res.json().await.unwrap();
    assert_eq!(body["code"], "plan_too_large", "{body}");
    assert!(
        body["detail"].as_str().unwrap().contains("Slowed"),
        "{body}"
    );
    let res = ask(format!("{fast}&on_too_fast=refuse"), &s.clinician)
        .await
        .unwrap();
    assert_eq!(problem(res, 422).await, "plan_too_fast");

    // The upload (two trials of 351 samples, two subtasks) was averaged onto 300 samples.
    let summary: Value = app
        .get(
            &format!("/v1/patients/{}/tasks/drinking", s.patient),
            &s.clinician,
        )
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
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
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/eating/demonstrations", s.patient),
            &s.clinician,
        )
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 422).await, "over_cost_limit");
}

/// A trial of its first `n` samples (at 100 Hz) as one subtask.
fn short_upload(n: usize) -> Value {
    let (t, q) = trial(100.0, 0.0);
    json!({ "trials": [{ "t": &t[..n], "joints": &q[..n] }], "boundaries": [] })
}

#[tokio::test]
async fn a_learn_that_misses_its_threshold_is_refused_with_its_figures() {
    let app = spawn_app().await;
    let s = app.clinic_setup("Poor").await;
    let url = format!("/v1/patients/{}/tasks/drinking/demonstrations", s.patient);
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
        let res = app
            .post(&url, &s.clinician)
            .json(body)
            .send()
            .await
            .unwrap();
        assert_eq!(res.status(), 422, "{what}");
        let p: Value = res.json().await.unwrap();
        assert_eq!(p["code"], "fit_above_threshold", "{what}: {p}");
        assert_eq!(p["max_nde"], 0.05, "{what}");
        let dims = p["dimensions"].as_array().unwrap();
        assert!(!dims.is_empty(), "{what}");
        for d in dims {
            assert!(d["nde_max"].as_f64().unwrap() > 0.05, "{what}: {d}");
            assert!(d["name"].is_string() && d["kernels"].is_u64(), "{d}");
        }
    }
    let tasks = app
        .json(&format!("/v1/patients/{}/tasks", s.patient), &s.clinician)
        .await;
    assert_eq!(tasks["tasks"], json!([]), "a refused learn was stored");
    // Asked to keep it, the same upload is stored, with the figures that say how poor it is.
    let mut keep = short_upload(10);
    keep["options"] = json!({"keep_poor_fit": true});
    let res = app
        .post(&url, &s.clinician)
        .json(&keep)
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201);
    let summary: Value = res.json().await.unwrap();
    assert!(summary["subtasks"][0]["dimensions"]
        .as_array()
        .unwrap()
        .iter()
        .any(|d| d["nde_max"].as_f64().unwrap() > 0.05));
}
