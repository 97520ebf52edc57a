//! Activities over HTTP: generated drinking, eating and pouring demonstrations (5 trials each,
//! 1 kHz, with the objects' positions; the service's own generator, the one the planner was
//! tuned on) uploaded, planned for every position of the 5 x 5 grid with the plan endpoint's
//! default request, the generalisation check judging exactly those plans, slowing where the
//! robot's limits need it, other grasps where the demonstrated one cannot reach, the lookup of
//! the nearest recorded set, refusals, and the clinic's own activity definitions with their
//! roles. (`tests/generalisation.rs` judges both generators' demonstrations independently.)

use crate::support::{plan_request, problem, spawn_clinic, strings_of, Expect, Setup, TestApp};
use dmp_planner::activities::shape::{correlation, speed_profile};
use dmp_planner::activities::{builtin, generate_demonstration, Grid, Scene, SyntheticConfig};
use dmp_planner::cli::adl::upload_json;
use dmp_planner::kinematics::{forward, JointLimits};
use nalgebra::Vector3;
use serde_json::{json, Value};

const REFUSALS: [&str; 4] = [
    "object_unreachable",
    "path_unreachable",
    "plan_outside_joint_limits",
    "plan_too_fast",
];

/// Five generated trials as an upload, with the objects and the subtask boundaries: each the
/// mean over the trials of where the generator put it (the middle of a pause). Left to the
/// service's segmentation, each subtask would be cut where the hand slows through 10 % of the
/// trial's peak speed, still moving, and a plan, which starts and ends every subtask at rest,
/// would not keep a speed profile that starts and ends moving.
/// A server with one clinic whose patient's drinking is learned from the default scene's
/// demonstration of `seed`.
async fn drinking_learned(clinic: &str, seed: u64) -> (TestApp, Setup, Scene) {
    let (app, s) = spawn_clinic(clinic).await;
    let scene = Scene::default();
    app.upload(&s, "drinking", &demonstration("drinking", &scene, seed))
        .await;
    (app, s, scene)
}

fn demonstration(activity: &str, scene: &Scene, seed: u64) -> Value {
    let cfg = SyntheticConfig::default();
    let trials = generate_demonstration(&builtin(activity).unwrap(), scene, 5, seed, &cfg)
        .expect("the scene is reachable");
    let mut upload = upload_json(&trials);
    let n = trials.len() as f64;
    let mean: Vec<f64> = (0..trials[0].boundaries.len())
        .map(|i| trials.iter().map(|t| t.boundaries[i]).sum::<f64>() / n)
        .collect();
    upload["boundaries"] = json!(mean);
    upload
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
        "object_unreachable" => {
            assert!(body["object"].is_string(), "{body}");
            let constraint = body["constraint"].as_str().unwrap();
            assert!(["turn", "tilt", "reach"].contains(&constraint), "{body}");
            let unit = if constraint == "reach" { "m" } else { "deg" };
            assert_eq!(body["excess_unit"], unit, "{body}");
        }
        _ => {}
    }
}

async fn check(app: &TestApp, s: &Setup, activity: &str, body: &Value) -> Value {
    app.post(
        &format!("/v1/patients/{}/tasks/{activity}/generalisation", s.patient),
        &s.clinician,
    )
    .json(body)
    .expect_json(200)
    .await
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
        assert_eq!(r["time_scale"].as_array().unwrap().len(), n_sub);
        assert!(r["joint_margin_deg"].as_f64().unwrap() >= 0.0);
        for key in ["subtask_correlations", "subtask_position_errors_m"] {
            assert_eq!(r[key].as_array().unwrap().len(), n_sub, "{key}");
        }
        let per_subtask = r["subtask_correlations"].as_array().unwrap();
        assert!(per_subtask.iter().all(|c| c.as_f64().unwrap() >= 0.9));
    }
}

