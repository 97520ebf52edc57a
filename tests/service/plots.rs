//! The figures over HTTP: valid SVG with the series they promise, scoped like the data, and
//! the background learn with its progress; the page and its assets.

use crate::support::{lasa_as_joints, spawn_app, spawn_clinic, Expect, Setup, TestApp};
use serde_json::Value;
use std::time::Duration;

/// How long a background learn of one LASA shape may take before the test fails: generous,
/// it only turns a learn that never ends into a failure that says so.
const LEARN_WITHIN: Duration = Duration::from_secs(120);

struct Svg {
    text: String,
}

impl Svg {
    fn doc(&self) -> roxmltree::Document<'_> {
        roxmltree::Document::parse(&self.text).expect("the figure is well-formed XML")
    }

    /// `<polyline>`s drawn with this stroke colour and width.
    fn polylines(&self, colour: &str, width: &str) -> usize {
        self.doc()
            .descendants()
            .filter(|n| n.has_tag_name("polyline"))
            .filter(|n| n.attribute("stroke") == Some(colour))
            .filter(|n| n.attribute("stroke-width") == Some(width))
            .count()
    }

    fn count(&self, tag: &str, attr: &str, value: &str) -> usize {
        self.doc()
            .descendants()
            .filter(|n| n.has_tag_name(tag) && n.attribute(attr) == Some(value))
            .count()
    }

    fn texts(&self) -> Vec<String> {
        self.doc()
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text().map(|t| t.trim().to_string()))
            .collect()
    }

    fn has_text(&self, t: &str) -> bool {
        self.texts().iter().any(|x| x == t)
    }
}

async fn svg(app: &TestApp, path: &str, key: &str) -> Svg {
    let res = app.get(path, key).send().await.unwrap();
    if res.status() != 200 {
        panic!("{path}: {} {}", res.status(), res.text().await.unwrap());
    }
    assert_eq!(
        res.headers()["content-type"],
        "image/svg+xml; charset=utf-8",
        "{path}"
    );
    assert_eq!(res.headers()["cache-control"], "no-store");
    let text = res.text().await.unwrap();
    let s = Svg { text };
    let doc = s.doc();
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    assert_eq!(root.attribute("width"), Some("800"), "{path}");
    drop(doc);
    s
}

const BLACK: &str = "#000000";
const BLUE: &str = "#0072B2";
const VERMILLION: &str = "#D55E00";

struct Learned {
    app: TestApp,
    key: String,
    base: String,
    summary: Value,
}

/// The LASA Snake (as joints) uploaded as the patient's `snake`, learned with the options in
/// `query` (`""` or `?...`); the request, for the caller to send.
fn upload_snake(app: &TestApp, s: &Setup, query: &str) -> reqwest::RequestBuilder {
    let path = format!("{}/demonstrations{query}", s.task("snake"));
    app.post_csv(&path, &s.clinician, lasa_as_joints("Snake"))
}

async fn learned_snake() -> Learned {
    let (app, s) = spawn_clinic("Clinic A").await;
    let base = s.task("snake");
    let summary = upload_snake(&app, &s, "").expect_json(201).await;
    Learned {
        app,
        key: s.clinician,
        base,
        summary,
    }
}

#[tokio::test]
async fn reproduction_has_a_demonstration_a_learned_curve_and_a_band_per_joint() {
    let l = learned_snake().await;
    let f = svg(
        &l.app,
        &format!("{}/plots/reproduction.svg", l.base),
        &l.key,
    )
    .await;
    // One per panel, and one in the legend.
    assert_eq!(f.polylines(BLACK, "3"), 8);
    assert_eq!(f.polylines(BLUE, "2"), 8);
    assert_eq!(f.count("polygon", "fill", "#E69F00"), 7, "error bands");
    assert_eq!(
        f.count("rect", "fill", "#E69F00"),
        1,
        "the band's legend key"
    );
    for j in 1..=7 {
        assert!(f.has_text(&format!("j{j} (deg)")), "axis title of j{j}");
    }
    assert!(f.has_text("time (s)"));
    assert!(f.has_text("learned primitive"));
    assert!(f.has_text("demonstration (filtered, trial mean)"));
    assert!(f.has_text("error"));
    let titles: Vec<String> = f
        .texts()
        .into_iter()
        .filter(|t| t.starts_with("j1: NDE max"))
        .collect();
    assert_eq!(titles.len(), 1, "the panel names its NDE: {:?}", f.texts());

    let c = svg(
        &l.app,
        &format!("{}/plots/reproduction.svg?space=cartesian", l.base),
        &l.key,
    )
    .await;
    assert_eq!(
        c.polylines(BLACK, "3"),
        8,
        "x y z qw qx qy qz and the legend"
    );
    assert!(c.has_text("x (mm)") && c.has_text("qw (1)"));
}

