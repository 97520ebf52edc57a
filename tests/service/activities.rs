//! Activities over HTTP: generated drinking, eating and pouring demonstrations (5 trials each,
//! 1 kHz, with the objects' positions) uploaded, planned for every position of the 5 x 5 grid,
//! the generalisation check, the lookup of the nearest recorded set, refusals, and the clinic's
//! own activity definitions with their roles.

use crate::support::{problem, spawn_app, Setup, TestApp};
use dmp_planner::activities::{builtin, generate_demonstration, Grid, Scene, SyntheticConfig};
use dmp_planner::cli::adl::upload_json;
use nalgebra::Vector3;
use serde_json::{json, Value};

const REFUSALS: [&str; 4] = [
    "object_unreachable",
    "path_unreachable",
    "plan_outside_joint_limits",
    "plan_too_fast",
];

fn demonstration(activity: &str, scene: &Scene, seed: u64) -> Value {
    let cfg = SyntheticConfig::default();
    let trials = generate_demonstration(&builtin(activity).unwrap(), scene, 5, seed, &cfg)
        .expect("the scene is reachable");
    upload_json(&trials)
}

async fn upload(app: &TestApp, s: &Setup, task: &str, body: &Value) -> Value {
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/{task}/demonstrations", s.patient),
            &s.clinician,
        )
        .json(body)
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    res.json().await.unwrap()
}

async fn plan(app: &TestApp, s: &Setup, task: &str, body: &Value) -> reqwest::Response {
    app.post(
        &format!("/v1/patients/{}/tasks/{task}/plan", s.patient),
        &s.bridge,
    )
    .json(body)
    .send()
    .await
    .unwrap()
}

/// `request` planned again at the feasible duration `refusal` names, if it names one.
async fn replan_at_feasible_duration(
    app: &TestApp,
    s: &Setup,
    task: &str,
    request: &Value,
    refusal: &Value,
) -> Option<(u16, Value)> {
    let feasible = refusal["feasible_duration_s"].as_f64()?;
    let mut slower = request.clone();
    slower["duration"] = json!(feasible);
    let res = plan(app, s, task, &slower).await;
    Some((res.status().as_u16(), res.json().await.unwrap()))
}

fn xyz(v: &Value) -> Vector3<f64> {
    Vector3::new(
        v[0].as_f64().unwrap(),
        v[1].as_f64().unwrap(),
        v[2].as_f64().unwrap(),
    )
}

/// A refusal's problem body names the subtask, what is exceeded and by how much.
fn assert_refusal(body: &Value) {
    let code = body["code"].as_str().unwrap();
    assert!(REFUSALS.contains(&code), "{body}");
    assert!(body["subtask"].as_u64().is_some(), "{body}");
    assert!(!body["subtask_name"].as_str().unwrap().is_empty(), "{body}");
    assert!(body["excess"].as_f64().unwrap() >= 0.0, "{body}");
    match code {
        "plan_outside_joint_limits" | "plan_too_fast" => {
            let j = body["joint"].as_u64().unwrap();
            assert!((1..=7).contains(&j), "{body}");
        }
        "object_unreachable" => assert!(body["object"].is_string(), "{body}"),
        _ => {}
    }
}

async fn check(app: &TestApp, s: &Setup, activity: &str, body: &Value) -> Value {
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/{activity}/generalisation", s.patient),
            &s.clinician,
        )
        .json(body)
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 200);
    res.json().await.unwrap()
}

/// Every successful position meets every criterion, subtask by subtask.
fn assert_successes_meet_the_criteria(report: &Value, n_sub: usize) {
    let results = report["results"].as_array().unwrap();
    let succeeded = results.iter().filter(|r| r["success"] == true).count();
    assert_eq!(report["succeeded"].as_u64().unwrap() as usize, succeeded);
    for r in results.iter().filter(|r| r["success"] == true) {
        assert!(r["position_error_m"].as_f64().unwrap() <= 0.01);
        assert!(r["orientation_error_deg"].as_f64().unwrap() <= 5.0);
        assert!(r["speed_correlation"].as_f64().unwrap() >= 0.9);
        assert!(r["velocity_ratio"].as_f64().unwrap() <= 1.0);
        assert!(r["joint_margin_deg"].as_f64().unwrap() >= 0.0);
        for key in ["subtask_correlations", "subtask_position_errors_m"] {
            assert_eq!(r[key].as_array().unwrap().len(), n_sub, "{key}");
        }
        let per_subtask = r["subtask_correlations"].as_array().unwrap();
        assert!(per_subtask.iter().all(|c| c.as_f64().unwrap() >= 0.9));
    }
}