#[tokio::test]
async fn every_grid_position_succeeds_for_every_activity_and_the_check_judges_the_plans_a_bridge_gets(
) {
    let (app, s) = spawn_clinic("Clinic ADL").await;
    let scene = Scene::default();
    for (activity, object) in [
        ("drinking", "glass"),
        ("eating", "plate"),
        ("pouring", "bottle"),
    ] {
        let summary = app
            .upload(&s, activity, &demonstration(activity, &scene, 1))
            .await;
        let n_sub = builtin(activity).unwrap().subtasks.len();
        assert_eq!(summary["subtasks"].as_array().unwrap().len(), n_sub);
        let recorded = scene.objects[object];
        // The check, with its defaults (the plan endpoint's): Cartesian plans judged through
        // their joint setpoints, the similarity generalisation, the paper's 5 x 5 grid.
        let report = check(&app, &s, activity, &json!({})).await;
        assert_eq!(report["space"], "cartesian");
        assert_eq!(report["generalisation"], "similarity");
        assert_eq!(report["positions"], 24);
        assert_eq!(report["moved_objects"], json!([object]));
        assert_successes_meet_the_criteria(&report, n_sub);
        let results = report["results"].as_array().unwrap();
        // Every position succeeds.
        let displacements = Grid::default().displacements();
        let failed: Vec<&Value> = results.iter().filter(|r| r["success"] != true).collect();
        assert!(failed.is_empty(), "{activity}: {failed:#?}");
        assert_eq!(report["succeeded"], 24, "{activity}");
        assert_eq!(report["success_rate"], 1.0, "{activity}");
        // Paths by the robot are bent out of the elbow's inner limit, by at most 6 cm.
        let bends: Vec<f64> = results
            .iter()
            .filter_map(|r| r["path_bend_m"].as_f64())
            .collect();
        assert!(bends.iter().all(|b| (0.0..=0.06).contains(b)), "{bends:?}");
        // Each position planned with only the objects, as the bridge asks: exactly the plan
        // the check judged (duration, pace, bend, grasps), with its joint setpoints.
        for (d, r) in displacements.into_iter().zip(results) {
            let at = recorded + d;
            let res = plan_request(
                &app,
                &s,
                activity,
                &json!({ "objects": { object: [at.x, at.y, at.z] } }),
            )
            .send()
            .await
            .unwrap();
            if let Some(why) = r["refused"].as_str() {
                let code = problem(res, 422).await;
                assert!(
                    why.starts_with(code.as_str()),
                    "{activity} at {d:?}: {why} vs {code}"
                );
                continue;
            }
            assert_eq!(res.status(), 200, "{activity} at {d:?}");
            let body: Value = res.json().await.unwrap();
            assert_eq!(body["space"], "cartesian");
            for key in ["path_bend_m", "duration_s", "time_scale"] {
                assert_eq!(body[key], r[key], "{activity} at {d:?}: {key}");
            }
            let sel = &body["selection"];
            assert_eq!(sel["demonstration_id"], summary["demonstration_id"]);
            assert!((sel["distance_m"].as_f64().unwrap() - d.norm()).abs() < 1e-9);
            let subtasks = body["activity"]["subtasks"].as_array().unwrap();
            assert_eq!(subtasks.len(), n_sub);
            for (i, st) in subtasks.iter().enumerate() {
                assert_eq!(st["moved"], st["object"].is_string(), "{st}");
                assert_eq!(st["grasp"], r["grasps"][i], "{activity} at {d:?}");
                if st["moved"] == true {
                    let g = &st["grasp"];
                    assert!(g["turn_deg"].as_f64().unwrap().abs() <= 60.0, "{g}");
                    assert!(g["tilt_deg"].as_f64().unwrap() <= 10.0, "{g}");
                }
            }
            assert_eq!(body["subtask_starts"].as_array().unwrap().len(), n_sub);
            assert_eq!(
                body["activity"]["generalisation"], "similarity",
                "{activity}"
            );
            let setpoints = body["setpoints"]["position"].as_array().unwrap();
            assert_eq!(setpoints.len(), body["samples"].as_u64().unwrap() as usize);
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
    let (app, s, scene) = drinking_learned("Clinic joint ADL", 2).await;
    let recorded = scene.objects["glass"];
    let mut planned = 0;
    for d in Grid::default().displacements() {
        let at = recorded + d;
        let request = json!({ "objects": { "glass": [at.x, at.y, at.z] }, "space": "joint" });
        let res = plan_request(&app, &s, "drinking", &request)
            .send()
            .await
            .unwrap();
        let status = res.status().as_u16();
        let body: Value = res.json().await.unwrap();
        if status == 422 {
            // Too fast is slowed, never refused, unless asked.
            assert_refusal(&body);
            assert_ne!(body["code"], "plan_too_fast", "{body}");
            continue;
        }
        assert_eq!(body["space"], "joint");
        assert_eq!(body["activity"]["generalisation"], "similarity");
        assert!(
            body.get("setpoints").is_none(),
            "a joint plan is its own setpoints"
        );
        planned += 1;
    }
    assert!(planned > 0);
}

/// The hand's speed profile of each subtask of a plan, by forward kinematics of its joints.
fn subtask_profiles(body: &Value) -> Vec<Vec<f64>> {
    let rows = if body["setpoints"].is_object() {
        &body["setpoints"]["position"]
    } else {
        &body["position"]
    };
    let times: Vec<f64> = body["times"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_f64().unwrap())
        .collect();
    let hand: Vec<Vector3<f64>> = rows
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let q: [f64; 7] = std::array::from_fn(|j| r[j].as_f64().unwrap());
            forward(&q).translation.vector
        })
        .collect();
    let starts: Vec<usize> = body["subtask_starts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    (0..starts.len())
        .map(|i| {
            let (a, b) = (
                starts[i],
                starts.get(i + 1).copied().unwrap_or(times.len() - 1),
            );
            speed_profile(&times[a..=b], &hand[a..=b])
        })
        .collect()
}

#[tokio::test]
async fn a_plan_too_fast_is_slowed_subtask_by_subtask_keeping_its_shape_and_says_so() {
    let (app, s, scene) = drinking_learned("Clinic pace", 1).await;
    let g = scene.objects["glass"];
    let objects = json!({ "glass": [g.x, g.y, g.z] });
    let at_pace = plan_request(&app, &s, "drinking", &json!({ "objects": objects }))
        .expect_json(200)
        .await;
    // Asked to take 1 s, a quarter of what the joints allow: slowed, each subtask by its own
    // factor, to within every limit.
    let res = plan_request(
        &app,
        &s,
        "drinking",
        &json!({ "objects": objects, "duration": 1.0 }),
    )
    .expect_status(200)
    .await;
    let header = res.headers()["x-time-scale"].to_str().unwrap().to_string();
    let fast: Value = res.json().await.unwrap();
    let scale: Vec<f64> = fast["time_scale"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| k.as_f64().unwrap())
        .collect();
    assert_eq!(scale.len(), 4);
    assert!(scale.iter().all(|k| *k > 1.0), "{scale:?}");
    let (lo, hi) = scale
        .iter()
        .fold((f64::MAX, 0.0f64), |(a, b), k| (a.min(*k), b.max(*k)));
    assert!(hi / lo > 1.05, "subtasks slowed alike: {scale:?}");
    assert_eq!(header.split(',').count(), 4, "{header}");
    let duration = fast["duration_s"].as_f64().unwrap();
    assert!(duration > 2.0, "{duration}");
    // Within the velocity limits by differences of the setpoints themselves, at most 2 % under
    // them somewhere (the fastest feasible pace).
    let limits = JointLimits::default();
    let rows = fast["setpoints"]["position"].as_array().unwrap();
    let times = fast["times"].as_array().unwrap();
    let mut fastest = 0.0f64;
    for k in 1..rows.len() - 1 {
        let dt = times[k + 1].as_f64().unwrap() - times[k - 1].as_f64().unwrap();
        let v: [f64; 7] = std::array::from_fn(|j| {
            (rows[k + 1][j].as_f64().unwrap() - rows[k - 1][j].as_f64().unwrap()) / dt
        });
        fastest = fastest.max(limits.velocity_ratio(&v));
    }
    assert!(fastest <= 1.0 && fastest > 0.9, "{fastest}");
    // Slowing keeps each subtask's speed profile: the same shape as at the demonstrated pace.
    for (i, (a, b)) in subtask_profiles(&fast)
        .iter()
        .zip(subtask_profiles(&at_pace))
        .enumerate()
    {
        let r = correlation(a, &b);
        assert!(r > 0.98, "subtask {i}: {r}");
    }
    // Asked to refuse instead, it is refused; the check judges the same plans either way.
    plan_request(
        &app,
        &s,
        "drinking",
        &json!({ "objects": objects, "duration": 1.0, "on_too_fast": "refuse" }),
    )
    .expect_problem(422, "plan_too_fast")
    .await;
    let grid = json!({ "size": 3, "spacing_m": 0.05 });
    let slowed = check(
        &app,
        &s,
        "drinking",
        &json!({ "grid": grid, "duration": 1.0 }),
    )
    .await;
    assert_eq!(slowed["succeeded_slowed"], slowed["succeeded"]);
    assert!(slowed["succeeded"].as_u64().unwrap() > 0);
    let refused = check(
        &app,
        &s,
        "drinking",
        &json!({ "grid": grid, "duration": 1.0, "on_too_fast": "refuse" }),
    )
    .await;
    assert_eq!(refused["succeeded"], 0);
    for r in refused["results"].as_array().unwrap() {
        assert!(
            r["refused"].as_str().unwrap().starts_with("plan_too_fast"),
            "{r}"
        );
    }
}

#[tokio::test]
async fn another_grasp_is_found_before_a_refusal_names_the_constraint_that_stands_in_the_way() {
    let (app, s) = spawn_clinic("Clinic grasp").await;
    let scene = Scene::default();
    let demo = demonstration("eating", &scene, 1);
    app.upload(&s, "eating", &demo).await;
    // The same demonstration as a clinic's activity that allows only the demonstrated grasp.
    let mut strict = json!({ "subtasks": builtin("eating").unwrap().subtasks });
    strict["subtasks"][1]["goal"]["grasp"] = json!({ "tilt_deg": 0, "turn_deg": 0 });
    app.put("/v1/activities/eating-strict", &s.clinician)
        .json(&strict)
        .expect_status(201)
        .await;
    app.upload(&s, "eating-strict", &demo).await;
    // Beyond the grid's far edge, the first position where the demonstrated grasp (the spoon
    // pitched 60 deg) cannot reach the plate but another allowed one can.
    let mut found = None;
    'search: for dx in [0.2, 0.22, 0.24, 0.26] {
        for dy in [0.0, 0.1, -0.1, 0.2, -0.2] {
            let p = scene.objects["plate"] + Vector3::new(dx, dy, 0.0);
            let request = json!({ "objects": { "plate": [p.x, p.y, p.z] } });
            let res = plan_request(&app, &s, "eating", &request)
                .send()
                .await
                .unwrap();
            if res.status() != 200 {
                continue;
            }
            let body: Value = res.json().await.unwrap();
            let other_grasp = body["activity"]["subtasks"][1]["grasp"]["turn_deg"] != 0.0
                || body["activity"]["subtasks"][1]["grasp"]["tilt_deg"] != 0.0;
            // Another grasp can also be chosen where the demonstrated one reaches the plate
            // but the path to it cannot be followed; the position wanted is one where the
            // demonstrated grasp itself is out of reach.
            let strict = plan_request(&app, &s, "eating-strict", &request)
                .send()
                .await
                .unwrap();
            if other_grasp && strict.status() == 422 {
                found = Some((p, request, body));
                break 'search;
            }
        }
    }
    let (p, request, body) = found.expect("a position reached only by another grasp");
    let grasp = &body["activity"]["subtasks"][1]["grasp"];
    let (turn, tilt) = (
        grasp["turn_deg"].as_f64().unwrap(),
        grasp["tilt_deg"].as_f64().unwrap(),
    );
    assert!(turn.abs() <= 60.0 && tilt <= 10.0, "{grasp}");
    assert!(
        turn != 0.0 || tilt != 0.0,
        "the demonstrated grasp: {grasp}"
    );
    // The plan ends that subtask holding the plate's spoon at the grasp it names: the target is
    // the demonstrated grasp turned and tilted about the plate's centre.
    let target = &body["activity"]["subtasks"][1]["target"];
    let tp = xyz(target);
    let recorded = plan_request(&app, &s, "eating", &json!({}))
        .expect_json(200)
        .await;
    let demonstrated = xyz(&recorded["activity"]["subtasks"][1]["target"]);
    let offset = demonstrated - scene.objects["plate"];
    assert!(((tp - p).norm() - offset.norm()).abs() < 1e-6, "{target}");
    // Allowed only the demonstrated grasp, the same request is refused, and the refusal says
    // which constraint stands in the way and by how much.
    let body = plan_request(&app, &s, "eating-strict", &request)
        .expect_json(422)
        .await;
    assert_refusal(&body);
    assert_eq!(body["code"], "object_unreachable");
    assert_eq!(body["subtask"], 1);
    let constraint = body["constraint"].as_str().unwrap();
    assert!(["turn", "tilt"].contains(&constraint), "{body}");
    assert!(body["excess"].as_f64().unwrap() > 0.0, "{body}");
    let detail = body["detail"].as_str().unwrap();
    assert!(detail.contains("more than the activity allows"), "{detail}");
}

