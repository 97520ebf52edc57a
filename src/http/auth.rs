//! API keys and who may call what.
//!
//! A clinic key is `dmpk_<clinic id, 32 hex>_<secret, 64 hex>`: the clinic id routes the
//! lookup to that clinic's own catalog, so a key can never reach another clinic's data. An
//! admin key is any string of at least 32 characters (generated ones are `dmpa_<64 hex>`).
//! Only SHA-256 of the secret is stored; the secret's 256 random bits make a slow hash
//! unnecessary. The key id is the first 16 hex digits of that hash; the full hash is compared
//! in constant time.

use super::error::ApiError;
use crate::service::AppState;
use crate::storage::{Actor, Role};
use axum::extract::{FromRequestParts, Request, State};
use axum::http::request::Parts;
use axum::middleware::Next;
use axum::response::Response;
use rand::RngCore;
use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;
use uuid::Uuid;

/// Which callers a route admits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// No key needed (health, metrics, the contract).
    Public,
    /// Operators of the deployment.
    Admin,
    /// Clinicians of the clinic.
    Clinician,
    /// Clinicians and the robot bridge.
    Planning,
    /// The robot bridge only (what it reports about its own robot).
    Bridge,
}

impl Access {
    pub fn admits(self, role: Role) -> bool {
        match self {
            Access::Public => true,
            Access::Admin => role == Role::Admin,
            Access::Clinician => role == Role::Clinician,
            Access::Planning => matches!(role, Role::Clinician | Role::Bridge),
            Access::Bridge => role == Role::Bridge,
        }
    }

    pub fn describe(self) -> &'static str {
        match self {
            Access::Public => "anyone",
            Access::Admin => "an operator (admin) key",
            Access::Clinician => "a clinician key",
            Access::Planning => "a clinician or bridge key",
            Access::Bridge => "a bridge key",
        }
    }
}

/// The authenticated caller, put in the request's extensions by [`authorize`].
#[derive(Debug, Clone)]
pub struct Caller {
    pub key_id: String,
    pub role: Role,
    /// `None` for operators.
    pub clinic: Option<Uuid>,
    pub request_id: Option<String>,
}

impl Caller {
    pub fn actor(&self) -> Actor {
        Actor {
            key_id: self.key_id.clone(),
            role: self.role,
            request_id: self.request_id.clone(),
        }
    }

    /// The caller's clinic; routes that need one admit only clinic keys.
    pub fn clinic(&self) -> Result<Uuid, ApiError> {
        self.clinic
            .ok_or_else(|| ApiError::Forbidden("This route needs a clinic key.".into()))
    }
}

impl<S: Send + Sync> FromRequestParts<S> for Caller {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        parts
            .extensions
            .get::<Caller>()
            .cloned()
            .ok_or_else(|| ApiError::Internal("route has no authorization layer".into()))
    }
}

pub fn sha256(bytes: &[u8]) -> Vec<u8> {
    Sha256::digest(bytes).to_vec()
}

fn key_id_of(hash: &[u8]) -> String {
    hex::encode(&hash[..8])
}

fn random_hex(bytes: usize) -> String {
    let mut buf = vec![0u8; bytes];
    rand::rngs::OsRng.fill_bytes(&mut buf);
    hex::encode(buf)
}

/// A newly minted key: the token to hand out once, the id and hash to store.
pub struct NewKey {
    pub token: String,
    pub id: String,
    pub hash: Vec<u8>,
}

pub fn new_clinic_key(clinic: Uuid) -> NewKey {
    let secret = random_hex(32);
    let hash = sha256(secret.as_bytes());
    NewKey {
        token: format!("dmpk_{}_{}", clinic.simple(), secret),
        id: key_id_of(&hash),
        hash,
    }
}

pub fn new_admin_key() -> NewKey {
    admin_key_from(format!("dmpa_{}", random_hex(32))).expect("generated key is long enough")
}

pub const MIN_ADMIN_KEY_LEN: usize = 32;

/// The id and hash of an operator-chosen admin key.
pub fn admin_key_from(token: String) -> Result<NewKey, String> {
    let token = token.trim().to_string();
    if token.len() < MIN_ADMIN_KEY_LEN {
        return Err(format!(
            "the admin key must be at least {MIN_ADMIN_KEY_LEN} characters"
        ));
    }
    if token.starts_with("dmpk_") {
        return Err(
            "the admin key must not start with dmpk_ (that is the clinic key prefix)".into(),
        );
    }
    let hash = sha256(token.as_bytes());
    Ok(NewKey {
        id: key_id_of(&hash),
        hash,
        token,
    })
}

