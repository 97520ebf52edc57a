//! The whole life of a patient's data: create, upload, summary, plan, relearn, export, erase.
//! One test per stage, each on its own server, so that the first failure does not hide the
//! rest.

use crate::support::{
    f32_rows, spawn_clinic, strings_of, trial_csv, upload_json, Expect, Setup, TestApp,
};
use serde_json::{json, Value};

/// A new start and goal for the patient's drinking, inside the joint limits.
const START: [f64; 7] = [0.05, 0.35, 0.02, -1.1, 0.05, 0.55, 0.05];
const GOAL: [f64; 7] = [0.1, 0.25, 0.05, -1.25, -0.05, 0.65, -0.05];

/// A server with a clinic whose patient's `drinking` is learned from five trials; the upload's
/// answer (the learned summary) with it.
async fn uploaded(clinic: &str) -> (TestApp, Setup, String, Value) {
    let (app, s) = spawn_clinic(clinic).await;
    let base = s.task("drinking");
    let created = app
        .post_json(
            &format!("{base}/demonstrations"),
            &s.clinician,
            &upload_json(5),
            201,
        )
        .await;
    (app, s, base, created)
}

/// Relearns `base` with 12 equally spaced kernels per joint and the joint space only.
async fn relearn_joints(app: &TestApp, s: &Setup, base: &str) -> Value {
    let options = json!({ "options": { "kernels": 12, "layout": "equal", "spaces": ["joint"] } });
    app.post_json(&format!("{base}/relearn"), &s.clinician, &options, 201)
        .await
}

/// The patient's export, a SQLite file.
async fn export(app: &TestApp, s: &Setup) -> Vec<u8> {
    let res = app
        .get(&format!("/v1/patients/{}/export", s.patient), &s.clinician)
        .expect_status(200)
        .await;
    assert_eq!(res.headers()["content-type"], "application/vnd.sqlite3");
    res.bytes().await.unwrap().to_vec()
}

#[tokio::test]
async fn an_upload_is_learned_and_read_back() {
    let (app, s, base, created) = uploaded("Lifecycle upload").await;
    let subtasks = created["subtasks"].as_array().unwrap();
    assert_eq!(
        subtasks.len(),
        2,
        "reach and return are two subtasks: {created}"
    );
    for sub in subtasks {
        let dims = sub["dimensions"].as_array().unwrap();
        let joints = dims.iter().filter(|d| d["space"] == "joint").count();
        let cart = dims.iter().filter(|d| d["space"] == "cartesian").count();
        assert_eq!((joints, cart), (7, 4), "{sub}");
        for d in dims {
            assert!(d["kernels"].as_u64().unwrap() >= 2);
            assert!(d["bytes"].as_u64().unwrap() >= 8);
            assert!(d["nde_max"].as_f64().is_some());
        }
    }
    let bytes: u64 = subtasks
        .iter()
        .flat_map(|s| s["dimensions"].as_array().unwrap())
        .map(|d| d["bytes"].as_u64().unwrap())
        .sum();
    assert_eq!(created["parameter_bytes"].as_u64().unwrap(), bytes);
    assert!(created["database_bytes"].as_u64().unwrap() > bytes);

    let summary = app.json(&base, &s.clinician).await;
    assert_eq!(summary["primitive_id"], created["primitive_id"]);
    assert_eq!(summary["subtasks"], created["subtasks"]);
}

