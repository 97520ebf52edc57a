//! Queries on one patient's database: demonstrations with their raw trials, learned
//! primitives (one row per subtask and dimension, weights as f32 blobs) and executions. The
//! `all_*` readers and [`insert_primitive`] keep ids, times and order as stored, for copies
//! between backends ([`crate::storage::records`]).

use super::glue::{bind, insert};
use crate::storage::records::PrimitiveRecord;
use crate::storage::rows::{self, StoredRow};
use crate::storage::Missing;
use crate::storage::{
    now, Demonstration, Execution, LearnedModel, Result, StorageError, StoredModel, TaskListing,
};
use sqlx::sqlite::SqliteRow;
use sqlx::{SqliteConnection, SqlitePool};
use uuid::Uuid;

pub async fn insert_demonstration(conn: &mut SqliteConnection, demo: &Demonstration) -> Result<()> {
    let sql = insert("demonstrations", rows::DEMONSTRATION_INSERT_COLUMNS);
    bind(sqlx::query(&sql), rows::demonstration_values(demo)?)
        .execute(&mut *conn)
        .await?;
    let sql = insert("trials", rows::TRIAL_INSERT_COLUMNS);
    for (idx, t) in demo.trials.iter().enumerate() {
        bind(sqlx::query(&sql), rows::trial_values(demo.id, idx, t)?)
            .execute(&mut *conn)
            .await?;
    }
    Ok(())
}

/// Insert a model as the newest primitive of `task`; returns its id and timestamp.
pub async fn insert_model(
    conn: &mut SqliteConnection,
    task: &str,
    demonstration: Uuid,
    model: &LearnedModel,
) -> Result<(Uuid, String)> {
    let id = Uuid::new_v4();
    let created_at = now();
    let seq: i64 = sqlx::query_scalar("SELECT COALESCE(MAX(seq), 0) + 1 FROM primitives")
        .fetch_one(&mut *conn)
        .await?;
    insert_primitive(conn, id, task, demonstration, &created_at, seq, model).await?;
    Ok((id, created_at))
}

/// Insert a primitive with the id, time and sequence number it already has.
pub async fn insert_primitive(
    conn: &mut SqliteConnection,
    id: Uuid,
    task: &str,
    demonstration: Uuid,
    created_at: &str,
    seq: i64,
    model: &LearnedModel,
) -> Result<()> {
    let sql = insert("primitives", rows::PRIMITIVE_COLUMNS);
    let head = rows::primitive_values(id, task, demonstration, created_at, seq, model);
    bind(sqlx::query(&sql), head).execute(&mut *conn).await?;
    let subtask_sql = insert("subtasks", rows::SUBTASK_INSERT_COLUMNS);
    let space_sql = insert("spaces", rows::SPACE_INSERT_COLUMNS);
    let dimension_sql = insert(
        "dimensions",
        &format!("primitive_id, {}", rows::DIMENSION_COLUMNS),
    );
    for (s_idx, s) in model.subtasks.iter().enumerate() {
        bind(
            sqlx::query(&subtask_sql),
            rows::subtask_values(id, s_idx, s)?,
        )
        .execute(&mut *conn)
        .await?;
        for sp in &s.spaces {
            bind(sqlx::query(&space_sql), rows::space_values(id, s_idx, sp)?)
                .execute(&mut *conn)
                .await?;
        }
        for d in &s.dimensions {
            bind(
                sqlx::query(&dimension_sql),
                rows::dimension_values(id, s_idx, d)?,
            )
            .execute(&mut *conn)
            .await?;
        }
    }
    Ok(())
}

pub async fn demonstration_task(pool: &SqlitePool, demonstration: Uuid) -> Result<Option<String>> {
    Ok(
        sqlx::query_scalar("SELECT task FROM demonstrations WHERE id = ?")
            .bind(demonstration.to_string())
            .fetch_optional(pool)
            .await?,
    )
}

pub async fn latest_demonstration(pool: &SqlitePool, task: &str) -> Result<Demonstration> {
    let row = sqlx::query(&format!(
        "SELECT {} FROM demonstrations WHERE task = ? ORDER BY created_at DESC, rowid DESC LIMIT 1",
        rows::DEMONSTRATION_COLUMNS
    ))
    .bind(task)
    .fetch_optional(pool)
    .await?
    .ok_or(StorageError::NotFound(Missing::Task))?;
    demonstration(pool, &row).await
}

/// Every demonstration of the patient with its trials, in the order they were stored.
pub async fn all_demonstrations(pool: &SqlitePool) -> Result<Vec<Demonstration>> {
    let heads = sqlx::query(&format!(
        "SELECT {} FROM demonstrations ORDER BY rowid",
        rows::DEMONSTRATION_COLUMNS
    ))
    .fetch_all(pool)
    .await?;
    let mut all = Vec::with_capacity(heads.len());
    for row in &heads {
        all.push(demonstration(pool, row).await?);
    }
    Ok(all)
}

