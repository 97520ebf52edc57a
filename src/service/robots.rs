//! Executions and recordings on a named robot: what a clinician may ask, what the bridge may
//! report, and which state follows which.
//!
//! **How the bridge and the service talk: the bridge polls.** Every `poll` interval (200 ms
//! by default) it asks `GET /v1/robots/{robot}/work` for the robot's unfinished jobs and
//! reports with `PUT`s. Polling was chosen over a held stream because: the service stays
//! plain request/response over SQLite (no connection state to lose on restart, no fan-out
//! to keep); either side can restart at any time and the next poll resynchronises from the
//! stored state; it passes every proxy and needs no keep-alive tuning on a hospital network;
//! and the cost, up to one poll interval before an execution starts or a cancel arrives, is
//! small against the human timescale of a therapy session. Cancelling a running motion does
//! not depend on it: the bridge's own guard and the KRC's stop work without the service.
//!
//! Execution states: `queued` -> `running` -> `succeeded` | `aborted` | `cancelled` |
//! `failed` (a queued execution can also end directly). Recording states: `requested` ->
//! `recording` -> `uploaded` | `failed`.

use super::fields;
use crate::service::error::{code, ServiceResult};
use nalgebra::Vector3;
use serde::Deserialize;
use std::collections::BTreeMap;

pub use crate::storage::robot_jobs::JobState;

/// Longest `reason` of a bridge's report, characters (one line).
pub const MAX_REASON: usize = 200;
/// Longest `detail` of a bridge's report, characters.
pub const MAX_DETAIL: usize = 2000;

/// Why a job ended as the bridge tells it: `reason` one line, `detail` free text.
fn check_why(reason: Option<&str>, detail: Option<&str>) -> ServiceResult<()> {
    fields::optional(reason, fields::line, "reason", MAX_REASON)?;
    fields::optional(detail, fields::text, "detail", MAX_DETAIL)
}

/// Longest recording a clinician may ask for, s.
pub const MAX_RECORDING_S: f64 = 600.0;

pub use dmp_wire::valid_robot_name;

/// How the bridge runs an execution.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ExecutionMode {
    /// The service plans from the measured pose and the bridge streams the sampled plan.
    #[default]
    Streamed,
    /// The bridge receives the learned activity ([`dmp_planning::live::LiveStart`]) and
    /// integrates it at the robot's cycle: objects may move while it runs, and the patient
    /// slows or holds it.
    Live,
}

impl ExecutionMode {
    fn is_streamed(&self) -> bool {
        *self == ExecutionMode::Streamed
    }
}

/// A clinician's request to run the task's plan on a robot.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct StartExecution {
    pub robot: String,
    /// `streamed` (default) or `live`.
    #[serde(default, skip_serializing_if = "ExecutionMode::is_streamed")]
    pub mode: ExecutionMode,
    /// Where the plan should start. The bridge plans from the measured pose anyway; a start
    /// given here that is not the measured pose is re-planned from it, or refused (bridge
    /// configuration).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goals: Option<Vec<Option<Vec<f64>>>>,
    /// Where the activity's objects stand now (name to x, y, z, m): the bridge's plan request
    /// names them, so the goals follow them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub objects: Option<std::collections::BTreeMap<String, Vec<f64>>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<f64>,
}

impl StartExecution {
    /// Why this request cannot run live, if it cannot: a live movement follows the activity's
    /// objects at its demonstrated pace, so it takes no joint goals and no duration.
    pub fn check_live(&self) -> ServiceResult<()> {
        let given: Vec<&str> = [
            ("goal", self.goal.is_some()),
            ("goals", self.goals.is_some()),
            ("duration", self.duration.is_some()),
        ]
        .into_iter()
        .filter_map(|(name, set)| set.then_some(name))
        .collect();
        if given.is_empty() {
            return Ok(());
        }
        Err(crate::service::error::ServiceError::invalid(
            code::LIVE_UNAVAILABLE,
            format!(
                "A live execution follows the activity's objects at the demonstrated pace: leave out {} (move an object with POST .../executions/{{id}}/objects while it runs).",
                given.join(", ")
            ),
        ))
    }
}

