//! What the audit log names, once for both backends: the resource of each change the storage
//! writes (`patients/<id>/tasks/<task>`, ...) and the details that go with some. Both logs
//! read the same whichever backend wrote them, which `dmp-planner migrate` relies on when it
//! copies one into the other.

use crate::storage::robot_jobs::RobotJob;
use crate::storage::LearnedModel;
use uuid::Uuid;

pub fn admin_key(id: &str) -> String {
    format!("admin-keys/{id}")
}

pub fn clinic(id: Uuid) -> String {
    format!("clinics/{id}")
}

pub fn key(id: &str) -> String {
    format!("keys/{id}")
}

pub fn patient(id: Uuid) -> String {
    format!("patients/{id}")
}

pub fn task(patient: Uuid, task: &str) -> String {
    format!("patients/{patient}/tasks/{task}")
}

pub fn execution(patient: Uuid, task: &str, id: Uuid) -> String {
    format!("patients/{patient}/tasks/{task}/executions/{id}")
}

/// A robot job, by its kind: `.../executions/<id>` or `.../recordings/<id>`.
pub fn robot_job(j: &RobotJob) -> String {
    format!(
        "patients/{}/tasks/{}/{}s/{}",
        j.patient_id,
        j.task,
        j.kind.as_str(),
        j.id
    )
}

/// The detail of a new robot job: the robot it is for.
pub fn robot_job_detail(j: &RobotJob) -> String {
    format!("robot {}", j.robot)
}

pub fn activity(name: &str) -> String {
    format!("activities/{name}")
}

/// The detail of a stored model: the primitive, what it was learned from and its size
/// (eq. 14's parameters), as JSON.
pub fn model_detail(primitive: Uuid, demonstration: Uuid, model: &LearnedModel) -> String {
    format!(
        "{{\"primitive\":\"{primitive}\",\"demonstration\":\"{demonstration}\",\"parameter_bytes\":{}}}",
        model.parameter_bytes()
    )
}
