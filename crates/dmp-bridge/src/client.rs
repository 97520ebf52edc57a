//! The bridge's service side: polls the service for the robot's work, plans from the
//! measured pose, hands resampled plans to the loop, reports progress and outcomes, and
//! uploads recordings. Runs on tokio; talks to the loop only through its channels and the
//! snapshot, so a slow or absent service never delays an answer to the KRC.
//!
//! Why polling and not a held stream: see the service's robot routes (`dmp_planner::service::robots`).

use super::config::StreamConfig;
use super::link_report::LinkReporter;
use super::messages::{AbortReason, Event, Progress, Sample, ToLoop, Trace};
use super::plan::{resample, JointPlan};
use super::rt::LoopShared;
use super::source::LiveRun;
use dmp_fri::frame::from_frame;
use dmp_fri::{SafetyConfig, SafetyViolation};
use dmp_planning::live::{LiveExecutor, LiveSettings, LiveStart};
use dmp_wire::object_update::{ObjectAt, ObjectUpdate, UpdateGate, UpdateKey};
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::collections::{HashMap, HashSet};
use std::future::Future;
use std::sync::mpsc::{Receiver, SyncSender};
use std::sync::Arc;
use std::time::{Duration, Instant};
use thiserror::Error;
use uuid::Uuid;

/// How to reach the service.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ServiceLink {
    /// e.g. `http://127.0.0.1:8080`.
    pub base_url: String,
    /// The bridge key (`dmpk_...` of role bridge). Not serialised back out.
    #[serde(skip_serializing)]
    pub key: String,
    /// This robot's name in the clinic.
    pub robot: String,
    /// Interval between two polls of the robot's work, ms.
    pub poll_ms: u64,
    /// Time step the plan is requested at, s (resampled to the KRC's cycle).
    pub plan_dt: f64,
    /// Interval between two progress reports of a running execution, ms.
    pub progress_ms: u64,
    /// Longest recording, s.
    pub max_recording_s: f64,
    /// Interval between two reports of the FRI link's state and counters, ms (a change of
    /// state is reported at once).
    pub link_report_ms: u64,
}

impl Default for ServiceLink {
    fn default() -> Self {
        ServiceLink {
            base_url: "http://127.0.0.1:8080".into(),
            key: String::new(),
            robot: "lwr-1".into(),
            poll_ms: 200,
            plan_dt: 0.01,
            progress_ms: 250,
            max_recording_s: 120.0,
            link_report_ms: 1000,
        }
    }
}