#[tokio::test]
async fn every_grid_position_succeeds_for_every_activity_and_the_check_agrees_with_the_plans() {
    let app = spawn_app().await;
    let s = app.clinic_setup("Clinic ADL").await;
    let scene = Scene::default();
    for (activity, object) in [
        ("drinking", "glass"),
        ("eating", "plate"),
        ("pouring", "bottle"),
    ] {
        let summary = upload(&app, &s, activity, &demonstration(activity, &scene, 1)).await;
        let n_sub = builtin(activity).unwrap().subtasks.len();
        assert_eq!(summary["subtasks"].as_array().unwrap().len(), n_sub);
        let recorded = scene.objects[object];
        // The check, with its defaults: Cartesian plans through their joint setpoints, the
        // similarity generalisation, the paper's 5 x 5 grid.
        let report = check(&app, &s, activity, &json!({})).await;
        assert_eq!(report["space"], "cartesian");
        assert_eq!(report["generalisation"], "similarity");
        assert_eq!(report["positions"], 24);
        assert_eq!(report["moved_objects"], json!([object]));
        assert_successes_meet_the_criteria(&report, n_sub);
        let results = report["results"].as_array().unwrap();
        // Every position succeeds.
        let failed: Vec<&Value> = results.iter().filter(|r| r["success"] != true).collect();
        assert!(failed.is_empty(), "{activity}: {failed:#?}");
        assert_eq!(report["succeeded"], 24, "{activity}");
        assert_eq!(report["success_rate"], 1.0, "{activity}");
        // Paths by the robot are bent out of the elbow's inner limit, by at most 6 cm.
        let bends: Vec<f64> = results
            .iter()
            .map(|r| r["path_bend_m"].as_f64().unwrap())
            .collect();
        assert!(bends.iter().all(|b| (0.0..=0.06).contains(b)), "{bends:?}");
        // Each position planned on its own: the same answer; a plan has moved goals and names
        // the recorded set.
        for (d, r) in Grid::default().displacements().into_iter().zip(results) {
            let at = recorded + d;
            let duration = r["duration_s"].as_f64();
            let mut body = json!({
                "objects": { object: [at.x, at.y, at.z] },
                "space": "cartesian",
                "joint_setpoints": true,
            });
            if let Some(t) = duration {
                body["duration"] = json!(t);
            }
            let res = plan(&app, &s, activity, &body).await;
            assert_eq!(res.status(), 200, "{activity} at {d:?}");
            let body: Value = res.json().await.unwrap();
            assert_eq!(body["path_bend_m"], r["path_bend_m"], "{activity} at {d:?}");
            let sel = &body["selection"];
            assert_eq!(sel["demonstration_id"], summary["demonstration_id"]);
            assert!((sel["distance_m"].as_f64().unwrap() - d.norm()).abs() < 1e-9);
            let subtasks = body["activity"]["subtasks"].as_array().unwrap();
            assert_eq!(subtasks.len(), n_sub);
            for st in subtasks {
                assert_eq!(st["moved"], st["object"].is_string(), "{st}");
            }
            assert_eq!(body["subtask_starts"].as_array().unwrap().len(), n_sub);
            assert_eq!(
                body["activity"]["generalisation"], "similarity",
                "{activity}"
            );
            assert!(body["setpoints"]["position"].is_array(), "{activity}");
        }
        // The other ways stay available and are reported; none does better at any activity.
        for (space, way) in [
            ("cartesian", "offset"),
            ("cartesian", "paper"),
            ("joint", "similarity"),
        ] {
            let other = check(
                &app,
                &s,
                activity,
                &json!({ "space": space, "generalisation": way }),
            )
            .await;
            assert_eq!(other["generalisation"], way);
            assert_eq!(other["space"], space);
            assert_successes_meet_the_criteria(&other, n_sub);
            for r in other["results"].as_array().unwrap() {
                if let Some(refused) = r["refused"].as_str() {
                    let code = refused.split(':').next().unwrap();
                    assert!(REFUSALS.contains(&code), "{refused}");
                }
            }
            assert!(
                other["succeeded"].as_u64() <= report["succeeded"].as_u64(),
                "{activity}: {space} {way} {}",
                other["succeeded"]
            );
        }
    }
}