/// A demonstration from its row and its trials' rows.
async fn demonstration(pool: &SqlitePool, row: &SqliteRow) -> Result<Demonstration> {
    let trials = sqlx::query(&format!(
        "SELECT {} FROM trials WHERE demonstration_id = ? ORDER BY idx",
        rows::TRIAL_COLUMNS
    ))
    .bind(row.text(0)?)
    .fetch_all(pool)
    .await?;
    rows::demonstration(row, &trials)
}

pub async fn current_model(pool: &SqlitePool, task: &str) -> Result<StoredModel> {
    let row = sqlx::query(&format!(
        "SELECT {} FROM primitives WHERE task = ? ORDER BY seq DESC LIMIT 1",
        rows::PRIMITIVE_COLUMNS
    ))
    .bind(task)
    .fetch_optional(pool)
    .await?
    .ok_or(StorageError::NotFound(Missing::Task))?;
    Ok(primitive(pool, &row).await?.stored)
}

/// The newest primitive of every demonstration of `task`, newest first.
pub async fn task_models(pool: &SqlitePool, task: &str) -> Result<Vec<StoredModel>> {
    let heads = sqlx::query(&format!(
        "SELECT {} FROM primitives p WHERE task = ? AND seq = \
           (SELECT MAX(q.seq) FROM primitives q WHERE q.demonstration_id = p.demonstration_id) \
         ORDER BY seq DESC",
        rows::PRIMITIVE_COLUMNS
    ))
    .bind(task)
    .fetch_all(pool)
    .await?;
    if heads.is_empty() {
        return Err(StorageError::NotFound(Missing::Task));
    }
    let mut out = Vec::with_capacity(heads.len());
    for row in &heads {
        out.push(primitive(pool, row).await?.stored);
    }
    Ok(out)
}

/// Every primitive of the patient, every task, oldest first.
pub async fn all_primitives(pool: &SqlitePool) -> Result<Vec<PrimitiveRecord>> {
    let heads = sqlx::query(&format!(
        "SELECT {} FROM primitives ORDER BY seq",
        rows::PRIMITIVE_COLUMNS
    ))
    .fetch_all(pool)
    .await?;
    let mut all = Vec::with_capacity(heads.len());
    for row in &heads {
        all.push(primitive(pool, row).await?);
    }
    Ok(all)
}

/// A primitive from its row and its subtask, space and dimension rows.
async fn primitive(pool: &SqlitePool, row: &SqliteRow) -> Result<PrimitiveRecord> {
    let id = row.text(0)?;
    let of = |columns: &str, table: &str, order: &str| {
        format!("SELECT {columns} FROM {table} WHERE primitive_id = ? ORDER BY {order}")
    };
    let subtasks = sqlx::query(&of(rows::SUBTASK_COLUMNS, "subtasks", "idx"))
        .bind(&id)
        .fetch_all(pool)
        .await?;
    let spaces = sqlx::query(&of(
        rows::SPACE_COLUMNS,
        "spaces",
        "subtask_idx, space DESC",
    ))
    .bind(&id)
    .fetch_all(pool)
    .await?;
    let order = "subtask_idx, space DESC, idx";
    let dimensions = sqlx::query(&of(rows::DIMENSION_COLUMNS, "dimensions", order))
        .bind(&id)
        .fetch_all(pool)
        .await?;
    rows::primitive(row, &subtasks, &spaces, &dimensions)
}

pub async fn list_tasks(pool: &SqlitePool) -> Result<Vec<TaskListing>> {
    let listed = sqlx::query(
        "SELECT p.task, p.id, p.demonstration_id, p.created_at, \
           (SELECT COUNT(*) FROM subtasks s WHERE s.primitive_id = p.id), \
           (SELECT COALESCE(SUM(length(d.weights)), 0) FROM dimensions d WHERE d.primitive_id = p.id) \
         FROM primitives p WHERE p.seq = (SELECT MAX(q.seq) FROM primitives q WHERE q.task = p.task) \
         ORDER BY p.task",
    )
    .fetch_all(pool)
    .await?;
    listed.iter().map(rows::task_listing).collect()
}

pub async fn insert_execution(conn: &mut SqliteConnection, e: &Execution) -> Result<()> {
    let sql = insert("executions", rows::EXECUTION_COLUMNS);
    bind(sqlx::query(&sql), rows::execution_values(e))
        .execute(conn)
        .await?;
    Ok(())
}

pub async fn list_executions(pool: &SqlitePool, task: &str) -> Result<Vec<Execution>> {
    let found = sqlx::query(&format!(
        "SELECT {} FROM executions WHERE task = ? ORDER BY created_at, rowid",
        rows::EXECUTION_COLUMNS
    ))
    .bind(task)
    .fetch_all(pool)
    .await?;
    found.iter().map(rows::execution).collect()
}

/// Every execution of the patient, in the order they were reported.
pub async fn all_executions(pool: &SqlitePool) -> Result<Vec<Execution>> {
    let found = sqlx::query(&format!(
        "SELECT {} FROM executions ORDER BY rowid",
        rows::EXECUTION_COLUMNS
    ))
    .fetch_all(pool)
    .await?;
    found.iter().map(rows::execution).collect()
}