#[tokio::test]
async fn a_plan_to_a_new_goal_is_the_same_in_json_csv_and_f32() {
    let (app, s, base, _) = uploaded("Lifecycle plan").await;
    // Plan from a new start to a new goal (the bridge's key).
    let plan = app
        .post(&format!("{base}/plan"), &s.bridge)
        .json(&json!({ "start": START, "goal": GOAL, "dt": 0.01 }))
        .expect_json(200)
        .await;
    let pos = plan["position"].as_array().unwrap();
    let first: Vec<f64> = serde_json::from_value(pos[0].clone()).unwrap();
    let last: Vec<f64> = serde_json::from_value(pos[pos.len() - 1].clone()).unwrap();
    for j in 0..7 {
        assert!(
            (first[j] - START[j]).abs() < 1e-9,
            "joint {j} starts at {} not {}",
            first[j],
            START[j]
        );
        assert!(
            (last[j] - GOAL[j]).abs() < 0.01,
            "joint {j} ends at {} not {}",
            last[j],
            GOAL[j]
        );
    }
    assert_eq!(plan["subtask_starts"].as_array().unwrap().len(), 2);
    let times = plan["times"].as_array().unwrap();
    assert_eq!(times.len(), pos.len());

    // The same plan as CSV and as raw f32, with the time step and columns stated.
    let q = format!(
        "{base}/plan?start={}&goal={}&dt=0.01",
        START.map(|v| v.to_string()).join(","),
        GOAL.map(|v| v.to_string()).join(",")
    );
    let res = app
        .get(&q, &s.bridge)
        .header("accept", "text/csv")
        .expect_status(200)
        .await;
    assert_eq!(res.headers()["x-time-step"], "0.01");
    let columns = res.headers()["x-columns"].to_str().unwrap().to_string();
    assert!(columns.starts_with("t,j1,j2"), "{columns}");
    let csv = res.text().await.unwrap();
    assert_eq!(csv.lines().next().unwrap(), columns);
    assert_eq!(csv.lines().count(), pos.len() + 1);
    let res = app
        .get(&q, &s.bridge)
        .header("accept", "application/octet-stream")
        .expect_status(200)
        .await;
    let ncol = res.headers()["x-columns"]
        .to_str()
        .unwrap()
        .split(',')
        .count();
    let raw = res.bytes().await.unwrap();
    assert_eq!(raw.len(), 4 * ncol * pos.len());
    let j1 = f32::from_le_bytes(raw[4..8].try_into().unwrap());
    assert!((j1 as f64 - START[0]).abs() < 1e-6);
    // Every cell of the raw table is the CSV's, row by row in the same column order.
    let cells: Vec<f64> = csv
        .lines()
        .skip(1)
        .flat_map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()))
        .collect();
    assert_eq!(cells.len(), raw.len() / 4);
    for (i, (bytes, v)) in raw.chunks_exact(4).zip(&cells).enumerate() {
        let got = f32::from_le_bytes(bytes.try_into().unwrap());
        assert_eq!(got, *v as f32, "row {} column {}", i / ncol, i % ncol);
    }
    app.get(&q, &s.bridge)
        .header("accept", "image/png")
        .expect_problem(406, "not_acceptable")
        .await;
}

#[tokio::test]
async fn cartesian_plans_start_where_asked_and_bad_starts_are_refused() {
    let (app, s, base, _) = uploaded("Lifecycle cartesian").await;
    // Cartesian plan from the recorded start.
    let cart = app
        .get(&format!("{base}/plan?space=cartesian"), &s.bridge)
        .expect_json(200)
        .await;
    assert_eq!(
        cart["names"],
        json!(["x", "y", "z", "qw", "qx", "qy", "qz"])
    );

    // A Cartesian plan from the robot's current joints starts at their flange pose.
    let cart = app
        .post(&format!("{base}/plan"), &s.bridge)
        .json(&json!({ "space": "cartesian", "start_joints": START }))
        .expect_json(200)
        .await;
    let p0: Vec<f64> = serde_json::from_value(cart["position"][0].clone()).unwrap();
    let fk = dmp_planner::kinematics::forward::pose_from_joints(&START);
    assert!(
        (p0[0] - fk.position.x).abs() < 1e-9 && (p0[2] - fk.position.z).abs() < 1e-9,
        "{p0:?}"
    );
    let q = fk.orientation.into_inner();
    let dot = p0[3] * q.w + p0[4] * q.i + p0[5] * q.j + p0[6] * q.k;
    assert!(dot.abs() > 1.0 - 1e-9, "orientation {p0:?} vs {q:?}");

    // A start beyond the joint limits is refused, and so is one of the wrong length.
    app.post(&format!("{base}/plan"), &s.bridge)
        .json(&json!({ "start": [0.0, 2.2, 0.0, 0.0, 0.0, 0.0, 0.0] }))
        .expect_problem(422, "joint_limit_exceeded")
        .await;
    app.post(&format!("{base}/plan"), &s.bridge)
        .json(&json!({ "start": [0.0, 0.0] }))
        .expect_problem(422, "invalid_plan_request")
        .await;
}

