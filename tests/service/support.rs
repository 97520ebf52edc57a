//! The test harness: the real server on 127.0.0.1:0 over fresh storage, driven with reqwest
//! (zero-to-production's `spawn_app`).
//!
//! The storage is the backend of the test target (`crate::BACKEND`): `tests/service` runs
//! every test on SQLite files in a temporary directory, `tests/service_postgres` runs the
//! same files on a scratch PostgreSQL database ([`crate::postgres_db`]).

use crate::postgres_db::TestDatabase;
use dmp_planner::server::config::{open_postgres, open_sqlite};
use dmp_planner::{AppState, ServiceConfig};
use serde_json::{json, Value};
use sqlx::Connection;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

pub const ADMIN_KEY: &str = "test-admin-key-0123456789abcdefghijklmnop";

/// Which storage a test target runs the service on.
#[allow(dead_code)] // each target names one
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    Sqlite,
    Postgres,
}

/// What a server stores into, kept across a restart: always a temporary directory (the SQLite
/// files, or export snapshots), and the database on PostgreSQL.
pub struct TestData {
    pub dir: tempfile::TempDir,
    pub db: Option<Arc<TestDatabase>>,
}

impl TestData {
    pub async fn new() -> TestData {
        TestData {
            dir: tempfile::tempdir().expect("temp dir"),
            db: match crate::BACKEND {
                Backend::Sqlite => None,
                Backend::Postgres => Some(Arc::new(TestDatabase::create().await)),
            },
        }
    }
}

#[allow(dead_code)] // not every test uses every part
pub struct TestApp {
    pub base: String,
    pub client: reqwest::Client,
    pub dir: tempfile::TempDir,
    pub db: Option<Arc<TestDatabase>>,
    shutdown: Option<oneshot::Sender<()>>,
    server: Option<JoinHandle<std::io::Result<()>>>,
}

pub async fn spawn_app() -> TestApp {
    spawn_app_with(ServiceConfig::default()).await
}

/// A server and one clinic on it, with a clinician key, a bridge key and one patient (see
/// [`TestApp::clinic_setup`]).
pub async fn spawn_clinic(name: &str) -> (TestApp, Setup) {
    let app = spawn_app().await;
    let s = app.clinic_setup(name).await;
    (app, s)
}

pub async fn spawn_app_with(config: ServiceConfig) -> TestApp {
    spawn_in(TestData::new().await, config).await
}

/// Start a server over existing data (to test restarts).
pub async fn spawn_in(data: TestData, config: ServiceConfig) -> TestApp {
    let TestData { dir, db } = data;
    let admin = Some(ADMIN_KEY.to_string());
    let storage = match &db {
        None => open_sqlite(dir.path(), 64, admin).await,
        Some(db) => open_postgres(db.config(&dir.path().join("tmp")), admin).await,
    }
    .expect("storage opens");
    let state = AppState::new(storage, config);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let base = format!("http://{}", listener.local_addr().unwrap());
    let (tx, rx) = oneshot::channel::<()>();
    let server = tokio::spawn(dmp_planner::run(listener, state, async {
        let _ = rx.await;
    }));
    let client = reqwest::Client::builder()
        .timeout(Duration::from_secs(60))
        .build()
        .unwrap();
    TestApp {
        base,
        client,
        dir,
        db,
        shutdown: Some(tx),
        server: Some(server),
    }
}

impl TestApp {
    pub fn url(&self, path: &str) -> String {
        format!("{}{}", self.base, path)
    }

    pub fn get(&self, path: &str, key: &str) -> reqwest::RequestBuilder {
        self.client.get(self.url(path)).bearer_auth(key)
    }

    pub fn post(&self, path: &str, key: &str) -> reqwest::RequestBuilder {
        self.client.post(self.url(path)).bearer_auth(key)
    }

    pub fn delete(&self, path: &str, key: &str) -> reqwest::RequestBuilder {
        self.client.delete(self.url(path)).bearer_auth(key)
    }

    pub fn put(&self, path: &str, key: &str) -> reqwest::RequestBuilder {
        self.client.put(self.url(path)).bearer_auth(key)
    }

    /// A POST of `csv` to `path` as `text/csv` (an upload in the CSV format).
    pub fn post_csv(
        &self,
        path: &str,
        key: &str,
        csv: impl Into<reqwest::Body>,
    ) -> reqwest::RequestBuilder {
        self.post(path, key)
            .header("content-type", "text/csv")
            .body(csv)
    }