/// An update of where a live execution's objects stand, from the clinician's app or a
/// perception process.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectsUpdate {
    /// Object name to x, y, z, m, robot base frame.
    pub objects: BTreeMap<String, Vec<f64>>,
    /// The update's sequence number, greater than every earlier update's of this execution
    /// (microseconds since the Unix epoch of the measurement is a good choice, and what the
    /// service uses when it is left out). A sequence not newer is a stale update, refused.
    #[serde(default)]
    pub sequence: Option<u64>,
}

/// Farthest an object may be said to stand from the robot's base, m: the arm reaches about
/// 1.2 m, and a position much farther is a unit mistake (mm for m), refused as such.
pub const MAX_OBJECT_DISTANCE_M: f64 = 3.0;

impl ObjectsUpdate {
    /// The positions checked: 1 to 8 objects, each one of `known` (those the activity's goals
    /// follow), three finite numbers within [`MAX_OBJECT_DISTANCE_M`].
    pub fn positions(&self, known: &[&str]) -> ServiceResult<BTreeMap<String, Vector3<f64>>> {
        use crate::service::error::ServiceError;
        let bad = |m: String| Err(ServiceError::invalid(code::INVALID_OBJECTS, m));
        if self.objects.is_empty() || self.objects.len() > 8 {
            return bad("objects names 1 to 8 objects of the activity.".into());
        }
        if let Some(name) = self.objects.keys().find(|n| !known.contains(&n.as_str())) {
            return bad(format!(
                "No goal of the activity follows an object {name:?}; its goals follow {}.",
                known.join(", ")
            ));
        }
        let positions = crate::service::learning::plan::request::objects_of(&self.objects)?;
        if let Some((name, p)) = positions
            .iter()
            .find(|(_, p)| p.norm() > MAX_OBJECT_DISTANCE_M)
        {
            return bad(format!(
                "{name} at ({}, {}, {}) is not a position within {MAX_OBJECT_DISTANCE_M} m of the robot's base (metres, robot base frame).",
                p.x, p.y, p.z
            ));
        }
        Ok(positions)
    }
}

/// A clinician's request to record a guided demonstration on a robot.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct StartRecording {
    pub robot: String,
    /// Stop by itself after this long, s (default 60, at most 600).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_seconds: Option<f64>,
    /// Learning options for the uploaded trial, as for an upload.
    #[serde(
        default,
        deserialize_with = "crate::service::json::non_null",
        skip_serializing_if = "Option::is_none"
    )]
    pub options: Option<serde_json::Value>,
    /// Where the recorded trial's subtasks meet, seconds from its first sample, as for an
    /// upload (a list, or a list holding the one trial's list). Without them, the marks set
    /// during the recording are its boundaries, and without marks it is segmented
    /// automatically.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boundaries: Option<serde_json::Value>,
    /// Where the objects stand while recording, as for an upload: the recording is then a
    /// demonstration of the task's activity, and plans for moved objects.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub objects: Option<serde_json::Map<String, serde_json::Value>>,
}

/// Marks closer together than this are one press (a double tap), refused, s.
pub const MIN_MARK_INTERVAL_S: f64 = 0.25;

/// Seconds from `began_at` (RFC 3339) to `at`, or `None` if `began_at` does not parse.
pub fn seconds_since(began_at: &str, at: time::OffsetDateTime) -> Option<f64> {
    let began =
        time::OffsetDateTime::parse(began_at, &time::format_description::well_known::Rfc3339)
            .ok()?;
    Some((at - began).as_seconds_f64())
}

/// The boundaries of a recorded trial lasting `duration` s: those given when the recording
/// started, else the marks set while it ran (those at or after its end left out, as they
/// separate nothing), else none (automatic segmentation); and how many marks were left out.
pub fn recording_boundaries(
    given: Option<crate::storage::Boundaries>,
    marks: &[f64],
    duration: f64,
) -> (Option<crate::storage::Boundaries>, usize) {
    if given.is_some() || marks.is_empty() {
        return (given, 0);
    }
    let inside: Vec<f64> = marks.iter().copied().filter(|m| *m < duration).collect();
    let left_out = marks.len() - inside.len();
    let boundaries = (!inside.is_empty()).then_some(crate::storage::Boundaries::Shared(inside));
    (boundaries, left_out)
}

