//! A patient's rows: demonstrations with their raw trials, learned primitives (one row per
//! subtask and dimension, weights as little-endian f32) and executions. The same tables as a
//! SQLite patient file, each keyed by (clinic, patient) first. Every function runs inside a
//! clinic transaction ([`super::tx`]) and names the clinic in its own queries as well.

use crate::storage::blob;
use crate::storage::records::PrimitiveRecord;
use crate::storage::{
    now, Demonstration, DimensionModel, Execution, LearnedModel, Outcome, RawTrial, Result, Space,
    SpaceModel, StorageError, StoredModel, SubtaskModel, TaskListing,
};
use sqlx::postgres::PgRow;
use sqlx::{PgConnection, Row};
use uuid::Uuid;

/// Which patient of which clinic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Scope {
    pub clinic: Uuid,
    pub patient: Uuid,
}

fn corrupt(what: &str) -> StorageError {
    StorageError::Internal(format!("the database holds a malformed {what}"))
}

/// Does the patient exist? Read inside the caller's transaction.
pub async fn exists(conn: &mut PgConnection, s: Scope) -> Result<bool> {
    let found: Option<i32> =
        sqlx::query_scalar("SELECT 1 FROM patients WHERE clinic_id = $1 AND id = $2")
            .bind(s.clinic)
            .bind(s.patient)
            .fetch_optional(conn)
            .await?;
    Ok(found.is_some())
}

/// Take the patient's write lock for the rest of the transaction, then check that the
/// patient exists. Writes to one patient queue here whichever replica they reach, and erasure
/// takes the same lock before it deletes, so a write after erasure finds no patient. (A
/// transaction-scoped advisory lock rather than `SELECT ... FOR UPDATE`, which would need the
/// UPDATE privilege on patients that the service's role does not have.)
pub async fn lock(conn: &mut PgConnection, s: Scope) -> Result<()> {
    lock_only(conn, s).await?;
    if exists(conn, s).await? {
        Ok(())
    } else {
        Err(StorageError::NotFound("patient"))
    }
}

/// The patient's write lock alone (erasure checks existence by deleting).
pub async fn lock_only(conn: &mut PgConnection, s: Scope) -> Result<()> {
    // 64 bits of the random id name the lock; a collision only makes two patients queue.
    let key = i64::from_le_bytes(s.patient.as_bytes()[..8].try_into().expect("8 bytes"));
    sqlx::query("SELECT pg_advisory_xact_lock($1)")
        .bind(key)
        .execute(conn)
        .await?;
    Ok(())
}