/// Joints 3 to 7 of the recording do not move (j4 holds -1.6 rad, -91.67325 deg): their axes
/// show a degree around the value, not the reproduction's rounding noise, so no tick label
/// needs more than two decimals (auto-scaled to 1e-13 rad they printed -91.67325 twice), and
/// no error is shaded where there is none.
#[tokio::test]
async fn a_joint_that_does_not_move_is_drawn_flat() {
    let l = learned_snake().await;
    for figure in [
        "plots/reproduction.svg",
        "plots/plan.svg?goal=0.3,0.6,0,-1.6,0,0.7,0",
    ] {
        let f = svg(&l.app, &format!("{}/{figure}", l.base), &l.key).await;
        let ticks: Vec<String> = f
            .texts()
            .into_iter()
            .filter(|t| t.parse::<f64>().is_ok())
            .collect();
        assert!(!ticks.is_empty(), "{figure}");
        for t in &ticks {
            let decimals = t.split_once('.').map_or(0, |(_, d)| d.len());
            assert!(decimals <= 2, "{figure}: tick label {t} in {ticks:?}");
        }
    }
    let f = svg(
        &l.app,
        &format!("{}/plots/reproduction.svg", l.base),
        &l.key,
    )
    .await;
    // The bands of the still joints are drawn with no area: every point of the polygon's
    // upper edge is also a point of its lower edge.
    let flat = f
        .doc()
        .descendants()
        .filter(|n| n.has_tag_name("polygon") && n.attribute("fill") == Some("#E69F00"))
        .filter(|n| {
            let pts: Vec<&str> = n.attribute("points").unwrap().split_whitespace().collect();
            let (upper, lower) = pts.split_at(pts.len() / 2);
            upper.iter().rev().eq(lower.iter())
        })
        .count();
    assert!(
        flat >= 5,
        "{flat} flat bands for the 5 joints that do not move"
    );
}

#[tokio::test]
async fn error_over_normalised_time_has_one_curve_per_joint() {
    let l = learned_snake().await;
    let f = svg(&l.app, &format!("{}/plots/error.svg", l.base), &l.key).await;
    let palette = [
        "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000",
    ];
    for (j, colour) in palette.iter().enumerate() {
        assert_eq!(f.polylines(colour, "2"), 2, "j{}: curve and legend", j + 1);
        assert!(f.has_text(&format!("j{}", j + 1)));
    }
    assert!(f.has_text("error (%)"));
    assert!(f.has_text("normalised time s (1)"));
}

#[tokio::test]
async fn kernels_show_both_layouts_with_the_stored_count_and_the_critical_points() {
    let l = learned_snake().await;
    let j2 = l.summary["subtasks"][0]["dimensions"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["space"] == "joint" && d["name"] == "j2")
        .unwrap()["kernels"]
        .as_u64()
        .unwrap() as usize;
    let f = svg(
        &l.app,
        &format!("{}/plots/kernels.svg?dimension=j2", l.base),
        &l.key,
    )
    .await;
    // Every kernel in both panels, one legend key.
    assert_eq!(f.polylines(BLUE, "1"), 2 * j2 + 1);
    assert!(
        f.has_text(&format!("equal (in use): {j2} kernels")),
        "{:?}",
        f.texts()
    );
    assert!(f.has_text(&format!("optimized: {j2} kernels")));
    // The Snake's second coordinate turns several times: its critical points are marked in
    // both panels and in the legend.
    let critical = f
        .texts()
        .into_iter()
        .find_map(|t| {
            t.strip_prefix("critical point (")
                .and_then(|r| r.strip_suffix(')'))
                .map(|n| n.parse::<usize>().unwrap())
        })
        .expect("a critical point legend entry");
    assert!(critical >= 2, "{critical}");
    assert_eq!(f.count("circle", "fill", VERMILLION), 2 * critical + 1);

    l.app
        .get(
            &format!("{}/plots/kernels.svg?dimension=q9", l.base),
            &l.key,
        )
        .expect_problem(400, "invalid_parameter")
        .await;
    l.app
        .get(&format!("{}/plots/kernels.svg?subtask=3", l.base), &l.key)
        .expect_problem(400, "invalid_parameter")
        .await;
}

