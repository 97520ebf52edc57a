//! No seams: a chained plan is continuous in position and velocity at its subtask boundaries,
//! every plan ends on its goal at rest (an activity's, a joint plan's for a requested goal, a
//! Cartesian plan's of a task without objects under a moved goal), a moved goal does not send
//! the hand far from the recorded path, and a Cartesian plan is checked against the joint limits
//! whether or not it was asked for its joint setpoints.

use crate::support::{lasa_as_joints, plan_request, spawn_clinic, Expect, Setup, TestApp};
use dmp_planner::activities::{builtin, generate_demonstration, Scene, SyntheticConfig};
use dmp_planner::cli::adl::upload_json;
use dmp_planner::kinematics::{forward, JointLimits};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde_json::{json, Value};

fn column(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// A plan's joints row by row: its setpoints, or its positions (a joint plan).
fn joints(plan: &Value) -> Vec<[f64; 7]> {
    let rows = if plan["setpoints"].is_object() {
        &plan["setpoints"]["position"]
    } else {
        &plan["position"]
    };
    rows.as_array()
        .unwrap()
        .iter()
        .map(|r| std::array::from_fn(|j| r[j].as_f64().unwrap()))
        .collect()
}

/// The joints' second differences stay within the acceleration limits everywhere, boundaries
/// included (a velocity jump between two samples 10 ms apart would not), and the last sample
/// is at rest.
fn assert_smooth_and_at_rest(plan: &Value, what: &str) {
    let t = column(&plan["times"]);
    let q = joints(plan);
    let limits = JointLimits::default();
    let n = t.len();
    let starts = column(&plan["subtask_starts"]);
    for k in 1..n - 1 {
        let (h0, h1) = (t[k] - t[k - 1], t[k + 1] - t[k]);
        let a: [f64; 7] = std::array::from_fn(|j| {
            2.0 * ((q[k + 1][j] - q[k][j]) / h1 - (q[k][j] - q[k - 1][j]) / h0) / (h0 + h1)
        });
        let boundary = starts.contains(&(k as f64));
        assert!(
            limits.acceleration_ratio(&a) <= 1.0,
            "{what}: sample {k} (a boundary: {boundary}) asks {:.2} of an acceleration limit",
            limits.acceleration_ratio(&a)
        );
    }
    let h = t[n - 1] - t[n - 2];
    let (last, before, third) = (q[n - 1], q[n - 2], q[n - 3]);
    for j in 0..7 {
        let v = (3.0 * last[j] - 4.0 * before[j] + third[j]) / (2.0 * h);
        assert!(
            v.abs() < 5e-3,
            "{what}: joint {} ends moving at {v} rad/s",
            j + 1
        );
    }
}

fn pose(t: &[f64]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(t[3], t[4], t[5], t[6])),
    )
}

async fn plan_ok(app: &TestApp, s: &Setup, task: &str, body: &Value) -> Value {
    let res = plan_request(app, s, task, body).send().await.unwrap();
    let status = res.status();
    let body: Value = res.json().await.unwrap();
    assert_eq!(status, 200, "{}", body["detail"]);
    body
}

#[tokio::test]
async fn an_activitys_chained_plan_has_no_seams_and_ends_on_its_goal_at_rest() {
    let (app, s) = spawn_clinic("Clinic seams").await;
    let scene = Scene::default();
    let trials = generate_demonstration(
        &builtin("drinking").unwrap(),
        &scene,
        5,
        1,
        &SyntheticConfig::default(),
    )
    .unwrap();
    app.post(
        &format!("/v1/patients/{}/tasks/drinking/demonstrations", s.patient),
        &s.clinician,
    )
    .json(&upload_json(&trials))
    .expect_status(201)
    .await;
    let g = scene.objects["glass"] + Vector3::new(-0.1, 0.1, 0.0);
    for space in ["cartesian", "joint"] {
        let plan = plan_ok(
            &app,
            &s,
            "drinking",
            &json!({ "objects": { "glass": [g.x, g.y, g.z] }, "space": space }),
        )
        .await;
        assert_smooth_and_at_rest(&plan, space);
        let q = joints(&plan);
        let subtasks = plan["activity"]["subtasks"].as_array().unwrap();
        let starts = column(&plan["subtask_starts"]);
        // Every subtask ends on its target, the plan's last on the last one.
        for (i, st) in subtasks.iter().enumerate() {
            let k = starts.get(i + 1).map_or(q.len() - 1, |s| *s as usize);
            let e =
                dmp_planner::kinematics::pose_error(&pose(&column(&st["target"])), &forward(&q[k]));
            assert!(
                e.fixed_rows::<3>(0).norm() < 1e-3 && e.fixed_rows::<3>(3).norm() < 1e-3,
                "{space} subtask {i}: {e}"
            );
        }
    }
}

/// The LASA Snake as joints, uploaded as the task `snake` (no objects).
async fn upload_snake(app: &TestApp, s: &Setup) {
    app.post_csv(
        &format!("/v1/patients/{}/tasks/snake/demonstrations", s.patient),
        &s.clinician,
        lasa_as_joints("Snake"),
    )
    .expect_status(201)
    .await;
}

