//! A patient's rows: demonstrations with their raw trials, learned primitives (one row per
//! subtask and dimension, weights as little-endian f32) and executions. The same tables as a
//! SQLite patient file, each keyed by (clinic, patient) first. Every function runs inside a
//! clinic transaction ([`super::tx`]) and names the clinic in its own queries as well.

use super::glue;
use crate::storage::blob;
use crate::storage::records::PrimitiveRecord;
use crate::storage::rows::{self, StoredRow, Value};
use crate::storage::statements::{all, each_whole, execute, Connection};
use crate::storage::{
    now, Demonstration, DimensionModel, Execution, LearnedModel, Result, StorageError, StoredModel,
    TaskListing,
};
use crate::storage::{Missing, PatientRef};
use sqlx::postgres::PgRow;
use sqlx::{PgConnection, Row};
use uuid::Uuid;

/// The INSERT of a row of one of the patient's tables: its clinic and patient first (bound
/// first), then `columns`.
fn insert_sql(table: &str, columns: &str) -> String {
    glue::insert(table, &format!("clinic_id, patient_id, {columns}"))
}

/// Every row of the patient in `table` (its `columns`), in `order`: the whole patient's,
/// for copies and the export. Bound with [`scoped`].
fn every(columns: &str, table: &str, order: &str) -> String {
    format!(
        "SELECT {columns} FROM {table} WHERE clinic_id = $1 AND patient_id = $2 ORDER BY {order}"
    )
}

/// `values` after the patient's clinic and id, as every query of the patient's rows binds
/// them first.
fn scoped(s: PatientRef, values: Vec<Value<'_>>) -> Vec<Value<'_>> {
    let mut all = vec![Value::Id(s.clinic), Value::Id(s.id)];
    all.extend(values);
    all
}

/// Does the patient exist? Read inside the caller's transaction.
pub async fn exists(conn: &mut PgConnection, s: PatientRef) -> Result<bool> {
    let found: Option<i32> =
        sqlx::query_scalar("SELECT 1 FROM patients WHERE clinic_id = $1 AND id = $2")
            .bind(s.clinic)
            .bind(s.id)
            .fetch_optional(conn)
            .await?;
    Ok(found.is_some())
}

/// Take the patient's write lock for the rest of the transaction, then check that the
/// patient exists. Writes to one patient queue here whichever replica they reach, and erasure
/// takes the same lock before it deletes, so a write after erasure finds no patient. (A
/// transaction-scoped advisory lock rather than `SELECT ... FOR UPDATE`, which would need the
/// UPDATE privilege on patients that the service's role does not have.)
pub async fn lock(conn: &mut PgConnection, s: PatientRef) -> Result<()> {
    lock_only(conn, s).await?;
    if exists(conn, s).await? {
        Ok(())
    } else {
        Err(StorageError::NotFound(Missing::Patient))
    }
}

/// The patient's write lock alone (erasure checks existence by deleting).
pub async fn lock_only(conn: &mut PgConnection, s: PatientRef) -> Result<()> {
    // 64 bits of the random id name the lock; a collision only makes two patients queue.
    let key = i64::from_le_bytes(s.id.as_bytes()[..8].try_into().expect("8 bytes"));
    sqlx::query("SELECT pg_advisory_xact_lock($1)")
        .bind(key)
        .execute(conn)
        .await?;
    Ok(())
}

pub async fn insert_demonstration(
    conn: &mut PgConnection,
    s: PatientRef,
    demo: &Demonstration,
) -> Result<()> {
    let sql = insert_sql("demonstrations", rows::DEMONSTRATION_INSERT_COLUMNS);
    execute(
        &mut *conn,
        &sql,
        scoped(s, rows::demonstration_values(demo)?),
    )
    .await?;
    let sql = insert_sql("trials", rows::TRIAL_INSERT_COLUMNS);
    for (idx, t) in demo.trials.iter().enumerate() {
        let values = scoped(s, rows::trial_values(demo.id, idx, t)?);
        execute(&mut *conn, &sql, values).await?;
    }
    Ok(())
}

/// What identifies a stored primitive, apart from its model.
pub struct PrimitiveHead<'a> {
    pub id: Uuid,
    pub task: &'a str,
    pub demonstration: Uuid,
    pub created_at: &'a str,
    pub seq: i64,
}