/// What the bridge reports about an execution.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExecutionReport {
    pub state: JobState,
    #[serde(default)]
    pub progress: Option<f64>,
    #[serde(default)]
    pub tracking_error: Option<f64>,
    #[serde(default)]
    pub tracking_error_max: Option<f64>,
    #[serde(default)]
    pub missed_cycles: Option<u64>,
    #[serde(default)]
    pub krc_missed_answers: Option<u64>,
    #[serde(default)]
    pub reason: Option<String>,
    #[serde(default)]
    pub detail: Option<String>,
    /// What was commanded and measured, usually with the final report.
    #[serde(default, deserialize_with = "crate::service::json::non_null")]
    pub trace: Option<ExecutionTrace>,
}

impl ExecutionReport {
    /// Refuse counts and text that a backend could not store as given ([`fields`]).
    pub fn check_fields(&self) -> ServiceResult<()> {
        fields::count(self.missed_cycles, "missed_cycles")?;
        fields::count(self.krc_missed_answers, "krc_missed_answers")?;
        check_why(self.reason.as_deref(), self.detail.as_deref())
    }
}

/// The joints an execution commanded and the robot measured at the same instants (rad), for
/// the clinician's tracking figure. The bridge thins them to [`TRACE_RATE_HZ`] or so.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ExecutionTrace {
    /// Seconds from the start of the execution, strictly increasing.
    pub t: Vec<f64>,
    pub commanded: Vec<[f64; 7]>,
    pub measured: Vec<[f64; 7]>,
    /// What happened during a live execution, in order: each an object with `t` (seconds
    /// from the start) and `event` (one of [`TRACE_EVENTS`]) and the event's own fields, as
    /// the live executor logs them (`dmp_planning::live::EventKind`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<serde_json::Map<String, serde_json::Value>>,
    /// The object-update datagrams a live execution received, accepted and refused by why.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub updates: Option<dmp_wire::object_update::UpdateCounts>,
}

/// The events a live execution's trace may hold: the live executor's.
pub const TRACE_EVENTS: [&str; 8] = dmp_planning::live::EventKind::NAMES;

/// Most events one trace may hold.
pub const MAX_TRACE_EVENTS: usize = 2000;

pub use dmp_wire::{MAX_TRACE_SAMPLES, TRACE_RATE_HZ};

impl ExecutionTrace {
    /// Why this trace cannot be stored, if it cannot.
    pub fn check(&self) -> Result<(), String> {
        let n = self.t.len();
        if !(2..=MAX_TRACE_SAMPLES).contains(&n) {
            return Err(format!(
                "a trace needs 2 to {MAX_TRACE_SAMPLES} samples, not {n}"
            ));
        }
        if self.commanded.len() != n || self.measured.len() != n {
            return Err(format!(
                "t has {n} samples but commanded has {} and measured {}",
                self.commanded.len(),
                self.measured.len()
            ));
        }
        let finite = |rows: &[[f64; 7]]| rows.iter().flatten().all(|v| v.is_finite());
        if !self.t.iter().all(|v| v.is_finite())
            || !finite(&self.commanded)
            || !finite(&self.measured)
        {
            return Err("the trace holds a value that is NaN or infinite".into());
        }
        if let Some(k) = self.t.windows(2).position(|w| w[1] <= w[0]) {
            return Err(format!("t is not strictly increasing at sample {}", k + 1));
        }
        self.check_events()
    }

    fn check_events(&self) -> Result<(), String> {
        if self.events.len() > MAX_TRACE_EVENTS {
            return Err(format!(
                "a trace holds at most {MAX_TRACE_EVENTS} events, not {}",
                self.events.len()
            ));
        }
        let mut last = 0.0;
        for (k, e) in self.events.iter().enumerate() {
            let t = e.get("t").and_then(serde_json::Value::as_f64);
            let Some(t) = t.filter(|t| t.is_finite() && *t >= last) else {
                return Err(format!(
                    "event {k} has no time t in seconds at or after the previous event's"
                ));
            };
            last = t;
            let name = e.get("event").and_then(serde_json::Value::as_str);
            if !name.is_some_and(|n| TRACE_EVENTS.contains(&n)) {
                return Err(format!("event {k} is none of {}", TRACE_EVENTS.join(", ")));
            }
        }
        Ok(())
    }

