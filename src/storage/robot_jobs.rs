//! Work for a clinic's robots, as stored: executions (stream a plan on a named robot) and
//! recordings (record a guided demonstration on it). Plain data; the transitions between
//! states are checked by the service (`crate::service::robots`).

use serde::{Deserialize, Serialize};
use uuid::Uuid;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobKind {
    Execution,
    Recording,
}

impl JobKind {
    pub fn as_str(self) -> &'static str {
        match self {
            JobKind::Execution => "execution",
            JobKind::Recording => "recording",
        }
    }
}

/// Where a job is. Executions: `queued` -> `running` -> `succeeded` | `aborted` | `cancelled`
/// | `failed` (a queued one can also end directly). Recordings: `requested` -> `recording` ->
/// `uploaded` | `failed`. Stored and sent as the lower-case name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobState {
    Queued,
    Running,
    Succeeded,
    Aborted,
    Cancelled,
    Failed,
    Requested,
    Recording,
    Uploaded,
}

impl JobState {
    pub const ALL: [JobState; 9] = [
        JobState::Queued,
        JobState::Running,
        JobState::Succeeded,
        JobState::Aborted,
        JobState::Cancelled,
        JobState::Failed,
        JobState::Requested,
        JobState::Recording,
        JobState::Uploaded,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Running => "running",
            JobState::Succeeded => "succeeded",
            JobState::Aborted => "aborted",
            JobState::Cancelled => "cancelled",
            JobState::Failed => "failed",
            JobState::Requested => "requested",
            JobState::Recording => "recording",
            JobState::Uploaded => "uploaded",
        }
    }

    pub fn parse(s: &str) -> Option<JobState> {
        JobState::ALL.into_iter().find(|j| j.as_str() == s)
    }

    /// Nothing follows: the job is over (what the robot's work list leaves out).
    pub fn is_terminal(self) -> bool {
        matches!(
            self,
            JobState::Succeeded
                | JobState::Aborted
                | JobState::Cancelled
                | JobState::Failed
                | JobState::Uploaded
        )
    }
}

impl std::fmt::Display for JobState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A job's list-like column as stored (the marks, the object updates): JSON, NULL when
/// empty.
pub fn json_column<T: Serialize + Default + PartialEq>(value: &T) -> Option<String> {
    (*value != T::default()).then(|| serde_json::to_string(value).expect("a column serialises"))
}

/// A stored list-like column read back (empty for NULL), `None` if it is malformed.
pub fn from_json_column<T: serde::de::DeserializeOwned + Default>(
    column: Option<&str>,
) -> Option<T> {
    match column {
        None => Some(T::default()),
        Some(text) => serde_json::from_str(text).ok(),
    }
}

pub use dmp_wire::object_update::ObjectAt;

/// The objects of a live execution as updated, by name.
pub type ObjectUpdates = std::collections::BTreeMap<String, ObjectAt>;

/// One job with everything reported about it so far.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotJob {
    pub id: Uuid,
    #[serde(skip)]
    pub kind: JobKind,
    pub robot: String,
    pub patient_id: Uuid,
    pub task: String,
    pub request: serde_json::Value,
    pub state: JobState,
    /// A clinician asked to cancel (execution) or stop (recording).
    pub stop_requested: bool,
    pub progress: f64,
    pub tracking_error: Option<f64>,
    pub tracking_error_max: Option<f64>,
    pub missed_cycles: u64,
    pub krc_missed_answers: u64,
    pub reason: Option<String>,
    pub detail: Option<String>,
    pub demonstration_id: Option<Uuid>,
    pub created_at: String,
    pub updated_at: String,
    /// Commanded and measured joints as the bridge reported them (JSON), for the tracking
    /// figure; not part of the job as listed.
    #[serde(skip)]
    pub trace: Option<String>,
    /// When the bridge reported that the recording began (RFC 3339, the service's clock).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub began_at: Option<String>,
    /// Marks set during a recording: where a subtask ends, seconds from `began_at`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub marks: Vec<f64>,
    /// A live execution's objects as updated while it runs (none before the first update).
    #[serde(skip_serializing_if = "ObjectUpdates::is_empty")]
    pub objects: ObjectUpdates,
}

