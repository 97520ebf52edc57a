//! The robot cases (see `main.rs`), on the backend of the including target.
//!
//! They run side by side, as the bridge's loopback tests do (`tests/bridge_loop.rs` says why).

#![allow(clippy::needless_range_loop)] // joint-by-joint checks read best indexed

/// The helpers the single-file targets share (`tests/support/mod.rs`).
#[path = "../support/mod.rs"]
mod shared;

use crate::support;
use crate::support::Expect;
use dmp_planner::activities::{builtin, generate_trial, Scene, SyntheticConfig};
use dmp_planner::bridge::client::ServiceLink;
use dmp_planner::bridge::{Bridge, RemoteConfig};
use dmp_planner::fri::FriState;
use dmp_planner::kinematics::{forward, inverse, IkConfig, JointLimits};
use dmp_planner::krc_sim::{
    human_guided_reach, FaultConfig, KrcSim, Playback, SimConfig, SimReport,
};
use nalgebra::{Isometry3, Translation3};
use serde_json::{json, Value};
use std::time::{Duration, Instant};
use support::{spawn_clinic, strings_of, upload_json, Setup, TestApp};

const CYCLE: f64 = 0.004;
const ROBOT: &str = "lwr-1";
const HOME: [f64; 7] = [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0];
const REACH: [f64; 7] = [0.4, 0.6, -0.2, -0.8, 0.3, 0.3, 0.4];

struct Cell {
    app: TestApp,
    s: Setup,
    bridge: Bridge,
    sim: KrcSim,
}

async fn cell(faults: FaultConfig) -> Cell {
    cell_at(faults, HOME).await
}

/// A cell whose simulated arm starts at `initial` joints.
async fn cell_at(faults: FaultConfig, initial: [f64; 7]) -> Cell {
    let (app, s) = spawn_clinic("Robots").await;
    let bridge = bridge_of(&app, &s);
    let sim = KrcSim::spawn(SimConfig {
        remote: bridge.local_addr(),
        cycle_s: CYCLE,
        initial_joints: initial,
        initial_seq: 65300,
        faults,
        ..SimConfig::default()
    })
    .unwrap();
    Cell {
        app,
        s,
        bridge,
        sim,
    }
}

/// The bridge of the setup's clinic as robot [`ROBOT`], polling `app` every 50 ms.
fn bridge_of(app: &TestApp, s: &Setup) -> Bridge {
    Bridge::spawn(
        RemoteConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            initial_seq: 65000,
            ..RemoteConfig::default()
        },
        Some(ServiceLink {
            base_url: app.base.clone(),
            key: s.bridge.clone(),
            robot: ROBOT.into(),
            poll_ms: 50,
            progress_ms: 100,
            ..ServiceLink::default()
        }),
    )
    .unwrap()
}

/// GETs `path` until `done` says so, or panics after `secs`.
async fn until(
    app: &TestApp,
    key: &str,
    path: &str,
    secs: f64,
    done: impl Fn(&Value) -> bool,
) -> Value {
    app.json_until(path, key, Duration::from_secs_f64(secs), done)
        .await
}