#[tokio::test]
async fn a_plan_is_drawn_against_the_recording_and_refused_like_a_plan() {
    let l = learned_snake().await;
    let f = svg(
        &l.app,
        &format!(
            "{}/plots/plan.svg?goal=0.3,0.7,0,-1.6,0,0.7,0&duration=5",
            l.base
        ),
        &l.key,
    )
    .await;
    assert_eq!(f.polylines(BLACK, "3"), 8, "recorded, per joint and legend");
    assert_eq!(f.polylines(BLUE, "2"), 8, "planned, per joint and legend");
    assert!(f.has_text("planned (1)"));
    l.app
        .get(
            &format!("{}/plots/plan.svg?goal=9,0,0,0,0,0,0", l.base),
            &l.key,
        )
        .expect_problem(422, "joint_limit_exceeded")
        .await;
}

#[tokio::test]
async fn the_fan_of_a_task_without_objects_moves_its_final_position() {
    let l = learned_snake().await;
    let f = svg(
        &l.app,
        &format!("{}/plots/fan.svg?size=3&spacing=0.01", l.base),
        &l.key,
    )
    .await;
    // Two views, each with the recorded path and the 8 positions around it; a legend key each.
    assert_eq!(f.polylines(BLACK, "3"), 3);
    assert_eq!(f.polylines(BLUE, "1"), 2 * 8 + 1);
    assert!(f.has_text("planned (8)"), "{:?}", f.texts());
    assert!(f.has_text("goal asked for"));
    assert!(f.has_text("from above") && f.has_text("from the front"));
    assert!(f.has_text("x (mm)") && f.has_text("y (mm)") && f.has_text("z (mm)"));
    for bad in ["size=1", "size=4", "size=13", "spacing=0.9", "spacing=0"] {
        assert_eq!(
            l.app
                .get(&format!("{}/plots/fan.svg?{bad}", l.base), &l.key)
                .problem_code(422)
                .await,
            "invalid_grid",
            "{bad}"
        );
    }
}

#[tokio::test]
async fn an_activity_is_drawn_per_subtask_and_its_fan_moves_the_object() {
    use dmp_planner::activities::{builtin, generate_demonstration, Scene, SyntheticConfig};
    let (app, s) = spawn_clinic("Clinic ADL").await;
    let trials = generate_demonstration(
        &builtin("drinking").unwrap(),
        &Scene::default(),
        2,
        1,
        &SyntheticConfig::default(),
    )
    .unwrap();
    let base = s.task("drinking");
    app.post(&format!("{base}/demonstrations"), &s.clinician)
        .json(&dmp_planner::cli::adl::upload_json(&trials))
        .expect_status(201)
        .await;

    // Four subtasks chained on one time axis, three boundaries between them.
    let f = svg(
        &app,
        &format!("{base}/plots/reproduction.svg"),
        &s.clinician,
    )
    .await;
    assert_eq!(f.polylines(BLACK, "3"), 8);
    assert!(f.has_text("subtask boundary"));
    assert!(
        f.texts()
            .iter()
            .any(|t| t.contains("4 subtask(s), 2 trial(s)")),
        "{:?}",
        f.texts()
    );
    let k = svg(
        &app,
        &format!("{base}/plots/kernels.svg?subtask=3&dimension=j4"),
        &s.clinician,
    )
    .await;
    assert!(k.has_text("drinking: kernels of j4 in subtask 3"));

    // A plan for the glass moved by 2 cm (in Cartesian space, every sample checked by inverse
    // kinematics), from the nearest recorded set, drawn against the recorded movement; slower
    // than the demonstration's 10 s, so no joint is too fast.
    let g = dmp_planner::activities::Scene::default().objects["glass"];
    let f = svg(
        &app,
        &format!(
            "{base}/plots/plan.svg?space=cartesian&joint_setpoints=true&duration=14&objects=glass:{},{},{}",
            g.x,
            g.y + 0.02,
            g.z
        ),
        &s.clinician,
    )
    .await;
    assert_eq!(
        f.polylines(BLUE, "2"),
        4,
        "the plan, per coordinate and legend"
    );
    assert!(f.has_text("drinking: plan and recorded movement"));
    assert!(f.has_text("x (mm)") && f.has_text("z (mm)"));

    // The glass moved over the 5 x 5 grid (the recorded position left out): every position
    // is planned or counted as refused.
    let f = svg(&app, &format!("{base}/plots/fan.svg"), &s.clinician).await;
    assert!(f.has_text("hand target that moved with the object"));
    let subtitle = f
        .texts()
        .into_iter()
        .find(|t| t.starts_with("hand path; glass moved on a 5 x 5 grid, 100 mm apart"))
        .expect("the fan says what moved");
    assert!(subtitle.contains("Cartesian space"), "{subtitle}");
    let refused = subtitle
        .split("; ")
        .find_map(|p| p.strip_suffix(" of 24 refused"))
        .map_or(0, |n| n.parse::<usize>().unwrap());
    let planned = 24 - refused;
    assert!(planned > 0, "{subtitle}");
    assert!(f.has_text(&format!("planned ({planned})")));
    assert_eq!(f.polylines(BLUE, "1"), 2 * planned + 1);
}