fn bearer(parts: &axum::http::HeaderMap) -> Result<&str, ApiError> {
    let value = parts
        .get(axum::http::header::AUTHORIZATION)
        .ok_or_else(|| {
            ApiError::Unauthorized("Send your API key as 'Authorization: Bearer <key>'.".into())
        })?
        .to_str()
        .map_err(|_| {
            ApiError::Unauthorized("The Authorization header is not readable text.".into())
        })?;
    let token = value
        .strip_prefix("Bearer ")
        .or_else(|| value.strip_prefix("bearer "))
        .ok_or_else(|| ApiError::Unauthorized("Use 'Authorization: Bearer <key>'.".into()))?;
    Ok(token.trim())
}

fn rejected() -> ApiError {
    ApiError::Unauthorized("This key is unknown or revoked.".into())
}

/// Resolve a bearer token to a caller.
pub async fn authenticate(state: &AppState, token: &str) -> Result<Caller, ApiError> {
    let (stored, clinic, hash) = if let Some(rest) = token.strip_prefix("dmpk_") {
        let (clinic, secret) = rest.split_once('_').ok_or_else(rejected)?;
        let clinic = Uuid::try_parse(clinic).map_err(|_| rejected())?;
        let hash = sha256(secret.as_bytes());
        let stored = state
            .storage
            .find_clinic_key(clinic, &key_id_of(&hash))
            .await?;
        (stored, Some(clinic), hash)
    } else {
        let hash = sha256(token.as_bytes());
        (
            state.storage.find_admin_key(&key_id_of(&hash)).await?,
            None,
            hash,
        )
    };
    let stored = stored.ok_or_else(rejected)?;
    if !bool::from(stored.hash.ct_eq(&hash)) || stored.record.revoked_at.is_some() {
        return Err(rejected());
    }
    Ok(Caller {
        key_id: stored.record.id,
        role: stored.record.role,
        clinic,
        request_id: None,
    })
}

/// The refusal of a key whose role the route does not admit.
fn forbidden(access: Access, role: Role) -> ApiError {
    let key = match role {
        Role::Admin => "an admin (operator)",
        Role::Clinician => "a clinician",
        Role::Bridge => "a bridge",
    };
    ApiError::Forbidden(format!(
        "This route needs {}; your key is {key} key.",
        access.describe()
    ))
}

/// Route layer: authenticate, check the route's [`Access`], store the [`Caller`].
pub async fn authorize(
    State((state, access)): State<(AppState, Access)>,
    mut req: Request,
    next: Next,
) -> Result<Response, ApiError> {
    if access != Access::Public {
        let token = bearer(req.headers())?;
        let mut caller = authenticate(&state, token).await?;
        if !access.admits(caller.role) {
            return Err(forbidden(access, caller.role));
        }
        caller.request_id = req
            .headers()
            .get("x-request-id")
            .and_then(|v| v.to_str().ok())
            .map(str::to_string);
        req.extensions_mut().insert(caller);
    }
    Ok(next.run(req).await)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clinic_key_names_its_clinic_and_hashes_its_secret() {
        let clinic = Uuid::new_v4();
        let k = new_clinic_key(clinic);
        let rest = k.token.strip_prefix("dmpk_").unwrap();
        let (c, secret) = rest.split_once('_').unwrap();
        assert_eq!(Uuid::try_parse(c).unwrap(), clinic);
        assert_eq!(sha256(secret.as_bytes()), k.hash);
        assert_eq!(k.id.len(), 16);
    }

    #[test]
    fn short_admin_keys_are_refused() {
        assert!(admin_key_from("short".into()).is_err());
        assert!(admin_key_from(format!("dmpk_{}", "x".repeat(40))).is_err());
        assert!(admin_key_from("y".repeat(40)).is_ok());
    }

    #[test]
    fn a_refusal_names_the_role_in_words() {
        let m = forbidden(Access::Clinician, Role::Admin).to_string();
        assert!(m.ends_with("your key is an admin (operator) key."), "{m}");
        let m = forbidden(Access::Admin, Role::Bridge).to_string();
        assert!(m.ends_with("your key is a bridge key."), "{m}");
    }

    #[test]
    fn access_levels() {
        assert!(Access::Planning.admits(Role::Bridge));
        assert!(!Access::Clinician.admits(Role::Bridge));
        assert!(!Access::Clinician.admits(Role::Admin));
        assert!(!Access::Admin.admits(Role::Clinician));
    }
}
