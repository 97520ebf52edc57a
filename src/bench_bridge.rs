//! `dmp-planner bench-bridge`: the bridge's answer latency and missed cycles at a 1 ms cycle
//! against the simulated KRC, with the service in the same process under HTTP load.
//!
//! Everything real except the robot: the service on 127.0.0.1:0 over a temporary data
//! directory, a clinic with a learned task, the bridge (loop and service client, polling),
//! and load clients that keep asking for plans (rollouts on every core) and queueing
//! executions, which the bridge streams one after another. Answer latency is measured in
//! the loop from the return of `recv_from` to the return of `send_to`; missed cycles are
//! the simulated KRC's count of measurements not answered before its next cycle.
//!
//! With `--live` the work is live executions of drinking (learned from three generated
//! trials) instead of streamed reaches: the bridge integrates the activity in its loop, so the
//! answer latency is then the live integrator's per-cycle compute plus the loop's own work;
//! with `--updates-hz` a tracker on loopback sends signed object-update datagrams for the
//! glass at that rate to the bridge's update socket while each execution runs.

use crate::bridge::client::ServiceLink;
use crate::bridge::config::RemoteConfig;
use crate::bridge::realtime::RealtimeConfig;
use crate::bridge::Bridge;
use crate::krc_sim::{human_guided_reach, KrcSim, SimConfig};
use crate::server::config::open_sqlite;
use crate::service::{AppState, ServiceConfig};
use anyhow::{bail, Context};
use clap::Args;
use serde_json::{json, Value};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Cycle, ms.
    #[arg(long, default_value_t = 1.0)]
    pub cycle_ms: f64,
    /// How long to measure, s.
    #[arg(long, default_value_t = 60.0)]
    pub duration_s: f64,
    /// Concurrent HTTP clients asking for plans.
    #[arg(long, default_value_t = 4)]
    pub http_clients: usize,
    /// Run the bridge's loop (and the simulator, one above) with SCHED_FIFO at this priority.
    #[arg(long)]
    pub fifo_priority: Option<i32>,
    /// Pin the bridge's loop to this CPU (the simulator goes to the next one).
    #[arg(long)]
    pub cpu: Option<usize>,
    /// The bridge's loop busy-waits this many microseconds before each measurement is due
    /// (with `--fifo-priority` only).
    #[arg(long, default_value_t = 0)]
    pub spin_us: u32,
    /// The simulated KRC busy-waits this many microseconds before each of its cycles, so it
    /// sends on time as a real controller does (with `--fifo-priority` only).
    #[arg(long, default_value_t = 0)]
    pub sim_spin_us: u32,
    /// Run live executions of drinking instead of streamed reaches.
    #[arg(long)]
    pub live: bool,
    /// With `--live`: object updates of the glass per second during each execution (0: none).
    #[arg(long, default_value_t = 0.0)]
    pub updates_hz: f64,
}

const ADMIN: &str = "bench-admin-key-0123456789abcdefghijklmnop";
const ROBOT: &str = "bench";
const HOME: [f64; 7] = [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0];
const REACH: [f64; 7] = [0.4, 0.6, -0.2, -0.8, 0.3, 0.3, 0.4];

async fn call(
    http: &reqwest::Client,
    req: reqwest::RequestBuilder,
    key: &str,
) -> anyhow::Result<Value> {
    let _ = http;
    let res = req.bearer_auth(key).send().await?;
    let status = res.status();
    let text = res.text().await?;
    if !status.is_success() {
        bail!("{status}: {text}");
    }
    Ok(serde_json::from_str(&text).unwrap_or(Value::Null))
}

pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    runtime.block_on(bench(args))
}