#[tokio::test]
async fn figures_are_scoped_like_the_data() {
    let l = learned_snake().await;
    let other = l.app.clinic_setup("Clinic B").await;
    for plot in ["reproduction", "error", "kernels", "plan", "fan"] {
        let path = format!("{}/plots/{plot}.svg", l.base);
        assert_eq!(
            l.app.get(&path, &other.clinician).problem_code(404).await,
            "unknown_patient",
            "{plot}"
        );
        assert_eq!(
            l.app.get(&path, &other.bridge).problem_code(403).await,
            "forbidden",
            "{plot}"
        );
        assert_eq!(
            l.app.client.get(l.app.url(&path)).problem_code(401).await,
            "unauthorized",
            "{plot}"
        );
    }
    let path = format!("/v1/patients/{}/tasks/snake/plots/error.svg", other.patient);
    l.app
        .get(&path, &other.clinician)
        .expect_problem(404, "unknown_task")
        .await;
}

#[tokio::test]
async fn a_background_learn_reports_progress_then_the_summary() {
    let (app, s) = spawn_clinic("Clinic A").await;
    let base = s.task("snake");
    // A fixed, large search bound and the LWR regression: many fits per dimension.
    let res = upload_snake(&app, &s, "?regression=lwr&max_nde=0.001&max_kernels=300")
        .header("prefer", "respond-async")
        .expect_status(202)
        .await;
    assert_eq!(res.headers()["preference-applied"], "respond-async");
    let location = res.headers()["location"].to_str().unwrap().to_string();
    assert!(
        location.starts_with(&format!("{base}/learn-jobs/")),
        "{location}"
    );
    let first: Value = res.json().await.unwrap();
    assert_eq!(first["state"], "running");

    let seen = std::sync::Mutex::new(Vec::new());
    let job = app
        .json_until(&location, &s.clinician, LEARN_WITHIN, |job| {
            seen.lock().unwrap().push(job["done"].as_u64().unwrap());
            job["state"] != "running"
        })
        .await;
    let seen = seen.into_inner().unwrap();
    assert_eq!(job["state"], "succeeded", "{job}");
    // 7 joints and one Cartesian space, one subtask.
    assert_eq!(job["total"], 8);
    assert_eq!(job["done"], 8);
    assert_eq!(job["progress"], 1.0);
    assert!(
        seen.windows(2).all(|w| w[0] <= w[1]),
        "progress never goes back: {seen:?}"
    );
    assert_eq!(job["summary"]["task"], "snake");
    // The learned task is the one the summary route shows.
    let summary = app.json(&base, &s.clinician).await;
    assert_eq!(summary["primitive_id"], job["summary"]["primitive_id"]);

    // Another clinic cannot read the job.
    let other = app.clinic_setup("Clinic B").await;
    app.get(&location, &other.clinician)
        .expect_problem(404, "unknown_learn_job")
        .await;
    // A body that cannot be read is refused at once, as without the preference.
    let upload = format!("{base}/demonstrations");
    let unreadable = "t,j1,j2,j3,j4,j5,j6,j7\n0,0,0,0,0,0,0,x\n";
    app.post_csv(&upload, &s.clinician, unreadable)
        .header("prefer", "respond-async")
        .expect_problem(400, "malformed_csv")
        .await;
    // A learn that fails (a recording in which nothing moves) reports its problem in the job.
    let still: String = std::iter::once("t,j1,j2,j3,j4,j5,j6,j7".to_string())
        .chain((0..50).map(|k| format!("{},0,0.3,0,-1.2,0,0.6,0", k as f64 / 100.0)))
        .collect::<Vec<_>>()
        .join("\n");
    let res = app
        .post_csv(&upload, &s.clinician, still)
        .header("prefer", "respond-async")
        .expect_status(202)
        .await;
    let location = res.headers()["location"].to_str().unwrap().to_string();
    let job = app
        .json_until(&location, &s.clinician, LEARN_WITHIN, |job| {
            job["state"] != "running"
        })
        .await;
    assert_eq!(job["state"], "failed");
    assert_eq!(job["error"]["status"], 422);
    assert_eq!(job["error"]["code"], "learning_failed");
}