#[tokio::test]
async fn a_joint_plan_for_a_requested_goal_ends_on_it_at_rest() {
    let (app, s) = spawn_clinic("Clinic snake").await;
    upload_snake(&app, &s).await;
    let recorded = plan_ok(&app, &s, "snake", &json!({})).await;
    assert_eq!(
        recorded["space"], "joint",
        "a task without objects plans in joint space"
    );
    let n = recorded["samples"].as_u64().unwrap() as usize;
    let last = column(&recorded["position"][n - 1]);
    let mut goal = last.clone();
    goal[0] += 0.3;
    for way in ["similarity", "paper", "offset"] {
        let plan = plan_ok(
            &app,
            &s,
            "snake",
            &json!({ "goal": goal, "generalisation": way }),
        )
        .await;
        let n = plan["samples"].as_u64().unwrap() as usize;
        let end = column(&plan["position"][n - 1]);
        for j in 0..7 {
            assert!(
                (end[j] - goal[j]).abs() < 1e-3,
                "{way}: j{} ends at {} for {}",
                j + 1,
                end[j],
                goal[j]
            );
        }
        let v = column(&plan["velocity"][n - 1]);
        assert!(
            v.iter().all(|x| x.abs() < 1e-9),
            "{way}: ends moving at {v:?}"
        );
        assert_smooth_and_at_rest(&plan, way);
    }
}

#[tokio::test]
async fn a_cartesian_plan_of_a_task_without_objects_ends_on_a_moved_goal_near_the_recorded_path() {
    let (app, s) = spawn_clinic("Clinic snake grid").await;
    upload_snake(&app, &s).await;
    let recorded = plan_ok(&app, &s, "snake", &json!({ "space": "cartesian" })).await;
    let n = recorded["samples"].as_u64().unwrap() as usize;
    let path = |p: &Value| -> Vec<Vector3<f64>> {
        (0..p["samples"].as_u64().unwrap() as usize)
            .map(|k| {
                let r = column(&p["position"][k]);
                Vector3::new(r[0], r[1], r[2])
            })
            .collect()
    };
    let was = path(&recorded);
    let last = column(&recorded["position"][n - 1]);
    let (mut planned, mut farthest) = (0, 0.0f64);
    for i in -2..=2 {
        for j in -2..=2 {
            if i == 0 && j == 0 {
                continue;
            }
            let d = Vector3::new(0.05 * i as f64, 0.05 * j as f64, 0.0);
            let mut goal = last.clone();
            goal[0] += d.x;
            goal[1] += d.y;
            let res = plan_request(
                &app,
                &s,
                "snake",
                &json!({ "space": "cartesian", "goal": goal }),
            )
            .send()
            .await
            .unwrap();
            if res.status() == 422 {
                continue;
            }
            let plan: Value = res.json().await.unwrap();
            planned += 1;
            // On the goal (the setpoints' hand too), at rest.
            let m = plan["samples"].as_u64().unwrap() as usize;
            let end = column(&plan["position"][m - 1]);
            let e = dmp_planner::kinematics::pose_error(&pose(&goal), &pose(&end));
            assert!(e.norm() < 1e-6, "{d:?}: {e}");
            let q = joints(&plan);
            let hand = forward(&q[m - 1]);
            let e = dmp_planner::kinematics::pose_error(&pose(&goal), &hand);
            assert!(
                e.fixed_rows::<3>(0).norm() < 1e-3 && e.fixed_rows::<3>(3).norm() < 1e-3,
                "{d:?}: {e}"
            );
            assert_smooth_and_at_rest(&plan, &format!("{d:?}"));
            // Near the recorded path at the same moment: no farther from it than the goal moved,
            // and a centimetre.
            let now = path(&plan);
            assert_eq!(now.len(), was.len());
            let off = now
                .iter()
                .zip(&was)
                .map(|(a, b)| (a - b).norm())
                .fold(0.0, f64::max);
            farthest = farthest.max(off / d.norm());
            assert!(
                off <= d.norm() + 0.01,
                "{d:?}: {off} m from the recorded path"
            );
        }
    }
    assert!(planned >= 20, "{planned} of 24 planned");
    assert!(farthest < 1.5, "{farthest}");
}

#[tokio::test]
async fn a_cartesian_plan_is_checked_against_the_joint_limits_without_being_asked_for_setpoints() {
    let (app, s) = spawn_clinic("Clinic unasked").await;
    upload_snake(&app, &s).await;
    // A tenth of a second: far too fast for the joints, though nobody asked for them.
    let fast = json!({ "space": "cartesian", "joint_setpoints": false, "duration": 0.1 });
    let plan = plan_ok(&app, &s, "snake", &fast).await;
    assert!(plan.get("setpoints").is_none(), "not asked for");
    let scale = column(&plan["time_scale"]);
    assert!(scale[0] > 2.0, "{scale:?}");
    assert!(plan["duration_s"].as_f64().unwrap() > 0.2);
    let mut refuse = fast.clone();
    refuse["on_too_fast"] = json!("refuse");
    plan_request(&app, &s, "snake", &refuse)
        .expect_problem(422, "plan_too_fast")
        .await;
}