#[tokio::test]
async fn the_nearest_recorded_set_is_used_and_named() {
    let (app, s) = spawn_clinic("Clinic lookup").await;
    let scene = Scene::default();
    let by = Vector3::new(-0.1, 0.0, 0.0);
    let first = app
        .upload(&s, "drinking", &demonstration("drinking", &scene, 1))
        .await;
    let moved = scene.displaced(&["glass"], by);
    let second = app
        .upload(&s, "drinking", &demonstration("drinking", &moved, 7))
        .await;
    for (near, expected) in [
        (scene.objects["glass"], &first),
        (moved.objects["glass"], &second),
    ] {
        let at = near + Vector3::new(0.01, -0.01, 0.0);
        let request = json!({ "objects": { "glass": [at.x, at.y, at.z] } });
        let body = plan_request(&app, &s, "drinking", &request)
            .expect_json(200)
            .await;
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
    let body = plan_request(&app, &s, "drinking", &json!({}))
        .expect_json(200)
        .await;
    assert_eq!(
        body["selection"]["demonstration_id"],
        second["demonstration_id"]
    );
}

#[tokio::test]
async fn refusals_say_which_subtask_which_constraint_by_how_much_and_what_duration_would_do() {
    let (app, s, scene) = drinking_learned("Clinic refusals", 1).await;
    // A glass out of reach.
    let body = plan_request(
        &app,
        &s,
        "drinking",
        &json!({ "objects": { "glass": [1.5, 0.0, -0.24] } }),
    )
    .expect_json(422)
    .await;
    assert_eq!(body["code"], "object_unreachable", "{body}");
    assert_refusal(&body);
    assert_eq!(body["subtask"], 0);
    assert_eq!(body["subtask_name"], "reach the glass");
    assert_eq!(body["object"], "glass");
    // Out of reach whatever the grasp: the constraint is the reach, by how much.
    assert_eq!(body["constraint"], "reach", "{body}");
    assert!(body["excess"].as_f64().unwrap() > 0.3, "{body}");
    assert_eq!(body["excess_unit"], "m");
    // Far too fast, asked to be refused: refused with the joint, its excess and a feasible
    // duration, which plans as asked.
    let g = scene.objects["glass"];
    let body = plan_request(
        &app,
        &s,
        "drinking",
        &json!({ "objects": { "glass": [g.x, g.y, g.z] }, "duration": 1.0, "on_too_fast": "refuse" }),
    ).expect_json(422).await;
    assert_eq!(body["code"], "plan_too_fast", "{body}");
    assert_refusal(&body);
    assert!(["deg/s", "deg/s^2"].contains(&body["excess_unit"].as_str().unwrap()));
    assert!(body["excess"].as_f64().unwrap() > 0.0);
    let feasible = body["feasible_duration_s"].as_f64().unwrap();
    assert!(feasible > 1.0, "{body}");
    let body = plan_request(
        &app,
        &s,
        "drinking",
        &json!({ "objects": { "glass": [g.x, g.y, g.z] }, "duration": feasible, "on_too_fast": "refuse" }),
    ).expect_json(200).await;
    assert!(body["time_scale"]
        .as_array()
        .unwrap()
        .iter()
        .all(|k| k == 1.0));
    // Malformed object positions are a 422 with a stable code; objects with goals are refused.
    plan_request(
        &app,
        &s,
        "drinking",
        &json!({ "objects": { "glass": [0.5, 0.0] } }),
    )
    .expect_problem(422, "invalid_objects")
    .await;
    plan_request(
        &app,
        &s,
        "drinking",
        &json!({ "objects": { "plate": [0.5, 0.0, -0.28] } }),
    )
    .expect_problem(422, "invalid_objects")
    .await;
    // A task uploaded without objects has no goals to move.
    let plain = json!({ "trials": demonstration("drinking", &scene, 3)["trials"] });
    app.upload(&s, "plain", &plain).await;
    plan_request(
        &app,
        &s,
        "plain",
        &json!({ "objects": { "glass": [0.5, 0.0, -0.24] } }),
    )
    .expect_problem(422, "not_an_activity")
    .await;
    app.post(&format!("{}/generalisation", s.task("plain")), &s.clinician)
        .expect_problem(422, "not_an_activity")
        .await;
    let check_drinking = format!("{}/generalisation", s.task("drinking"));
    app.post(&check_drinking, &s.clinician)
        .json(&json!({ "grid": { "size": 4 } }))
        .expect_problem(422, "invalid_grid")
        .await;
    app.post(&check_drinking, &s.clinician)
        .json(&json!({ "dt": 5.0 }))
        .expect_problem(422, "invalid_plan_request")
        .await;
    // The check is the clinician's; another clinic's patient is not found.
    app.post(&check_drinking, &s.bridge)
        .expect_problem(403, "forbidden")
        .await;
    let other = app.clinic_setup("Clinic other").await;
    app.post(&check_drinking, &other.clinician)
        .expect_problem(404, "unknown_patient")
        .await;
}

#[tokio::test]
async fn clinics_define_their_own_activities() {
    let (app, s) = spawn_clinic("Clinic defs").await;
    let wiping = json!({ "subtasks": [
        { "name": "reach the sponge", "goal": { "kind": "object", "object": "sponge" } },
        { "name": "wipe", "goal": { "kind": "fixed", "place": "table edge" } },
        { "name": "return to rest", "goal": { "kind": "fixed", "place": "rest" } }
    ] });
    let put = |key: &str, name: &str, body: &Value| {
        app.put(&format!("/v1/activities/{name}"), key).json(body)
    };
    let a = put(&s.clinician, "wiping", &wiping).expect_json(201).await;
    assert_eq!(a["builtin"], false);
    assert_eq!(a["objects"], json!(["sponge"]));
    put(&s.clinician, "wiping", &wiping)
        .expect_status(200)
        .await;
    put(&s.clinician, "drinking", &wiping)
        .expect_problem(409, "conflict")
        .await;
    put(&s.clinician, "empty", &json!({ "subtasks": [] }))
        .expect_problem(422, "invalid_activity")
        .await;
    put(&s.clinician, "odd", &json!({ "steps": [] }))
        .expect_problem(400, "malformed_json")
        .await;
    // How an object may be grasped is the activity's to say, within bounds; a definition that
    // does not say gets the defaults, which the activity then states.
    let mut lax = wiping.clone();
    lax["subtasks"][0]["goal"]["grasp"] = json!({ "tilt_deg": 60, "turn_deg": 0 });
    put(&s.clinician, "lax", &lax)
        .expect_problem(422, "invalid_activity")
        .await;
    lax["subtasks"][0]["goal"]["grasp"] = json!({ "tilt_deg": 5, "spin": 0 });
    let res = put(&s.clinician, "lax", &lax).send().await.unwrap();
    assert_eq!(res.status().as_u16() / 100, 4);
    assert_eq!(
        a["subtasks"][0]["goal"]["grasp"],
        json!({ "tilt_deg": 10.0, "turn_deg": 60.0 })
    );
    put(&s.bridge, "wiping", &wiping)
        .expect_problem(403, "forbidden")
        .await;

    let list = app.json("/v1/activities", &s.clinician).await;
    let names = strings_of(&list, "activities", "name");
    assert_eq!(names, ["drinking", "eating", "pouring", "wiping"]);
    let drinking = app.json("/v1/activities/drinking", &s.clinician).await;
    assert_eq!(drinking["subtasks"].as_array().unwrap().len(), 4);
    assert_eq!(drinking["builtin"], true);
    // Another clinic does not see it.
    let other = app.clinic_setup("Clinic other").await;
    app.get("/v1/activities/wiping", &other.clinician)
        .expect_problem(404, "unknown_activity")
        .await;
    // A demonstration of the clinic's activity binds to it: its object must be given, and
    // the number of subtasks must match the segmentation.
    let scene = Scene::default();
    let mut demo = demonstration("drinking", &scene, 1);
    demo["objects"] = json!({ "sponge": [0.5, 0.0, -0.24] });
    app.post(
        &format!("/v1/patients/{}/tasks/wiping/demonstrations", s.patient),
        &s.clinician,
    )
    .json(&demo)
    .expect_problem(422, "invalid_boundaries")
    .await;
    app.post(
        &format!("/v1/patients/{}/tasks/stirring/demonstrations", s.patient),
        &s.clinician,
    )
    .json(&demo)
    .expect_problem(422, "not_an_activity")
    .await;
    // Nothing was stored by the refused uploads.
    app.get(&s.task("wiping"), &s.clinician)
        .expect_problem(404, "unknown_task")
        .await;
}

/// Boundaries may be one list per trial (JSON, CSV with a `trial` column, relearning), the
/// single list of before still works, and what each trial was cut at is in the summary.
#[tokio::test]
async fn boundaries_per_trial_over_http() {
    let (app, s) = spawn_clinic("Clinic per trial").await;
    let scene = Scene::default();
    let cfg = SyntheticConfig::default();
    let trials = generate_demonstration(&builtin("drinking").unwrap(), &scene, 3, 4, &cfg).unwrap();
    let lists: Vec<Vec<f64>> = trials.iter().map(|t| t.boundaries.clone()).collect();
    let mut body = upload_json(&trials);
    body["boundaries"] = json!(lists);
    let summary = app.upload(&s, "drinking", &body).await;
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
    let relearn_path = format!("{}/relearn", s.task("drinking"));
    let relearn = |b: Value| {
        app.post(&relearn_path, &s.clinician)
            .json(&json!({ "boundaries": b }))
    };
    let shared: Vec<f64> = (0..3)
        .map(|k| lists.iter().map(|l| l[k]).sum::<f64>() / 3.0)
        .collect();
    relearn(json!(shared)).expect_status(201).await;
    relearn(json!([lists[0], lists[1]]))
        .expect_problem(422, "invalid_boundaries")
        .await;
    relearn(json!(lists)).expect_status(201).await;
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
        .post_csv(
            &format!(
                "/v1/patients/{}/tasks/plain/demonstrations?spaces=joint&boundaries={}",
                s.patient,
                query.join(";")
            ),
            &s.clinician,
            csv,
        )
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    let plain: Value = res.json().await.unwrap();
    assert_eq!(plain["options"]["boundaries"], json!(lists[..2]));
    assert_eq!(plain["subtasks"].as_array().unwrap().len(), 4);
}