/// A joint plan for moved objects: its goals are the inverse kinematics of the moved targets,
/// and it is a plan or a refusal with reasons at every grid position.
#[tokio::test]
async fn joint_plans_for_moved_objects_are_planned_or_refused_with_reasons() {
    let app = spawn_app().await;
    let s = app.clinic_setup("Clinic joint ADL").await;
    let scene = Scene::default();
    upload(&app, &s, "drinking", &demonstration("drinking", &scene, 2)).await;
    let recorded = scene.objects["glass"];
    let mut planned = 0;
    for d in Grid::default().displacements() {
        let at = recorded + d;
        let request = json!({ "objects": { "glass": [at.x, at.y, at.z] } });
        let res = plan(&app, &s, "drinking", &request).await;
        let status = res.status().as_u16();
        let mut body: Value = res.json().await.unwrap();
        if status == 422 {
            assert_refusal(&body);
            // Only too fast: the duration the refusal names plans, or is refused for another
            // reason.
            let Some((status, slower)) =
                replan_at_feasible_duration(&app, &s, "drinking", &request, &body).await
            else {
                continue;
            };
            body = slower;
            if status == 422 {
                assert_refusal(&body);
                assert_ne!(body["code"], "plan_too_fast", "{body}");
                continue;
            }
        }
        assert_eq!(body["space"], "joint", "{body}");
        assert_eq!(body["activity"]["generalisation"], "similarity");
        planned += 1;
    }
    assert!(planned > 0);
}

#[tokio::test]
async fn the_nearest_recorded_set_is_used_and_named() {
    let app = spawn_app().await;
    let s = app.clinic_setup("Clinic lookup").await;
    let scene = Scene::default();
    let by = Vector3::new(-0.1, 0.0, 0.0);
    let first = upload(&app, &s, "drinking", &demonstration("drinking", &scene, 1)).await;
    let moved = scene.displaced(&["glass"], by);
    let second = upload(&app, &s, "drinking", &demonstration("drinking", &moved, 7)).await;
    for (near, expected) in [
        (scene.objects["glass"], &first),
        (moved.objects["glass"], &second),
    ] {
        let at = near + Vector3::new(0.01, -0.01, 0.0);
        let request = json!({ "objects": { "glass": [at.x, at.y, at.z] } });
        let res = plan(&app, &s, "drinking", &request).await;
        let status = res.status().as_u16();
        let mut body: Value = res.json().await.unwrap();
        if status == 422 && body["code"] == "plan_too_fast" {
            // At the demonstrated pace the robot's velocity limits may bind; the lookup is the
            // same at the feasible duration.
            if let Some((_, slower)) =
                replan_at_feasible_duration(&app, &s, "drinking", &request, &body).await
            {
                body = slower;
            }
        }
        let sel = if body["selection"].is_object() {
            body["selection"].clone()
        } else {
            panic!("near a recorded position the plan is made: {body}");
        };
        assert_eq!(sel["demonstration_id"], expected["demonstration_id"]);
        assert_eq!(sel["candidates"], 2);
        assert!(
            (xyz(&sel["recorded_objects"]["glass"]) - (at - Vector3::new(0.01, -0.01, 0.0))).norm()
                < 1e-12
        );
    }
    // Without objects the newest demonstration plans, as for any task.
    let res = plan(&app, &s, "drinking", &json!({})).await;
    assert_eq!(res.status(), 200);
    let body: Value = res.json().await.unwrap();
    assert_eq!(
        body["selection"]["demonstration_id"],
        second["demonstration_id"]
    );
}

