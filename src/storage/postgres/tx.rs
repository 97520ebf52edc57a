//! Transactions scoped to one clinic.
//!
//! Every query on clinic data runs inside one of these: `app.clinic` is set for the
//! transaction alone (`set_config('app.clinic', id, true)`), so the row-level-security
//! policies admit that clinic's rows and no other's, and the setting cannot leak to the next
//! user of a pooled connection. Queries also name the clinic in their own `WHERE`; the policy
//! is what holds when a query forgets to.

use crate::storage::Result;
use sqlx::{PgPool, Postgres, Transaction};
use uuid::Uuid;

pub type Tx = Transaction<'static, Postgres>;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Read,
    Write,
}

/// Begin a transaction of `clinic`. One round trip: `BEGIN` and `set_config` go as one simple
/// query; the clinic is inlined, which is safe because a `Uuid`'s text is hex digits and dashes.
pub async fn begin(pool: &PgPool, clinic: Uuid, mode: Mode) -> Result<Tx> {
    let begin = match mode {
        Mode::Read => "BEGIN READ ONLY",
        Mode::Write => "BEGIN",
    };
    let sql = format!(
        "{begin}; SELECT set_config('app.clinic', '{}', true)",
        clinic.hyphenated()
    );
    Ok(pool.begin_with(sql).await?)
}

/// Begin a transaction with no clinic set, for the deployment's own tables (clinics, admin
/// keys, the operators' audit log): clinic tables read as empty in it.
pub async fn begin_deployment(pool: &PgPool) -> Result<Tx> {
    Ok(pool.begin().await?)
}

/// Begin a write of `clinic` that a trigger may notify to the replicas ([`super::changes`]):
/// `token` (hex digits, safe to inline) goes into the notification as `app.change`.
pub async fn begin_change(pool: &PgPool, clinic: Uuid, token: &str) -> Result<Tx> {
    assert!(
        token.bytes().all(|b| b.is_ascii_hexdigit()),
        "a change token is hex"
    );
    let sql = format!(
        "BEGIN; SELECT set_config('app.clinic', '{}', true), set_config('app.change', '{token}', true)",
        clinic.hyphenated()
    );
    Ok(pool.begin_with(sql).await?)
}

/// Set `clinic` for the rest of the transaction (which may have had another set before).
pub async fn set_clinic(tx: &mut Tx, clinic: Uuid) -> Result<()> {
    sqlx::query("SELECT set_config('app.clinic', $1, true)")
        .bind(clinic.hyphenated().to_string())
        .execute(&mut **tx)
        .await?;
    Ok(())
}