impl RobotJob {
    /// A new job of `kind` for `robot`, a patient's task, in its first state (an execution
    /// `queued`, a recording `requested` of the bridge), nothing reported yet, created now.
    pub fn new(
        kind: JobKind,
        robot: String,
        (patient, task): (Uuid, &str),
        request: serde_json::Value,
    ) -> RobotJob {
        let at = super::now();
        RobotJob {
            id: Uuid::new_v4(),
            kind,
            robot,
            patient_id: patient,
            task: task.to_string(),
            request,
            state: match kind {
                JobKind::Execution => JobState::Queued,
                JobKind::Recording => JobState::Requested,
            },
            stop_requested: false,
            progress: 0.0,
            tracking_error: None,
            tracking_error_max: None,
            missed_cycles: 0,
            krc_missed_answers: 0,
            reason: None,
            detail: None,
            demonstration_id: None,
            created_at: at.clone(),
            updated_at: at,
            trace: None,
            began_at: None,
            marks: Vec::new(),
            objects: Default::default(),
        }
    }
}

/// What decides whether a job may change as it is: `Err` with the reason it may not.
pub type JobCheck = dyn for<'j> Fn(&'j RobotJob) -> std::result::Result<(), String> + Send + Sync;

/// A change to job `id` of `clinic`, as [`crate::storage::RobotJobs::update_robot_job`]
/// makes it: the patch, the check the job must pass as it is stored, and what the task's
/// history records of it if it ends (outcome and notes). One value for what a report on a
/// job says, so the backends and the routes pass it along whole.
pub struct JobUpdate<'a> {
    pub clinic: Uuid,
    pub id: Uuid,
    pub patch: JobPatch,
    pub check: &'a JobCheck,
    pub history: Option<(crate::storage::Outcome, Option<String>)>,
}

/// A change to a job; `None` leaves a field as it is.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JobPatch {
    pub state: Option<JobState>,
    pub stop_requested: Option<bool>,
    pub progress: Option<f64>,
    pub tracking_error: Option<f64>,
    pub tracking_error_max: Option<f64>,
    pub missed_cycles: Option<u64>,
    pub krc_missed_answers: Option<u64>,
    pub reason: Option<String>,
    pub detail: Option<String>,
    pub demonstration_id: Option<Uuid>,
    pub trace: Option<String>,
    pub began_at: Option<String>,
    /// The whole list of marks, replacing the one stored.
    pub marks: Option<Vec<f64>>,
    /// Object updates merged into the stored ones (an object named replaces its entry).
    pub objects: Option<ObjectUpdates>,
}

impl JobPatch {
    /// Change `j` as this patch says if `check` accepts it as it is (a refusal is a
    /// `Conflict`), stamped as updated now. Returns the audit detail of the change of state
    /// (`before -> after`), `None` if the state stayed (progress is not audited).
    pub fn apply_checked(
        &self,
        j: &mut RobotJob,
        check: &JobCheck,
    ) -> crate::storage::Result<Option<String>> {
        check(j).map_err(crate::storage::StorageError::Conflict)?;
        let before = j.state;
        self.apply(j);
        j.updated_at = crate::storage::now();
        Ok((j.state != before).then(|| format!("{before} -> {}", j.state)))
    }

    /// Change `j` as this patch says.
    pub fn apply(&self, j: &mut RobotJob) {
        if let Some(v) = self.state {
            j.state = v;
        }
        if let Some(v) = self.stop_requested {
            j.stop_requested = v;
        }
        if let Some(v) = self.progress {
            j.progress = v;
        }
        if self.tracking_error.is_some() {
            j.tracking_error = self.tracking_error;
        }
        if self.tracking_error_max.is_some() {
            j.tracking_error_max = self.tracking_error_max;
        }
        if let Some(v) = self.missed_cycles {
            j.missed_cycles = v;
        }
        if let Some(v) = self.krc_missed_answers {
            j.krc_missed_answers = v;
        }
        if self.reason.is_some() {
            j.reason.clone_from(&self.reason);
        }
        if self.detail.is_some() {
            j.detail.clone_from(&self.detail);
        }
        if self.demonstration_id.is_some() {
            j.demonstration_id = self.demonstration_id;
        }
        if self.trace.is_some() {
            j.trace.clone_from(&self.trace);
        }
        if self.began_at.is_some() {
            j.began_at.clone_from(&self.began_at);
        }
        if let Some(m) = &self.marks {
            j.marks.clone_from(m);
        }
        if let Some(o) = &self.objects {
            j.objects.extend(o.iter().map(|(k, v)| (k.clone(), *v)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn job_states_read_back_by_name() {
        for s in JobState::ALL {
            assert_eq!(JobState::parse(s.as_str()), Some(s));
            assert_eq!(serde_json::to_value(s).unwrap(), s.as_str());
        }
        assert_eq!(JobState::parse("paused"), None);
        let over: Vec<_> = JobState::ALL
            .into_iter()
            .filter(|s| s.is_terminal())
            .collect();
        assert_eq!(over.len(), 5);
    }
}
