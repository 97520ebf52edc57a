//! Clinicians: patients, their export and erasure, and the clinic's audit log.

use super::admin::{audit_page, Audit, AuditQuery};
use super::{audited, audited_patient};
use crate::http::auth::Caller;
use crate::http::error::ApiResult;
use crate::http::extract::ApiQuery;
use crate::http::scope::PatientScope;
use crate::service::fields::label;
use crate::service::AppState;
use crate::storage::{Patient, TaskListing};
use axum::body::Body;
use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct NewPatient {
    /// The clinic's own pseudonym for the patient (no names: this is not a patient record).
    #[serde(default, deserialize_with = "crate::http::extract::non_null")]
    label: Option<String>,
}

pub async fn create(
    State(state): State<AppState>,
    caller: Caller,
    body: crate::http::extract::Body,
) -> ApiResult<(StatusCode, Json<Patient>)> {
    let clinic = caller.clinic()?;
    // An empty body is a patient without a label (handy with curl).
    let body: NewPatient = if body.bytes.is_empty() {
        NewPatient::default()
    } else {
        body.json()?
    };
    let label = match &body.label {
        Some(l) => label(l, "label", 100)?,
        None => String::new(),
    };
    let patient = state
        .write_storage(
            move |s| async move { s.create_patient(&caller.actor(), clinic, &label).await },
        )
        .await?;
    Ok((StatusCode::CREATED, Json(patient)))
}

#[derive(Serialize)]
pub struct Patients {
    patients: Vec<Patient>,
}

pub async fn list(State(state): State<AppState>, caller: Caller) -> ApiResult<Json<Patients>> {
    let clinic = caller.clinic()?;
    let patients = state.storage.list_patients(clinic).await?;
    audited(&state, &caller, clinic, "read", "patients").await?;
    Ok(Json(Patients { patients }))
}

#[derive(Serialize)]
pub struct PatientDetail {
    #[serde(flatten)]
    patient: Patient,
    tasks: Vec<TaskListing>,
    /// Size of the patient's database file (what an export downloads).
    database_bytes: u64,
    /// DMP parameters stored over all tasks, 4 bytes each (eq. 14).
    parameter_bytes: u64,
}

pub async fn show(
    State(state): State<AppState>,
    PatientScope(caller, p): PatientScope,
) -> ApiResult<Json<PatientDetail>> {
    let patient = state.storage.get_patient(p).await?;
    let tasks = state.storage.list_tasks(p).await?;
    let database_bytes = state.storage.patient_file_bytes(p).await?;
    audited_patient(&state, &caller, p, "read", "").await?;
    Ok(Json(PatientDetail {
        parameter_bytes: tasks.iter().map(|t| t.parameter_bytes).sum(),
        patient,
        tasks,
        database_bytes,
    }))
}

pub async fn erase(
    State(state): State<AppState>,
    PatientScope(caller, p): PatientScope,
) -> ApiResult<StatusCode> {
    state
        .write_storage(move |s| async move { s.delete_patient(&caller.actor(), p).await })
        .await?;
    Ok(StatusCode::NO_CONTENT)
}

/// The patient's SQLite database, as a consistent snapshot (`VACUUM INTO`).
pub async fn export(
    State(state): State<AppState>,
    PatientScope(caller, p): PatientScope,
) -> ApiResult<Response> {
    let path = state.storage.export_patient(&caller.actor(), p).await?;
    let bytes = tokio::fs::read(&path).await;
    let _ = tokio::fs::remove_file(&path).await;
    let bytes =
        bytes.map_err(|e| crate::http::error::ApiError::Internal(format!("export: {e}")))?;
    Ok((
        [
            (header::CONTENT_TYPE, "application/vnd.sqlite3".to_string()),
            (
                header::CONTENT_DISPOSITION,
                format!("attachment; filename=\"patient-{}.db\"", p.id),
            ),
        ],
        Body::from(bytes),
    )
        .into_response())
}

pub async fn audit(
    State(state): State<AppState>,
    caller: Caller,
    ApiQuery(q): ApiQuery<AuditQuery>,
) -> ApiResult<Json<Audit>> {
    audit_page(&state, caller.clinic()?, q).await
}