#[tokio::test]
async fn the_page_and_its_assets_are_served_from_the_binary() {
    let app = spawn_app().await;
    for (path, kind) in [
        ("/", "text/html; charset=utf-8"),
        ("/ui/app.js", "text/javascript; charset=utf-8"),
        ("/ui/app.css", "text/css; charset=utf-8"),
    ] {
        let res = app.anonymous(path).send().await.unwrap();
        assert_eq!(res.status(), 200, "{path}");
        assert_eq!(res.headers()["content-type"], kind, "{path}");
        let csp = res.headers()["content-security-policy"]
            .to_str()
            .unwrap()
            .to_string();
        assert!(csp.contains("default-src 'self'"), "{csp}");
        let body = res.text().await.unwrap();
        // Nothing from another origin: the clinic network may be closed.
        assert!(
            !body.contains("http://") && !body.contains("https://"),
            "{path}"
        );
    }
    let html = app.text("/").await;
    for id in [
        "key",
        "upload-file",
        "upload-task",
        "plan-goal",
        "figure-kind",
    ] {
        assert!(
            html.contains(&format!("<label for=\"{id}\"")),
            "{id} has a label"
        );
    }
}

#[tokio::test]
async fn an_execution_shows_commanded_against_measured_once_the_bridge_reports_its_trace() {
    let (app, s) = spawn_clinic("Clinic A").await;
    let base = s.task("snake");
    upload_snake(&app, &s, "?spaces=joint")
        .expect_status(201)
        .await;
    let exec = app
        .post(&format!("{base}/executions"), &s.clinician)
        .json(&serde_json::json!({ "robot": "lwr-1" }))
        .expect_json(201)
        .await;
    let id = exec["id"].as_str().unwrap();
    let figure = format!("{base}/executions/{id}/tracking.svg");
    app.get(&figure, &s.clinician)
        .expect_problem(422, "figure_unavailable")
        .await;

    let report = format!("/v1/robots/lwr-1/executions/{id}");
    let put = |body: Value| app.put(&report, &s.bridge).json(&body);
    put(serde_json::json!({ "state": "running" }))
        .expect_status(200)
        .await;
    let n = 200;
    let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
    let commanded: Vec<[f64; 7]> = t
        .iter()
        .map(|&x| [0.2 + 0.1 * x, 0.5, 0.0, -1.6, 0.0, 0.7, 0.0])
        .collect();
    let measured: Vec<[f64; 7]> = commanded
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let mut m = *c;
            m[0] -= 0.002 * (k as f64 / n as f64);
            m
        })
        .collect();
    let mut bad = serde_json::json!({ "state": "succeeded", "trace": { "t": t, "commanded": commanded, "measured": measured[..10] } });
    put(bad.take()).expect_problem(422, "invalid_trace").await;
    let body = put(serde_json::json!({
        "state": "succeeded",
        "trace": { "t": t, "commanded": commanded, "measured": measured }
    }))
    .expect_json(200)
    .await;
    assert!(
        body.get("trace").is_none(),
        "the trace is not echoed in the job"
    );

    let f = svg(&app, &figure, &s.clinician).await;
    assert_eq!(
        f.polylines(BLACK, "3"),
        8,
        "commanded, per joint and legend"
    );
    assert_eq!(f.polylines(BLUE, "2"), 8, "measured, per joint and legend");
    assert!(f.has_text("commanded") && f.has_text("measured") && f.has_text("tracking error"));
    assert!(f.has_text("j1: largest gap 0.11 deg"), "{:?}", f.texts());

    let other = app.clinic_setup("Clinic B").await;
    app.get(&figure, &other.clinician)
        .expect_problem(404, "unknown_patient")
        .await;
    app.get(&figure, &s.bridge)
        .expect_problem(403, "forbidden")
        .await;
}