/// Insert a model as the newest primitive of `task` (the patient must be [`lock`]ed);
/// returns its id and timestamp.
pub async fn insert_model(
    conn: &mut PgConnection,
    s: PatientRef,
    task: &str,
    demonstration: Uuid,
    model: &LearnedModel,
) -> Result<(Uuid, String)> {
    let seq: i64 = sqlx::query_scalar(
        "SELECT COALESCE(MAX(seq), 0) + 1 FROM primitives WHERE clinic_id = $1 AND patient_id = $2",
    )
    .bind(s.clinic)
    .bind(s.id)
    .fetch_one(&mut *conn)
    .await?;
    let id = Uuid::new_v4();
    let created_at = now();
    let head = PrimitiveHead {
        id,
        task,
        demonstration,
        created_at: &created_at,
        seq,
    };
    insert_primitive(conn, s, &head, model).await?;
    Ok((id, created_at))
}

/// Insert a primitive with the id, time and sequence number it already has.
pub async fn insert_primitive(
    conn: &mut PgConnection,
    s: PatientRef,
    head: &PrimitiveHead<'_>,
    model: &LearnedModel,
) -> Result<()> {
    let sql = insert_sql("primitives", rows::PRIMITIVE_COLUMNS);
    let values = rows::primitive_values(
        head.id,
        head.task,
        head.demonstration,
        head.created_at,
        head.seq,
        model,
    );
    execute(&mut *conn, &sql, scoped(s, values)).await?;
    let subtask_sql = insert_sql("subtasks", rows::SUBTASK_INSERT_COLUMNS);
    let space_sql = insert_sql("spaces", rows::SPACE_INSERT_COLUMNS);
    for (s_idx, sub) in model.subtasks.iter().enumerate() {
        let values = scoped(s, rows::subtask_values(head.id, s_idx, sub)?);
        execute(&mut *conn, &subtask_sql, values).await?;
        for sp in &sub.spaces {
            let values = scoped(s, rows::space_values(head.id, s_idx, sp)?);
            execute(&mut *conn, &space_sql, values).await?;
        }
        insert_dimensions(conn, s, head.id, s_idx as i32, &sub.dimensions).await?;
    }
    Ok(())
}