    /// The times of the events named `name`, s.
    pub fn times_of(&self, name: &str) -> Vec<f64> {
        self.events
            .iter()
            .filter(|e| e.get("event").and_then(serde_json::Value::as_str) == Some(name))
            .filter_map(|e| e.get("t").and_then(serde_json::Value::as_f64))
            .collect()
    }
}

/// Commanded against measured joints, per joint, in degrees; the gap between them shaded; a live
/// execution's pauses, resumptions, goal changes and stop drawn as vertical lines at their times.
pub fn tracking_figure(
    task: &str,
    (robot, state): (&str, JobState),
    trace: &ExecutionTrace,
) -> crate::plots::comparison::Comparison {
    use crate::plots::comparison::{Comparison, Dimension, EventMark};
    let deg = 180.0 / std::f64::consts::PI;
    let column = |rows: &[[f64; 7]], j: usize| rows.iter().map(|r| r[j] * deg).collect();
    let dims = (0..7)
        .map(|j| {
            let worst = trace
                .commanded
                .iter()
                .zip(&trace.measured)
                .map(|(c, m)| (c[j] - m[j]).abs() * deg)
                .fold(0.0, f64::max);
            Dimension {
                name: format!("j{}", j + 1),
                unit: "deg".into(),
                note: Some(format!("largest gap {worst:.2} deg")),
                t: trace.t.clone(),
                reference: column(&trace.commanded, j),
                other: column(&trace.measured, j),
                min_span: 1.0,
            }
        })
        .collect();
    Comparison {
        title: format!("{task}: commanded and measured joints"),
        subtitle: Some(format!(
            "execution on {robot}, {state}; {} samples",
            trace.t.len()
        )),
        reference_label: "commanded".into(),
        other_label: "measured".into(),
        band_label: Some("tracking error".into()),
        x_label: "time since start (s)".into(),
        dims,
        boundaries: Vec::new(),
        events: [
            (EventMark::Paused, "paused"),
            (EventMark::Resumed, "resumed"),
            (EventMark::GoalChanged, "goal_changed"),
            (EventMark::Stopped, "stopped"),
        ]
        .into_iter()
        .flat_map(|(mark, name)| trace.times_of(name).into_iter().map(move |t| (t, mark)))
        .collect(),
    }
}

/// What the bridge reports about a recording; `uploaded` carries the trial.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordingReport {
    pub state: JobState,
    #[serde(default)]
    pub reason: Option<String>,
    #[serde(default)]
    pub detail: Option<String>,
    /// One trial as in an upload: `t`, `joints`, optionally `pose`.
    #[serde(default, deserialize_with = "crate::service::json::non_null")]
    pub trial: Option<serde_json::Value>,
}

impl RecordingReport {
    /// Refuse text that a backend could not store as given ([`fields`]).
    pub fn check_fields(&self) -> ServiceResult<()> {
        check_why(self.reason.as_deref(), self.detail.as_deref())
    }
}

/// May an execution in state `from` be reported as `to` by the bridge?
pub fn execution_transition(from: JobState, to: JobState) -> Result<(), String> {
    use JobState::*;
    if from.is_terminal() {
        return Err(format!("execution already {from}"));
    }
    match (from, to) {
        (Queued | Running, Running | Succeeded | Aborted | Cancelled | Failed) => Ok(()),
        (_, t) => Err(format!(
            "state {:?} is not one of running, succeeded, aborted, cancelled, failed",
            t.as_str()
        )),
    }
}