#[tokio::test]
async fn refusals_say_which_subtask_which_joint_by_how_much_and_what_duration_would_do() {
    let app = spawn_app().await;
    let s = app.clinic_setup("Clinic refusals").await;
    let scene = Scene::default();
    upload(&app, &s, "drinking", &demonstration("drinking", &scene, 1)).await;
    // A glass out of reach.
    let res = plan(
        &app,
        &s,
        "drinking",
        &json!({ "objects": { "glass": [1.5, 0.0, -0.24] } }),
    )
    .await;
    assert_eq!(res.status(), 422);
    let body: Value = res.json().await.unwrap();
    assert_eq!(body["code"], "object_unreachable", "{body}");
    assert_eq!(body["subtask"], 0);
    assert_eq!(body["subtask_name"], "reach the glass");
    assert_eq!(body["object"], "glass");
    assert!(body["excess"].as_f64().unwrap() > 0.3, "{body}");
    assert_eq!(body["excess_unit"], "m");
    // Far too fast: refused with the joint, its excess and a feasible duration, which plans.
    let g = scene.objects["glass"];
    let res = plan(
        &app,
        &s,
        "drinking",
        &json!({ "objects": { "glass": [g.x, g.y, g.z] }, "duration": 1.0 }),
    )
    .await;
    assert_eq!(res.status(), 422);
    let body: Value = res.json().await.unwrap();
    assert_eq!(body["code"], "plan_too_fast", "{body}");
    assert_refusal(&body);
    assert_eq!(body["excess_unit"], "deg/s");
    assert!(body["excess"].as_f64().unwrap() > 0.0);
    let feasible = body["feasible_duration_s"].as_f64().unwrap();
    assert!(feasible > 1.0, "{body}");
    let res = plan(
        &app,
        &s,
        "drinking",
        &json!({ "objects": { "glass": [g.x, g.y, g.z] }, "duration": feasible }),
    )
    .await;
    assert_eq!(res.status(), 200, "{}", res.text().await.unwrap());
    // Malformed object positions are a 422 with a stable code; objects with goals are refused.
    let res = plan(
        &app,
        &s,
        "drinking",
        &json!({ "objects": { "glass": [0.5, 0.0] } }),
    )
    .await;
    assert_eq!(problem(res, 422).await, "invalid_objects");
    let res = plan(
        &app,
        &s,
        "drinking",
        &json!({ "objects": { "plate": [0.5, 0.0, -0.28] } }),
    )
    .await;
    assert_eq!(problem(res, 422).await, "invalid_objects");
    // A task uploaded without objects has no goals to move.
    let plain = json!({ "trials": demonstration("drinking", &scene, 3)["trials"] });
    upload(&app, &s, "plain", &plain).await;
    let res = plan(
        &app,
        &s,
        "plain",
        &json!({ "objects": { "glass": [0.5, 0.0, -0.24] } }),
    )
    .await;
    assert_eq!(problem(res, 422).await, "not_an_activity");
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/plain/generalisation", s.patient),
            &s.clinician,
        )
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 422).await, "not_an_activity");
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/drinking/generalisation", s.patient),
            &s.clinician,
        )
        .json(&json!({ "grid": { "size": 4 } }))
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 422).await, "invalid_grid");
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/drinking/generalisation", s.patient),
            &s.clinician,
        )
        .json(&json!({ "dt": 5.0 }))
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 422).await, "invalid_plan_request");
    // The check is the clinician's; another clinic's patient is not found.
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/drinking/generalisation", s.patient),
            &s.bridge,
        )
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 403).await, "forbidden");
    let other = app.clinic_setup("Clinic other").await;
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/drinking/generalisation", s.patient),
            &other.clinician,
        )
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 404).await, "unknown_patient");
}

#[tokio::test]
async fn clinics_define_their_own_activities() {
    let app = spawn_app().await;
    let s = app.clinic_setup("Clinic defs").await;
    let wiping = json!({ "subtasks": [
        { "name": "reach the sponge", "goal": { "kind": "object", "object": "sponge" } },
        { "name": "wipe", "goal": { "kind": "fixed", "place": "table edge" } },
        { "name": "return to rest", "goal": { "kind": "fixed", "place": "rest" } }
    ] });
    let put = |key: &str, name: &str, body: &Value| {
        app.client
            .put(app.url(&format!("/v1/activities/{name}")))
            .bearer_auth(key)
            .json(body)
            .send()
    };
    let res = put(&s.clinician, "wiping", &wiping).await.unwrap();
    assert_eq!(res.status(), 201);
    let a: Value = res.json().await.unwrap();
    assert_eq!(a["builtin"], false);
    assert_eq!(a["objects"], json!(["sponge"]));
    let res = put(&s.clinician, "wiping", &wiping).await.unwrap();
    assert_eq!(res.status(), 200);
    let res = put(&s.clinician, "drinking", &wiping).await.unwrap();
    assert_eq!(problem(res, 409).await, "conflict");
    let res = put(&s.clinician, "empty", &json!({ "subtasks": [] }))
        .await
        .unwrap();
    assert_eq!(problem(res, 422).await, "invalid_activity");
    let res = put(&s.clinician, "odd", &json!({ "steps": [] }))
        .await
        .unwrap();
    assert_eq!(problem(res, 400).await, "malformed_json");
    let res = put(&s.bridge, "wiping", &wiping).await.unwrap();
    assert_eq!(problem(res, 403).await, "forbidden");

    let list: Value = app
        .get("/v1/activities", &s.clinician)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let names: Vec<&str> = list["activities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["drinking", "eating", "pouring", "wiping"]);
    let drinking: Value = app
        .get("/v1/activities/drinking", &s.clinician)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(drinking["subtasks"].as_array().unwrap().len(), 4);
    assert_eq!(drinking["builtin"], true);
    // Another clinic does not see it.
    let other = app.clinic_setup("Clinic other").await;
    let res = app
        .get("/v1/activities/wiping", &other.clinician)
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 404).await, "unknown_activity");
    // A demonstration of the clinic's activity binds to it: its object must be given, and
    // the number of subtasks must match the segmentation.
    let scene = Scene::default();
    let mut demo = demonstration("drinking", &scene, 1);
    demo["objects"] = json!({ "sponge": [0.5, 0.0, -0.24] });
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/wiping/demonstrations", s.patient),
            &s.clinician,
        )
        .json(&demo)
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 422).await, "invalid_boundaries");
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/stirring/demonstrations", s.patient),
            &s.clinician,
        )
        .json(&demo)
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 422).await, "not_an_activity");
    // Nothing was stored by the refused uploads.
    let res = app
        .get(
            &format!("/v1/patients/{}/tasks/wiping", s.patient),
            &s.clinician,
        )
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 404).await, "unknown_task");
}

