//! Operators: clinics and their keys, and each clinic's audit log.

use crate::http::auth::{new_clinic_key, Caller};
use crate::http::error::{ApiError, ApiResult};
use crate::http::extract::{id, ApiJson, ApiPath, ApiQuery};
use crate::service::fields::label;
use crate::service::AppState;
use crate::storage::{AuditEntry, Clinic, KeyRecord, KeyWrite, Role};
use axum::extract::State;
use axum::http::StatusCode;
use axum::Json;
use serde::{Deserialize, Serialize};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NewClinic {
    name: String,
}

pub async fn create_clinic(
    State(state): State<AppState>,
    caller: Caller,
    ApiJson(body): ApiJson<NewClinic>,
) -> ApiResult<(StatusCode, Json<Clinic>)> {
    let name = label(&body.name, "name", 100)?;
    let clinic = state
        .write_storage(move |s| async move { s.create_clinic(&caller.actor(), &name).await })
        .await?;
    Ok((StatusCode::CREATED, Json(clinic)))
}

#[derive(Serialize)]
pub struct Clinics {
    clinics: Vec<Clinic>,
}

pub async fn list_clinics(State(state): State<AppState>) -> ApiResult<Json<Clinics>> {
    Ok(Json(Clinics {
        clinics: state.storage.list_clinics().await?,
    }))
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
pub enum KeyRole {
    Clinician,
    Bridge,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NewKey {
    role: KeyRole,
    #[serde(default, deserialize_with = "crate::http::extract::non_null")]
    label: Option<String>,
}

#[derive(Serialize)]
pub struct CreatedKey {
    #[serde(flatten)]
    record: KeyRecord,
    clinic_id: uuid::Uuid,
    /// The key itself; shown only in this response.
    key: String,
}

pub async fn create_key(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(clinic_id): ApiPath<String>,
    ApiJson(body): ApiJson<NewKey>,
) -> ApiResult<(StatusCode, Json<CreatedKey>)> {
    let clinic = id(&clinic_id, "clinic")?;
    let role = match body.role {
        KeyRole::Clinician => Role::Clinician,
        KeyRole::Bridge => Role::Bridge,
    };
    let label = match &body.label {
        Some(l) => label(l, "label", 100)?,
        None => role.as_str().to_string(),
    };
    let key = new_clinic_key(clinic);
    let (key_id, hash) = (key.id.clone(), key.hash.clone());
    let record = state
        .write_storage(move |s| async move {
            let write = KeyWrite {
                id: &key_id,
                hash: &hash,
                role,
                label: &label,
            };
            s.create_key(&caller.actor(), clinic, write).await
        })
        .await?;
    Ok((
        StatusCode::CREATED,
        Json(CreatedKey {
            record,
            clinic_id: clinic,
            key: key.token,
        }),
    ))
}

#[derive(Serialize)]
pub struct Keys {
    keys: Vec<KeyRecord>,
}

pub async fn list_keys(
    State(state): State<AppState>,
    ApiPath(clinic_id): ApiPath<String>,
) -> ApiResult<Json<Keys>> {
    let clinic = id(&clinic_id, "clinic")?;
    Ok(Json(Keys {
        keys: state.storage.list_keys(clinic).await?,
    }))
}

pub async fn revoke_key(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath((clinic_id, key_id)): ApiPath<(String, String)>,
) -> ApiResult<StatusCode> {
    let clinic = id(&clinic_id, "clinic")?;
    state
        .write_storage(move |s| async move { s.revoke_key(&caller.actor(), clinic, &key_id).await })
        .await?;
    Ok(StatusCode::NO_CONTENT)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AuditQuery {
    /// Entries after this sequence number.
    #[serde(default)]
    after: i64,
    #[serde(default = "default_limit")]
    limit: u32,
}

fn default_limit() -> u32 {
    100
}

#[derive(Serialize)]
pub struct Audit {
    entries: Vec<AuditEntry>,
}

pub async fn audit_page(
    state: &AppState,
    clinic: uuid::Uuid,
    q: AuditQuery,
) -> ApiResult<Json<Audit>> {
    if !(1..=1000).contains(&q.limit) {
        return Err(ApiError::InvalidParameter(
            "limit must be between 1 and 1000.".into(),
        ));
    }
    Ok(Json(Audit {
        entries: state.storage.list_audit(clinic, q.after, q.limit).await?,
    }))
}

pub async fn clinic_audit(
    State(state): State<AppState>,
    ApiPath(clinic_id): ApiPath<String>,
    ApiQuery(q): ApiQuery<AuditQuery>,
) -> ApiResult<Json<Audit>> {
    let clinic = id(&clinic_id, "clinic")?;
    audit_page(&state, clinic, q).await
}