#[derive(Debug, Error)]
pub enum ClientError {
    #[error("service request failed: {0}")]
    Http(#[from] reqwest::Error),
    #[error("service answered {status}: {body}")]
    Status { status: u16, body: String },
    #[error("the plan cannot be streamed: {0}")]
    Plan(String),
    #[error("the plan leaves the safety limits: {0}")]
    Unsafe(#[from] SafetyViolation),
    #[error("no measurement from the KRC yet")]
    NoMeasurement,
}

#[derive(Debug, Deserialize)]
struct Job {
    id: Uuid,
    patient_id: Uuid,
    task: String,
    request: Value,
    state: String,
    stop_requested: bool,
    /// A live execution's objects as updated over HTTP while it runs.
    #[serde(default)]
    objects: std::collections::BTreeMap<String, ObjectAt>,
}

impl Job {
    fn is_live(&self) -> bool {
        self.request.get("mode").and_then(Value::as_str) == Some("live")
    }
}

#[derive(Debug, Deserialize)]
struct Work {
    executions: Vec<Job>,
    recordings: Vec<Job>,
}

#[derive(Debug, Deserialize)]
struct PlanJson {
    times: Vec<f64>,
    position: Vec<Vec<f64>>,
    #[serde(default)]
    velocity: Vec<Vec<f64>>,
    /// A Cartesian plan's joints: what is streamed.
    #[serde(default)]
    setpoints: Option<SetpointsJson>,
}

#[derive(Debug, Deserialize)]
struct SetpointsJson {
    position: Vec<Vec<f64>>,
    #[serde(default)]
    velocity: Vec<Vec<f64>>,
}

struct Current {
    id: Uuid,
    patient: Uuid,
    task: String,
    request: Value,
    cancel_sent: bool,
    last_report: Instant,
    /// A live execution's secret and the newest update sequence handed to the loop.
    live: Option<(UpdateKey, u64)>,
}

struct RecordingLocal {
    stop_sent: bool,
    /// The service ended it (stopped before it began): discard what the loop returns.
    dropped: bool,
}

/// Checks every setpoint of a resampled plan against the limits and the step bound before
/// it is handed to the loop, so an impossible plan is refused before the robot moves at
/// all (the loop's guard would stop it mid-way).
pub fn validate_plan(plan: &JointPlan, safety: &SafetyConfig) -> Result<(), SafetyViolation> {
    let mut guard = dmp_fri::SafetyGuard::new(*safety, plan.cycle_s)?;
    let first = plan.start().map(|v| v as f32);
    guard.begin(first)?;
    for q in &plan.setpoints {
        guard.check(&q.map(|v| v as f32))?;
    }
    Ok(())
}

/// The client's ends of the real-time loop: the channel it sends commands into, the channel
/// the loop's events come out of, and the state the loop shares (its snapshot of the link).
///
/// The only ways the client reaches the loop, handed to [`Client::new`] as one value.
pub struct LoopHandles {
    pub control: SyncSender<ToLoop>,
    pub events: Receiver<Event>,
    pub shared: Arc<LoopShared>,
}

/// The service side of one bridge.
pub struct Client {
    http: reqwest::Client,
    link: ServiceLink,
    stream: StreamConfig,
    safety: SafetyConfig,
    rt: LoopHandles,
    current: Option<Current>,
    finished: HashSet<Uuid>,
    recordings: HashMap<Uuid, RecordingLocal>,
    link_reporter: LinkReporter,
}

impl Client {
    pub fn new(
        link: ServiceLink,
        stream: StreamConfig,
        safety: SafetyConfig,
        rt: LoopHandles,
    ) -> Client {
        Client {
            link_reporter: LinkReporter::new(Duration::from_millis(link.link_report_ms)),
            http: reqwest::Client::builder()
                .timeout(Duration::from_secs(30))
                .build()
                .expect("HTTP client"),
            link,
            stream,
            safety,
            rt,
            current: None,
            finished: HashSet::new(),
            recordings: HashMap::new(),
        }
    }

    /// Runs until `shutdown` resolves: events every 20 ms, work every `poll_ms`.
    pub async fn run(mut self, shutdown: impl Future<Output = ()>) {
        tokio::pin!(shutdown);
        let mut tick = tokio::time::interval(Duration::from_millis(20));
        let mut last_poll = Instant::now() - Duration::from_secs(3600);
        loop {
            tokio::select! {
                _ = &mut shutdown => break,
                _ = tick.tick() => {}
            }
            while let Ok(e) = self.rt.events.try_recv() {
                if let Err(err) = self.on_event(e).await {
                    tracing::warn!(error = %err, "report to the service failed");
                }
            }
            if last_poll.elapsed() >= Duration::from_millis(self.link.poll_ms) {
                last_poll = Instant::now();
                if let Err(err) = self.poll().await {
                    tracing::warn!(error = %err, "polling the service failed");
                }
            }
            if let Err(err) = self.report_link().await {
                tracing::warn!(error = %err, "reporting the FRI link failed");
            }
        }
    }

    /// Reports the FRI link when a report is due ([`LinkReporter`]).
    async fn report_link(&mut self) -> Result<(), ClientError> {
        let snapshot = self.snapshot();
        let Some(report) = self.link_reporter.due(&snapshot, Instant::now()) else {
            return Ok(());
        };
        let path = format!("/v1/robots/{}/link", self.link.robot);
        self.send(self.http.put(self.url(&path)).json(&report))
            .await?;
        self.link_reporter.sent(&report, &snapshot, Instant::now());
        Ok(())
    }

    /// The loop's newest snapshot of the link.
    fn snapshot(&self) -> super::messages::Snapshot {
        *self
            .rt
            .shared
            .snapshot
            .lock()
            .unwrap_or_else(|e| e.into_inner())
    }

    fn url(&self, path: &str) -> String {
        format!("{}{}", self.link.base_url.trim_end_matches('/'), path)
    }

    async fn send(&self, req: reqwest::RequestBuilder) -> Result<Value, ClientError> {
        let res = req.bearer_auth(&self.link.key).send().await?;
        let status = res.status();
        let body = res.text().await?;
        if !status.is_success() {
            return Err(ClientError::Status {
                status: status.as_u16(),
                body,
            });
        }
        Ok(serde_json::from_str(&body).unwrap_or(Value::Null))
    }

    async fn report(&self, id: Uuid, body: Value) -> Result<(), ClientError> {
        let path = format!("/v1/robots/{}/executions/{id}", self.link.robot);
        match self.send(self.http.put(self.url(&path)).json(&body)).await {
            // Already ended on the service (cancelled while queued): nothing to add.
            Err(ClientError::Status { status: 409, .. }) => Ok(()),
            other => other.map(|_| ()),
        }
    }

    async fn report_recording(&self, id: Uuid, body: Value) -> Result<(), ClientError> {
        let path = format!("/v1/robots/{}/recordings/{id}", self.link.robot);
        self.send(self.http.put(self.url(&path)).json(&body))
            .await
            .map(|_| ())
    }

    fn figures(state: &str, p: &Progress) -> Value {
        json!({
            "state": state,
            "progress": p.fraction,
            "tracking_error": p.tracking_error,
            "tracking_error_max": p.tracking_error_max,
            "missed_cycles": p.missed_cycles,
            "krc_missed_answers": p.krc_missed_answers,
        })
    }

    /// The final report carries what was commanded and measured (the service draws it), when
    /// the execution moved at all.
    fn add_trace(body: &mut Value, trace: &Trace) {
        if trace.t.len() >= 2 {
            body["trace"] = json!({
                "t": trace.t,
                "commanded": trace.commanded,
                "measured": trace.measured,
            });
            if !trace.events.is_empty() {
                body["trace"]["events"] = json!(trace.events);
            }
            if let Some(u) = &trace.updates {
                body["trace"]["updates"] = json!(u);
            }
        }
    }

    async fn on_event(&mut self, e: Event) -> Result<(), ClientError> {
        match e {
            Event::Started { id } => {
                self.report(id, json!({ "state": "running", "progress": 0.0 }))
                    .await
            }
            Event::Progress { id, progress } => {
                let due = self.current.as_ref().is_some_and(|c| {
                    c.id == id
                        && c.last_report.elapsed() >= Duration::from_millis(self.link.progress_ms)
                });
                if !due {
                    return Ok(());
                }
                if let Some(c) = &mut self.current {
                    c.last_report = Instant::now();
                }
                self.report(id, Self::figures("running", &progress)).await
            }
            Event::Succeeded {
                id,
                progress,
                trace,
            } => {
                self.end(id);
                let mut body = Self::figures("succeeded", &progress);
                Self::add_trace(&mut body, &trace);
                self.report(id, body).await
            }
            Event::Aborted {
                id,
                reason,
                detail,
                progress,
                trace,
            } => {
                self.end(id);
                let state = if reason == AbortReason::Cancelled {
                    "cancelled"
                } else {
                    "aborted"
                };
                let mut body = Self::figures(state, &progress);
                body["reason"] = json!(reason.code());
                body["detail"] = json!(detail);
                Self::add_trace(&mut body, &trace);
                self.report(id, body).await
            }
            Event::NeedsReplan { id, measured } => {
                let Some(c) = self.current.as_ref().filter(|c| c.id == id) else {
                    return Ok(());
                };
                let (patient, task, request) = (c.patient, c.task.clone(), c.request.clone());
                match self.plan(patient, &task, &request, measured).await {
                    Ok(plan) => {
                        let _ = self.rt.control.try_send(ToLoop::Execute {
                            id,
                            plan: Arc::new(plan),
                        });
                        Ok(())
                    }
                    Err(err) => self.fail(id, "plan_failed", err.to_string()).await,
                }
            }
            Event::RecordingStarted { id } => {
                if self.recordings.get(&id).is_some_and(|r| r.dropped) {
                    return Ok(());
                }
                self.report_recording(id, json!({ "state": "recording" }))
                    .await
            }
            Event::Recorded { id, samples } => {
                let dropped = self.recordings.remove(&id).is_none_or(|r| r.dropped);
                if dropped {
                    return Ok(());
                }
                if samples.len() < 10 {
                    let body = json!({ "state": "failed", "reason": "too_short",
                        "detail": format!("{} samples recorded", samples.len()) });
                    return self.report_recording(id, body).await;
                }
                let body = json!({ "state": "uploaded", "trial": trial_json(&samples) });
                self.report_recording(id, body).await
            }
            Event::RecordingFailed { id, reason } => {
                let dropped = self.recordings.remove(&id).is_none_or(|r| r.dropped);
                if dropped {
                    return Ok(());
                }
                self.report_recording(id, json!({ "state": "failed", "reason": reason }))
                    .await
            }
        }
    }

    fn end(&mut self, id: Uuid) {
        if self.current.as_ref().is_some_and(|c| c.id == id) {
            self.current = None;
        }
        self.finished.insert(id);
    }

    async fn fail(&mut self, id: Uuid, reason: &str, detail: String) -> Result<(), ClientError> {
        self.end(id);
        let _ = self.rt.control.try_send(ToLoop::Cancel { id });
        self.report(
            id,
            json!({ "state": "failed", "reason": reason, "detail": detail }),
        )
        .await
    }

    async fn poll(&mut self) -> Result<(), ClientError> {
        let path = format!("/v1/robots/{}/work", self.link.robot);
        let work: Work = serde_json::from_value(self.send(self.http.get(self.url(&path))).await?)
            .map_err(|e| ClientError::Plan(format!("work listing: {e}")))?;
        self.forward_updates(&work.executions);
        // The current execution ended on the service (cancelled while queued): stop it.
        if let Some(c) = &self.current {
            let listed = work.executions.iter().find(|j| j.id == c.id);
            if listed.is_none_or(|j| j.stop_requested) && !c.cancel_sent {
                let id = c.id;
                let _ = self.rt.control.try_send(ToLoop::Cancel { id });
                if let Some(c) = &mut self.current {
                    c.cancel_sent = true;
                }
            }
        }
        for job in &work.executions {
            if self.finished.contains(&job.id)
                || self.current.as_ref().is_some_and(|c| c.id == job.id)
            {
                continue;
            }
            if job.state == "running" {
                // Running on the service but not here: this bridge restarted mid-motion.
                self.finished.insert(job.id);
                self.report(
                    job.id,
                    json!({ "state": "aborted", "reason": "bridge_restarted" }),
                )
                .await?;
                continue;
            }
            if self.current.is_none() && job.state == "queued" && !job.stop_requested {
                self.start(job).await?;
            }
        }
        self.poll_recordings(&work.recordings);
        Ok(())
    }

    /// Object updates of the current live execution that the service received since the
    /// last poll, oldest first, as datagrams to the loop (which judges them like the update
    /// socket's: a sequence not newer than one a tracker sent meanwhile is refused as stale).
    fn forward_updates(&mut self, listed: &[Job]) {
        let Some(c) = &mut self.current else {
            return;
        };
        let Some((key, forwarded)) = &mut c.live else {
            return;
        };
        let Some(job) = listed.iter().find(|j| j.id == c.id) else {
            return;
        };
        let mut newer: Vec<(&String, &ObjectAt)> = job
            .objects
            .iter()
            .filter(|(_, at)| at.sequence > *forwarded)
            .collect();
        newer.sort_by_key(|(_, at)| at.sequence);
        for (name, at) in newer {
            match ObjectUpdate::new(*c.id.as_bytes(), at.sequence, name, at.position) {
                Ok(u) => {
                    let datagram = u.encode(key);
                    if self
                        .rt
                        .control
                        .try_send(ToLoop::ObjectUpdate { datagram })
                        .is_err()
                    {
                        return; // the loop is busy: the next poll sends it again
                    }
                }
                Err(e) => {
                    tracing::warn!(object = %name, error = %e, "an object update cannot be sent")
                }
            }
            *forwarded = at.sequence;
        }
    }

    fn poll_recordings(&mut self, listed: &[Job]) {
        let snapshot = self.snapshot();
        for job in listed {
            match self.recordings.get_mut(&job.id) {
                Some(r) if job.stop_requested && !r.stop_sent => {
                    r.stop_sent = true;
                    let _ = self
                        .rt
                        .control
                        .try_send(ToLoop::StopRecording { id: job.id });
                }
                Some(_) => {}
                None if job.state == "requested" && !job.stop_requested => {
                    let cycle = f64::from(snapshot.msr_sample_time_s);
                    if !(cycle > 0.0 && cycle <= 0.1) {
                        continue; // no measurement yet: try on the next poll
                    }
                    let seconds = job
                        .request
                        .get("max_seconds")
                        .and_then(Value::as_f64)
                        .unwrap_or(60.0)
                        .min(self.link.max_recording_s);
                    let capacity = (seconds / cycle).ceil() as usize + 1;
                    let sent = self.rt.control.try_send(ToLoop::StartRecording {
                        id: job.id,
                        buffer: Vec::with_capacity(capacity),
                    });
                    if sent.is_ok() {
                        self.recordings.insert(
                            job.id,
                            RecordingLocal {
                                stop_sent: false,
                                dropped: false,
                            },
                        );
                    }
                }
                None => {}
            }
        }
        // Ended on the service while here: stop and discard.
        for (id, r) in self.recordings.iter_mut() {
            if !r.dropped && !listed.iter().any(|j| j.id == *id) {
                r.dropped = true;
                let _ = self.rt.control.try_send(ToLoop::StopRecording { id: *id });
            }
        }
    }

    async fn start(&mut self, job: &Job) -> Result<(), ClientError> {
        let snapshot = self.snapshot();
        if !snapshot.link.live() {
            return Ok(()); // nothing to plan from yet; the next poll tries again
        }
        let measured = snapshot.msr_jnt_pos.map(f64::from);
        self.current = Some(Current {
            id: job.id,
            patient: job.patient_id,
            task: job.task.clone(),
            request: job.request.clone(),
            cancel_sent: false,
            last_report: Instant::now(),
            live: None,
        });
        if let Some(start) = job.request.get("start").and_then(Value::as_array) {
            let start: Vec<f64> = start.iter().filter_map(Value::as_f64).collect();
            let far = start.len() != 7
                || start
                    .iter()
                    .zip(&measured)
                    .any(|(a, b)| (a - b).abs() > self.stream.start_tolerance_rad);
            if far && !self.stream.replan {
                self.end(job.id);
                let detail =
                    format!("requested start {start:?} is not the measured pose {measured:?}");
                return self
                    .report(
                        job.id,
                        json!({ "state": "aborted", "reason": "start_mismatch", "detail": detail }),
                    )
                    .await;
            }
        }
        if job.is_live() {
            return match self.live(job.id, measured).await {
                Ok((live, key, sequence)) => {
                    if let Some(c) = &mut self.current {
                        c.live = Some((key, sequence));
                    }
                    let sent = self
                        .rt
                        .control
                        .try_send(ToLoop::ExecuteLive { id: job.id, live });
                    if sent.is_err() {
                        self.current = None; // the loop is busy; the next poll tries again
                    }
                    Ok(())
                }
                Err(err) => self.fail(job.id, "live_failed", err.to_string()).await,
            };
        }
        match self
            .plan(job.patient_id, &job.task, &job.request, measured)
            .await
        {
            Ok(plan) => {
                let sent = self.rt.control.try_send(ToLoop::Execute {
                    id: job.id,
                    plan: Arc::new(plan),
                });
                if sent.is_err() {
                    self.current = None; // the loop is busy; the next poll tries again
                }
                Ok(())
            }
            Err(err) => self.fail(job.id, "plan_failed", err.to_string()).await,
        }
    }

    /// Asks the service for what live execution `id` runs and makes its executor from `from`
    /// (the measured pose) at the KRC's command cycle: every subtask's target is solved here,
    /// before the loop sees it. Returns the run, its update secret and the sequence of the
    /// newest update already in its objects.
    async fn live(
        &self,
        id: Uuid,
        from: [f64; 7],
    ) -> Result<(Box<LiveRun>, UpdateKey, u64), ClientError> {
        let cycle = self.command_cycle()?;
        let path = format!("/v1/robots/{}/executions/{id}/live", self.link.robot);
        let value = self.send(self.http.get(self.url(&path))).await?;
        let start: LiveStart =
            serde_json::from_value(value).map_err(|e| ClientError::Plan(e.to_string()))?;
        let key =
            UpdateKey::from_hex(&start.update_key).map_err(|e| ClientError::Plan(e.to_string()))?;
        let duration: f64 = start.program.subtasks.iter().map(|s| s.duration).sum();
        let settings = LiveSettings {
            dt: cycle,
            coupling: start.coupling,
            ..LiveSettings::default()
        };
        let executor = LiveExecutor::new(start.program, settings, from, start.objects)
            .map_err(|e| ClientError::Plan(e.to_string()))?;
        let gate = UpdateGate::new(*id.as_bytes(), key.clone());
        let live = Box::new(LiveRun::new(executor, gate, cycle, duration));
        Ok((live, key, start.objects_sequence))
    }

    /// The KRC's command cycle, s, when there is a session to plan for.
    fn command_cycle(&self) -> Result<f64, ClientError> {
        let snapshot = self.snapshot();
        let cycle = f64::from(snapshot.cmd_sample_time_s);
        if !(snapshot.link.live() && cycle > 0.0 && cycle <= 0.1) {
            return Err(ClientError::NoMeasurement);
        }
        Ok(cycle)
    }

    /// Asks the service for the task's plan from `from` (the measured pose), resamples it
    /// to the KRC's command cycle and checks it against the safety limits.
    async fn plan(
        &self,
        patient: Uuid,
        task: &str,
        request: &Value,
        from: [f64; 7],
    ) -> Result<JointPlan, ClientError> {
        let cycle = self.command_cycle()?;
        // The service's default plan from the measured joints (for an activity: Cartesian, its
        // joint setpoints streamed; otherwise joint space), slowed where the robot's limits
        // need it.
        let mut body = json!({ "start_joints": from, "dt": self.link.plan_dt });
        for k in ["goal", "goals", "objects", "duration"] {
            if let Some(v) = request.get(k).filter(|v| !v.is_null()) {
                body[k] = v.clone();
            }
        }
        let path = format!("/v1/patients/{patient}/tasks/{task}/plan");
        let value = self
            .send(self.http.post(self.url(&path)).json(&body))
            .await?;
        let p: PlanJson =
            serde_json::from_value(value).map_err(|e| ClientError::Plan(e.to_string()))?;
        let (position, velocity) = match &p.setpoints {
            Some(s) => (&s.position, &s.velocity),
            None => (&p.position, &p.velocity),
        };
        let velocities = (velocity.len() == position.len()).then_some(&velocity[..]);
        let plan = resample(&p.times, position, velocities, cycle)
            .map_err(|e| ClientError::Plan(e.to_string()))?;
        validate_plan(&plan, &self.safety)?;
        Ok(plan)
    }
}

/// A recording as an upload's trial: `t`, `joints` and the flange `pose` (x y z, qw qx qy
/// qz) from msrCartPos.
pub fn trial_json(samples: &[Sample]) -> Value {
    let t: Vec<f64> = samples.iter().map(|s| s.t).collect();
    let joints: Vec<[f64; 7]> = samples.iter().map(|s| s.joints.map(f64::from)).collect();
    let pose: Vec<[f64; 7]> = samples
        .iter()
        .map(|s| {
            let iso = from_frame(&s.frame);
            let p = iso.translation.vector;
            let q = iso.rotation;
            [p.x, p.y, p.z, q.w, q.i, q.j, q.k]
        })
        .collect();
    json!({ "t": t, "joints": joints, "pose": pose })
}