async fn bench(args: BenchArgs) -> anyhow::Result<()> {
    let dir = std::env::temp_dir().join(format!("dmp-bench-{}", uuid::Uuid::new_v4()));
    std::fs::create_dir_all(&dir)?;
    let storage = open_sqlite(&dir, 64, Some(ADMIN.to_string())).await?;
    let state = AppState::new(storage, ServiceConfig::default());
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
    let base = format!("http://{}", listener.local_addr()?);
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(crate::run(listener, state, async {
        let _ = stop_rx.await;
    }));
    let http = reqwest::Client::new();
    let u = |p: &str| format!("{base}{p}");

    // A clinic, its keys, a patient and a learned task.
    let clinic = call(
        &http,
        http.post(u("/v1/clinics")).json(&json!({"name": "Bench"})),
        ADMIN,
    )
    .await?;
    let clinic = clinic["id"].as_str().context("clinic id")?.to_string();
    let key = |role: &'static str| {
        let http = http.clone();
        let url = u(&format!("/v1/clinics/{clinic}/keys"));
        async move {
            let v = call(&http, http.post(url).json(&json!({"role": role})), ADMIN).await?;
            anyhow::Ok(v["key"].as_str().context("key")?.to_string())
        }
    };
    let clinician = key("clinician").await?;
    let bridge_key = key("bridge").await?;
    let patient = call(
        &http,
        http.post(u("/v1/patients")).json(&json!({})),
        &clinician,
    )
    .await?;
    let patient = patient["id"].as_str().context("patient id")?.to_string();
    let scene = crate::activities::Scene::default();
    let glass = scene.objects["glass"];
    let (upload, task, home) = if args.live {
        let trials = crate::activities::generate_demonstration(
            &crate::activities::builtin("drinking").context("drinking")?,
            &scene,
            3,
            1,
            &crate::activities::SyntheticConfig::default(),
        )?;
        let upload = crate::cli::adl::upload_json_per_trial(&trials);
        let task = format!("/v1/patients/{patient}/tasks/drinking");
        (upload, task, scene.rest_joints)
    } else {
        let demo = human_guided_reach(HOME, REACH, 1.5, 0.3, 2e-4, 0.004);
        let upload = json!({ "trials": [{ "t": demo.times, "joints": demo.joints }] });
        (upload, format!("/v1/patients/{patient}/tasks/reach"), HOME)
    };
    call(
        &http,
        http.post(u(&format!("{task}/demonstrations")))
            .json(&upload),
        &clinician,
    )
    .await?;

    // The bridge and the simulated KRC at the benchmark's cycle.
    let bridge_rt = RealtimeConfig {
        fifo_priority: args.fifo_priority,
        cpu: args.cpu,
        spin_us: args.spin_us,
    };
    let sim_rt = RealtimeConfig {
        fifo_priority: args.fifo_priority.map(|p| (p + 1).min(99)),
        cpu: args
            .cpu
            .map(|c| (c + 1) % std::thread::available_parallelism().map_or(1, |n| n.get())),
        spin_us: args.sim_spin_us,
    };
    let bridge = Bridge::spawn(
        RemoteConfig {
            bind: "127.0.0.1:0".parse()?,
            realtime: bridge_rt,
            updates_bind: Some("127.0.0.1:0".parse()?),
            ..RemoteConfig::default()
        },
        Some(ServiceLink {
            base_url: base.clone(),
            key: bridge_key,
            robot: ROBOT.into(),
            ..ServiceLink::default()
        }),
    )?;
    let cycle_s = args.cycle_ms / 1000.0;
    let sim = KrcSim::spawn(SimConfig {
        remote: bridge.local_addr(),
        cycle_s,
        initial_joints: home,
        start_after_cycles: Some((0.5 / cycle_s) as u64),
        realtime: sim_rt,
        ..SimConfig::default()
    })?;

    // Load: plan requests on every client, one queued execution at a time.
    let running = Arc::new(AtomicBool::new(true));
    let plans = Arc::new(AtomicU64::new(0));
    let executions = Arc::new(AtomicU64::new(0));
    let succeeded = Arc::new(AtomicU64::new(0));
    let mut load = Vec::new();
    let live = args.live;
    let updates = Arc::new(AtomicU64::new(0));
    for i in 0..args.http_clients {
        let (http, running, plans) = (http.clone(), running.clone(), plans.clone());
        let (url, key) = (u(&format!("{task}/plan")), clinician.clone());
        load.push(tokio::spawn(async move {
            while running.load(Ordering::Relaxed) {
                let body = if live {
                    let at = [glass.x, glass.y + 0.01 * (i as f64), glass.z];
                    json!({ "objects": { "glass": at }, "dt": 0.004 })
                } else {
                    let goal: Vec<f64> = REACH.iter().map(|v| v + 0.01 * (i as f64)).collect();
                    json!({ "goal": goal, "dt": 0.004 })
                };
                let req = http.post(&url).json(&body);
                if call(&http, req, &key).await.is_ok() {
                    plans.fetch_add(1, Ordering::Relaxed);
                }
            }
        }));
    }
    {
        let (http, running, executions) = (http.clone(), running.clone(), executions.clone());
        let succeeded = succeeded.clone();
        let (base_task, key) = (u(&task), clinician.clone());
        let tracker = Tracker {
            to: bridge
                .rt_loop
                .updates_addr()
                .context("the bridge's update socket")?,
            hz: args.updates_hz,
            glass: [glass.x, glass.y, glass.z],
            sent: updates.clone(),
        };
        load.push(tokio::spawn(async move {
            let mut to_reach = true;
            while running.load(Ordering::Relaxed) {
                let goal = if to_reach { REACH } else { HOME };
                to_reach = !to_reach;
                let body = if live {
                    json!({ "robot": ROBOT, "mode": "live", "objects": { "glass": tracker.glass } })
                } else {
                    json!({ "robot": ROBOT, "goal": goal, "duration": 2.0 })
                };
                let req = http.post(format!("{base_task}/executions")).json(&body);
                let Ok(e) = call(&http, req, &key).await else {
                    tokio::time::sleep(Duration::from_millis(200)).await;
                    continue;
                };
                let tracking = e["update_key"]
                    .as_str()
                    .and_then(|k| tracker.spawn(e["id"].as_str()?, k));
                let path = format!("{base_task}/executions/{}", e["id"].as_str().unwrap_or(""));
                loop {
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    let Ok(v) = call(&http, http.get(&path), &key).await else {
                        break;
                    };
                    let s = v["state"].as_str().unwrap_or("");
                    if !["queued", "running"].contains(&s) {
                        executions.fetch_add(1, Ordering::Relaxed);
                        if s == "succeeded" {
                            succeeded.fetch_add(1, Ordering::Relaxed);
                        } else {
                            eprintln!("  an execution ended {s}: {} {}", v["reason"], v["detail"]);
                        }
                        break;
                    }
                    if !running.load(Ordering::Relaxed) {
                        break;
                    }
                }
                if let Some(t) = tracking {
                    t.abort();
                }
            }
        }));
    }

    // Measure from the first command-mode cycle on.
    let started = Instant::now();
    while sim.handle().state() != crate::fri::FriState::Cmd {
        if started.elapsed() > Duration::from_secs(10) {
            bail!("the simulated KRC did not reach command mode");
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let report0 = sim.handle().report();
    let (miss0, timing0) = (report0.miss_counter, report0.timing);
    let measured_from = Instant::now();
    let stats0 = bridge
        .rt_loop
        .shared
        .stats
        .lock()
        .map(|s| s.latency.count())
        .unwrap_or(0);
    tokio::time::sleep(Duration::from_secs_f64(args.duration_s)).await;
    running.store(false, Ordering::Relaxed);
    let elapsed = measured_from.elapsed().as_secs_f64();
    let report = sim.stop();
    let stats = bridge.stop();
    for t in load {
        t.abort();
    }
    let _ = stop_tx.send(());
    let _ = server.await;
    let _ = std::fs::remove_dir_all(&dir);

    let l = stats.latency_summary();
    let cycles = (elapsed / cycle_s).round() as u64;
    println!(
        "bench-bridge: cycle {} ms, {:.1} s measured, {} HTTP plan clients, SCHED_FIFO {:?}, CPU {:?}, spin {} us (simulator {} us; spinning needs SCHED_FIFO)",
        args.cycle_ms,
        elapsed,
        args.http_clients,
        args.fifo_priority,
        args.cpu,
        bridge_rt.spin().as_micros(),
        sim_rt.spin().as_micros(),
    );
    println!(
        "  answers: {} (of which {} before measuring began)",
        l.count, stats0
    );
    println!(
        "  answer latency: p50 {:.0} us, p99 {:.0} us, p99.9 {:.0} us, max {:.0} us",
        l.p50_us, l.p99_us, l.p999_us, l.max_us
    );
    if args.live {
        let step = stats.live_step.summary();
        println!(
            "  live executor per cycle (its step, part of the answer): {} cycles, p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.0} us",
            step.count, step.p50_us, step.p99_us, step.p999_us, step.max_us
        );
    }
    let timing = report.timing;
    let rt = timing.round_trip;
    println!(
        "  round trip seen by the KRC (measurement sent -> answer in its socket, whole run): p50 {:.0} us, p99 {:.0} us, max {:.0} us",
        rt.p50_us, rt.p99_us, rt.max_us
    );
    println!(
        "  missed cycles (KRC side, no answer before the next cycle): {} of ~{cycles}",
        report.miss_counter - miss0
    );
    println!(
        "    answers arriving more than one cycle after their measurement was sent: {}, measurements never answered: {}",
        timing.late_answers - timing0.late_answers,
        timing.unanswered - timing0.unanswered
    );
    let late = timing.send_lateness;
    println!(
        "    simulator's own sends more than {} us late: {} (lateness p99 {:.0} us, max {:.0} us, whole run)",
        (cycle_s * 200_000.0).round(),
        timing.late_sends - timing0.late_sends,
        late.p99_us,
        late.max_us
    );
    println!(
        "  stalls (a spinning thread not run for over {} us): bridge {} (longest {} us), simulator {} (longest {} us)",
        crate::bridge::wait::Stalls::THRESHOLD.as_micros(),
        stats.stalls.count,
        stats.stalls.longest.as_micros(),
        report.stalls.count,
        report.stalls.longest.as_micros()
    );
    println!(
        "  measurements lost before the bridge: {}, late answers seen by the KRC: {}, interpolation errors: {}",
        stats.link.missed,
        report.stale_answers(),
        report.interpolation_errors()
    );
    println!(
        "  HTTP load: {} plans, {} executions ({} succeeded) {} ({}), {} object-update datagrams sent",
        plans.load(Ordering::Relaxed),
        executions.load(Ordering::Relaxed),
        succeeded.load(Ordering::Relaxed),
        if args.live { "run live" } else { "streamed" },
        if args.live { "drinking" } else { "reach and back" },
        updates.load(Ordering::Relaxed)
    );
    Ok(())
}

/// A tracker on the robot's network: while an execution runs, the glass's position (a 4 mm
/// wobble about where it stands) as signed update datagrams, `hz` a second.
#[derive(Clone)]
struct Tracker {
    to: std::net::SocketAddr,
    hz: f64,
    glass: [f64; 3],
    sent: Arc<AtomicU64>,
}

impl Tracker {
    /// Starts sending for execution `id` with its secret `key` (hex); `None` at 0 Hz or for
    /// an id or key that does not read.
    fn spawn(&self, id: &str, key: &str) -> Option<tokio::task::JoinHandle<()>> {
        use crate::wire::object_update::{ObjectUpdate, UpdateKey};
        if self.hz.is_nan() || self.hz <= 0.0 {
            return None;
        }
        let id = uuid::Uuid::parse_str(id).ok()?;
        let key = UpdateKey::from_hex(key).ok()?;
        let me = self.clone();
        Some(tokio::spawn(async move {
            let Ok(socket) = tokio::net::UdpSocket::bind("127.0.0.1:0").await else {
                return;
            };
            let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / me.hz));
            for k in 1u64.. {
                tick.tick().await;
                let wobble = 0.004 * (k as f64 * 0.05).sin();
                let [x, y, z] = me.glass;
                let Ok(u) = ObjectUpdate::new(*id.as_bytes(), k, "glass", [x, y + wobble, z])
                else {
                    return;
                };
                if socket.send_to(&u.encode(&key), me.to).await.is_ok() {
                    me.sent.fetch_add(1, Ordering::Relaxed);
                }
            }
        }))
    }
}
