//! Queries on one patient's database: demonstrations with their raw trials, learned
//! primitives (one row per subtask and dimension, weights as f32 blobs) and executions. The
//! `all_*` readers and [`insert_primitive`] keep ids, times and order as stored, for copies
//! between backends ([`crate::storage::records`]).

use crate::storage::blob;
use crate::storage::records::PrimitiveRecord;
use crate::storage::{
    now, Demonstration, DimensionModel, Execution, LearnedModel, Outcome, RawTrial, Result, Space,
    SpaceModel, StorageError, StoredModel, SubtaskModel, TaskListing,
};
use sqlx::sqlite::SqliteRow;
use sqlx::{Row, SqliteConnection, SqlitePool};
use uuid::Uuid;

fn corrupt(what: &str) -> StorageError {
    StorageError::Internal(format!("patient database holds a malformed {what}"))
}

fn parse_uuid(s: &str) -> Result<Uuid> {
    Uuid::parse_str(s).map_err(|_| corrupt("id"))
}

pub async fn insert_demonstration(conn: &mut SqliteConnection, demo: &Demonstration) -> Result<()> {
    let boundaries = demo
        .boundaries
        .as_ref()
        .map(|b| serde_json::to_string(b).expect("lists of f64 serialise"));
    let objects = demo.objects.as_ref().map(|o| o.to_string());
    sqlx::query(
        "INSERT INTO demonstrations (id, task, created_at, boundaries, objects, trial_count) \
         VALUES (?, ?, ?, ?, ?, ?)",
    )
    .bind(demo.id.to_string())
    .bind(&demo.task)
    .bind(&demo.created_at)
    .bind(boundaries)
    .bind(objects)
    .bind(demo.trials.len() as i64)
    .execute(&mut *conn)
    .await?;
    for (idx, t) in demo.trials.iter().enumerate() {
        sqlx::query(
            "INSERT INTO trials (demonstration_id, idx, samples, joint_names, times, joints, pose) \
             VALUES (?, ?, ?, ?, ?, ?, ?)",
        )
        .bind(demo.id.to_string())
        .bind(idx as i64)
        .bind(t.times.len() as i64)
        .bind(serde_json::to_string(&t.joint_names).expect("names serialise"))
        .bind(blob::f64_to_le(&t.times))
        .bind(blob::rows7_to_le(&t.joints))
        .bind(t.pose.as_ref().map(|p| blob::rows7_to_le(p)))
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
    sqlx::query(
        "INSERT INTO primitives (id, task, demonstration_id, created_at, options, seq, activity) \
         VALUES (?, ?, ?, ?, ?, ?, ?)",
    )
    .bind(id.to_string())
    .bind(task)
    .bind(demonstration.to_string())
    .bind(created_at)
    .bind(model.options.to_string())
    .bind(seq)
    .bind(model.activity.as_ref().map(|a| a.to_string()))
    .execute(&mut *conn)
    .await?;
    for (s_idx, s) in model.subtasks.iter().enumerate() {
        sqlx::query("INSERT INTO subtasks (primitive_id, idx, t_start, t_end) VALUES (?, ?, ?, ?)")
            .bind(id.to_string())
            .bind(s_idx as i64)
            .bind(s.t_start)
            .bind(s.t_end)
            .execute(&mut *conn)
            .await?;
        for sp in &s.spaces {
            sqlx::query(
                "INSERT INTO spaces (primitive_id, subtask_idx, space, meta) VALUES (?, ?, ?, ?)",
            )
            .bind(id.to_string())
            .bind(s_idx as i64)
            .bind(sp.space.as_str())
            .bind(sp.meta.to_string())
            .execute(&mut *conn)
            .await?;
        }
        for d in &s.dimensions {
            sqlx::query(
                "INSERT INTO dimensions (primitive_id, subtask_idx, space, idx, name, kernels, weights, meta, \
                 nde_max, nde_rms, msi, normaliser) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            )
            .bind(id.to_string())
            .bind(s_idx as i64)
            .bind(d.space.as_str())
            .bind(d.index as i64)
            .bind(&d.name)
            .bind(d.kernels as i64)
            .bind(blob::f32_to_le(&d.weights))
            .bind(d.meta.to_string())
            .bind(d.nde_max)
            .bind(d.nde_rms)
            .bind(d.msi)
            .bind(&d.normaliser)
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
    let row = sqlx::query(
        "SELECT id, task, created_at, boundaries, objects FROM demonstrations WHERE task = ? \
         ORDER BY created_at DESC, rowid DESC LIMIT 1",
    )
    .bind(task)
    .fetch_optional(pool)
    .await?
    .ok_or(StorageError::NotFound("task"))?;
    demonstration(pool, &row).await
}

/// Every demonstration of the patient with its trials, in the order they were stored.
pub async fn all_demonstrations(pool: &SqlitePool) -> Result<Vec<Demonstration>> {
    let rows = sqlx::query(
        "SELECT id, task, created_at, boundaries, objects FROM demonstrations ORDER BY rowid",
    )
    .fetch_all(pool)
    .await?;
    let mut all = Vec::with_capacity(rows.len());
    for row in &rows {
        all.push(demonstration(pool, row).await?);
    }
    Ok(all)
}

/// A demonstration from its row (id, task, created_at, boundaries, objects) and its trials.
async fn demonstration(pool: &SqlitePool, row: &SqliteRow) -> Result<Demonstration> {
    let id: String = row.get(0);
    let boundaries: Option<String> = row.get(3);
    let objects: Option<String> = row.get(4);
    let trial_rows = sqlx::query(
        "SELECT joint_names, times, joints, pose FROM trials WHERE demonstration_id = ? ORDER BY idx",
    )
    .bind(&id)
    .fetch_all(pool)
    .await?;
    let mut trials = Vec::with_capacity(trial_rows.len());
    for r in trial_rows {
        let names: String = r.get(0);
        let times: Vec<u8> = r.get(1);
        let joints: Vec<u8> = r.get(2);
        let pose: Option<Vec<u8>> = r.get(3);
        trials.push(RawTrial {
            joint_names: serde_json::from_str(&names).map_err(|_| corrupt("trial"))?,
            times: blob::f64_from_le(&times).ok_or_else(|| corrupt("trial"))?,
            joints: blob::rows7_from_le(&joints).ok_or_else(|| corrupt("trial"))?,
            pose: match pose {
                None => None,
                Some(p) => Some(blob::rows7_from_le(&p).ok_or_else(|| corrupt("trial"))?),
            },
        });
    }
    Ok(Demonstration {
        id: parse_uuid(&id)?,
        task: row.get(1),
        created_at: row.get(2),
        boundaries: match boundaries {
            None => None,
            Some(b) => Some(serde_json::from_str(&b).map_err(|_| corrupt("boundary list"))?),
        },
        objects: match objects {
            None => None,
            Some(o) => Some(serde_json::from_str(&o).map_err(|_| corrupt("object list"))?),
        },
        trials,
    })
}

const PRIMITIVE_COLUMNS: &str = "id, demonstration_id, created_at, options, task, seq, activity";

pub async fn current_model(pool: &SqlitePool, task: &str) -> Result<StoredModel> {
    let row = sqlx::query(&format!(
        "SELECT {PRIMITIVE_COLUMNS} FROM primitives WHERE task = ? ORDER BY seq DESC LIMIT 1"
    ))
    .bind(task)
    .fetch_optional(pool)
    .await?
    .ok_or(StorageError::NotFound("task"))?;
    Ok(primitive(pool, &row).await?.stored)
}

/// The newest primitive of every demonstration of `task`, newest first.
pub async fn task_models(pool: &SqlitePool, task: &str) -> Result<Vec<StoredModel>> {
    let rows = sqlx::query(&format!(
        "SELECT {PRIMITIVE_COLUMNS} FROM primitives p WHERE task = ? AND seq = \
           (SELECT MAX(q.seq) FROM primitives q WHERE q.demonstration_id = p.demonstration_id) \
         ORDER BY seq DESC"
    ))
    .bind(task)
    .fetch_all(pool)
    .await?;
    if rows.is_empty() {
        return Err(StorageError::NotFound("task"));
    }
    let mut out = Vec::with_capacity(rows.len());
    for row in &rows {
        out.push(primitive(pool, row).await?.stored);
    }
    Ok(out)
}

/// Every primitive of the patient, every task, oldest first.
pub async fn all_primitives(pool: &SqlitePool) -> Result<Vec<PrimitiveRecord>> {
    let rows = sqlx::query(&format!(
        "SELECT {PRIMITIVE_COLUMNS} FROM primitives ORDER BY seq"
    ))
    .fetch_all(pool)
    .await?;
    let mut all = Vec::with_capacity(rows.len());
    for row in &rows {
        all.push(primitive(pool, row).await?);
    }
    Ok(all)
}

/// A primitive from its row ([`PRIMITIVE_COLUMNS`]) and its subtask, space and dimension rows.
async fn primitive(pool: &SqlitePool, row: &SqliteRow) -> Result<PrimitiveRecord> {
    let id: String = row.get(0);
    let demonstration: String = row.get(1);
    let options: String = row.get(3);
    let activity: Option<String> = row.get(6);
    let subtask_rows =
        sqlx::query("SELECT t_start, t_end FROM subtasks WHERE primitive_id = ? ORDER BY idx")
            .bind(&id)
            .fetch_all(pool)
            .await?;
    let mut subtasks: Vec<SubtaskModel> = subtask_rows
        .iter()
        .map(|r| SubtaskModel {
            t_start: r.get(0),
            t_end: r.get(1),
            spaces: Vec::new(),
            dimensions: Vec::new(),
        })
        .collect();
    let spaces = sqlx::query("SELECT subtask_idx, space, meta FROM spaces WHERE primitive_id = ? ORDER BY subtask_idx, space DESC")
        .bind(&id)
        .fetch_all(pool)
        .await?;
    for r in spaces {
        let s_idx: i64 = r.get(0);
        let space: String = r.get(1);
        let meta: String = r.get(2);
        subtasks
            .get_mut(s_idx as usize)
            .ok_or_else(|| corrupt("space row"))?
            .spaces
            .push(SpaceModel {
                space: Space::parse(&space).ok_or_else(|| corrupt("space"))?,
                meta: serde_json::from_str(&meta).map_err(|_| corrupt("space metadata"))?,
            });
    }
    let dims = sqlx::query(
        "SELECT subtask_idx, space, idx, name, kernels, weights, meta, nde_max, nde_rms, msi, normaliser \
         FROM dimensions WHERE primitive_id = ? ORDER BY subtask_idx, space DESC, idx",
    )
    .bind(&id)
    .fetch_all(pool)
    .await?;
    for r in dims {
        let s_idx: i64 = r.get(0);
        let space: String = r.get(1);
        let weights: Vec<u8> = r.get(5);
        let meta: String = r.get(6);
        let subtask = subtasks
            .get_mut(s_idx as usize)
            .ok_or_else(|| corrupt("dimension row"))?;
        subtask.dimensions.push(DimensionModel {
            space: Space::parse(&space).ok_or_else(|| corrupt("space"))?,
            index: r.get::<i64, _>(2) as usize,
            name: r.get(3),
            kernels: r.get::<i64, _>(4) as usize,
            weights: blob::f32_from_le(&weights).ok_or_else(|| corrupt("weight blob"))?,
            meta: serde_json::from_str(&meta).map_err(|_| corrupt("dimension metadata"))?,
            nde_max: r.get(7),
            nde_rms: r.get(8),
            msi: r.get(9),
            normaliser: r.get(10),
        });
    }
    Ok(PrimitiveRecord {
        seq: row.get(5),
        stored: StoredModel {
            primitive_id: parse_uuid(&id)?,
            demonstration_id: parse_uuid(&demonstration)?,
            task: row.get(4),
            created_at: row.get(2),
            model: LearnedModel {
                options: serde_json::from_str(&options).map_err(|_| corrupt("options"))?,
                subtasks,
                activity: match activity {
                    None => None,
                    Some(a) => Some(serde_json::from_str(&a).map_err(|_| corrupt("activity"))?),
                },
            },
        },
    })
}

pub async fn list_tasks(pool: &SqlitePool) -> Result<Vec<TaskListing>> {
    let rows = sqlx::query(
        "SELECT p.task, p.id, p.demonstration_id, p.created_at, \
           (SELECT COUNT(*) FROM subtasks s WHERE s.primitive_id = p.id), \
           (SELECT COALESCE(SUM(length(d.weights)), 0) FROM dimensions d WHERE d.primitive_id = p.id) \
         FROM primitives p WHERE p.seq = (SELECT MAX(q.seq) FROM primitives q WHERE q.task = p.task) \
         ORDER BY p.task",
    )
    .fetch_all(pool)
    .await?;
    rows.iter()
        .map(|r| {
            Ok(TaskListing {
                task: r.get(0),
                primitive_id: parse_uuid(r.get::<&str, _>(1))?,
                demonstration_id: parse_uuid(r.get::<&str, _>(2))?,
                learned_at: r.get(3),
                subtasks: r.get::<i64, _>(4) as usize,
                parameter_bytes: r.get::<i64, _>(5) as u64,
            })
        })
        .collect()
}

pub async fn insert_execution(conn: &mut SqliteConnection, e: &Execution) -> Result<()> {
    sqlx::query(
        "INSERT INTO executions (id, task, primitive_id, created_at, outcome, notes) VALUES (?, ?, ?, ?, ?, ?)",
    )
    .bind(e.id.to_string())
    .bind(&e.task)
    .bind(e.primitive_id.map(|p| p.to_string()))
    .bind(&e.created_at)
    .bind(e.outcome.as_str())
    .bind(e.notes.as_deref())
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn list_executions(pool: &SqlitePool, task: &str) -> Result<Vec<Execution>> {
    let rows = sqlx::query(
        "SELECT id, primitive_id, created_at, outcome, notes, task FROM executions WHERE task = ? ORDER BY created_at, rowid",
    )
    .bind(task)
    .fetch_all(pool)
    .await?;
    rows.iter().map(execution).collect()
}

/// Every execution of the patient, in the order they were reported.
pub async fn all_executions(pool: &SqlitePool) -> Result<Vec<Execution>> {
    let rows = sqlx::query(
        "SELECT id, primitive_id, created_at, outcome, notes, task FROM executions ORDER BY rowid",
    )
    .fetch_all(pool)
    .await?;
    rows.iter().map(execution).collect()
}

fn execution(r: &SqliteRow) -> Result<Execution> {
    let outcome: String = r.get(3);
    let primitive: Option<String> = r.get(1);
    Ok(Execution {
        id: parse_uuid(r.get::<&str, _>(0))?,
        task: r.get(5),
        primitive_id: match primitive {
            None => None,
            Some(p) => Some(parse_uuid(&p)?),
        },
        created_at: r.get(2),
        outcome: Outcome::parse(&outcome).ok_or_else(|| corrupt("execution outcome"))?,
        notes: r.get(4),
    })
}