/// The dimensions of one subtask in one statement (an upload has 11 per subtask).
async fn insert_dimensions(
    conn: &mut PgConnection,
    s: PatientRef,
    primitive: Uuid,
    subtask: i32,
    dims: &[DimensionModel],
) -> Result<()> {
    let spaces: Vec<&str> = dims.iter().map(|d| d.space.as_str()).collect();
    let idx: Vec<i32> = dims.iter().map(|d| d.index as i32).collect();
    let names: Vec<&str> = dims.iter().map(|d| d.name.as_str()).collect();
    let kernels: Vec<i32> = dims.iter().map(|d| d.kernels as i32).collect();
    let weights: Vec<Vec<u8>> = dims.iter().map(|d| blob::f32_to_le(&d.weights)).collect();
    let meta: Vec<String> = dims.iter().map(|d| d.meta.to_string()).collect();
    let nde_max: Vec<f64> = dims.iter().map(|d| d.nde_max).collect();
    let nde_rms: Vec<f64> = dims.iter().map(|d| d.nde_rms).collect();
    let msi: Vec<Option<f64>> = dims.iter().map(|d| d.msi).collect();
    let normaliser: Vec<&str> = dims.iter().map(|d| d.normaliser.as_str()).collect();
    sqlx::query(
        "INSERT INTO dimensions (clinic_id, patient_id, primitive_id, subtask_idx, space, idx, name, kernels, \
           weights, meta, nde_max, nde_rms, msi, normaliser) \
         SELECT $1, $2, $3, $4, * FROM unnest($5::text[], $6::int[], $7::text[], $8::int[], $9::bytea[], \
           $10::text[], $11::float8[], $12::float8[], $13::float8[], $14::text[])",
    )
    .bind(s.clinic)
    .bind(s.id)
    .bind(primitive)
    .bind(subtask)
    .bind(spaces)
    .bind(idx)
    .bind(names)
    .bind(kernels)
    .bind(weights)
    .bind(meta)
    .bind(nde_max)
    .bind(nde_rms)
    .bind(msi)
    .bind(normaliser)
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn demonstration_task(
    conn: &mut PgConnection,
    s: PatientRef,
    demonstration: Uuid,
) -> Result<Option<String>> {
    Ok(sqlx::query_scalar(
        "SELECT task FROM demonstrations WHERE clinic_id = $1 AND patient_id = $2 AND id = $3",
    )
    .bind(s.clinic)
    .bind(s.id)
    .bind(demonstration)
    .fetch_optional(conn)
    .await?)
}

pub async fn latest_demonstration(
    conn: &mut PgConnection,
    s: PatientRef,
    task: &str,
) -> Result<Demonstration> {
    let sql = format!(
        "SELECT {} FROM demonstrations \
         WHERE clinic_id = $1 AND patient_id = $2 AND task = $3 \
         ORDER BY created_at DESC, ord DESC LIMIT 1",
        rows::DEMONSTRATION_COLUMNS
    );
    let row = (&mut *conn)
        .fetch_optional(&sql, scoped(s, vec![Value::Text(task.into())]))
        .await?
        .ok_or(StorageError::NotFound(Missing::Task))?;
    demonstration(conn, s, &row).await
}

/// Every demonstration of the patient with its trials, in the order they were stored.
pub async fn all_demonstrations(
    conn: &mut PgConnection,
    s: PatientRef,
) -> Result<Vec<Demonstration>> {
    let sql = every(rows::DEMONSTRATION_COLUMNS, "demonstrations", "ord");
    let heads = (&mut *conn).fetch_all(&sql, scoped(s, Vec::new())).await?;
    each_whole!(heads, |row| demonstration(conn, s, row).await)
}

async fn demonstration(
    conn: &mut PgConnection,
    s: PatientRef,
    row: &PgRow,
) -> Result<Demonstration> {
    let sql = format!(
        "SELECT {} FROM trials \
         WHERE clinic_id = $1 AND patient_id = $2 AND demonstration_id = $3 ORDER BY idx",
        rows::TRIAL_COLUMNS
    );
    let trials = conn
        .fetch_all(&sql, scoped(s, vec![Value::Id(row.id(0)?)]))
        .await?;
    rows::demonstration(row, &trials)
}

/// The current primitive of a task: its id, or why there is none (no such patient, or no
/// such task), in one query.
pub async fn current_primitive_id(
    conn: &mut PgConnection,
    s: PatientRef,
    task: &str,
) -> Result<Uuid> {
    let row = sqlx::query(
        "SELECT pr.id FROM patients p \
         LEFT JOIN LATERAL (SELECT q.id FROM primitives q \
             WHERE q.clinic_id = p.clinic_id AND q.patient_id = p.id AND q.task = $3 \
             ORDER BY q.seq DESC LIMIT 1) pr ON true \
         WHERE p.clinic_id = $1 AND p.id = $2",
    )
    .bind(s.clinic)
    .bind(s.id)
    .bind(task)
    .fetch_optional(conn)
    .await?
    .ok_or(StorageError::NotFound(Missing::Patient))?;
    row.get::<Option<Uuid>, _>(0)
        .ok_or(StorageError::NotFound(Missing::Task))
}

pub async fn primitive_by_id(
    conn: &mut PgConnection,
    s: PatientRef,
    id: Uuid,
) -> Result<PrimitiveRecord> {
    let sql = format!(
        "SELECT {} FROM primitives WHERE clinic_id = $1 AND patient_id = $2 AND id = $3",
        rows::PRIMITIVE_COLUMNS
    );
    let row = (&mut *conn)
        .fetch_optional(&sql, scoped(s, vec![Value::Id(id)]))
        .await?
        .ok_or(StorageError::NotFound(Missing::Task))?;
    primitive(conn, s, &row).await
}

/// The newest primitive of every demonstration of `task`, newest first; `NotFound(Missing::Task)`
/// when there is none.
pub async fn task_models(
    conn: &mut PgConnection,
    s: PatientRef,
    task: &str,
) -> Result<Vec<StoredModel>> {
    let sql = format!(
        "SELECT {} FROM primitives p \
         WHERE clinic_id = $1 AND patient_id = $2 AND task = $3 AND seq = \
           (SELECT MAX(q.seq) FROM primitives q WHERE q.clinic_id = p.clinic_id \
              AND q.patient_id = p.patient_id AND q.demonstration_id = p.demonstration_id) \
         ORDER BY seq DESC",
        rows::PRIMITIVE_COLUMNS
    );
    let values = scoped(s, vec![Value::Text(task.into())]);
    let heads = (&mut *conn).fetch_all(&sql, values).await?;
    if heads.is_empty() {
        return Err(StorageError::NotFound(Missing::Task));
    }
    each_whole!(heads, |row| primitive(conn, s, row).await.map(|p| p.stored))
}

/// Every primitive of the patient, every task, oldest first.
pub async fn all_primitives(
    conn: &mut PgConnection,
    s: PatientRef,
) -> Result<Vec<PrimitiveRecord>> {
    let sql = every(rows::PRIMITIVE_COLUMNS, "primitives", "seq");
    let heads = (&mut *conn).fetch_all(&sql, scoped(s, Vec::new())).await?;
    each_whole!(heads, |row| primitive(conn, s, row).await)
}

/// A primitive from its row and its subtask, space and dimension rows.
async fn primitive(conn: &mut PgConnection, s: PatientRef, row: &PgRow) -> Result<PrimitiveRecord> {
    let id = row.id(0)?;
    let mut parts = Vec::with_capacity(3);
    for (columns, table, order) in rows::PRIMITIVE_PARTS {
        let sql = format!(
            "SELECT {columns} FROM {table} \
             WHERE clinic_id = $1 AND patient_id = $2 AND primitive_id = $3 ORDER BY {order}"
        );
        parts.push(
            (&mut *conn)
                .fetch_all(&sql, scoped(s, vec![Value::Id(id)]))
                .await?,
        );
    }
    rows::primitive(row, &parts[0], &parts[1], &parts[2])
}

pub async fn list_tasks(conn: &mut PgConnection, s: PatientRef) -> Result<Vec<TaskListing>> {
    let listed = sqlx::query(
        "SELECT DISTINCT ON (p.task) p.task, p.id, p.demonstration_id, p.created_at, \
           (SELECT COUNT(*) FROM subtasks t WHERE t.clinic_id = p.clinic_id AND t.patient_id = p.patient_id AND t.primitive_id = p.id), \
           (SELECT COALESCE(SUM(length(d.weights)), 0)::bigint FROM dimensions d \
              WHERE d.clinic_id = p.clinic_id AND d.patient_id = p.patient_id AND d.primitive_id = p.id) \
         FROM primitives p WHERE p.clinic_id = $1 AND p.patient_id = $2 \
         ORDER BY p.task, p.seq DESC",
    )
    .bind(s.clinic)
    .bind(s.id)
    .fetch_all(conn)
    .await?;
    listed.iter().map(rows::task_listing).collect()
}

pub async fn insert_execution(conn: &mut PgConnection, s: PatientRef, e: &Execution) -> Result<()> {
    let sql = insert_sql("executions", rows::EXECUTION_COLUMNS);
    execute(conn, &sql, scoped(s, rows::execution_values(e))).await
}

pub async fn list_executions(
    conn: &mut PgConnection,
    s: PatientRef,
    task: &str,
) -> Result<Vec<Execution>> {
    let sql = format!(
        "SELECT {} FROM executions \
         WHERE clinic_id = $1 AND patient_id = $2 AND task = $3 ORDER BY created_at, ord",
        rows::EXECUTION_COLUMNS
    );
    let values = scoped(s, vec![Value::Text(task.into())]);
    all(conn, &sql, values, rows::execution).await
}

/// Every execution of the patient, in the order they were reported.
pub async fn all_executions(conn: &mut PgConnection, s: PatientRef) -> Result<Vec<Execution>> {
    let sql = every(rows::EXECUTION_COLUMNS, "executions", "ord");
    all(conn, &sql, scoped(s, Vec::new()), rows::execution).await
}

/// Bytes the patient's rows take (PostgreSQL's own size of each row, TOAST-compressed
/// values as stored), indexes not counted: the answer to "how big is this patient" that
/// does not depend on what else shares the tables.
pub async fn stored_bytes(conn: &mut PgConnection, s: PatientRef) -> Result<u64> {
    let total: i64 = sqlx::query_scalar(
        "SELECT (SELECT COALESCE(SUM(pg_column_size(t.*)), 0) FROM patients t WHERE t.clinic_id = $1 AND t.id = $2) \
          + (SELECT COALESCE(SUM(pg_column_size(t.*)), 0) FROM demonstrations t WHERE t.clinic_id = $1 AND t.patient_id = $2) \
          + (SELECT COALESCE(SUM(pg_column_size(t.*)), 0) FROM trials t WHERE t.clinic_id = $1 AND t.patient_id = $2) \
          + (SELECT COALESCE(SUM(pg_column_size(t.*)), 0) FROM primitives t WHERE t.clinic_id = $1 AND t.patient_id = $2) \
          + (SELECT COALESCE(SUM(pg_column_size(t.*)), 0) FROM subtasks t WHERE t.clinic_id = $1 AND t.patient_id = $2) \
          + (SELECT COALESCE(SUM(pg_column_size(t.*)), 0) FROM spaces t WHERE t.clinic_id = $1 AND t.patient_id = $2) \
          + (SELECT COALESCE(SUM(pg_column_size(t.*)), 0) FROM dimensions t WHERE t.clinic_id = $1 AND t.patient_id = $2) \
          + (SELECT COALESCE(SUM(pg_column_size(t.*)), 0) FROM executions t WHERE t.clinic_id = $1 AND t.patient_id = $2)",
    )
    .bind(s.clinic)
    .bind(s.id)
    .fetch_one(conn)
    .await?;
    Ok(total as u64)
}