    /// A POST of raw f32 rows to `path` (an upload in the raw format), with the time step
    /// `dt` in its header, or without one (`None`).
    pub fn post_f32(
        &self,
        path: &str,
        key: &str,
        dt: Option<&str>,
        rows: Vec<u8>,
    ) -> reqwest::RequestBuilder {
        let req = self
            .post(path, key)
            .header("content-type", "application/octet-stream");
        match dt {
            Some(dt) => req.header("x-time-step", dt),
            None => req,
        }
        .body(rows)
    }

    /// A GET of `path` without a key.
    pub fn anonymous(&self, path: &str) -> reqwest::RequestBuilder {
        self.client.get(self.url(path))
    }

    /// The body of a GET of `path` without a key (a public page, the spec, the metrics).
    pub async fn text(&self, path: &str) -> String {
        let res = self.anonymous(path).send().await.unwrap();
        assert!(res.status().is_success(), "{path}: {}", res.status());
        res.text().await.unwrap()
    }

    pub async fn create_clinic(&self, name: &str) -> String {
        let clinic = self
            .post("/v1/clinics", ADMIN_KEY)
            .json(&json!({ "name": name }))
            .expect_json(201)
            .await;
        text_of(&clinic["id"])
    }

    pub async fn create_key(&self, clinic: &str, role: &str) -> String {
        let key = self
            .post(&format!("/v1/clinics/{clinic}/keys"), ADMIN_KEY)
            .json(&json!({ "role": role }))
            .expect_json(201)
            .await;
        text_of(&key["key"])
    }

    pub async fn create_patient(&self, key: &str) -> String {
        let patient = self
            .post("/v1/patients", key)
            .json(&json!({ "label": "P-001" }))
            .expect_json(201)
            .await;
        text_of(&patient["id"])
    }

    /// The JSON body of a GET of `path` with `key`, which must succeed.
    pub async fn json(&self, path: &str, key: &str) -> Value {
        let (what, res) = send(self.get(path, key)).await;
        let got = res.status();
        let body = res.text().await.unwrap();
        assert!(got.is_success(), "{what}: {got} {body}");
        serde_json::from_str(&body).unwrap_or_else(|e| panic!("{what}: {e}: {body}"))
    }

    /// POSTs `body` as JSON to `path` with `key`; the answer must have `status`; its JSON body.
    pub async fn post_json(&self, path: &str, key: &str, body: &Value, status: u16) -> Value {
        self.post(path, key).json(body).expect_json(status).await
    }