pub async fn insert_demonstration(
    conn: &mut PgConnection,
    s: Scope,
    demo: &Demonstration,
) -> Result<()> {
    let boundaries = demo
        .boundaries
        .as_ref()
        .map(|b| serde_json::to_string(b).expect("lists of f64 serialise"));
    let objects = demo.objects.as_ref().map(|o| o.to_string());
    sqlx::query(
        "INSERT INTO demonstrations (clinic_id, patient_id, id, task, created_at, boundaries, objects, trial_count) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
    )
    .bind(s.clinic)
    .bind(s.patient)
    .bind(demo.id)
    .bind(&demo.task)
    .bind(&demo.created_at)
    .bind(boundaries)
    .bind(objects)
    .bind(demo.trials.len() as i32)
    .execute(&mut *conn)
    .await?;
    for (idx, t) in demo.trials.iter().enumerate() {
        sqlx::query(
            "INSERT INTO trials (clinic_id, patient_id, demonstration_id, idx, samples, joint_names, times, joints, pose) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9)",
        )
        .bind(s.clinic)
        .bind(s.patient)
        .bind(demo.id)
        .bind(idx as i32)
        .bind(t.times.len() as i32)
        .bind(serde_json::to_string(&t.joint_names).expect("names serialise"))
        .bind(blob::f64_to_le(&t.times))
        .bind(blob::rows7_to_le(&t.joints))
        .bind(t.pose.as_ref().map(|p| blob::rows7_to_le(p)))
        .execute(&mut *conn)
        .await?;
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
    s: Scope,
    task: &str,
    demonstration: Uuid,
    model: &LearnedModel,
) -> Result<(Uuid, String)> {
    let seq: i64 = sqlx::query_scalar(
        "SELECT COALESCE(MAX(seq), 0) + 1 FROM primitives WHERE clinic_id = $1 AND patient_id = $2",
    )
    .bind(s.clinic)
    .bind(s.patient)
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
    s: Scope,
    head: &PrimitiveHead<'_>,
    model: &LearnedModel,
) -> Result<()> {
    sqlx::query(
        "INSERT INTO primitives (clinic_id, patient_id, id, task, demonstration_id, created_at, options, seq, activity) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9)",
    )
    .bind(s.clinic)
    .bind(s.patient)
    .bind(head.id)
    .bind(head.task)
    .bind(head.demonstration)
    .bind(head.created_at)
    .bind(model.options.to_string())
    .bind(head.seq)
    .bind(model.activity.as_ref().map(|a| a.to_string()))
    .execute(&mut *conn)
    .await?;
    for (s_idx, sub) in model.subtasks.iter().enumerate() {
        sqlx::query(
            "INSERT INTO subtasks (clinic_id, patient_id, primitive_id, idx, t_start, t_end) \
             VALUES ($1, $2, $3, $4, $5, $6)",
        )
        .bind(s.clinic)
        .bind(s.patient)
        .bind(head.id)
        .bind(s_idx as i32)
        .bind(sub.t_start)
        .bind(sub.t_end)
        .execute(&mut *conn)
        .await?;
        for sp in &sub.spaces {
            sqlx::query(
                "INSERT INTO spaces (clinic_id, patient_id, primitive_id, subtask_idx, space, meta) \
                 VALUES ($1, $2, $3, $4, $5, $6)",
            )
            .bind(s.clinic)
            .bind(s.patient)
            .bind(head.id)
            .bind(s_idx as i32)
            .bind(sp.space.as_str())
            .bind(sp.meta.to_string())
            .execute(&mut *conn)
            .await?;
        }
        insert_dimensions(conn, s, head.id, s_idx as i32, &sub.dimensions).await?;
    }
    Ok(())
}

/// The dimensions of one subtask in one statement (an upload has 11 per subtask).
async fn insert_dimensions(
    conn: &mut PgConnection,
    s: Scope,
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
    .bind(s.patient)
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
    s: Scope,
    demonstration: Uuid,
) -> Result<Option<String>> {
    Ok(sqlx::query_scalar(
        "SELECT task FROM demonstrations WHERE clinic_id = $1 AND patient_id = $2 AND id = $3",
    )
    .bind(s.clinic)
    .bind(s.patient)
    .bind(demonstration)
    .fetch_optional(conn)
    .await?)
}

const DEMONSTRATION_COLUMNS: &str = "id, task, created_at, boundaries, objects";

pub async fn latest_demonstration(
    conn: &mut PgConnection,
    s: Scope,
    task: &str,
) -> Result<Demonstration> {
    let row = sqlx::query(&format!(
        "SELECT {DEMONSTRATION_COLUMNS} FROM demonstrations \
         WHERE clinic_id = $1 AND patient_id = $2 AND task = $3 \
         ORDER BY created_at DESC, ord DESC LIMIT 1"
    ))
    .bind(s.clinic)
    .bind(s.patient)
    .bind(task)
    .fetch_optional(&mut *conn)
    .await?
    .ok_or(StorageError::NotFound("task"))?;
    demonstration(conn, s, &row).await
}

/// Every demonstration of the patient with its trials, in the order they were stored.
pub async fn all_demonstrations(conn: &mut PgConnection, s: Scope) -> Result<Vec<Demonstration>> {
    let rows = sqlx::query(&format!(
        "SELECT {DEMONSTRATION_COLUMNS} FROM demonstrations \
         WHERE clinic_id = $1 AND patient_id = $2 ORDER BY ord"
    ))
    .bind(s.clinic)
    .bind(s.patient)
    .fetch_all(&mut *conn)
    .await?;
    let mut all = Vec::with_capacity(rows.len());
    for row in &rows {
        all.push(demonstration(conn, s, row).await?);
    }
    Ok(all)
}

async fn demonstration(conn: &mut PgConnection, s: Scope, row: &PgRow) -> Result<Demonstration> {
    let id: Uuid = row.get(0);
    let boundaries: Option<String> = row.get(3);
    let objects: Option<String> = row.get(4);
    let trial_rows = sqlx::query(
        "SELECT joint_names, times, joints, pose FROM trials \
         WHERE clinic_id = $1 AND patient_id = $2 AND demonstration_id = $3 ORDER BY idx",
    )
    .bind(s.clinic)
    .bind(s.patient)
    .bind(id)
    .fetch_all(conn)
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
        id,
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

/// The current primitive of a task: its id, or why there is none (no such patient, or no
/// such task), in one query.
pub async fn current_primitive_id(conn: &mut PgConnection, s: Scope, task: &str) -> Result<Uuid> {
    let row = sqlx::query(
        "SELECT pr.id FROM patients p \
         LEFT JOIN LATERAL (SELECT q.id FROM primitives q \
             WHERE q.clinic_id = p.clinic_id AND q.patient_id = p.id AND q.task = $3 \
             ORDER BY q.seq DESC LIMIT 1) pr ON true \
         WHERE p.clinic_id = $1 AND p.id = $2",
    )
    .bind(s.clinic)
    .bind(s.patient)
    .bind(task)
    .fetch_optional(conn)
    .await?
    .ok_or(StorageError::NotFound("patient"))?;
    row.get::<Option<Uuid>, _>(0)
        .ok_or(StorageError::NotFound("task"))
}

const PRIMITIVE_COLUMNS: &str = "id, demonstration_id, created_at, options, task, seq, activity";

pub async fn primitive_by_id(
    conn: &mut PgConnection,
    s: Scope,
    id: Uuid,
) -> Result<PrimitiveRecord> {
    let row = sqlx::query(&format!(
        "SELECT {PRIMITIVE_COLUMNS} FROM primitives WHERE clinic_id = $1 AND patient_id = $2 AND id = $3"
    ))
    .bind(s.clinic)
    .bind(s.patient)
    .bind(id)
    .fetch_optional(&mut *conn)
    .await?
    .ok_or(StorageError::NotFound("task"))?;
    primitive(conn, s, &row).await
}

/// The newest primitive of every demonstration of `task`, newest first; `NotFound("task")`
/// when there is none.
pub async fn task_models(
    conn: &mut PgConnection,
    s: Scope,
    task: &str,
) -> Result<Vec<StoredModel>> {
    let rows = sqlx::query(&format!(
        "SELECT {PRIMITIVE_COLUMNS} FROM primitives p \
         WHERE clinic_id = $1 AND patient_id = $2 AND task = $3 AND seq = \
           (SELECT MAX(q.seq) FROM primitives q WHERE q.clinic_id = p.clinic_id \
              AND q.patient_id = p.patient_id AND q.demonstration_id = p.demonstration_id) \
         ORDER BY seq DESC"
    ))
    .bind(s.clinic)
    .bind(s.patient)
    .bind(task)
    .fetch_all(&mut *conn)
    .await?;
    if rows.is_empty() {
        return Err(StorageError::NotFound("task"));
    }
    let mut out = Vec::with_capacity(rows.len());
    for row in &rows {
        out.push(primitive(conn, s, row).await?.stored);
    }
    Ok(out)
}

/// Every primitive of the patient, every task, oldest first.
pub async fn all_primitives(conn: &mut PgConnection, s: Scope) -> Result<Vec<PrimitiveRecord>> {
    let rows = sqlx::query(&format!(
        "SELECT {PRIMITIVE_COLUMNS} FROM primitives WHERE clinic_id = $1 AND patient_id = $2 ORDER BY seq"
    ))
    .bind(s.clinic)
    .bind(s.patient)
    .fetch_all(&mut *conn)
    .await?;
    let mut all = Vec::with_capacity(rows.len());
    for row in &rows {
        all.push(primitive(conn, s, row).await?);
    }
    Ok(all)
}

async fn primitive(conn: &mut PgConnection, s: Scope, row: &PgRow) -> Result<PrimitiveRecord> {
    let id: Uuid = row.get(0);
    let options: String = row.get(3);
    let activity: Option<String> = row.get(6);
    let subtask_rows = sqlx::query(
        "SELECT t_start, t_end FROM subtasks \
         WHERE clinic_id = $1 AND patient_id = $2 AND primitive_id = $3 ORDER BY idx",
    )
    .bind(s.clinic)
    .bind(s.patient)
    .bind(id)
    .fetch_all(&mut *conn)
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
    let spaces = sqlx::query(
        "SELECT subtask_idx, space, meta FROM spaces \
         WHERE clinic_id = $1 AND patient_id = $2 AND primitive_id = $3 ORDER BY subtask_idx, space DESC",
    )
    .bind(s.clinic)
    .bind(s.patient)
    .bind(id)
    .fetch_all(&mut *conn)
    .await?;
    for r in spaces {
        let s_idx: i32 = r.get(0);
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
         FROM dimensions WHERE clinic_id = $1 AND patient_id = $2 AND primitive_id = $3 \
         ORDER BY subtask_idx, space DESC, idx",
    )
    .bind(s.clinic)
    .bind(s.patient)
    .bind(id)
    .fetch_all(&mut *conn)
    .await?;
    for r in dims {
        let s_idx: i32 = r.get(0);
        let space: String = r.get(1);
        let weights: Vec<u8> = r.get(5);
        let meta: String = r.get(6);
        subtasks
            .get_mut(s_idx as usize)
            .ok_or_else(|| corrupt("dimension row"))?
            .dimensions
            .push(DimensionModel {
                space: Space::parse(&space).ok_or_else(|| corrupt("space"))?,
                index: r.get::<i32, _>(2) as usize,
                name: r.get(3),
                kernels: r.get::<i32, _>(4) as usize,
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
            primitive_id: id,
            demonstration_id: row.get(1),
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

pub async fn list_tasks(conn: &mut PgConnection, s: Scope) -> Result<Vec<TaskListing>> {
    let rows = sqlx::query(
        "SELECT DISTINCT ON (p.task) p.task, p.id, p.demonstration_id, p.created_at, \
           (SELECT COUNT(*) FROM subtasks t WHERE t.clinic_id = p.clinic_id AND t.patient_id = p.patient_id AND t.primitive_id = p.id), \
           (SELECT COALESCE(SUM(length(d.weights)), 0)::bigint FROM dimensions d \
              WHERE d.clinic_id = p.clinic_id AND d.patient_id = p.patient_id AND d.primitive_id = p.id) \
         FROM primitives p WHERE p.clinic_id = $1 AND p.patient_id = $2 \
         ORDER BY p.task, p.seq DESC",
    )
    .bind(s.clinic)
    .bind(s.patient)
    .fetch_all(conn)
    .await?;
    Ok(rows
        .iter()
        .map(|r| TaskListing {
            task: r.get(0),
            primitive_id: r.get(1),
            demonstration_id: r.get(2),
            learned_at: r.get(3),
            subtasks: r.get::<i64, _>(4) as usize,
            parameter_bytes: r.get::<i64, _>(5) as u64,
        })
        .collect())
}

pub async fn insert_execution(conn: &mut PgConnection, s: Scope, e: &Execution) -> Result<()> {
    sqlx::query(
        "INSERT INTO executions (clinic_id, patient_id, id, task, primitive_id, created_at, outcome, notes) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
    )
    .bind(s.clinic)
    .bind(s.patient)
    .bind(e.id)
    .bind(&e.task)
    .bind(e.primitive_id)
    .bind(&e.created_at)
    .bind(e.outcome.as_str())
    .bind(e.notes.as_deref())
    .execute(conn)
    .await?;
    Ok(())
}

const EXECUTION_COLUMNS: &str = "id, primitive_id, created_at, outcome, notes, task";

pub async fn list_executions(
    conn: &mut PgConnection,
    s: Scope,
    task: &str,
) -> Result<Vec<Execution>> {
    let rows = sqlx::query(&format!(
        "SELECT {EXECUTION_COLUMNS} FROM executions \
         WHERE clinic_id = $1 AND patient_id = $2 AND task = $3 ORDER BY created_at, ord"
    ))
    .bind(s.clinic)
    .bind(s.patient)
    .bind(task)
    .fetch_all(conn)
    .await?;
    rows.iter().map(execution).collect()
}

/// Every execution of the patient, in the order they were reported.
pub async fn all_executions(conn: &mut PgConnection, s: Scope) -> Result<Vec<Execution>> {
    let rows = sqlx::query(&format!(
        "SELECT {EXECUTION_COLUMNS} FROM executions WHERE clinic_id = $1 AND patient_id = $2 ORDER BY ord"
    ))
    .bind(s.clinic)
    .bind(s.patient)
    .fetch_all(conn)
    .await?;
    rows.iter().map(execution).collect()
}

fn execution(r: &PgRow) -> Result<Execution> {
    let outcome: String = r.get(3);
    Ok(Execution {
        id: r.get(0),
        task: r.get(5),
        primitive_id: r.get(1),
        created_at: r.get(2),
        outcome: Outcome::parse(&outcome).ok_or_else(|| corrupt("execution outcome"))?,
        notes: r.get(4),
    })
}

/// Bytes the patient's rows take (PostgreSQL's own size of each row, TOAST-compressed
/// values as stored), indexes not counted: the answer to "how big is this patient" that
/// does not depend on what else shares the tables.
pub async fn stored_bytes(conn: &mut PgConnection, s: Scope) -> Result<u64> {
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
    .bind(s.patient)
    .fetch_one(conn)
    .await?;
    Ok(total as u64)
}