/// May a recording in state `from` be reported as `to` by the bridge?
pub fn recording_transition(from: JobState, to: JobState) -> Result<(), String> {
    use JobState::*;
    if from.is_terminal() {
        return Err(format!("recording already {from}"));
    }
    match (from, to) {
        (Requested | Recording, Recording | Uploaded | Failed) => Ok(()),
        (_, t) => Err(format!(
            "state {:?} is not one of recording, uploaded, failed",
            t.as_str()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn traces_are_checked() {
        let ok = ExecutionTrace {
            t: vec![0.0, 0.01],
            commanded: vec![[0.0; 7]; 2],
            measured: vec![[0.0; 7]; 2],
            events: Vec::new(),
            updates: None,
        };
        assert!(ok.check().is_ok());
        let mut bad = ok.clone();
        bad.t[1] = 0.0;
        assert!(bad.check().unwrap_err().contains("strictly increasing"));
        let mut bad = ok.clone();
        bad.measured.pop();
        assert!(bad.check().is_err());
        let mut bad = ok;
        bad.commanded[0][3] = f64::NAN;
        assert!(bad.check().is_err());
    }

    fn event(t: f64, name: &str) -> serde_json::Map<String, serde_json::Value> {
        serde_json::json!({ "t": t, "event": name, "subtask": 0 })
            .as_object()
            .unwrap()
            .clone()
    }

    fn live_trace(events: Vec<serde_json::Map<String, serde_json::Value>>) -> ExecutionTrace {
        ExecutionTrace {
            t: vec![0.0, 0.5, 1.0],
            commanded: vec![[0.0; 7]; 3],
            measured: vec![[0.0; 7]; 3],
            events,
            updates: None,
        }
    }

    #[test]
    fn a_live_trace_holds_known_events_in_time_order() {
        let ok = live_trace(vec![event(0.1, "paused"), event(0.4, "resumed")]);
        assert!(ok.check().is_ok());
        let err = live_trace(vec![event(0.4, "paused"), event(0.1, "resumed")]).check();
        assert!(err.unwrap_err().contains("event 1 has no time"));
        let err = live_trace(vec![event(0.1, "exploded")]).check();
        assert!(err.unwrap_err().contains("event 0 is none of"));
        let mut no_time = event(0.1, "paused");
        no_time.remove("t");
        assert!(live_trace(vec![no_time]).check().is_err());
        let many = (0..=MAX_TRACE_EVENTS)
            .map(|k| event(k as f64, "goal_changed"))
            .collect();
        assert!(live_trace(many).check().unwrap_err().contains("at most"));
    }

    #[test]
    fn the_tracking_figure_marks_pauses_and_goal_changes() {
        use crate::plots::comparison::EventMark;
        let trace = live_trace(vec![
            event(0.1, "subtask_started"),
            event(0.2, "paused"),
            event(0.6, "resumed"),
            event(0.8, "goal_changed"),
            event(0.9, "goal_changed"),
        ]);
        let figure = tracking_figure("drinking", ("lwr-1", JobState::Succeeded), &trace);
        assert_eq!(
            figure.events,
            vec![
                (0.2, EventMark::Paused),
                (0.6, EventMark::Resumed),
                (0.8, EventMark::GoalChanged),
                (0.9, EventMark::GoalChanged),
            ]
        );
        let svg = figure.render().unwrap();
        assert!(svg.contains("goal changed (object moved)"));
        assert!(svg.contains("paused (held by the patient)"));
        assert!(!svg.contains("stopped"), "no mark without its event");
    }

    #[test]
    fn transitions() {
        use JobState::*;
        assert!(execution_transition(Queued, Running).is_ok());
        assert!(execution_transition(Running, Running).is_ok());
        assert!(execution_transition(Running, Aborted).is_ok());
        assert!(execution_transition(Queued, Cancelled).is_ok());
        assert!(execution_transition(Succeeded, Running).is_err());
        assert!(execution_transition(Running, Queued).is_err());
        assert!(execution_transition(Running, Uploaded).is_err());
        assert!(recording_transition(Requested, Recording).is_ok());
        assert!(recording_transition(Recording, Uploaded).is_ok());
        assert!(recording_transition(Uploaded, Failed).is_err());
        assert!(recording_transition(Recording, Running).is_err());
        assert!(valid_robot_name("lwr-1"));
        assert!(!valid_robot_name("LWR 1"));
        assert!(!valid_robot_name(""));
    }
}
