//! Load benchmark of the service (not a timed test): the real server on 127.0.0.1:0 over a
//! temporary data directory, driven over HTTP by closed-loop clients in the same process.
//!
//! Reports plan latency p50/p99 and throughput at 1, 16 and 64 concurrent clients (the
//! bridge's format, little-endian f32), and learn latency of a 5-trial upload (default
//! options: equal layout, kernel-count search, joint and Cartesian space). Then the same
//! plan request through the router in the benchmark's task, one at a time: the server's own
//! time and CPU per plan, without sockets or clients.
//!
//! Then the multi-clinic load: 10 clinics with 2 patients each, 64 clients spread over them,
//! planning (p50/p99, throughput), then uploading (uploads/s, p50/p99); the storage a
//! patient's task takes (bytes per patient per task, 20 patients with one 5-trial upload); and
//! plan latency in clinics of 10 to 10,000 stored primitives ([`clinic_size`]). Every load
//! gives the CPU per request of this process and, on PostgreSQL, of the database server
//! ([`db_cpu`]), which shares the cores.
//!
//! `cargo bench --bench service`; `DMP_BENCH_SECS` sets the seconds per load level (default
//! 5), `DMP_BENCH_UPLOADS` the number of timed uploads (default 10), `DMP_BENCH_LOG=json` or
//! `text` the service's own logs on standard output (default none). Everything runs on each
//! backend of `DMP_BENCH_BACKENDS` in turn, in one process, and a table compares them at the
//! end: `sqlite,postgres` by default when `DMP_TEST_POSTGRES_URL` names a PostgreSQL server
//! (a superuser's URL, as for the tests: the run gets a scratch database of its own), else
//! `sqlite` alone. `.ci/postgres.sh start DIR PORT durable` starts a server with its default
//! durability (fsync on), which is what the README's figures use. The last table puts the
//! backends side by side, with the ratio of the last to the first.

#[path = "service/clinic_size.rs"]
mod clinic_size;
#[path = "service/db_cpu.rs"]
mod db_cpu;
#[path = "../tests/service/postgres_db.rs"]
mod postgres_db;
#[path = "service/raw_http.rs"]
mod raw_http;

/// The service binary's allocator (see `src/main.rs`), so the benchmark measures what runs.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use dmp_planner::server::config::{open_postgres, open_sqlite};
use dmp_planner::{AppState, ServiceConfig};
use postgres_db::TestDatabase;
use serde_json::{json, Value};
use sqlx::Connection;
use std::sync::Arc;
use std::time::{Duration, Instant};

const ADMIN: &str = "bench-admin-key-0123456789abcdefghijklmnopqrstuvwxyz";

/// The bridge's plan request, under a patient: a new start, the recorded goals, 100 Hz.
const PLAN: &str = "tasks/drinking/plan?start=0.05,0.35,0.02,-1.1,0.05,0.55,0.05&dt=0.01";

fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