#[tokio::test]
async fn a_relearn_replaces_the_model_from_the_same_demonstration() {
    let (app, s, base, created) = uploaded("Lifecycle relearn").await;
    // The bridge reports an execution of the first model.
    app.post(&format!("{base}/executions"), &s.bridge)
        .json(&json!({ "outcome": "succeeded" }))
        .expect_status(201)
        .await;

    let relearned = relearn_joints(&app, &s, &base).await;
    assert_ne!(relearned["primitive_id"], created["primitive_id"]);
    assert_eq!(relearned["demonstration_id"], created["demonstration_id"]);
    for sub in relearned["subtasks"].as_array().unwrap() {
        for d in sub["dimensions"].as_array().unwrap() {
            assert_eq!(d["kernels"], 12);
            assert_eq!(d["bytes"], 48, "4 bytes per parameter");
        }
    }
    // Learned in the joint space only, it has no Cartesian plan.
    app.get(&format!("{base}/plan?space=cartesian"), &s.bridge)
        .expect_problem(422, "invalid_plan_request")
        .await;
    let summary = app.json(&base, &s.clinician).await;
    assert_eq!(summary["primitive_id"], relearned["primitive_id"]);
}

#[tokio::test]
async fn csv_and_f32_uploads_learn_other_tasks_and_bad_ones_are_refused() {
    let (app, s, _, _) = uploaded("Lifecycle formats").await;
    app.post_csv(
        &format!(
            "/v1/patients/{}/tasks/pouring/demonstrations?kernels=10&spaces=joint",
            s.patient
        ),
        &s.clinician,
        trial_csv(200.0),
    )
    .expect_status(201)
    .await;
    let detail = app.json(&s.patient_path(), &s.clinician).await;
    let tasks = strings_of(&detail, "tasks", "task");
    assert_eq!(tasks, ["drinking", "pouring"], "{detail}");

    // A raw little-endian f32 upload: rows of 7 joints, the time step in a header.
    let raw = f32_rows(&crate::support::trial(100.0, 0.0).1);
    let partial = raw[..raw.len() - 3].to_vec();
    let eating = format!("{}/demonstrations", s.task("eating"));
    let learn = format!("{eating}?kernels=10&spaces=joint");
    app.post_f32(&learn, &s.clinician, Some("0.01"), raw)
        .expect_status(201)
        .await;
    assert_eq!(
        app.post_f32(&eating, &s.clinician, None, partial.clone())
            .problem_code(400)
            .await,
        "malformed_body",
        "no x-time-step"
    );
    assert_eq!(
        app.post_f32(&eating, &s.clinician, Some("0.01"), partial)
            .problem_code(422)
            .await,
        "ragged_array",
        "a partial row"
    );
    let detail = app.json(&s.patient_path(), &s.clinician).await;
    assert_eq!(detail["tasks"].as_array().unwrap().len(), 3, "{detail}");
}