    /// GETs `path` with `key` every 20 ms until `done` accepts the JSON body (of any status:
    /// a route may answer a problem until what is awaited exists), and returns it; fails the
    /// test after `within`, showing the last body (no test waits without a bound).
    pub async fn json_until(
        &self,
        path: &str,
        key: &str,
        within: Duration,
        done: impl Fn(&Value) -> bool,
    ) -> Value {
        let deadline = tokio::time::Instant::now() + within;
        loop {
            let res = self.get(path, key).send().await.unwrap();
            let v: Value = res.json().await.unwrap();
            if done(&v) {
                return v;
            }
            assert!(
                tokio::time::Instant::now() < deadline,
                "{path}: not done within {within:?}, last: {v}"
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// [`Self::clinic_setup`] with the patient's `drinking` learned from two trials.
    pub async fn learned_setup(&self, name: &str) -> Setup {
        let s = self.clinic_setup(name).await;
        self.upload(&s, "drinking", &upload_json(2)).await;
        s
    }

    /// The tasks of the setup's patient (its `tasks` list), as its clinician reads them.
    pub async fn tasks(&self, s: &Setup) -> Value {
        let path = format!("{}/tasks", s.patient_path());
        self.json(&path, &s.clinician).await["tasks"].clone()
    }

    /// Uploads `body` (JSON) as the demonstration of the setup's patient's `task`, which must
    /// be learned (201); the summary.
    pub async fn upload(&self, s: &Setup, task: &str, body: &Value) -> Value {
        let path = format!("{}/demonstrations", s.task(task));
        self.post_json(&path, &s.clinician, body, 201).await
    }

    /// A clinic with a clinician key, a bridge key and one patient.
    pub async fn clinic_setup(&self, name: &str) -> Setup {
        let clinic = self.create_clinic(name).await;
        let clinician = self.create_key(&clinic, "clinician").await;
        let bridge = self.create_key(&clinic, "bridge").await;
        let patient = self.create_patient(&clinician).await;
        Setup {
            clinic,
            clinician,
            bridge,
            patient,
        }
    }

    #[allow(dead_code)]
    /// Stop gracefully; returns the data for a restart.
    pub async fn stop(mut self) -> TestData {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(server) = self.server.take() {
            server.await.unwrap().unwrap();
        }
        TestData {
            dir: std::mem::replace(&mut self.dir, tempfile::tempdir().unwrap()),
            db: self.db.take(),
        }
    }

    #[allow(dead_code)]
    /// Is anything of the patient stored? On SQLite: its file. On PostgreSQL: any row naming
    /// it, counted as the superuser (past the row-level-security policies).
    pub async fn patient_data_exists(&self, clinic: &str, patient: &str) -> bool {
        match &self.db {
            None => self
                .dir
                .path()
                .join("clinics")
                .join(clinic)
                .join("patients")
                .join(format!("{patient}.db"))
                .exists(),
            Some(db) => {
                let mut conn = sqlx::PgConnection::connect_with(&db.superuser())
                    .await
                    .unwrap();
                let id = uuid::Uuid::parse_str(patient).unwrap();
                let mut rows = 0i64;
                for (table, column) in [
                    ("patients", "id"),
                    ("demonstrations", "patient_id"),
                    ("trials", "patient_id"),
                    ("primitives", "patient_id"),
                    ("subtasks", "patient_id"),
                    ("spaces", "patient_id"),
                    ("dimensions", "patient_id"),
                    ("executions", "patient_id"),
                    ("robot_jobs", "patient_id"),
                ] {
                    let n: i64 = sqlx::query_scalar(&format!(
                        "SELECT COUNT(*) FROM {table} WHERE {column} = $1"
                    ))
                    .bind(id)
                    .fetch_one(&mut conn)
                    .await
                    .unwrap();
                    rows += n;
                }
                let _ = conn.close().await;
                rows > 0
            }
        }
    }
}

impl Drop for TestApp {
    fn drop(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
    }
}

pub struct Setup {
    pub clinic: String,
    pub clinician: String,
    pub bridge: String,
    pub patient: String,
}

impl Setup {
    /// The patient's resource, `/v1/patients/{id}`.
    pub fn patient_path(&self) -> String {
        format!("/v1/patients/{}", self.patient)
    }

    /// The patient's `task`, `/v1/patients/{id}/tasks/{task}`.
    pub fn task(&self, task: &str) -> String {
        format!("/v1/patients/{}/tasks/{task}", self.patient)
    }
}

/// A JSON array of numbers as numbers.
/// The string `field` of every element of the array `list` of `v` (the ids of a listing, the
/// names of a catalogue), in order.
pub fn strings_of<'a>(v: &'a Value, list: &str, field: &str) -> Vec<&'a str> {
    v[list]
        .as_array()
        .unwrap_or_else(|| panic!("no array {list} in {v}"))
        .iter()
        .map(|e| {
            e[field]
                .as_str()
                .unwrap_or_else(|| panic!("no string {field} in {e}"))
        })
        .collect()
}

pub fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap_or_else(|| panic!("not a number: {x}")))
        .collect()
}

/// A JSON string member as a `String`; fails the test on anything else.
pub fn text_of(v: &Value) -> String {
    v.as_str()
        .unwrap_or_else(|| panic!("not a string: {v}"))
        .to_string()
}

/// Minimum-jerk blend from 0 to 1 over s in [0, 1].
fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

/// A smooth 7-joint trial at `hz`: a reach from `q0` to `q1`, a pause, a return to `q0`
/// (two sub-movements), with a per-trial variation `wobble` so trials differ.
pub fn trial(hz: f64, wobble: f64) -> (Vec<f64>, Vec<[f64; 7]>) {
    let q0 = [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0];
    let q1 = [0.6, 0.7, -0.3, -0.6, 0.4, 0.2, 0.5];
    let (reach, pause, back) = (1.5, 0.5, 1.5);
    let total = reach + pause + back;
    let n = (total * hz) as usize + 1;
    let mut t = Vec::with_capacity(n);
    let mut q = Vec::with_capacity(n);
    for k in 0..n {
        let time = k as f64 / hz;
        let a = if time <= reach {
            min_jerk(time / reach)
        } else if time <= reach + pause {
            1.0
        } else {
            1.0 - min_jerk((time - reach - pause) / back)
        };
        let mut row = [0.0; 7];
        for j in 0..7 {
            let bump = wobble * (std::f64::consts::PI * a).sin() * (j as f64 + 1.0) / 7.0;
            row[j] = q0[j] + a * (q1[j] - q0[j]) + bump;
        }
        t.push(time);
        q.push(row);
    }
    (t, q)
}

pub fn trial_json(hz: f64, wobble: f64) -> Value {
    let (t, q) = trial(hz, wobble);
    json!({ "t": t, "joints": q })
}

/// An upload of `trials` trials at 100 Hz.
pub fn upload_json(trials: usize) -> Value {
    let trials: Vec<Value> = (0..trials)
        .map(|i| trial_json(100.0, 0.02 * i as f64))
        .collect();
    json!({ "trials": trials })
}

