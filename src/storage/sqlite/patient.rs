//! Queries on one patient's database: demonstrations with their raw trials, learned
//! primitives (one row per subtask and dimension, weights as f32 blobs) and executions. The
//! `all_*` readers and [`insert_primitive`] keep ids, times and order as stored, for copies
//! between backends ([`crate::storage::records`]).

use super::glue::insert;
use crate::storage::records::PrimitiveRecord;
use crate::storage::rows::{self, StoredRow, Value};
use crate::storage::statements::{all, each_whole, execute, Connection};
use crate::storage::Missing;
use crate::storage::{
    now, Demonstration, Execution, LearnedModel, Result, StorageError, StoredModel, TaskListing,
};
use sqlx::sqlite::SqliteRow;
use sqlx::{SqliteConnection, SqlitePool};
use uuid::Uuid;

pub async fn insert_demonstration(conn: &mut SqliteConnection, demo: &Demonstration) -> Result<()> {
    let sql = insert("demonstrations", rows::DEMONSTRATION_INSERT_COLUMNS);
    execute(&mut *conn, &sql, rows::demonstration_values(demo)?).await?;
    let sql = insert("trials", rows::TRIAL_INSERT_COLUMNS);
    for (idx, t) in demo.trials.iter().enumerate() {
        execute(&mut *conn, &sql, rows::trial_values(demo.id, idx, t)?).await?;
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
    execute(&mut *conn, &sql, head).await?;
    let subtask_sql = insert("subtasks", rows::SUBTASK_INSERT_COLUMNS);
    let space_sql = insert("spaces", rows::SPACE_INSERT_COLUMNS);
    let dimension_sql = insert(
        "dimensions",
        &format!("primitive_id, {}", rows::DIMENSION_COLUMNS),
    );
    for (s_idx, s) in model.subtasks.iter().enumerate() {
        execute(
            &mut *conn,
            &subtask_sql,
            rows::subtask_values(id, s_idx, s)?,
        )
        .await?;
        for sp in &s.spaces {
            execute(&mut *conn, &space_sql, rows::space_values(id, s_idx, sp)?).await?;
        }
        for d in &s.dimensions {
            execute(
                &mut *conn,
                &dimension_sql,
                rows::dimension_values(id, s_idx, d)?,
            )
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

/// Every row of `table` (its `columns`) in `order`: the whole file's, for copies.
fn every(columns: &str, table: &str, order: &str) -> String {
    format!("SELECT {columns} FROM {table} ORDER BY {order}")
}

/// The newest row `sql` selects of `task` (its demonstrations or its primitives, newest
/// first); a task with none is not found.
async fn newest(pool: &SqlitePool, sql: &str, task: &str) -> Result<SqliteRow> {
    pool.fetch_optional(sql, vec![Value::Text(task.into())])
        .await?
        .ok_or(StorageError::NotFound(Missing::Task))
}

pub async fn latest_demonstration(pool: &SqlitePool, task: &str) -> Result<Demonstration> {
    let sql = format!(
        "SELECT {} FROM demonstrations WHERE task = ? ORDER BY created_at DESC, rowid DESC LIMIT 1",
        rows::DEMONSTRATION_COLUMNS
    );
    demonstration(pool, &newest(pool, &sql, task).await?).await
}

/// Every demonstration of the patient with its trials, in the order they were stored.
pub async fn all_demonstrations(pool: &SqlitePool) -> Result<Vec<Demonstration>> {
    let sql = every(rows::DEMONSTRATION_COLUMNS, "demonstrations", "rowid");
    let heads = pool.fetch_all(&sql, Vec::new()).await?;
    each_whole!(heads, |row| demonstration(pool, row).await)
}

/// A demonstration from its row and its trials' rows.
async fn demonstration(pool: &SqlitePool, row: &SqliteRow) -> Result<Demonstration> {
    let sql = format!(
        "SELECT {} FROM trials WHERE demonstration_id = ? ORDER BY idx",
        rows::TRIAL_COLUMNS
    );
    let trials = pool
        .fetch_all(&sql, vec![Value::Text(row.text(0)?.into())])
        .await?;
    rows::demonstration(row, &trials)
}

pub async fn current_model(pool: &SqlitePool, task: &str) -> Result<StoredModel> {
    let sql = format!(
        "SELECT {} FROM primitives WHERE task = ? ORDER BY seq DESC LIMIT 1",
        rows::PRIMITIVE_COLUMNS
    );
    Ok(primitive(pool, &newest(pool, &sql, task).await?)
        .await?
        .stored)
}

/// The newest primitive of every demonstration of `task`, newest first.
pub async fn task_models(pool: &SqlitePool, task: &str) -> Result<Vec<StoredModel>> {
    let sql = format!(
        "SELECT {} FROM primitives p WHERE task = ? AND seq = \
           (SELECT MAX(q.seq) FROM primitives q WHERE q.demonstration_id = p.demonstration_id) \
         ORDER BY seq DESC",
        rows::PRIMITIVE_COLUMNS
    );
    let heads = pool.fetch_all(&sql, vec![Value::Text(task.into())]).await?;
    if heads.is_empty() {
        return Err(StorageError::NotFound(Missing::Task));
    }
    each_whole!(heads, |row| primitive(pool, row).await.map(|p| p.stored))
}

/// Every primitive of the patient, every task, oldest first.
pub async fn all_primitives(pool: &SqlitePool) -> Result<Vec<PrimitiveRecord>> {
    let sql = every(rows::PRIMITIVE_COLUMNS, "primitives", "seq");
    let heads = pool.fetch_all(&sql, Vec::new()).await?;
    each_whole!(heads, |row| primitive(pool, row).await)
}

/// A primitive from its row and its subtask, space and dimension rows.
async fn primitive(pool: &SqlitePool, row: &SqliteRow) -> Result<PrimitiveRecord> {
    let id = row.text(0)?;
    let mut parts = Vec::with_capacity(3);
    for (columns, table, order) in rows::PRIMITIVE_PARTS {
        let sql = format!("SELECT {columns} FROM {table} WHERE primitive_id = ? ORDER BY {order}");
        parts.push(
            pool.fetch_all(&sql, vec![Value::Text((&id).into())])
                .await?,
        );
    }
    rows::primitive(row, &parts[0], &parts[1], &parts[2])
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
    execute(conn, &sql, rows::execution_values(e)).await
}

pub async fn list_executions(pool: &SqlitePool, task: &str) -> Result<Vec<Execution>> {
    let sql = format!(
        "SELECT {} FROM executions WHERE task = ? ORDER BY created_at, rowid",
        rows::EXECUTION_COLUMNS
    );
    all(pool, &sql, vec![Value::Text(task.into())], rows::execution).await
}

/// Every execution of the patient, in the order they were reported.
pub async fn all_executions(pool: &SqlitePool) -> Result<Vec<Execution>> {
    let sql = every(rows::EXECUTION_COLUMNS, "executions", "rowid");
    all(pool, &sql, Vec::new(), rows::execution).await
}
