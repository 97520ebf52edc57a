//! The JSON rules of the API's bodies, shared by the HTTP extractors and the service's own
//! parsing of uploads: a body is one object, numbers are finite, and a member the contract
//! does not let be `null` is refused when it is.

use crate::service::error::{BodyFormat, ServiceError};
use serde::de::DeserializeOwned;
use serde::Deserialize;

/// Parse a request body. Every body of the contract is a JSON object: serde alone would also
/// read a struct from an array of its fields in order (`[]` as every default), which the
/// schema forbids, so anything but an object is refused here, for every route at once.
pub fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ServiceError> {
    if bytes.iter().find(|b| !b.is_ascii_whitespace()) != Some(&b'{') {
        return Err(ServiceError::malformed(
            BodyFormat::Json,
            "The body must be a JSON object ({...}), as the API's schema for this request states.",
        ));
    }
    serde_json::from_slice(bytes).map_err(|e| {
        ServiceError::malformed(BodyFormat::Json, format!(
            "The JSON body could not be read: {e}. Numbers must be finite (JSON has no NaN or Infinity)."
        ))
    })
}

/// For `#[serde(default, deserialize_with = "non_null")]` on an `Option` field whose schema in
/// `openapi.yaml` is not nullable: absent is `None`, a value is `Some`, and `null` is refused
/// (serde alone reads `null` as absent, so a body the contract forbids would be accepted).
pub fn non_null<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: serde::Deserialize<'de>,
{
    match Option::<T>::deserialize(d)? {
        Some(v) => Ok(Some(v)),
        None => Err(serde::de::Error::custom(
            "null is not allowed here; leave the member out instead",
        )),
    }
}