#[tokio::test]
async fn the_export_is_a_sqlite_file_with_f32_weights_and_the_raw_trials() {
    let (app, s, base, _) = uploaded("Lifecycle export").await;
    let relearned = relearn_joints(&app, &s, &base).await;
    let file = export(&app, &s).await;
    assert!(file.starts_with(b"SQLite format 3\0"));
    let path = app.dir.path().join("exported.db");
    std::fs::write(&path, &file).unwrap();
    let pool = sqlx::SqlitePool::connect(&format!("sqlite://{}", path.display()))
        .await
        .unwrap();
    let (n, blob_bytes, kernels): (i64, i64, i64) = sqlx::query_as(
        "SELECT COUNT(*), SUM(length(weights)), SUM(CASE WHEN idx < 3 OR space = 'joint' THEN kernels ELSE 3 * kernels END) \
         FROM dimensions d JOIN primitives p ON p.id = d.primitive_id \
         WHERE p.id = ?",
    )
    .bind(relearned["primitive_id"].as_str().unwrap())
    .fetch_one(&pool)
    .await
    .unwrap();
    assert_eq!(n, 14, "two subtasks of 7 joints");
    assert_eq!(
        blob_bytes,
        4 * kernels,
        "weights are stored as 4-byte floats (eq. 14)"
    );
    let trials: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM trials")
        .fetch_one(&pool)
        .await
        .unwrap();
    assert_eq!(trials, 5, "the upload's raw trials are kept");
    pool.close().await;
}

#[tokio::test]
async fn erasure_removes_everything_and_the_audit_log_says_who() {
    let (app, s, base, _) = uploaded("Lifecycle erase").await;
    app.json(&base, &s.clinician).await;
    app.get(&format!("{base}/plan"), &s.bridge)
        .expect_status(200)
        .await;
    relearn_joints(&app, &s, &base).await;
    export(&app, &s).await;

    assert!(app.patient_data_exists(&s.clinic, &s.patient).await);
    app.delete(&s.patient_path(), &s.clinician)
        .expect_status(204)
        .await;
    assert!(
        !app.patient_data_exists(&s.clinic, &s.patient).await,
        "erasure deletes the patient's file (SQLite) or every row of the patient (PostgreSQL)"
    );
    app.get(&base, &s.clinician)
        .expect_problem(404, "unknown_patient")
        .await;
    app.get(&format!("{base}/plan"), &s.bridge)
        .expect_problem(404, "unknown_patient")
        .await;
    let audit = app.json("/v1/audit", &s.clinician).await;
    let actions = strings_of(&audit, "entries", "action");
    for a in ["create", "read", "plan", "relearn", "export", "erase"] {
        assert!(actions.contains(&a), "no {a} in {actions:?}");
    }
}

/// The model a plan of `base` was made from.
async fn planned_from(app: &TestApp, s: &Setup, base: &str) -> Value {
    let plan = app.json(&format!("{base}/plan"), &s.bridge).await;
    plan["selection"]["primitive_id"].clone()
}

#[tokio::test]
async fn a_relearned_or_recreated_task_never_plans_from_a_cached_model() {
    let (app, mut s, base, created) = uploaded("Lifecycle stale").await;
    // Planned twice: the second plan is served from the cached model.
    for _ in 0..2 {
        assert_eq!(planned_from(&app, &s, &base).await, created["primitive_id"]);
    }
    let relearned = relearn_joints(&app, &s, &base).await;
    assert_ne!(relearned["primitive_id"], created["primitive_id"]);
    assert_eq!(
        planned_from(&app, &s, &base).await,
        relearned["primitive_id"]
    );

    // Erased, then a patient made again and the same task uploaded again.
    app.delete(&s.patient_path(), &s.clinician)
        .expect_status(204)
        .await;
    app.get(&format!("{base}/plan"), &s.bridge)
        .expect_problem(404, "unknown_patient")
        .await;
    s.patient = app.create_patient(&s.clinician).await;
    let base = s.task("drinking");
    let again = app
        .post_json(
            &format!("{base}/demonstrations"),
            &s.clinician,
            &upload_json(4),
            201,
        )
        .await;
    for old in [&created["primitive_id"], &relearned["primitive_id"]] {
        assert_ne!(&again["primitive_id"], old);
    }
    assert_eq!(planned_from(&app, &s, &base).await, again["primitive_id"]);
}