/// A 4 s reach-pause-return of the 7 joints at `hz`, varied by `wobble`.
fn trial(hz: f64, wobble: f64) -> Value {
    let q0 = [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0];
    let q1 = [0.6, 0.7, -0.3, -0.6, 0.4, 0.2, 0.5];
    let n = (4.0 * hz) as usize + 1;
    let mut t = Vec::with_capacity(n);
    let mut q = Vec::with_capacity(n);
    for k in 0..n {
        let time = k as f64 / hz;
        let a = if time <= 1.75 {
            min_jerk(time / 1.75)
        } else if time <= 2.25 {
            1.0
        } else {
            1.0 - min_jerk((time - 2.25) / 1.75)
        };
        let row: Vec<f64> = (0..7)
            .map(|j| {
                q0[j]
                    + a * (q1[j] - q0[j])
                    + wobble * (std::f64::consts::PI * a).sin() * (j as f64 + 1.0) / 7.0
            })
            .collect();
        t.push(time);
        q.push(row);
    }
    json!({ "t": t, "joints": q })
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    if sorted.is_empty() {
        return Duration::ZERO;
    }
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i]
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn env_f64(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

async fn post_json(client: &reqwest::Client, url: String, key: &str, body: &Value) -> Value {
    let res = client
        .post(url)
        .bearer_auth(key)
        .json(body)
        .send()
        .await
        .unwrap();
    assert!(res.status().is_success(), "{}", res.status());
    res.json().await.unwrap()
}

/// Make a clinic with its two keys; returns (clinic id, clinician, bridge).
async fn clinic_with_keys(
    client: &reqwest::Client,
    base: &str,
    name: &str,
) -> (String, String, String) {
    let clinic = post_json(
        client,
        format!("{base}/v1/clinics"),
        ADMIN,
        &json!({ "name": name }),
    )
    .await;
    let clinic = clinic["id"].as_str().unwrap().to_string();
    let mut keys = Vec::new();
    for role in ["clinician", "bridge"] {
        let k = post_json(
            client,
            format!("{base}/v1/clinics/{clinic}/keys"),
            ADMIN,
            &json!({ "role": role }),
        )
        .await;
        keys.push(k["key"].as_str().unwrap().to_string());
    }
    let bridge = keys.pop().unwrap();
    (clinic, keys.pop().unwrap(), bridge)
}

async fn new_patient(client: &reqwest::Client, base: &str, clinician: &str) -> String {
    post_json(client, format!("{base}/v1/patients"), clinician, &json!({})).await["id"]
        .as_str()
        .unwrap()
        .to_string()
}

/// One plan in the bridge's format: its rows (the `x-rows` header) and bytes.
async fn probe_plan(client: &reqwest::Client, url: &str, bridge: &str) -> (String, usize) {
    let res = client
        .get(url)
        .bearer_auth(bridge)
        .header("accept", "application/octet-stream")
        .send()
        .await
        .unwrap();
    let rows = res.headers()["x-rows"].to_str().unwrap().to_string();
    (rows, res.bytes().await.unwrap().len())
}

/// One load level: the latencies of its requests (sorted), its wall time, the CPU time the
/// process (server and clients) spent in it and, on PostgreSQL, the database server's
/// ([`db_cpu`]), all in seconds.
pub struct Run {
    pub lat: Vec<Duration>,
    pub wall: f64,
    pub cpu: f64,
    pub db_cpu: f64,
}

/// CPU time (user and system) of this process so far, seconds. Less sensitive than the wall
/// time to what else the shared machine runs, so a change is judged by CPU per request too.
fn process_cpu() -> f64 {
    // SAFETY: getrusage only writes the struct it is given.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) };
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    secs(usage.ru_utime) + secs(usage.ru_stime)
}

/// Runs `clients` closed-loop clients for `secs`: `client(i, until)` spawns client `i`, which
/// returns its latencies once `until` has passed.
pub async fn run_clients(
    clients: usize,
    secs: f64,
    client: impl Fn(usize, Instant) -> tokio::task::JoinHandle<Vec<Duration>>,
) -> Run {
    let until = Instant::now() + Duration::from_secs_f64(secs);
    let (started, cpu, db) = (Instant::now(), process_cpu(), db_cpu::seconds());
    let tasks: Vec<_> = (0..clients).map(|i| client(i, until)).collect();
    let mut lat = Vec::new();
    for t in tasks {
        lat.extend(t.await.expect("client task"));
    }
    let wall = started.elapsed().as_secs_f64();
    let (cpu, db_cpu) = (process_cpu() - cpu, db_cpu::seconds() - db);
    lat.sort();
    Run {
        lat,
        wall,
        cpu,
        db_cpu,
    }
}

/// The plan request through the service's router, one after another for `secs` on one task:
/// what the server spends on a plan without the sockets, the connections' tasks or the
/// clients (every response must succeed).
async fn in_process(router: &axum::Router, path: &str, auth: &str, secs: f64) -> Run {
    use tower::ServiceExt;
    let (router, path) = (router.clone(), path.to_string());
    let auth = axum::http::HeaderValue::from_str(auth).unwrap();
    run_clients(1, secs, move |_, until| {
        let (router, path, auth) = (router.clone(), path.clone(), auth.clone());
        tokio::spawn(async move {
            let mut lat = Vec::new();
            while Instant::now() < until {
                let t = Instant::now();
                let request = axum::http::Request::get(path.as_str())
                    .header("authorization", auth.clone())
                    .header("accept", "application/octet-stream")
                    .body(axum::body::Body::empty())
                    .unwrap();
                let response = router.clone().oneshot(request).await.unwrap();
                assert!(response.status().is_success(), "{}", response.status());
                let body = axum::body::to_bytes(response.into_body(), usize::MAX)
                    .await
                    .unwrap();
                assert!(!body.is_empty());
                lat.push(t.elapsed());
            }
            lat
        })
    })
    .await
}

/// `clients` closed-loop reqwest clients for `secs`, client `i` sending `request(i)` (every
/// request must succeed).
async fn closed_loop<F>(clients: usize, secs: f64, request: F) -> Run
where
    F: Fn(usize) -> reqwest::RequestBuilder + Send + Sync + 'static,
{
    let request = Arc::new(request);
    run_clients(clients, secs, |i, until| {
        let request = request.clone();
        tokio::spawn(async move {
            let mut lat = Vec::new();
            while Instant::now() < until {
                let t = Instant::now();
                let res = request(i).send().await.unwrap();
                let status = res.status();
                let _ = res.bytes().await.unwrap();
                assert!(status.is_success(), "{status}");
                lat.push(t.elapsed());
            }
            lat
        })
    })
    .await
}

/// Requests, throughput, latency and CPU per request (the process's, the database's) of one
/// load.
#[derive(Debug, Clone, Copy, Default)]
struct Load {
    requests: usize,
    per_second: f64,
    p50_ms: f64,
    p99_ms: f64,
    cpu_us: f64,
    db_cpu_us: f64,
}

impl Load {
    fn of(run: &Run) -> Load {
        let n = run.lat.len().max(1) as f64;
        Load {
            requests: run.lat.len(),
            per_second: run.lat.len() as f64 / run.wall,
            p50_ms: ms(percentile(&run.lat, 0.5)),
            p99_ms: ms(percentile(&run.lat, 0.99)),
            cpu_us: run.cpu / n * 1e6,
            db_cpu_us: run.db_cpu / n * 1e6,
        }
    }
}

/// What one backend gave, for the comparison at the end.
struct Summary {
    backend: &'static str,
    /// The 10-clinic plan load in the backend's own turn.
    plans: Load,
    /// The same load, the backends alternated ([`alternate`]).
    alternated: Load,
    /// The router alone, one plan at a time: wall and CPU (process and database) us per plan.
    router: Load,
    uploads: Load,
    sizes: Vec<clinic_size::SizeRow>,
    database_bytes: u64,
    disk_bytes: Option<i64>,
}

/// (clinician, bridge, patient) of each patient of the 10-clinic load.
type Targets = Arc<Vec<(String, String, String)>>;

/// The 10-clinic plan load: 64 clients, client i planning for patient i mod 20.
async fn clinics_plans(client: &reqwest::Client, base: &str, targets: &Targets, secs: f64) -> Run {
    closed_loop(CLINIC_CLIENTS, secs, {
        let (client, base, targets) = (client.clone(), base.to_string(), targets.clone());
        move |i| {
            let (_, bridge, patient) = &targets[i % targets.len()];
            client
                .get(format!("{base}/v1/patients/{patient}/{PLAN}"))
                .bearer_auth(bridge)
                .header("accept", "application/octet-stream")
        }
    })
    .await
}

const CLINIC_CLIENTS: usize = 64;

/// 10 clinics x 2 patients, 64 clients spread over them: plans, then uploads.
async fn clinics_load(client: &reqwest::Client, base: &str, secs: f64) -> (Load, Load, Targets) {
    const CLINICS: usize = 10;
    const PATIENTS: usize = 2;
    const CLIENTS: usize = CLINIC_CLIENTS;
    let upload = Arc::new(
        json!({ "trials": (0..5).map(|i| trial(100.0, 0.02 * i as f64)).collect::<Vec<_>>() }),
    );
    // (clinician, bridge, patient) per target.
    let mut targets = Vec::new();
    for c in 0..CLINICS {
        let (_, clinician, bridge) = clinic_with_keys(client, base, &format!("load {c}")).await;
        for _ in 0..PATIENTS {
            let patient = new_patient(client, base, &clinician).await;
            post_json(
                client,
                format!("{base}/v1/patients/{patient}/tasks/drinking/demonstrations"),
                &clinician,
                &upload,
            )
            .await;
            targets.push((clinician.clone(), bridge.clone(), patient));
        }
    }
    let targets = Arc::new(targets);
    let (_, bridge, patient) = &targets[0];
    let (rows, bytes) = probe_plan(
        client,
        &format!("{base}/v1/patients/{patient}/{PLAN}"),
        bridge,
    )
    .await;
    println!(
        "{CLINICS} clinics x {PATIENTS} patients, {CLIENTS} clients (client i -> patient i mod {}), plans of {rows} samples ({bytes} bytes):",
        CLINICS * PATIENTS
    );
    println!("load     requests  throughput/s  p50 ms  p99 ms  max ms  cpu/req us  db cpu/req us");
    let plans = clinics_plans(client, base, &targets, secs).await;
    report("plan", &plans);
    let uploads = closed_loop(CLIENTS, secs, {
        let (client, base, targets) = (client.clone(), base.to_string(), targets.clone());
        move |i| {
            let (clinician, _, patient) = &targets[i % targets.len()];
            client
                .post(format!(
                    "{base}/v1/patients/{patient}/tasks/drinking/demonstrations"
                ))
                .bearer_auth(clinician)
                .json(upload.as_ref())
        }
    })
    .await;
    report("upload", &uploads);
    println!("(upload: 5 trials x 401 samples, 4 s at 100 Hz, default options)");
    (Load::of(&plans), Load::of(&uploads), targets)
}

/// Requests, throughput, p50, p99 and max latency, and CPU per request (the process's, the
/// database server's), as table cells.
fn load_cells(run: &Run) -> String {
    let load = Load::of(run);
    format!(
        "{:>8}  {:>12.1}  {:>6.2}  {:>6.2}  {:>6.2}  {:>10.1}  {:>13.1}",
        load.requests,
        load.per_second,
        load.p50_ms,
        load.p99_ms,
        ms(*run.lat.last().unwrap_or(&Duration::ZERO)),
        load.cpu_us,
        load.db_cpu_us
    )
}

/// One row of the plan table.
fn level_row(client: &str, clients: usize, run: &Run) {
    println!("{client:<7}  {clients:>7}  {}", load_cells(run));
}

fn report(what: &str, run: &Run) {
    println!("{what:<7}  {}", load_cells(run));
}

/// Bytes per patient per task: 20 new patients, one 5-trial upload each (4 s at 500 Hz, the
/// learn benchmark's), as the API reports them (`database_bytes`) and, on PostgreSQL, as the
/// tables grew on disk.
async fn sizes(
    client: &reqwest::Client,
    base: &str,
    db: Option<&TestDatabase>,
) -> (u64, Option<i64>) {
    const PATIENTS: usize = 20;
    let (_, clinician, _) = clinic_with_keys(client, base, "sizes").await;
    let upload =
        json!({ "trials": (0..5).map(|i| trial(500.0, 0.02 * i as f64)).collect::<Vec<_>>() });
    let relations = "SELECT SUM(pg_total_relation_size(c.oid))::bigint FROM pg_class c \
         WHERE c.relkind = 'r' AND c.relname IN ('patients', 'demonstrations', 'trials', 'primitives', \
         'subtasks', 'spaces', 'dimensions', 'executions', 'robot_jobs')";
    let mut root = match db {
        Some(db) => Some(
            sqlx::PgConnection::connect_with(&db.superuser())
                .await
                .unwrap(),
        ),
        None => None,
    };
    let disk_before: i64 = match root.as_mut() {
        Some(c) => sqlx::query_scalar(relations).fetch_one(c).await.unwrap(),
        None => 0,
    };
    let mut database_bytes = Vec::new();
    let mut parameter_bytes = 0;
    for _ in 0..PATIENTS {
        let patient = new_patient(client, base, &clinician).await;
        let s = post_json(
            client,
            format!("{base}/v1/patients/{patient}/tasks/drinking/demonstrations"),
            &clinician,
            &upload,
        )
        .await;
        parameter_bytes = s["parameter_bytes"].as_u64().unwrap();
        database_bytes.push(s["database_bytes"].as_u64().unwrap());
    }
    let raw = 5 * 2001 * 8 * 8;
    let mean = database_bytes.iter().sum::<u64>() / PATIENTS as u64;
    println!(
        "size per patient with one task (5 trials x 2001 samples, {raw} bytes of raw f64 samples, {parameter_bytes} parameter bytes): database_bytes {mean} (min {}, max {})",
        database_bytes.iter().min().unwrap(),
        database_bytes.iter().max().unwrap()
    );
    let mut disk = None;
    if let Some(c) = root.as_mut() {
        sqlx::query("CHECKPOINT").execute(&mut *c).await.unwrap();
        let disk_after: i64 = sqlx::query_scalar(relations)
            .fetch_one(&mut *c)
            .await
            .unwrap();
        let per = (disk_after - disk_before) / PATIENTS as i64;
        println!(
            "PostgreSQL tables and indexes grew by {per} bytes per patient-task ({PATIENTS} patients)"
        );
        disk = Some(per);
    }
    if let Some(c) = root {
        let _ = c.close().await;
    }
    (mean, disk)
}

/// (sum, count) of the plan and learn duration histograms of `/metrics`.
async fn server_times(client: &reqwest::Client, base: &str) -> ((f64, f64), (f64, f64)) {
    let metrics = client
        .get(format!("{base}/metrics"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let sum_count = |name: &str| -> (f64, f64) {
        let get = |suffix: &str| {
            metrics
                .lines()
                .filter(|l| l.starts_with(&format!("{name}{suffix}")))
                .filter_map(|l| l.rsplit(' ').next()?.parse::<f64>().ok())
                .sum::<f64>()
        };
        (get("_sum"), get("_count"))
    };
    (
        sum_count("dmp_plan_duration_seconds"),
        sum_count("dmp_learn_duration_seconds"),
    )
}

fn main() {
    // The service's own logs (a line per request, on standard output), as `serve` installs
    // them: `DMP_BENCH_LOG=json` or `text`; unset, the benchmark runs without logs.
    match std::env::var("DMP_BENCH_LOG").as_deref() {
        Ok("json") => dmp_planner::server::config::init_logging(true),
        Ok("text") => dmp_planner::server::config::init_logging(false),
        _ => {}
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap();
    runtime.block_on(async {
        let secs = env_f64("DMP_BENCH_SECS", 5.0);
        let uploads = env_f64("DMP_BENCH_UPLOADS", 10.0) as usize;
        let have_server = std::env::var_os(postgres_db::URL_VAR).is_some_and(|v| !v.is_empty());
        let backends = std::env::var("DMP_BENCH_BACKENDS").unwrap_or_else(|_| {
            if have_server {
                "sqlite,postgres".into()
            } else {
                println!(
                    "{} is not set: SQLite only (set it to a PostgreSQL superuser's URL for both)",
                    postgres_db::URL_VAR
                );
                "sqlite".into()
            }
        });
        let mut summaries = Vec::new();
        let mut live = Vec::new();
        for b in backends.split(',').map(str::trim) {
            let postgres = match b {
                "sqlite" => false,
                "postgres" => true,
                other => panic!("DMP_BENCH_BACKENDS: unknown backend {other:?} (sqlite, postgres)"),
            };
            let (summary, server) = bench(postgres, secs, uploads).await;
            summaries.push(summary);
            live.push(server);
            println!();
        }
        for (s, load) in summaries.iter_mut().zip(alternate(&live, secs).await) {
            s.alternated = load;
        }
        // Last, as filling the clinics leaves the databases busy with what they wrote.
        for (s, server) in summaries.iter_mut().zip(&live) {
            println!("backend: {}, plans by clinic size", server.backend);
            db_cpu::watch(server.postmaster);
            s.sizes = clinic_size::run(&server.state, &server.client, &server.base, secs).await;
            db_cpu::watch(None);
        }
        for server in live {
            server.stop().await;
        }
        compare(&summaries, secs);
    });
}

/// The backends side by side (the last against the first: PostgreSQL against SQLite by
/// default), from this one run.
fn compare(summaries: &[Summary], secs: f64) {
    let Some(first) = summaries.first() else {
        return;
    };
    let row = |name: &str, value: &dyn Fn(&Summary) -> f64, digits: usize| {
        let mut line = format!("{name:<38}");
        for s in summaries {
            line.push_str(&format!("  {:>12.digits$}", value(s)));
        }
        if summaries.len() > 1 {
            let last = summaries.last().map(value).unwrap_or(0.0);
            line.push_str(&format!("  {:>9.2}", last / value(first)));
        }
        println!("{line}");
    };
    println!("both backends, this run ({secs} s per load):");
    let mut head = format!("{:<38}", "");
    for s in summaries {
        head.push_str(&format!("  {:>12}", s.backend));
    }
    if summaries.len() > 1 {
        head.push_str(&format!("  {:>9}", "ratio"));
    }
    println!("{head}");
    println!(
        "10 clinics x 2 patients, 64 clients, plans, the backends alternated ({ALTERNATIONS} turns of {:.1} s each):",
        2.0 * secs / ALTERNATIONS as f64
    );
    row("  plans/s", &|s| s.alternated.per_second, 0);
    row("  p50 ms", &|s| s.alternated.p50_ms, 2);
    row("  p99 ms", &|s| s.alternated.p99_ms, 2);
    row(
        "  CPU per plan, service + clients, us",
        &|s| s.alternated.cpu_us,
        1,
    );
    row(
        "  CPU per plan, database server, us",
        &|s| s.alternated.db_cpu_us,
        1,
    );
    row(
        "  CPU per plan, all, us",
        &|s| s.alternated.cpu_us + s.alternated.db_cpu_us,
        1,
    );
    println!("the same load in each backend's own turn ({secs} s):");
    row("  plans/s", &|s| s.plans.per_second, 0);
    row("  p99 ms", &|s| s.plans.p99_ms, 2);
    println!("the router alone, one plan at a time:");
    row("  us per plan", &|s| 1e3 / s.router.per_second * 1e3, 1);
    row(
        "  CPU per plan, all, us",
        &|s| s.router.cpu_us + s.router.db_cpu_us,
        1,
    );
    println!("10 clinics, 64 clients, uploads:");
    row("  uploads/s", &|s| s.uploads.per_second, 1);
    row("  p50 ms", &|s| s.uploads.p50_ms, 1);
    row("  p99 ms", &|s| s.uploads.p99_ms, 1);
    println!("plan p50 ms, 1 client, by primitives stored in the clinic:");
    for (i, r) in first.sizes.iter().enumerate() {
        let of = |s: &Summary| s.sizes.get(i).map_or(f64::NAN, |r| r.p50_ms);
        row(&format!("  {}", r.primitives), &of, 3);
    }
    for s in summaries {
        if let (Some(small), Some(big)) = (s.sizes.first(), s.sizes.last()) {
            println!(
                "{}: p50 with {} primitives is {:+.1} % of that with {}",
                s.backend,
                big.primitives,
                100.0 * (big.p50_ms / small.p50_ms - 1.0),
                small.primitives
            );
        }
    }
    println!("bytes per patient-task:");
    for s in summaries {
        let disk = s
            .disk_bytes
            .map(|d| format!(" ({d} on disk)"))
            .unwrap_or_default();
        println!("  {}: {}{disk}", s.backend, s.database_bytes);
        assert!(s.plans.requests > 0 && s.uploads.requests > 0);
    }
}

/// A backend's server kept running after its benchmark, for [`alternate`].
struct Live {
    backend: &'static str,
    state: AppState,
    client: reqwest::Client,
    base: String,
    targets: Targets,
    /// The database server's postmaster, to count its CPU ([`db_cpu`]).
    postmaster: Option<i32>,
    stop: tokio::sync::oneshot::Sender<()>,
    server: tokio::task::JoinHandle<std::io::Result<()>>,
    _dir: tempfile::TempDir,
    _db: Option<TestDatabase>,
}

impl Live {
    async fn stop(self) {
        let _ = self.stop.send(());
        self.server.await.unwrap().unwrap();
    }
}

/// Turns of the alternated 10-clinic plan load per backend.
const ALTERNATIONS: usize = 10;

/// The 10-clinic plan load again, the backends taking turns ([`ALTERNATIONS`] of a fifth of
/// `secs` each: twice a load level in all), so that what else the shared machine does falls
/// on each alike: the fair comparison of their throughput. The databases are checkpointed
/// first, so that no backend's turns pay for the writes of the uploads before.
async fn alternate(live: &[Live], secs: f64) -> Vec<Load> {
    for l in live {
        if let Some(db) = &l._db {
            let mut root = sqlx::PgConnection::connect_with(&db.superuser())
                .await
                .unwrap();
            sqlx::query("CHECKPOINT").execute(&mut root).await.unwrap();
            let _ = root.close().await;
        }
    }
    let turn = 2.0 * secs / ALTERNATIONS as f64;
    let mut runs: Vec<Option<Run>> = live.iter().map(|_| None).collect();
    for _ in 0..ALTERNATIONS {
        for (l, total) in live.iter().zip(runs.iter_mut()) {
            db_cpu::watch(l.postmaster);
            let run = clinics_plans(&l.client, &l.base, &l.targets, turn).await;
            *total = Some(match total.take() {
                None => run,
                Some(mut t) => {
                    t.lat.extend(run.lat);
                    t.wall += run.wall;
                    t.cpu += run.cpu;
                    t.db_cpu += run.db_cpu;
                    t
                }
            });
        }
    }
    db_cpu::watch(None);
    runs.into_iter()
        .map(|r| {
            let mut r = r.expect("a run per backend");
            r.lat.sort();
            Load::of(&r)
        })
        .collect()
}

/// The whole benchmark on one backend; its server stays up for [`alternate`].
async fn bench(postgres: bool, secs: f64, uploads: usize) -> (Summary, Live) {
    let dir = tempfile::tempdir().unwrap();
    let db = if postgres {
        Some(TestDatabase::create().await)
    } else {
        None
    };
    // On PostgreSQL, count the database server's CPU too.
    let mut postmaster = None;
    if let Some(db) = &db {
        let mut root = sqlx::PgConnection::connect_with(&db.superuser())
            .await
            .unwrap();
        let backend: i32 = sqlx::query_scalar("SELECT pg_backend_pid()")
            .fetch_one(&mut root)
            .await
            .unwrap();
        postmaster = db_cpu::postmaster_of(backend);
        let _ = root.close().await;
    }
    db_cpu::watch(postmaster);
    let storage = match &db {
        None => open_sqlite(dir.path(), 256, Some(ADMIN.into())).await,
        Some(db) => {
            let mut config = db.config(&dir.path().join("tmp"));
            config.max_connections = 16;
            open_postgres(config, Some(ADMIN.into())).await
        }
    }
    .unwrap();
    println!(
        "backend: {}",
        if postgres {
            "PostgreSQL (scratch database, 16 connections)"
        } else {
            "SQLite"
        }
    );
    let state = AppState::new(storage, ServiceConfig::default());
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let base = format!("http://{}", listener.local_addr().unwrap());
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let router = dmp_planner::http::router(state.clone());
    let server = tokio::spawn(dmp_planner::run(listener, state.clone(), async {
        let _ = stopped.await;
    }));
    let client = reqwest::Client::builder()
        .pool_max_idle_per_host(128)
        .build()
        .unwrap();
    let before = server_times(&client, &base).await;

    let clinic = post_json(
        &client,
        format!("{base}/v1/clinics"),
        ADMIN,
        &json!({"name": "bench"}),
    )
    .await;
    let clinic = clinic["id"].as_str().unwrap().to_string();
    let key = |role: &'static str| {
        let client = client.clone();
        let url = format!("{base}/v1/clinics/{clinic}/keys");
        async move {
            post_json(&client, url, ADMIN, &json!({ "role": role })).await["key"]
                .as_str()
                .unwrap()
                .to_string()
        }
    };
    let clinician = key("clinician").await;
    let bridge = key("bridge").await;
    let patient = post_json(
        &client,
        format!("{base}/v1/patients"),
        &clinician,
        &json!({}),
    )
    .await;
    let patient = patient["id"].as_str().unwrap().to_string();

    // Learn latency: 5 trials of 4 s at 500 Hz, default options.
    let upload =
        json!({ "trials": (0..5).map(|i| trial(500.0, 0.02 * i as f64)).collect::<Vec<_>>() });
    let mut learn = Vec::with_capacity(uploads);
    let mut summary = Value::Null;
    for _ in 0..uploads.max(1) {
        let t = Instant::now();
        summary = post_json(
            &client,
            format!("{base}/v1/patients/{patient}/tasks/drinking/demonstrations"),
            &clinician,
            &upload,
        )
        .await;
        learn.push(t.elapsed());
    }
    learn.sort();
    let kernels: Vec<u64> = summary["subtasks"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|s| {
            s["dimensions"]
                .as_array()
                .unwrap()
                .iter()
                .map(|d| d["kernels"].as_u64().unwrap())
        })
        .collect();
    println!(
        "learn, 5 trials x 2001 samples (4 s at 500 Hz), {} subtasks, {} DMPs, {} parameter bytes: p50 {:.1} ms, p99 {:.1} ms over {} uploads",
        summary["subtasks"].as_array().unwrap().len(),
        kernels.len(),
        summary["parameter_bytes"],
        ms(percentile(&learn, 0.5)),
        ms(percentile(&learn, 0.99)),
        learn.len()
    );

    // Plans: the bridge's request, from a new start, to the recorded goals, at 100 Hz.
    let plan_url = Arc::new(format!("{base}/v1/patients/{patient}/{PLAN}"));
    let (rows, bytes) = probe_plan(&client, &plan_url, &bridge).await;
    println!("plan: {rows} samples x 22 columns, {bytes} bytes as f32");
    println!(
        "client   clients  requests  throughput/s  p50 ms  p99 ms  max ms  cpu/req us  db cpu/req us"
    );
    for clients in [1usize, 16, 64] {
        let run = closed_loop(clients, secs, {
            let (client, url, key) = (client.clone(), plan_url.clone(), bridge.clone());
            move |_| {
                client
                    .get(url.as_str())
                    .bearer_auth(&key)
                    .header("accept", "application/octet-stream")
            }
        })
        .await;
        level_row("reqwest", clients, &run);
    }
    // The same requests from the lean client (see raw_http.rs).
    let addr: std::net::SocketAddr = base.trim_start_matches("http://").parse().unwrap();
    let path = plan_url.trim_start_matches(base.as_str()).to_string();
    let auth = format!("Bearer {bridge}");
    let request = raw_http::get(
        addr,
        &path,
        &[
            ("authorization", auth.as_str()),
            ("accept", "application/octet-stream"),
        ],
    );
    for clients in [1usize, 16, 64] {
        let run = raw_http::closed_loop(addr, clients, secs, request.clone()).await;
        level_row("raw", clients, &run);
    }
    let alone = in_process(&router, &path, &auth, secs).await;
    println!(
        "in process, one request at a time (the router without sockets or other clients): {} plans, {:.1} us each, {:.1} us CPU each ({:.1} us of the database's)",
        alone.lat.len(),
        1e6 * alone.wall / alone.lat.len() as f64,
        1e6 * (alone.cpu + alone.db_cpu) / alone.lat.len() as f64,
        1e6 * alone.db_cpu / alone.lat.len() as f64
    );
    let (plans, upload_load, targets) = clinics_load(&client, &base, secs).await;
    let (database_bytes, disk_bytes) = sizes(&client, &base, db.as_ref()).await;

    // Where the time goes: the server's own histograms (the recorder is the process's, so
    // what an earlier backend's run recorded is subtracted).
    let (plan_time, learn_time) = server_times(&client, &base).await;
    let (ps, pc) = (plan_time.0 - before.0 .0, plan_time.1 - before.0 .1);
    let (ls, lc) = (learn_time.0 - before.1 .0, learn_time.1 - before.1 .1);
    println!(
        "server side: rollout {:.3} ms mean over {pc} plans; learning {:.1} ms mean over {lc} uploads",
        1e3 * ps / pc.max(1.0),
        1e3 * ls / lc.max(1.0)
    );
    db_cpu::watch(None);
    let summary = Summary {
        backend: if postgres { "PostgreSQL" } else { "SQLite" },
        plans,
        alternated: Load::default(),
        router: Load::of(&alone),
        uploads: upload_load,
        sizes: Vec::new(),
        database_bytes,
        disk_bytes,
    };
    let live = Live {
        backend: if postgres { "PostgreSQL" } else { "SQLite" },
        state,
        client,
        base,
        targets,
        postmaster,
        stop,
        server,
        _dir: dir,
        _db: db,
    };
    (summary, live)
}