/// Joint rows as the raw upload format: little-endian f32, 7 to a row.
pub fn f32_rows(rows: &[[f64; 7]]) -> Vec<u8> {
    rows.iter()
        .flatten()
        .flat_map(|v| (*v as f32).to_le_bytes())
        .collect()
}

pub fn trial_csv(hz: f64) -> String {
    let (t, q) = trial(hz, 0.0);
    let mut s = String::from("t,j1,j2,j3,j4,j5,j6,j7\n");
    for (time, row) in t.iter().zip(&q) {
        s.push_str(&format!("{time}"));
        for v in row {
            s.push_str(&format!(",{v}"));
        }
        s.push('\n');
    }
    s
}

/// Sending a request and checking its answer in one step, so that a test says what it expects
/// of the answer (a status, a problem's code) and the failure names the request.
#[allow(async_fn_in_trait)] // implemented for reqwest's builder only, awaited in these tests
pub trait Expect {
    /// Sends the request; the answer must have `status`, else the test fails showing the
    /// request and the body. The answer, for its headers or its body.
    async fn expect_status(self, status: u16) -> reqwest::Response;

    /// Sends the request; the answer must have `status`; its JSON body.
    async fn expect_json(self, status: u16) -> Value;

    /// Sends the request; the answer must be a problem ([`problem`]) with `status`; its code.
    async fn problem_code(self, status: u16) -> String;

    /// Sends the request; the answer must be a problem with `status` and `code`.
    async fn expect_problem(self, status: u16, code: &str);
}

impl Expect for reqwest::RequestBuilder {
    async fn expect_status(self, status: u16) -> reqwest::Response {
        let (what, res) = send(self).await;
        if res.status() != status {
            let got = res.status();
            panic!("{what}: {got}, not {status}: {}", res.text().await.unwrap());
        }
        res
    }

    async fn expect_json(self, status: u16) -> Value {
        let (what, res) = send(self).await;
        let got = res.status();
        let body = res.text().await.unwrap();
        assert_eq!(got, status, "{what}: {body}");
        serde_json::from_str(&body).unwrap_or_else(|e| panic!("{what}: {e}: {body}"))
    }

    async fn problem_code(self, status: u16) -> String {
        let (what, res) = send(self).await;
        read_problem(res, status, &what).await
    }

    async fn expect_problem(self, status: u16, code: &str) {
        let (what, res) = send(self).await;
        assert_eq!(read_problem(res, status, &what).await, code, "{what}");
    }
}

/// Sends `req`; its method and URL (for a failure's message) and the answer.
async fn send(req: reqwest::RequestBuilder) -> (String, reqwest::Response) {
    let (client, req) = req.build_split();
    let req = req.expect("a well-formed request");
    let what = format!("{} {}", req.method(), req.url());
    (what, client.execute(req).await.unwrap())
}

/// The problem's `code`, asserting the response is problem+json with the given status.
pub async fn problem(res: reqwest::Response, status: u16) -> String {
    read_problem(res, status, "the answer").await
}

/// [`problem`], naming `what` was asked in a failure.
async fn read_problem(res: reqwest::Response, status: u16, what: &str) -> String {
    let content_type = res
        .headers()
        .get("content-type")
        .map(|v| v.to_str().unwrap().to_string());
    let got = res.status().as_u16();
    let body = res.text().await.unwrap();
    assert_eq!(
        content_type.as_deref(),
        Some("application/problem+json"),
        "{what}: {got} {body}"
    );
    let body: Value = serde_json::from_str(&body).unwrap();
    assert_eq!(got, status, "{what}: {body}");
    for field in ["type", "title", "status", "code", "detail"] {
        assert!(body.get(field).is_some(), "problem without {field}: {body}");
    }
    body["code"].as_str().unwrap().to_string()
}

/// A LASA shape as a 7-joint recording: its x and y (mm) drive joints 1 and 2 (0.01 rad per
/// mm, about a rest posture), the other joints hold the rest posture.
pub fn lasa_as_joints(shape: &str) -> String {
    let path = format!(
        "{}/tests/data/lasa/{shape}/demo1.csv",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(path).expect("LASA file");
    let mut out = String::from("t,j1,j2,j3,j4,j5,j6,j7\n");
    for line in text.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        out.push_str(&format!(
            "{},{},{},0,-1.6,0,0.7,0\n",
            v[0],
            0.2 + 0.01 * v[1],
            0.5 + 0.01 * v[2]
        ));
    }
    out
}

/// `POST .../tasks/{task}/plan` with `body`, as the bridge asks; the request, to send.
pub fn plan_request(app: &TestApp, s: &Setup, task: &str, body: &Value) -> reqwest::RequestBuilder {
    app.post(&format!("{}/plan", s.task(task)), &s.bridge)
        .json(body)
}