/// Waits for the simulated arm's playback to end; fails the test after 60 s.
async fn playback_ended(sim: &KrcSim) {
    let deadline = Instant::now() + Duration::from_secs(60);
    while sim.handle().playing() {
        assert!(Instant::now() < deadline, "the playback never ended");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// Stops the recording at `rec_path` and waits until the bridge has uploaded it (or failed).
async fn stop_and_wait(app: &TestApp, key: &str, rec_path: &str) -> Value {
    app.post(&format!("{rec_path}/stop"), key)
        .expect_status(200)
        .await;
    until(app, key, rec_path, 60.0, |v| {
        v["state"] == "uploaded" || v["state"] == "failed"
    })
    .await
}

/// The JSON at `path`, now.
async fn get_json(app: &TestApp, key: &str, path: &str) -> Value {
    until(app, key, path, 1.0, |_| true).await
}

/// No command executed in CMD crossed a limit or a step bound, no interpolation error, and
/// every header the simulator saw was right.
fn assert_safe(r: &SimReport) {
    let in_cmd = shared::assert_cmd_commands_within_the_guard(r, CYCLE);
    assert!(in_cmd > 0, "nothing was commanded");
    assert_eq!(r.interpolation_errors(), 0, "{:?}", r.events);
    let errors = r.counter_errors();
    assert!(
        errors.is_empty(),
        "{} counter errors, first {:?}",
        errors.len(),
        errors.first()
    );
}

fn moved_object_goal() -> ([f64; 7], nalgebra::Vector3<f64>) {
    let recorded = forward(&REACH);
    let target = Isometry3::from_parts(
        Translation3::from(recorded.translation.vector + nalgebra::Vector3::new(0.04, -0.03, 0.02)),
        recorded.rotation,
    );
    let q = inverse(
        &target,
        &REACH,
        &REACH,
        &JointLimits::default(),
        &IkConfig::default(),
    )
    .unwrap();
    (q, target.translation.vector)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn record_by_playback_learn_plan_for_a_moved_object_and_execute() {
    let Cell {
        app,
        s,
        bridge,
        sim,
    } = cell(FaultConfig::default()).await;
    let task = s.task("reach");

    // The therapist starts a recording; the bridge begins once it sees the KRC in MON.
    let rec = app
        .post(&format!("{task}/recordings"), &s.clinician)
        .json(&json!({ "robot": ROBOT, "max_seconds": 20, "options": { "spaces": ["joint"] } }))
        .expect_json(201)
        .await;
    let rec_path = format!("{task}/recordings/{}", rec["id"].as_str().unwrap());
    until(&app, &s.clinician, &rec_path, 10.0, |v| {
        v["state"] == "recording"
    })
    .await;

    // The guided movement (played back by the simulated arm in monitor mode).
    sim.handle()
        .start_playback(human_guided_reach(HOME, REACH, 1.6, 0.3, 2e-4, 0.002));
    playback_ended(&sim).await;
    let rec = stop_and_wait(&app, &s.clinician, &rec_path).await;
    assert_eq!(rec["state"], "uploaded", "{rec}");
    assert!(rec["demonstration_id"].is_string());
    let summary = get_json(&app, &s.clinician, &task).await;
    assert_eq!(
        summary["demonstration_id"], rec["demonstration_id"],
        "{summary}"
    );

    // Execute for an object moved by (4, -3, 2) cm.
    let (goal, target) = moved_object_goal();
    let exec = app
        .post(&format!("{task}/executions"), &s.clinician)
        .json(&json!({ "robot": ROBOT, "goal": goal }))
        .expect_json(201)
        .await;
    assert_eq!(exec["state"], "queued");
    let exec_path = format!("{task}/executions/{}", exec["id"].as_str().unwrap());
    sim.handle().request_start(); // KRL friStart
    let done = until(&app, &s.clinician, &exec_path, 60.0, |v| {
        ["succeeded", "aborted", "cancelled", "failed"].contains(&v["state"].as_str().unwrap_or(""))
    })
    .await;
    assert_eq!(done["state"], "succeeded", "{done}");
    assert_eq!(done["progress"], 1.0);
    assert!(done["tracking_error"].as_f64().unwrap() <= 0.002, "{done}");

    // The bridge reported what it commanded and what the arm measured: the tracking figure
    // has both, per joint (and a legend key each).
    let res = app
        .get(&format!("{exec_path}/tracking.svg"), &s.clinician)
        .expect_status(200)
        .await;
    assert_eq!(
        res.headers()["content-type"],
        "image/svg+xml; charset=utf-8"
    );
    let svg = res.text().await.unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let curves = |colour: &str, width: &str| {
        doc.descendants()
            .filter(|n| n.has_tag_name("polyline"))
            .filter(|n| {
                n.attribute("stroke") == Some(colour) && n.attribute("stroke-width") == Some(width)
            })
            .count()
    };
    assert_eq!(curves("#000000", "3"), 8, "commanded");
    assert_eq!(curves("#0072B2", "2"), 8, "measured");

    let r = sim.stop();
    let stats = bridge.stop();
    // The plan's end is the DMP's approach to the goal (within 10 mrad, as the service's
    // lifecycle test holds it), and the arm settled on it.
    for j in 0..7 {
        assert!(
            (r.joints[j] - goal[j]).abs() < 0.01,
            "joint {j}: {:?} vs {goal:?}",
            r.joints
        );
    }
    let reached = forward(&r.joints).translation.vector;
    assert!(
        (reached - target).norm() < 0.01,
        "flange {reached} vs object {target}"
    );
    assert_safe(&r);
    assert_eq!(stats.rejected.total(), 0);

    // The patient's own history has it.
    let list = app.json(&format!("{task}/executions"), &s.clinician).await;
    let ids = strings_of(&list, "executions", "id");
    assert!(ids.contains(&exec["id"].as_str().unwrap()), "{list}");
}

/// The hand at sample `k` of a plan: forward kinematics of its joints (a joint plan) or of
/// its joint setpoints (a Cartesian plan).
fn planned_hand(plan: &Value, k: usize) -> nalgebra::Vector3<f64> {
    let rows = if plan["space"] == "joint" {
        &plan["position"]
    } else {
        &plan["setpoints"]["position"]
    };
    // Row-major: one row of 7 joints per sample.
    let q: [f64; 7] = std::array::from_fn(|j| rows[k][j].as_f64().unwrap());
    forward(&q).translation.vector
}

fn xyz(v: &Value) -> nalgebra::Vector3<f64> {
    nalgebra::Vector3::new(
        v[0].as_f64().unwrap(),
        v[1].as_f64().unwrap(),
        v[2].as_f64().unwrap(),
    )
}

/// A kinesthetic demonstration like any other: the therapist guides the arm through drinking
/// (played back by the simulated KRC in monitor mode, over real UDP), the clinician's app marks
/// the end of each subtask while it records, the recording carries where the glass stood, and
/// the learned activity then plans for a moved glass: the hand ends each subtask attached to
/// the glass where the moved glass is, at the hand-glass offset the trial really showed.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recording_with_objects_and_marks_plans_for_a_moved_glass() {
    let scene = Scene::default();
    let drinking = builtin("drinking").unwrap();
    let cfg = SyntheticConfig {
        noise_rad: 0.0, // the simulated arm adds its own measurement
        ..SyntheticConfig::default()
    };
    let guided = generate_trial(&drinking, &scene, 5, &cfg).unwrap();
    let Cell {
        app,
        s,
        bridge,
        sim,
    } = cell_at(FaultConfig::default(), guided.joints[0]).await;
    let task = s.task("drinking");
    let glass = scene.objects["glass"];

    // Objects for a task that is no activity, objects without the activity's own, and
    // boundaries too few for it are refused before any robot hears of the recording.
    let at = json!([glass.x, glass.y, glass.z]);
    for (path, body, code) in [
        (
            format!("/v1/patients/{}/tasks/reach/recordings", s.patient),
            json!({ "robot": ROBOT, "objects": { "glass": at } }),
            "not_an_activity",
        ),
        (
            format!("{task}/recordings"),
            json!({ "robot": ROBOT, "objects": { "plate": at } }),
            "invalid_objects",
        ),
        (
            format!("{task}/recordings"),
            json!({ "robot": ROBOT, "objects": { "glass": at }, "boundaries": [1.0, 2.0] }),
            "invalid_boundaries",
        ),
    ] {
        assert_eq!(
            app.post(&path, &s.clinician)
                .json(&body)
                .problem_code(422)
                .await,
            code,
            "{body}"
        );
    }
    let work = get_json(&app, &s.bridge, &format!("/v1/robots/{ROBOT}/work")).await;
    assert_eq!(
        work["recordings"],
        json!([]),
        "a refused recording was queued"
    );
    let rec = app
        .post(&format!("{task}/recordings"), &s.clinician)
        .json(&json!({ "robot": ROBOT, "max_seconds": 40,
                       "objects": { "glass": [glass.x, glass.y, glass.z] } }))
        .expect_json(201)
        .await;
    let rec_path = format!("{task}/recordings/{}", rec["id"].as_str().unwrap());
    let mark = || async {
        app.post(&format!("{rec_path}/marks"), &s.clinician)
            .send()
            .await
            .unwrap()
    };
    let res = mark().await;
    // Refused before the bridge begins (it may begin at once, so either answer is right).
    assert!(
        [200, 409].contains(&res.status().as_u16()),
        "{}",
        res.status()
    );
    until(&app, &s.clinician, &rec_path, 10.0, |v| {
        v["state"] == "recording"
    })
    .await;
    // Whatever got through before it began is not a mark.
    let marks_before = get_json(&app, &s.clinician, &rec_path).await["marks"]
        .as_array()
        .map_or(0, Vec::len);

    // The guided movement, marked by the clinician in the middle of each rest.
    let playback = Playback::new(guided.times.clone(), guided.joints.clone()).unwrap();
    sim.handle().start_playback(playback);
    let played = Instant::now();
    for (k, b) in guided.boundaries.iter().enumerate() {
        tokio::time::sleep_until((played + Duration::from_secs_f64(*b)).into()).await;
        let res = mark().await;
        assert_eq!(res.status(), 200, "mark {k}: {}", res.text().await.unwrap());
        // A second press at once is the same press.
        assert_eq!(support::problem(mark().await, 409).await, "conflict");
    }
    // Drinking has four subtasks: a fourth mark is refused.
    assert_eq!(support::problem(mark().await, 409).await, "conflict");
    playback_ended(&sim).await;
    let rec = stop_and_wait(&app, &s.clinician, &rec_path).await;
    assert_eq!(rec["state"], "uploaded", "{rec}");
    assert_eq!(marks_before, 0, "{rec}");
    let marks = rec["marks"].as_array().unwrap();
    assert_eq!(marks.len(), 3, "{rec}");
    let summary = get_json(&app, &s.clinician, &task).await;
    assert_eq!(summary["demonstration_id"], rec["demonstration_id"]);
    assert_eq!(
        summary["subtasks"].as_array().unwrap().len(),
        4,
        "{summary}"
    );
    assert_eq!(summary["options"]["boundaries"], rec["marks"], "{summary}");

    // Where the guided trial really ended each subtask attached to the glass, moved with it.
    let by = nalgebra::Vector3::new(0.05, -0.05, 0.0);
    let moved = glass + by;
    let turn = dmp_planner::activities::binding::bearing_turn(&glass, &moved);
    let end_of = |i: usize| {
        let k = guided.times.partition_point(|t| *t < guided.boundaries[i]);
        forward(&guided.joints[k]).translation.vector
    };
    let request = json!({ "objects": { "glass": [moved.x, moved.y, moved.z] } });
    let path = format!("{task}/plan");
    let res = app
        .post(&path, &s.bridge)
        .json(&request)
        .send()
        .await
        .unwrap();
    let mut plan: Value = res.json().await.unwrap();
    if plan["code"] == "plan_too_fast" {
        let mut slower = request.clone();
        slower["duration"] = plan["feasible_duration_s"].clone();
        plan = app
            .post(&path, &s.bridge)
            .json(&slower)
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
    }
    assert!(plan["times"].is_array(), "{plan}");
    let subtasks = plan["activity"]["subtasks"].as_array().unwrap();
    let starts: Vec<usize> = plan["subtask_starts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    let samples = plan["times"].as_array().unwrap().len();
    for i in [0, 2] {
        assert_eq!(subtasks[i]["moved"], true, "{}", subtasks[i]);
        let expected = moved + turn * (end_of(i) - glass);
        let target = xyz(&subtasks[i]["target"]);
        assert!(
            (target - expected).norm() < 0.002,
            "subtask {i}: target {target} vs {expected}"
        );
        let last = starts.get(i + 1).map_or(samples - 1, |k| k - 1);
        let hand = planned_hand(&plan, last);
        assert!(
            (hand - expected).norm() < 0.01,
            "subtask {i}: the hand ends at {hand}, the moved glass's grasp is {expected}"
        );
    }
    sim.stop();
    bridge.stop();
}

/// Uploads the support demonstration (reach and return from HOME) and starts it.
async fn execute_uploaded(c: &Cell, duration: f64) -> String {
    let task = c.s.task("drinking");
    c.app
        .post(&format!("{task}/demonstrations"), &c.s.clinician)
        .json(&upload_json(1))
        .expect_status(201)
        .await;
    let exec = c
        .app
        .post(&format!("{task}/executions"), &c.s.clinician)
        .json(&json!({ "robot": ROBOT, "duration": duration }))
        .expect_json(201)
        .await;
    c.sim.handle().request_start();
    format!("{task}/executions/{}", exec["id"].as_str().unwrap())
}

async fn finished(c: &Cell, path: &str) -> Value {
    finished_by(&c.app, &c.s.clinician, path).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn loss_reorder_and_garbage_give_no_unsafe_command_and_a_right_ending() {
    let faults = FaultConfig {
        seed: 7,
        // 20 % of datagrams lost: measurements and commands, 10 % each way.
        loss_out: 0.1,
        loss_in: 0.1,
        reorder: 0.05,
        duplicate: 0.02,
        garbage: 0.1,
        ..FaultConfig::default()
    };
    let c = cell(faults).await;
    let path = execute_uploaded(&c, 3.0).await;
    let done = finished(&c, &path).await;
    let Cell { sim, bridge, .. } = c;
    let r = sim.stop();
    let stats = bridge.stop();
    eprintln!("ended {}: {done}", done["state"]);
    assert_safe(&r);
    assert!(r.injected.lost_out + r.injected.lost_in > 0 && r.injected.garbage > 0);
    assert_eq!(stats.rejected.total(), r.injected.garbage);
    match done["state"].as_str().unwrap() {
        "succeeded" => {
            assert!(done["missed_cycles"].as_u64().unwrap() > 0, "{done}");
            for j in 0..7 {
                assert!((r.joints[j] - HOME[j]).abs() < 0.01, "{:?}", r.joints);
            }
        }
        "aborted" => {
            let reason = done["reason"].as_str().unwrap();
            assert!(
                ["quality_below_threshold", "command_mode_lost"].contains(&reason),
                "{done}"
            );
        }
        other => panic!("ended {other}: {done}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dropping_to_mon_mid_motion_aborts_cleanly() {
    let faults = FaultConfig {
        drop_to_mon_after_cmd_cycles: Some(300),
        ..FaultConfig::default()
    };
    let c = cell(faults).await;
    let path = execute_uploaded(&c, 3.0).await;
    let done = finished(&c, &path).await;
    assert_eq!(done["state"], "aborted", "{done}");
    assert_eq!(done["reason"], "command_mode_lost", "{done}");
    let p = done["progress"].as_f64().unwrap();
    assert!(p > 0.1 && p < 0.9, "{done}");
    // The bridge mirrors from then on: the arm stays where it was left.
    tokio::time::sleep(Duration::from_millis(200)).await;
    let Cell {
        sim,
        bridge,
        app,
        s,
        ..
    } = c;
    let before = sim.handle().joints();
    tokio::time::sleep(Duration::from_millis(200)).await;
    let r = sim.stop();
    bridge.stop();
    assert_eq!(r.state, FriState::Mon);
    for j in 0..7 {
        assert!((r.joints[j] - before[j]).abs() < 1e-6);
    }
    assert_safe(&r);
    // A cancel after the end is a conflict.
    app.post(&format!("{path}/cancel"), &s.clinician)
        .expect_problem(409, "conflict")
        .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_running_execution_is_cancelled_and_holds_position() {
    let c = cell(FaultConfig::default()).await;
    let path = execute_uploaded(&c, 3.0).await;
    until(&c.app, &c.s.clinician, &path, 30.0, |v| {
        v["progress"].as_f64().unwrap_or(0.0) > 0.1
    })
    .await;
    c.app
        .post(&format!("{path}/cancel"), &c.s.clinician)
        .expect_status(200)
        .await;
    let done = finished(&c, &path).await;
    assert_eq!(done["state"], "cancelled", "{done}");
    let Cell { sim, bridge, .. } = c;
    let r = sim.stop();
    bridge.stop();
    assert_eq!(
        r.state,
        FriState::Cmd,
        "holding in command mode, not dropped"
    );
    assert_safe(&r);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn robot_routes_check_roles_and_ids() {
    let (app, s) = spawn_clinic("Roles").await;
    // The bridge's routes refuse a clinician key, and the clinician's recording route a bridge key.
    app.get(&format!("/v1/robots/{ROBOT}/work"), &s.clinician)
        .expect_problem(403, "forbidden")
        .await;
    app.post(
        &format!("/v1/patients/{}/tasks/reach/recordings", s.patient),
        &s.bridge,
    )
    .json(&json!({ "robot": ROBOT }))
    .expect_problem(403, "forbidden")
    .await;
    // Unknown ids are the right 404s; a bad robot name is a 400.
    app.get(
        &format!(
            "/v1/patients/{}/tasks/reach/executions/{}",
            s.patient,
            uuid::Uuid::new_v4()
        ),
        &s.clinician,
    )
    .expect_problem(404, "unknown_execution")
    .await;
    app.get("/v1/robots/LWR%201/work", &s.bridge)
        .expect_problem(400, "invalid_parameter")
        .await;
    // An execution of a task that was never learned is refused before any robot hears of it.
    app.post(
        &format!("/v1/patients/{}/tasks/reach/executions", s.patient),
        &s.clinician,
    )
    .json(&json!({ "robot": ROBOT }))
    .expect_problem(404, "unknown_task")
    .await;
    let work = app
        .json(&format!("/v1/robots/{ROBOT}/work"), &s.bridge)
        .await;
    assert_eq!(work, json!({ "executions": [], "recordings": [] }));
    // A report for an execution that does not exist.
    app.put(
        &format!("/v1/robots/{ROBOT}/executions/{}", uuid::Uuid::new_v4()),
        &s.bridge,
    )
    .json(&json!({ "state": "running" }))
    .expect_problem(404, "unknown_execution")
    .await;
}

/// The bridge reports its link to the service as it is: monitor, then command with the
/// controller it answers, then, once the controller stops sending, no measurements (not the
/// last quality it saw).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_bridge_reports_its_link_as_it_is() {
    let c = cell(FaultConfig::default()).await;
    let link = format!("/v1/robots/{ROBOT}/link");
    let krc = c.sim.local_addr().to_string();
    let v = until(&c.app, &c.s.clinician, &link, 10.0, |v| {
        v["state"] == "monitor"
    })
    .await;
    assert_eq!(v["krc"], krc.as_str(), "{v}");
    c.sim.handle().request_start(); // KRL friStart
    let v = until(&c.app, &c.s.clinician, &link, 10.0, |v| {
        v["state"] == "command" && v["quality"] == "perfect"
    })
    .await;
    assert!(v["counters"]["measurements"].as_u64().unwrap() > 0, "{v}");
    assert_eq!(v["counters"]["sessions"], 1, "{v}");
    assert_eq!(v["current"], true);
    let Cell {
        app,
        s,
        bridge,
        sim,
        ..
    } = c;
    sim.stop();
    let v = until(&app, &s.clinician, &link, 10.0, |v| {
        v["state"] == "no_measurements"
    })
    .await;
    assert!(v["quality"].is_null() && v["krc"].is_null(), "{v}");
    assert!(v["counters"]["timeouts"].as_u64().unwrap() > 0, "{v}");
    bridge.stop();
}

/// Marks through the routes alone (this test reports as the bridge does, no robot): refused
/// where they could not cut the trial, left out past its end, and the trial cut at the rest.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn marks_cut_a_recording_where_they_can_and_are_refused_where_they_cannot() {
    let (app, s) = spawn_clinic("Marks").await;
    let task = s.task("reach");
    let start = |body: Value| {
        app.post(&format!("{task}/recordings"), &s.clinician)
            .json(&body)
    };
    let report = |id: &str, body: Value| {
        app.put(&format!("/v1/robots/{ROBOT}/recordings/{id}"), &s.bridge)
            .json(&body)
    };
    let mark = |id: &str, key: &str| app.post(&format!("{task}/recordings/{id}/marks"), key);

    // A recording started with `body`, as the clinician sees it, and as the bridge reports
    // that it began.
    let started = |body: Value| async {
        let rec = start(body).expect_json(201).await;
        let id = rec["id"].as_str().unwrap().to_string();
        (rec, id)
    };
    let began = |id: String| async move {
        report(&id, json!({ "state": "recording" }))
            .expect_status(200)
            .await;
    };
    // Started with its boundaries: no marks.
    let (rec, id) = started(json!({ "robot": ROBOT, "boundaries": [[0.5]] })).await;
    assert_eq!(rec["request"]["boundaries"], json!([0.5]), "{rec}");
    began(id.clone()).await;
    mark(&id, &s.clinician)
        .expect_problem(409, "conflict")
        .await;
    report(&id, json!({ "state": "failed", "reason": "test" }))
        .expect_status(200)
        .await;
    // Two lists for the one trial of a recording.
    start(json!({ "robot": ROBOT, "boundaries": [[0.5], [0.6]] }))
        .expect_problem(422, "invalid_boundaries")
        .await;

    let (_, id) = started(json!({ "robot": ROBOT })).await;
    // Not recording yet; and the bridge's key may not mark.
    mark(&id, &s.clinician)
        .expect_problem(409, "conflict")
        .await;
    began(id.clone()).await;
    mark(&id, &s.bridge).expect_problem(403, "forbidden").await;
    tokio::time::sleep(Duration::from_millis(400)).await;
    let rec = mark(&id, &s.clinician).expect_json(200).await;
    let first = rec["marks"][0].as_f64().unwrap();
    assert!((0.4..0.55).contains(&first), "{rec}");
    assert!(rec["began_at"].is_string());
    tokio::time::sleep(Duration::from_millis(400)).await;
    mark(&id, &s.clinician).expect_status(200).await;
    // The trial the bridge uploads lasts 0.7 s: the second mark (at 0.8 s or later) is left out.
    let (t, q) = support::trial(100.0, 0.0);
    let trial = json!({ "t": t[..71], "joints": q[..71] });
    let rec = report(&id, json!({ "state": "uploaded", "trial": trial }))
        .expect_json(200)
        .await;
    assert_eq!(rec["state"], "uploaded");
    assert!(rec["detail"].as_str().unwrap().contains("1 mark"), "{rec}");
    let summary = get_json(&app, &s.clinician, &task).await;
    assert_eq!(
        summary["options"]["boundaries"],
        json!([first]),
        "{summary}"
    );
    assert_eq!(summary["subtasks"].as_array().unwrap().len(), 2);
    mark(&id, &s.clinician)
        .expect_problem(409, "conflict")
        .await;
}

/// A live execution end to end: drinking learned from three generated trials, started live
/// over HTTP; the simulated patient pushes against the reach early on (20 N for 0.5 s), and
/// once the movement has resumed the clinician's app moves the glass by 10 cm over HTTP. The
/// bridge fetches the learned activity from the service, integrates it at the KRC's cycle,
/// receives the moved glass on its next poll, and the hand reaches the moved glass; the
/// trace the bridge reports holds the pause, the resumption and the goal change, and the
/// tracking figure draws them. With `DMP_FIGURE_OUT=<path>` the figure is also written there
/// (the README's figure: `docs/figures/live-execution.svg`).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_live_execution_pauses_for_the_patient_and_follows_a_glass_moved_over_http() {
    use dmp_planner::activities::generate_demonstration;
    use dmp_planner::cli::adl::upload_json_per_trial;
    use dmp_planner::krc_sim::{ForceSegment, PushConfig};
    use dmp_planner::service::learning::live::LiveStart;

    let scene = Scene::default();
    let drinking = builtin("drinking").unwrap();
    let trials =
        generate_demonstration(&drinking, &scene, 3, 1, &SyntheticConfig::default()).unwrap();
    let upload = upload_json_per_trial(&trials);
    let glass = scene.objects["glass"];
    let hand = forward(&scene.rest_joints).translation.vector;

    // The simulator's patient pushes against the reach from 0.1 s to 0.6 s of command mode.
    let (app, s) = spawn_clinic("Live").await;
    let task = s.task("drinking");
    app.post(&format!("{task}/demonstrations"), &s.clinician)
        .json(&upload)
        .expect_status(201)
        .await;
    let exec = app
        .post(&format!("{task}/executions"), &s.clinician)
        .json(&json!({ "robot": ROBOT, "mode": "live",
                       "objects": { "glass": [glass.x, glass.y, glass.z] } }))
        .expect_json(201)
        .await;
    let id = exec["id"].as_str().unwrap().to_string();
    let key = exec["update_key"].as_str().unwrap().to_string();
    assert_eq!(key.len(), 64, "{exec}");
    let path = format!("{task}/executions/{id}");
    assert!(
        get_json(&app, &s.clinician, &path)
            .await
            .get("update_key")
            .is_none(),
        "the secret is handed out once"
    );
    // What the bridge will fetch: the program, and the same secret.
    let start: LiveStart = serde_json::from_value(
        get_json(
            &app,
            &s.bridge,
            &format!("/v1/robots/{ROBOT}/executions/{id}/live"),
        )
        .await,
    )
    .unwrap();
    assert_eq!(start.update_key, key);
    let reach_s = start.program.subtasks[0].duration;
    let target = |at: nalgebra::Vector3<f64>| {
        let objects = [("glass".to_string(), at)].into_iter().collect();
        start.program.binding.targets(&objects).unwrap()[0]
            .pose
            .translation
            .vector
    };
    let against = (hand - target(glass)).normalize() * 20.0;

    let bridge = bridge_of(&app, &s);
    let sim = KrcSim::spawn(SimConfig {
        remote: bridge.local_addr(),
        cycle_s: CYCLE,
        initial_joints: scene.rest_joints,
        push: PushConfig {
            profile: vec![ForceSegment {
                from_s: 0.1,
                to_s: 0.6,
                force_n: against.into(),
            }],
            spring: None,
        },
        ..SimConfig::default()
    })
    .unwrap();
    sim.handle().request_start();
    until(&app, &s.clinician, &path, 30.0, |v| v["state"] == "running").await;
    // After the hold (0.6 s, then 0.1 s of calm and the ramp back up), about a third of the
    // reach on: the glass is put down 10 cm to the side.
    tokio::time::sleep(Duration::from_secs_f64(0.9 + 0.3 * reach_s)).await;
    let moved = glass + nalgebra::Vector3::new(0.0, 0.1, 0.0);
    let updated = app
        .post(&format!("{path}/objects"), &s.clinician)
        .json(&json!({ "objects": { "glass": [moved.x, moved.y, moved.z] } }))
        .expect_json(200)
        .await;
    let sequence = updated["objects"]["glass"]["sequence"].as_u64().unwrap();
    // A stale update (an older sequence) and another clinic's are refused, and change nothing.
    app.post(&format!("{path}/objects"), &s.clinician)
        .json(&json!({ "objects": { "glass": [glass.x, glass.y, glass.z] }, "sequence": sequence }))
        .expect_problem(409, "conflict")
        .await;
    let other = app.clinic_setup("Elsewhere").await;
    app.post(&format!("{path}/objects"), &other.clinician)
        .json(&json!({ "objects": { "glass": [glass.x, glass.y, glass.z] } }))
        .expect_problem(404, "unknown_patient")
        .await;
    let done = finished_by(&app, &s.clinician, &path).await;
    let r = sim.stop();
    bridge.stop();
    assert_eq!(done["state"], "succeeded", "{done}");
    assert_safe(&r);
    assert_eq!(done["objects"]["glass"]["sequence"], sequence, "{done}");

    // The hand reached the moved glass: the closest commanded flange to its grasp.
    let grasp = target(moved);
    let closest = r
        .seen
        .iter()
        .filter(|c| c.executed)
        .map(|c| (forward(&c.jnt_pos.map(f64::from)).translation.vector - grasp).norm())
        .fold(f64::INFINITY, f64::min);
    eprintln!(
        "closest to the moved glass's grasp: {:.2} mm",
        closest * 1e3
    );
    assert!(closest < 0.01, "{closest} m from the moved glass's grasp");

    // The trace holds the pause, the resumption and the goal change, in that order.
    let events = done["events"].as_array().unwrap();
    let at = |name: &str| {
        events
            .iter()
            .find(|e| e["event"] == name)
            .and_then(|e| e["t"].as_f64())
            .unwrap_or_else(|| panic!("no {name} in {events:?}"))
    };
    let (paused, resumed, changed) = (at("paused"), at("resumed"), at("goal_changed"));
    eprintln!(
        "paused at {paused:.3} s, resumed at {resumed:.3} s, goal changed at {changed:.3} s (the reach takes {reach_s:.3} s at the demonstrated pace)"
    );
    assert!(paused < resumed && resumed < changed, "{events:?}");
    assert!(
        paused < 0.1 + 0.04,
        "paused {paused} s, the push began at 0.1 s"
    );
    assert_eq!(done["updates"]["accepted"], 1, "{done}");
    let svg = app
        .get(&format!("{path}/tracking.svg"), &s.clinician)
        .expect_status(200)
        .await
        .text()
        .await
        .unwrap();
    for label in [
        "paused (held by the patient)",
        "resumed",
        "goal changed (object moved)",
    ] {
        assert!(svg.contains(label), "the figure has no {label:?}");
    }
    if let Ok(out) = std::env::var("DMP_FIGURE_OUT") {
        std::fs::write(&out, &svg).unwrap();
    }
}

/// The execution at `path` once it has ended (60 s at most).
async fn finished_by(app: &TestApp, key: &str, path: &str) -> Value {
    until(app, key, path, 60.0, |v| {
        ["succeeded", "aborted", "cancelled", "failed"].contains(&v["state"].as_str().unwrap_or(""))
    })
    .await
}
