//! Learning in the background, with progress a page can show.
//!
//! **Why a job with a progress route, not a streamed response:** a learn of many trials with a
//! large kernel-count search takes seconds to minutes. An upload sent with
//! `Prefer: respond-async` answers `202 Accepted` at once with the job's address; the client
//! polls `GET .../learn-jobs/{job_id}` (a few times a second is cheap: it reads two counters)
//! until the job says `succeeded` (with the same summary a synchronous upload returns) or
//! `failed` (with the problem it would have returned). Polling survives proxies that buffer
//! streamed bodies, needs no connection held open for minutes, and a page that is reloaded
//! finds its job again. Jobs live in memory: a restart loses a running learn (the upload was
//! not stored yet, so nothing is half-written) and finished jobs are forgotten after
//! [`KEEP_FINISHED`].
//!
//! Progress is counted in units of [`crate::service::learning::work_units`]: one per joint
//! and per Cartesian space of each subtask, reported by the core after each dimension.

use crate::service::error::ServiceError;
use serde::Serialize;
use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use uuid::Uuid;

/// How long a finished job can still be read.
pub const KEEP_FINISHED: Duration = Duration::from_secs(600);
/// Jobs held at once (running or finished); beyond, new async uploads are refused with 503.
pub const MAX_JOBS: usize = 1024;

/// How a job ended, as the client will read it.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "state", rename_all = "lowercase")]
enum Outcome {
    Running,
    Succeeded { summary: serde_json::Value },
    Failed { error: Failure },
}

/// The problem a synchronous upload would have answered.
#[derive(Debug, Clone, Serialize)]
pub struct Failure {
    pub status: u16,
    pub code: String,
    pub detail: String,
}

/// One background learn.
pub struct LearnJob {
    pub id: Uuid,
    pub clinic: Uuid,
    pub patient: Uuid,
    pub task: String,
    done: AtomicUsize,
    total: AtomicUsize,
    outcome: Mutex<(Outcome, Option<Instant>)>,
}

/// What `GET .../learn-jobs/{job_id}` answers.
#[derive(Debug, Serialize)]
pub struct JobView {
    pub id: Uuid,
    pub task: String,
    /// Units done and to do (0 of 0 until the trials are preprocessed).
    pub done: usize,
    pub total: usize,
    /// `done / total`, 0 to 1.
    pub progress: f64,
    #[serde(flatten)]
    outcome: Outcome,
}

impl LearnJob {
    /// The progress callback of [`crate::service::learning::learn_reporting`].
    pub fn report(&self, done: usize, total: usize) {
        self.total.store(total, Ordering::Relaxed);
        self.done.store(done.min(total), Ordering::Relaxed);
    }

    /// Ends the job with its summary, or with the problem a synchronous upload would have
    /// answered (the HTTP layer words it: `Failure` carries its status).
    pub fn finish(&self, result: Result<serde_json::Value, Failure>) {
        let outcome = match result {
            Ok(summary) => {
                let total = self.total.load(Ordering::Relaxed);
                self.done.store(total, Ordering::Relaxed);
                Outcome::Succeeded { summary }
            }
            Err(error) => Outcome::Failed { error },
        };
        *self.outcome.lock().expect("lock") = (outcome, Some(Instant::now()));
    }

    pub fn view(&self) -> JobView {
        let (done, total) = (
            self.done.load(Ordering::Relaxed),
            self.total.load(Ordering::Relaxed),
        );
        let outcome = self.outcome.lock().expect("lock").0.clone();
        JobView {
            id: self.id,
            task: self.task.clone(),
            done,
            total,
            progress: if total == 0 {
                0.0
            } else {
                done as f64 / total as f64
            },
            outcome,
        }
    }

    fn finished_before(&self, t: Instant) -> bool {
        self.outcome
            .lock()
            .expect("lock")
            .1
            .is_some_and(|at| at < t)
    }
}

/// The jobs of every clinic, by id.
#[derive(Default)]
pub struct LearnJobs {
    map: Mutex<HashMap<Uuid, Arc<LearnJob>>>,
}

impl LearnJobs {
    /// A new running job, after forgetting those finished more than [`KEEP_FINISHED`] ago.
    pub fn start(
        &self,
        clinic: Uuid,
        patient: Uuid,
        task: &str,
    ) -> Result<Arc<LearnJob>, ServiceError> {
        let mut map = self.map.lock().expect("lock");
        if let Some(cutoff) = Instant::now().checked_sub(KEEP_FINISHED) {
            map.retain(|_, j| !j.finished_before(cutoff));
        }
        if map.len() >= MAX_JOBS {
            return Err(ServiceError::Unavailable(
                "Too many learns are running or waiting to be read; try again in a few minutes, or upload without Prefer: respond-async.".into(),
            ));
        }
        let job = Arc::new(LearnJob {
            id: Uuid::new_v4(),
            clinic,
            patient,
            task: task.to_string(),
            done: AtomicUsize::new(0),
            total: AtomicUsize::new(0),
            outcome: Mutex::new((Outcome::Running, None)),
        });
        map.insert(job.id, job.clone());
        Ok(job)
    }

    /// The job, if it belongs to this clinic's patient and task (anything else is not found).
    pub fn get(
        &self,
        clinic: Uuid,
        patient: Uuid,
        task: &str,
        id: Uuid,
    ) -> Result<Arc<LearnJob>, ServiceError> {
        self.map
            .lock()
            .expect("lock")
            .get(&id)
            .filter(|j| j.clinic == clinic && j.patient == patient && j.task == task)
            .cloned()
            .ok_or_else(|| ServiceError::not_found("learn job"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_job_is_found_only_by_its_clinic_patient_and_task() {
        let jobs = LearnJobs::default();
        let (c, p) = (Uuid::new_v4(), Uuid::new_v4());
        let j = jobs.start(c, p, "drinking").unwrap();
        assert!(jobs.get(c, p, "drinking", j.id).is_ok());
        assert!(jobs.get(Uuid::new_v4(), p, "drinking", j.id).is_err());
        assert!(jobs.get(c, Uuid::new_v4(), "drinking", j.id).is_err());
        assert!(jobs.get(c, p, "eating", j.id).is_err());
    }

    #[test]
    fn progress_and_outcome() {
        let jobs = LearnJobs::default();
        let j = jobs.start(Uuid::new_v4(), Uuid::new_v4(), "t").unwrap();
        assert_eq!(j.view().progress, 0.0);
        j.report(3, 12);
        let v = serde_json::to_value(j.view()).unwrap();
        assert_eq!(v["state"], "running");
        assert_eq!(v["progress"], 0.25);
        j.finish(Err(Failure {
            status: 422,
            code: "learning_failed".into(),
            detail: "no movement".into(),
        }));
        let v = serde_json::to_value(j.view()).unwrap();
        assert_eq!(v["state"], "failed");
        assert_eq!(v["error"]["status"], 422);
        assert_eq!(v["error"]["code"], "learning_failed");
        j.finish(Ok(serde_json::json!({"task": "t"})));
        let v = serde_json::to_value(j.view()).unwrap();
        assert_eq!(v["state"], "succeeded");
        assert_eq!(v["summary"]["task"], "t");
        assert_eq!(v["progress"], 1.0);
    }
}