/// Boundaries may be one list per trial (JSON, CSV with a `trial` column, relearning), the
/// single list of before still works, and what each trial was cut at is in the summary.
#[tokio::test]
async fn boundaries_per_trial_over_http() {
    let app = spawn_app().await;
    let s = app.clinic_setup("Clinic per trial").await;
    let scene = Scene::default();
    let cfg = SyntheticConfig::default();
    let trials = generate_demonstration(&builtin("drinking").unwrap(), &scene, 3, 4, &cfg).unwrap();
    let lists: Vec<Vec<f64>> = trials.iter().map(|t| t.boundaries.clone()).collect();
    let mut body = upload_json(&trials);
    body["boundaries"] = json!(lists);
    let summary = upload(&app, &s, "drinking", &body).await;
    assert_eq!(summary["options"]["boundaries"], json!(lists));
    // Where each trial was cut: per trial, per subtask, [start, end] s from its first sample.
    let segments = summary["options"]["segments"].as_array().unwrap();
    assert_eq!(segments.len(), 3);
    for (seg, (list, t)) in segments.iter().zip(lists.iter().zip(&trials)) {
        let seg = seg.as_array().unwrap();
        assert_eq!(seg.len(), 4);
        for (k, b) in list.iter().enumerate() {
            let end = seg[k][1].as_f64().unwrap();
            assert!((end - b).abs() <= 1e-3 + 1e-9, "{end} vs {b}");
            assert_eq!(seg[k][1], seg[k + 1][0]);
        }
        let last = seg[3][1].as_f64().unwrap();
        assert!((last - t.times[t.times.len() - 1]).abs() < 1e-9);
    }
    // Relearned with one list for all (the first form), then with lists per trial again.
    let relearn = |b: Value| {
        app.post(
            &format!("/v1/patients/{}/tasks/drinking/relearn", s.patient),
            &s.clinician,
        )
        .json(&json!({ "boundaries": b }))
        .send()
    };
    let shared: Vec<f64> = (0..3)
        .map(|k| lists.iter().map(|l| l[k]).sum::<f64>() / 3.0)
        .collect();
    let res = relearn(json!(shared)).await.unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    let res = relearn(json!([lists[0], lists[1]])).await.unwrap();
    assert_eq!(problem(res, 422).await, "invalid_boundaries");
    let res = relearn(json!(lists)).await.unwrap();
    assert_eq!(res.status(), 201);
    // CSV: the trials in a `trial` column, their lists separated by ';'.
    let mut csv = String::from("trial,t,j1,j2,j3,j4,j5,j6,j7\n");
    for (i, t) in trials.iter().enumerate().take(2) {
        for (time, q) in t.times.iter().zip(&t.joints) {
            csv.push_str(&format!("{i},{time}"));
            for v in q {
                csv.push_str(&format!(",{v}"));
            }
            csv.push('\n');
        }
    }
    let query: Vec<String> = lists[..2]
        .iter()
        .map(|l| {
            l.iter()
                .map(|b| b.to_string())
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect();
    let res = app
        .post(
            &format!(
                "/v1/patients/{}/tasks/plain/demonstrations?spaces=joint&boundaries={}",
                s.patient,
                query.join(";")
            ),
            &s.clinician,
        )
        .header("content-type", "text/csv")
        .body(csv)
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    let plain: Value = res.json().await.unwrap();
    assert_eq!(plain["options"]["boundaries"], json!(lists[..2]));
    assert_eq!(plain["subtasks"].as_array().unwrap().len(), 4);
}
