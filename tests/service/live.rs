//! Live executions over HTTP, without a robot: what is refused before a bridge hears of one,
//! the update secret handed out once and given again to the bridge only, object updates
//! (roles, clinics, stale sequences, unknown objects, streamed and ended executions), and the
//! coupling constants as learning settings. (The robot tests run one end to end.)

use crate::support::{floats, spawn_clinic, upload_json, Expect, Setup, TestApp};
use dmp_planner::activities::{builtin, generate_demonstration, Scene, SyntheticConfig};
use serde_json::{json, Value};

const ROBOT: &str = "lwr-1";

/// Drinking from two generated trials with their own boundaries, learned with `coupling`.
fn drinking(scene: &Scene, coupling: Value) -> Value {
    let trials = generate_demonstration(
        &builtin("drinking").unwrap(),
        scene,
        2,
        1,
        &SyntheticConfig::default(),
    )
    .unwrap();
    let mut upload = dmp_planner::cli::adl::upload_json_per_trial(&trials);
    upload["options"] = json!({ "coupling": coupling });
    upload
}

async fn start_live(app: &TestApp, s: &Setup, body: Value) -> Value {
    app.post(&format!("{}/executions", s.task("drinking")), &s.clinician)
        .json(&body)
        .expect_json(201)
        .await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn live_executions_are_checked_and_their_objects_move_only_as_they_may() {
    let (app, s) = spawn_clinic("Live routes").await;
    let scene = Scene::default();
    let glass = scene.objects["glass"];
    let at = json!([glass.x, glass.y, glass.z]);
    let drinking_task = s.task("drinking");

    // Coupling constants that cannot work are refused with the upload, which stores nothing.
    app.post(&format!("{drinking_task}/demonstrations"), &s.clinician)
        .json(&drinking(&scene, json!({ "hold_force_n": 2.0 })))
        .expect_problem(422, "invalid_options")
        .await;
    app.get(&drinking_task, &s.clinician)
        .expect_problem(404, "unknown_task")
        .await;
    app.upload(
        &s,
        "drinking",
        &drinking(&scene, json!({ "hold_force_n": 25.0 })),
    )
    .await;
    app.upload(&s, "reach", &upload_json(2)).await;

    // What a live movement cannot be: a task that is no activity, joint goals or a duration.
    app.post(&format!("{}/executions", s.task("reach")), &s.clinician)
        .json(&json!({ "robot": ROBOT, "mode": "live" }))
        .expect_problem(422, "live_unavailable")
        .await;
    for extra in [
        json!({ "duration": 9.0 }),
        json!({ "goal": [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0] }),
    ] {
        let mut body = json!({ "robot": ROBOT, "mode": "live" });
        body.as_object_mut()
            .unwrap()
            .extend(extra.as_object().unwrap().clone());
        app.post(&format!("{drinking_task}/executions"), &s.clinician)
            .json(&body)
            .expect_problem(422, "live_unavailable")
            .await;
    }
    app.post(&format!("{drinking_task}/executions"), &s.clinician)
        .json(&json!({ "robot": ROBOT, "mode": "dancing" }))
        .expect_problem(400, "malformed_json")
        .await;
    let work = app
        .json(&format!("/v1/robots/{ROBOT}/work"), &s.bridge)
        .await;
    assert_eq!(
        work["executions"],
        json!([]),
        "a refused execution was queued"
    );

    // A live execution: its secret once, in the 201; the bridge gets the same one, the
    // program, the patient's coupling constants and the objects where they stand.
    let exec = start_live(
        &app,
        &s,
        json!({ "robot": ROBOT, "mode": "live", "objects": { "glass": at } }),
    )
    .await;
    let id = exec["id"].as_str().unwrap().to_string();
    let key = exec["update_key"].as_str().unwrap().to_string();
    assert!(
        key.len() == 64 && key.chars().all(|c| c.is_ascii_hexdigit()),
        "{key}"
    );
    let path = format!("{drinking_task}/executions/{id}");
    let shown = app.json(&path, &s.clinician).await;
    assert!(shown.get("update_key").is_none(), "{shown}");
    let listed = app
        .json(&format!("{drinking_task}/executions"), &s.clinician)
        .await;
    assert!(
        !listed.to_string().contains(&key),
        "the list shows the secret"
    );
    let live_path = format!("/v1/robots/{ROBOT}/executions/{id}/live");
    app.get(&live_path, &s.clinician)
        .expect_problem(403, "forbidden")
        .await;
    app.get(&format!("/v1/robots/lwr-2/executions/{id}/live"), &s.bridge)
        .expect_problem(404, "unknown_execution")
        .await;
    let start = app.json(&live_path, &s.bridge).await;
    assert_eq!(start["update_key"], key.as_str());
    assert_eq!(start["coupling"]["hold_force_n"], 25.0);
    assert_eq!(
        start["coupling"]["force_threshold_n"], 5.0,
        "defaults for the rest"
    );
    assert_eq!(start["program"]["version"], 1);
    assert_eq!(start["program"]["subtasks"].as_array().unwrap().len(), 4);
    assert_eq!(start["objects"]["glass"], at);
    assert_eq!(start["objects_sequence"], 0);
    // Another execution's secret is another.
    let second = start_live(
        &app,
        &s,
        json!({ "robot": "lwr-2", "mode": "live", "objects": { "glass": at } }),
    )
    .await;
    assert_ne!(second["update_key"], key.as_str());

    // Object updates: checked, numbered, stored, listed for the bridge.
    let objects = format!("{path}/objects");
    let moved = json!([glass.x, glass.y + 0.1, glass.z]);
    for (body, code) in [
        (json!({ "objects": { "plate": moved } }), "invalid_objects"),
        (
            json!({ "objects": { "glass": [0.5, 0.1] } }),
            "invalid_objects",
        ),
        (
            json!({ "objects": { "glass": [500.0, 100.0, 0.0] } }),
            "invalid_objects",
        ),
        (json!({ "objects": {} }), "invalid_objects"),
    ] {
        app.post(&objects, &s.clinician)
            .json(&body)
            .expect_problem(422, code)
            .await;
    }
    let updated = app
        .post(&objects, &s.bridge)
        .json(&json!({ "objects": { "glass": moved }, "sequence": 1000 }))
        .expect_json(200)
        .await;
    assert_eq!(updated["objects"]["glass"]["sequence"], 1000, "{updated}");
    assert_eq!(updated["objects"]["glass"]["position"], moved);
    for stale in [1000, 999] {
        app.post(&objects, &s.clinician)
            .json(&json!({ "objects": { "glass": at }, "sequence": stale }))
            .expect_problem(409, "conflict")
            .await;
    }
    let newer = app
        .post(&objects, &s.clinician)
        .json(&json!({ "objects": { "glass": moved } }))
        .expect_json(200)
        .await;
    let sequence = newer["objects"]["glass"]["sequence"].as_u64().unwrap();
    assert!(sequence > 1000, "{newer}");
    let start = app.json(&live_path, &s.bridge).await;
    assert_eq!(start["objects"]["glass"], moved);
    assert_eq!(start["objects_sequence"], sequence);
    let work = app
        .json(&format!("/v1/robots/{ROBOT}/work"), &s.bridge)
        .await;
    assert_eq!(work["executions"][0]["objects"]["glass"]["position"], moved);

    // Another clinic sees none of it.
    let other = app.clinic_setup("Elsewhere").await;
    app.post(&objects, &other.clinician)
        .json(&json!({ "objects": { "glass": at } }))
        .expect_problem(404, "unknown_patient")
        .await;
    app.get(&live_path, &other.bridge)
        .expect_problem(404, "unknown_execution")
        .await;

    // A streamed execution does not follow moved objects; an ended one moves nothing.
    let streamed = start_live(&app, &s, json!({ "robot": "lwr-3" })).await;
    let streamed_path = format!(
        "{drinking_task}/executions/{}",
        streamed["id"].as_str().unwrap()
    );
    assert!(streamed.get("update_key").is_none(), "{streamed}");
    app.post(&format!("{streamed_path}/objects"), &s.clinician)
        .json(&json!({ "objects": { "glass": moved } }))
        .expect_problem(409, "conflict")
        .await;
    app.get(
        &format!(
            "/v1/robots/lwr-3/executions/{}/live",
            streamed["id"].as_str().unwrap()
        ),
        &s.bridge,
    )
    .expect_problem(409, "conflict")
    .await;
    app.post(&format!("{path}/cancel"), &s.clinician)
        .expect_status(200)
        .await;
    app.post(&objects, &s.clinician)
        .json(&json!({ "objects": { "glass": at } }))
        .expect_problem(409, "conflict")
        .await;
    app.get(&live_path, &s.bridge)
        .expect_problem(409, "conflict")
        .await;
    let ended = app.json(&path, &s.clinician).await;
    assert_eq!(ended["state"], "cancelled");
    assert_eq!(ended["objects"]["glass"]["sequence"], sequence, "{ended}");
}

/// A demonstration faster than the robot may move runs live at the pace the plan endpoint
/// gives it: each live subtask lasts what the same request's plan makes it last.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_live_movement_keeps_the_pace_of_the_plan() {
    let (app, s) = spawn_clinic("Live pace").await;
    let scene = Scene::default();
    let glass = scene.objects["glass"];
    let mut upload = drinking(&scene, json!({}));
    // Three times as fast as demonstrated (every third sample, so still at 1 kHz): beyond
    // the joints' velocity limits.
    for trial in upload["trials"].as_array_mut().unwrap() {
        for column in ["t", "joints"] {
            let thinned: Vec<Value> = trial[column]
                .as_array()
                .unwrap()
                .iter()
                .step_by(3)
                .cloned()
                .collect();
            trial[column] = json!(thinned);
        }
        for t in trial["t"].as_array_mut().unwrap() {
            *t = json!(t.as_f64().unwrap() / 3.0);
        }
    }
    for lists in upload["boundaries"].as_array_mut().unwrap() {
        for b in lists.as_array_mut().unwrap() {
            *b = json!(b.as_f64().unwrap() / 3.0);
        }
    }
    app.upload(&s, "drinking", &upload).await;
    let objects = json!({ "glass": [glass.x, glass.y, glass.z] });
    let plan = app
        .post(&format!("{}/plan", s.task("drinking")), &s.bridge)
        .json(&json!({ "objects": objects }))
        .expect_json(200)
        .await;
    let scales = floats(&plan["time_scale"]);
    assert!(scales.iter().any(|k| *k > 1.2), "not slowed: {scales:?}");
    let times = floats(&plan["times"]);
    let mut starts: Vec<usize> = plan["subtask_starts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| k.as_u64().unwrap() as usize)
        .collect();
    starts.push(times.len() - 1);
    let exec = start_live(
        &app,
        &s,
        json!({ "robot": ROBOT, "mode": "live", "objects": objects }),
    )
    .await;
    let live = app
        .json(
            &format!(
                "/v1/robots/{ROBOT}/executions/{}/live",
                exec["id"].as_str().unwrap()
            ),
            &s.bridge,
        )
        .await;
    let dt = times[1] - times[0];
    for (i, sub) in live["program"]["subtasks"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
    {
        let planned = times[starts[i + 1]] - times[starts[i]];
        let lasts = sub["duration"].as_f64().unwrap();
        assert!(
            (lasts - planned).abs() <= 2.0 * dt,
            "subtask {i}: live {lasts} s, planned {planned} s (time scales {scales:?})"
        );
    }
}
