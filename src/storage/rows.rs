//! How each stored type is laid out in columns, once for both backends: which columns a row
//! has, in which order, and how a value becomes column values and back. The backends keep
//! only their SQL (tables, keys, placeholders, order); reading a column of a row
//! ([`StoredRow`]) and binding a [`Value`] is [`crate::storage::dialect`]'s, also once. Both
//! hold the same columns; they differ in how a column is typed (an id is TEXT on SQLite,
//! `uuid` on PostgreSQL; a flag an INTEGER or a `boolean`), which the dialect absorbs. So a
//! row written by one backend reads the same from the other, which `dmp-planner migrate` and
//! the PostgreSQL export rely on.

use crate::storage::records::PrimitiveRecord;
use crate::storage::robot_jobs::{from_json_column, json_column, JobKind, JobState, RobotJob};
use crate::storage::robot_links::StoredLink;
use crate::storage::{
    blob, ActivityRecord, AuditEntry, Clinic, Demonstration, DimensionModel, Execution, KeyRecord,
    LearnedModel, Outcome, Patient, RawTrial, Result, Role, Space, SpaceModel, StorageError,
    StoredKey, StoredModel, SubtaskModel, TaskListing,
};
use std::borrow::Cow;
use uuid::Uuid;

/// A row the database holds that does not decode: not the request's fault, the data's.
pub fn corrupt(what: &str) -> StorageError {
    StorageError::Internal(format!("the database holds a malformed {what}"))
}

/// One column value to bind, typed as the schema types it.
#[derive(Debug, Clone, PartialEq)]
pub enum Value<'a> {
    Id(Uuid),
    OptId(Option<Uuid>),
    Text(Cow<'a, str>),
    OptText(Option<Cow<'a, str>>),
    /// A 64-bit integer (`bigint` on PostgreSQL).
    Int(i64),
    /// An index or a count within one model or trial (`integer` on PostgreSQL).
    Small(i32),
    Real(f64),
    OptReal(Option<f64>),
    Flag(bool),
    Bytes(Vec<u8>),
    OptBytes(Option<Vec<u8>>),
}

fn text(s: &str) -> Value<'_> {
    Value::Text(Cow::Borrowed(s))
}

fn opt_text(s: Option<&str>) -> Value<'_> {
    Value::OptText(s.map(Cow::Borrowed))
}

fn owned(s: String) -> Value<'static> {
    Value::Text(Cow::Owned(s))
}

fn small(n: usize, what: &str) -> Result<Value<'static>> {
    i32::try_from(n)
        .map(Value::Small)
        .map_err(|_| StorageError::Invalid(format!("{what} {n} is out of range")))
}

fn count(n: u64, what: &str) -> Result<Value<'static>> {
    i64::try_from(n)
        .map(Value::Int)
        .map_err(|_| StorageError::Invalid(format!("{what} {n} is out of range")))
}

/// Reading the columns of a fetched row, by position. The `opt_*` readers are the driver's
/// ([`crate::storage::dialect`]); a NULL where the schema has none is a malformed row.
pub trait StoredRow {
    fn opt_text(&self, i: usize) -> Result<Option<String>>;
    fn opt_int(&self, i: usize) -> Result<Option<i64>>;
    fn opt_real(&self, i: usize) -> Result<Option<f64>>;
    fn opt_bytes(&self, i: usize) -> Result<Option<Vec<u8>>>;
    fn opt_id(&self, i: usize) -> Result<Option<Uuid>>;
    fn flag(&self, i: usize) -> Result<bool>;

    fn text(&self, i: usize) -> Result<String> {
        self.opt_text(i)?.ok_or_else(|| corrupt("row (NULL text)"))
    }
    fn int(&self, i: usize) -> Result<i64> {
        self.opt_int(i)?
            .ok_or_else(|| corrupt("row (NULL integer)"))
    }
    fn real(&self, i: usize) -> Result<f64> {
        self.opt_real(i)?
            .ok_or_else(|| corrupt("row (NULL number)"))
    }
    fn bytes(&self, i: usize) -> Result<Vec<u8>> {
        self.opt_bytes(i)?.ok_or_else(|| corrupt("row (NULL blob)"))
    }
    fn id(&self, i: usize) -> Result<Uuid> {
        self.opt_id(i)?.ok_or_else(|| corrupt("row (NULL id)"))
    }
    fn index(&self, i: usize) -> Result<usize> {
        usize::try_from(self.int(i)?).map_err(|_| corrupt("row (negative index)"))
    }
    fn json(&self, i: usize, what: &str) -> Result<serde_json::Value> {
        serde_json::from_str(&self.text(i)?).map_err(|_| corrupt(what))
    }
    fn opt_json<T: serde::de::DeserializeOwned>(&self, i: usize, what: &str) -> Result<Option<T>>
    where
        Self: Sized,
    {
        match self.opt_text(i)? {
            None => Ok(None),
            Some(t) => serde_json::from_str(&t)
                .map(Some)
                .map_err(|_| corrupt(what)),
        }
    }
}

// --- deployment and catalog rows ------------------------------------------------------------

pub const CLINIC_COLUMNS: &str = "id, name, created_at";

pub fn clinic(r: &impl StoredRow) -> Result<Clinic> {
    Ok(Clinic {
        id: r.id(0)?,
        name: r.text(1)?,
        created_at: r.text(2)?,
    })
}

pub fn clinic_values(c: &Clinic) -> Vec<Value<'_>> {
    vec![Value::Id(c.id), text(&c.name), text(&c.created_at)]
}

pub const PATIENT_COLUMNS: &str = "id, label, created_at";

pub fn patient(r: &impl StoredRow) -> Result<Patient> {
    Ok(Patient {
        id: r.id(0)?,
        label: r.text(1)?,
        created_at: r.text(2)?,
    })
}

pub fn patient_values(p: &Patient) -> Vec<Value<'_>> {
    vec![Value::Id(p.id), text(&p.label), text(&p.created_at)]
}

/// An admin key (the deployment's `admin_keys`, which has no role column).
pub const ADMIN_KEY_COLUMNS: &str = "id, hash, label, created_at, revoked_at";
/// A clinic key (a catalog's `keys`).
pub const KEY_COLUMNS: &str = "id, hash, label, created_at, revoked_at, role";

fn key_with(r: &impl StoredRow, role: Role) -> Result<StoredKey> {
    Ok(StoredKey {
        record: KeyRecord {
            id: r.text(0)?,
            role,
            label: r.text(2)?,
            created_at: r.text(3)?,
            revoked_at: r.opt_text(4)?,
        },
        hash: r.bytes(1)?,
    })
}

pub fn admin_key(r: &impl StoredRow) -> Result<StoredKey> {
    key_with(r, Role::Admin)
}

pub fn clinic_key(r: &impl StoredRow) -> Result<StoredKey> {
    let role = r.text(5)?;
    let role = Role::parse(&role).ok_or_else(|| corrupt(&format!("key role {role:?}")))?;
    key_with(r, role)
}

/// [`ADMIN_KEY_COLUMNS`]' values of a key.
pub fn admin_key_values(k: &StoredKey) -> Vec<Value<'_>> {
    vec![
        text(&k.record.id),
        Value::Bytes(k.hash.clone()),
        text(&k.record.label),
        text(&k.record.created_at),
        opt_text(k.record.revoked_at.as_deref()),
    ]
}

/// [`KEY_COLUMNS`]' values of a key.
pub fn key_values(k: &StoredKey) -> Vec<Value<'_>> {
    let mut v = admin_key_values(k);
    v.push(text(k.record.role.as_str()));
    v
}

pub const AUDIT_COLUMNS: &str = "seq, at, actor, role, action, resource, request_id, detail, hash";

pub fn audit_entry(r: &impl StoredRow) -> Result<AuditEntry> {
    Ok(AuditEntry {
        seq: r.int(0)?,
        at: r.text(1)?,
        actor: r.text(2)?,
        role: r.text(3)?,
        action: r.text(4)?,
        resource: r.text(5)?,
        request_id: r.opt_text(6)?,
        detail: r.opt_text(7)?,
        hash: r.opt_bytes(8)?.map(hex::encode),
    })
}

pub const ACTIVITY_COLUMNS: &str = "name, definition, created_at, updated_at";

pub fn activity(r: &impl StoredRow) -> Result<ActivityRecord> {
    Ok(ActivityRecord {
        name: r.text(0)?,
        definition: r.json(1, "activity definition")?,
        created_at: r.text(2)?,
        updated_at: r.text(3)?,
    })
}

pub fn activity_values(a: &ActivityRecord) -> Vec<Value<'_>> {
    vec![
        text(&a.name),
        owned(a.definition.to_string()),
        text(&a.created_at),
        text(&a.updated_at),
    ]
}

pub const LINK_COLUMNS: &str = "report, reported_at";

pub fn link(r: &impl StoredRow) -> Result<StoredLink> {
    Ok(StoredLink {
        report: r.text(0)?,
        reported_at: r.text(1)?,
    })
}

pub fn link_values(l: &StoredLink) -> Vec<Value<'_>> {
    vec![text(&l.report), text(&l.reported_at)]
}

/// `a = excluded.a, b = excluded.b, ...` for `columns`: the `SET` of an upsert that replaces
/// every one of them (the same SQL on SQLite and PostgreSQL).
pub fn set_excluded(columns: &str) -> String {
    columns
        .split(',')
        .map(|c| format!("{0} = excluded.{0}", c.trim()))
        .collect::<Vec<_>>()
        .join(", ")
}

// --- robot jobs ------------------------------------------------------------------------------

/// What may change of a job once it exists, in the order of [`job_update_values`].
pub const JOB_UPDATE_COLUMNS: [&str; 15] = [
    "state",
    "stop_requested",
    "progress",
    "tracking_error",
    "tracking_error_max",
    "missed_cycles",
    "krc_missed_answers",
    "reason",
    "detail",
    "demonstration_id",
    "updated_at",
    "trace",
    "began_at",
    "marks",
    "objects",
];

/// A job's columns: what it is, then [`JOB_UPDATE_COLUMNS`] in their order.
pub const JOB_COLUMNS: &str =
    "id, kind, robot, patient_id, task, request, created_at, state, stop_requested, progress, \
     tracking_error, tracking_error_max, missed_cycles, krc_missed_answers, reason, detail, \
     demonstration_id, updated_at, trace, began_at, marks, objects";

pub fn job(r: &impl StoredRow) -> Result<RobotJob> {
    let kind = match r.text(1)?.as_str() {
        "execution" => JobKind::Execution,
        "recording" => JobKind::Recording,
        _ => return Err(corrupt("robot job (kind)")),
    };
    let count = |i| Ok::<_, StorageError>(r.int(i)?.max(0) as u64);
    Ok(RobotJob {
        id: r.id(0)?,
        kind,
        robot: r.text(2)?,
        patient_id: r.id(3)?,
        task: r.text(4)?,
        request: r.json(5, "robot job (request)")?,
        created_at: r.text(6)?,
        state: JobState::parse(&r.text(7)?).ok_or_else(|| corrupt("robot job (state)"))?,
        stop_requested: r.flag(8)?,
        progress: r.real(9)?,
        tracking_error: r.opt_real(10)?,
        tracking_error_max: r.opt_real(11)?,
        missed_cycles: count(12)?,
        krc_missed_answers: count(13)?,
        reason: r.opt_text(14)?,
        detail: r.opt_text(15)?,
        demonstration_id: r.opt_id(16)?,
        updated_at: r.text(17)?,
        trace: r.opt_text(18)?,
        began_at: r.opt_text(19)?,
        marks: from_json_column(r.opt_text(20)?.as_deref())
            .ok_or_else(|| corrupt("robot job (marks)"))?,
        objects: from_json_column(r.opt_text(21)?.as_deref())
            .ok_or_else(|| corrupt("robot job (objects)"))?,
    })
}

/// The values of [`JOB_UPDATE_COLUMNS`].
pub fn job_update_values(j: &RobotJob) -> Result<Vec<Value<'_>>> {
    Ok(vec![
        text(j.state.as_str()),
        Value::Flag(j.stop_requested),
        Value::Real(j.progress),
        Value::OptReal(j.tracking_error),
        Value::OptReal(j.tracking_error_max),
        count(j.missed_cycles, "missed_cycles")?,
        count(j.krc_missed_answers, "krc_missed_answers")?,
        opt_text(j.reason.as_deref()),
        opt_text(j.detail.as_deref()),
        Value::OptId(j.demonstration_id),
        text(&j.updated_at),
        opt_text(j.trace.as_deref()),
        opt_text(j.began_at.as_deref()),
        Value::OptText(json_column(&j.marks).map(Cow::Owned)),
        Value::OptText(json_column(&j.objects).map(Cow::Owned)),
    ])
}

/// The values of [`JOB_COLUMNS`].
pub fn job_values(j: &RobotJob) -> Result<Vec<Value<'_>>> {
    let mut v = vec![
        Value::Id(j.id),
        text(j.kind.as_str()),
        text(&j.robot),
        Value::Id(j.patient_id),
        text(&j.task),
        owned(j.request.to_string()),
        text(&j.created_at),
    ];
    v.append(&mut job_update_values(j)?);
    Ok(v)
}

// --- a patient's rows ------------------------------------------------------------------------

/// A demonstration as read ([`demonstration`]); inserted with `trial_count` after these.
pub const DEMONSTRATION_COLUMNS: &str = "id, task, created_at, boundaries, objects";
pub const DEMONSTRATION_INSERT_COLUMNS: &str =
    "id, task, created_at, boundaries, objects, trial_count";

pub fn demonstration_values(d: &Demonstration) -> Result<Vec<Value<'_>>> {
    let boundaries = d
        .boundaries
        .as_ref()
        .map(|b| serde_json::to_string(b).expect("lists of f64 serialise"));
    Ok(vec![
        Value::Id(d.id),
        text(&d.task),
        text(&d.created_at),
        Value::OptText(boundaries.map(Cow::Owned)),
        Value::OptText(d.objects.as_ref().map(|o| Cow::Owned(o.to_string()))),
        small(d.trials.len(), "trial count")?,
    ])
}

/// A trial as read ([`trial`]).
pub const TRIAL_COLUMNS: &str = "joint_names, times, joints, pose";
pub const TRIAL_INSERT_COLUMNS: &str =
    "demonstration_id, idx, samples, joint_names, times, joints, pose";

/// The values of [`TRIAL_INSERT_COLUMNS`]: trial `idx` of demonstration `demo`.
pub fn trial_values(demo: Uuid, idx: usize, t: &RawTrial) -> Result<Vec<Value<'static>>> {
    Ok(vec![
        Value::Id(demo),
        small(idx, "trial index")?,
        small(t.times.len(), "sample count")?,
        owned(serde_json::to_string(&t.joint_names).expect("names serialise")),
        Value::Bytes(blob::f64_to_le(&t.times)),
        Value::Bytes(blob::rows7_to_le(&t.joints)),
        Value::OptBytes(t.pose.as_ref().map(|p| blob::rows7_to_le(p))),
    ])
}

pub fn trial(r: &impl StoredRow) -> Result<RawTrial> {
    let bad = || corrupt("trial");
    Ok(RawTrial {
        joint_names: serde_json::from_str(&r.text(0)?).map_err(|_| bad())?,
        times: blob::f64_from_le(&r.bytes(1)?).ok_or_else(bad)?,
        joints: blob::rows7_from_le(&r.bytes(2)?).ok_or_else(bad)?,
        pose: match r.opt_bytes(3)? {
            None => None,
            Some(p) => Some(blob::rows7_from_le(&p).ok_or_else(bad)?),
        },
    })
}

/// A demonstration from its row ([`DEMONSTRATION_COLUMNS`]) and its trials' rows
/// ([`TRIAL_COLUMNS`], in trial order).
pub fn demonstration<R: StoredRow>(head: &R, trials: &[R]) -> Result<Demonstration> {
    Ok(Demonstration {
        id: head.id(0)?,
        task: head.text(1)?,
        created_at: head.text(2)?,
        boundaries: head.opt_json(3, "boundary list")?,
        objects: head.opt_json(4, "object list")?,
        trials: trials.iter().map(trial).collect::<Result<_>>()?,
    })
}

/// A primitive's own row, read and inserted.
pub const PRIMITIVE_COLUMNS: &str =
    "id, demonstration_id, created_at, options, task, seq, activity";

/// The values of [`PRIMITIVE_COLUMNS`].
pub fn primitive_values<'a>(
    id: Uuid,
    task: &'a str,
    demonstration: Uuid,
    created_at: &'a str,
    seq: i64,
    model: &LearnedModel,
) -> Vec<Value<'a>> {
    vec![
        Value::Id(id),
        Value::Id(demonstration),
        text(created_at),
        owned(model.options.to_string()),
        text(task),
        Value::Int(seq),
        Value::OptText(model.activity.as_ref().map(|a| Cow::Owned(a.to_string()))),
    ]
}

pub const SUBTASK_COLUMNS: &str = "t_start, t_end";
pub const SUBTASK_INSERT_COLUMNS: &str = "primitive_id, idx, t_start, t_end";

pub fn subtask_values(
    primitive: Uuid,
    idx: usize,
    s: &SubtaskModel,
) -> Result<Vec<Value<'static>>> {
    Ok(vec![
        Value::Id(primitive),
        small(idx, "subtask index")?,
        Value::Real(s.t_start),
        Value::Real(s.t_end),
    ])
}

pub const SPACE_COLUMNS: &str = "subtask_idx, space, meta";
pub const SPACE_INSERT_COLUMNS: &str = "primitive_id, subtask_idx, space, meta";

pub fn space_values(
    primitive: Uuid,
    subtask: usize,
    s: &SpaceModel,
) -> Result<Vec<Value<'static>>> {
    Ok(vec![
        Value::Id(primitive),
        small(subtask, "subtask index")?,
        text(s.space.as_str()),
        owned(s.meta.to_string()),
    ])
}

pub const DIMENSION_COLUMNS: &str =
    "subtask_idx, space, idx, name, kernels, weights, meta, nde_max, nde_rms, msi, normaliser";

/// The values of `primitive_id` and then [`DIMENSION_COLUMNS`].
pub fn dimension_values(
    primitive: Uuid,
    subtask: usize,
    d: &DimensionModel,
) -> Result<Vec<Value<'_>>> {
    Ok(vec![
        Value::Id(primitive),
        small(subtask, "subtask index")?,
        text(d.space.as_str()),
        small(d.index, "dimension index")?,
        text(&d.name),
        small(d.kernels, "kernel count")?,
        Value::Bytes(blob::f32_to_le(&d.weights)),
        owned(d.meta.to_string()),
        Value::Real(d.nde_max),
        Value::Real(d.nde_rms),
        Value::OptReal(d.msi),
        text(&d.normaliser),
    ])
}

/// The rows a primitive heads, in the order [`primitive`] takes them: each table's columns
/// and the order its rows are read in (the order the model lists them).
pub const PRIMITIVE_PARTS: [(&str, &str, &str); 3] = [
    (SUBTASK_COLUMNS, "subtasks", "idx"),
    (SPACE_COLUMNS, "spaces", "subtask_idx, space DESC"),
    (
        DIMENSION_COLUMNS,
        "dimensions",
        "subtask_idx, space DESC, idx",
    ),
];

fn space(r: &impl StoredRow, i: usize) -> Result<Space> {
    Space::parse(&r.text(i)?).ok_or_else(|| corrupt("space"))
}

/// A primitive from its row ([`PRIMITIVE_COLUMNS`]) and its subtasks' ([`SUBTASK_COLUMNS`],
/// in subtask order), spaces' ([`SPACE_COLUMNS`]) and dimensions' ([`DIMENSION_COLUMNS`],
/// each in the order the model lists them) rows.
pub fn primitive<R: StoredRow>(
    head: &R,
    subtask_rows: &[R],
    space_rows: &[R],
    dimension_rows: &[R],
) -> Result<PrimitiveRecord> {
    let mut subtasks = subtask_rows
        .iter()
        .map(|r| {
            Ok(SubtaskModel {
                t_start: r.real(0)?,
                t_end: r.real(1)?,
                spaces: Vec::new(),
                dimensions: Vec::new(),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    for r in space_rows {
        subtasks
            .get_mut(r.index(0)?)
            .ok_or_else(|| corrupt("space row"))?
            .spaces
            .push(SpaceModel {
                space: space(r, 1)?,
                meta: r.json(2, "space metadata")?,
            });
    }
    for r in dimension_rows {
        subtasks
            .get_mut(r.index(0)?)
            .ok_or_else(|| corrupt("dimension row"))?
            .dimensions
            .push(DimensionModel {
                space: space(r, 1)?,
                index: r.index(2)?,
                name: r.text(3)?,
                kernels: r.index(4)?,
                weights: blob::f32_from_le(&r.bytes(5)?).ok_or_else(|| corrupt("weight blob"))?,
                meta: r.json(6, "dimension metadata")?,
                nde_max: r.real(7)?,
                nde_rms: r.real(8)?,
                msi: r.opt_real(9)?,
                normaliser: r.text(10)?,
            });
    }
    Ok(PrimitiveRecord {
        seq: head.int(5)?,
        stored: StoredModel {
            primitive_id: head.id(0)?,
            demonstration_id: head.id(1)?,
            task: head.text(4)?,
            created_at: head.text(2)?,
            model: LearnedModel {
                options: head.json(3, "options")?,
                subtasks,
                activity: head.opt_json(6, "activity")?,
            },
            derived: Default::default(),
        },
    })
}

/// A row of a task listing: task, primitive id, demonstration id, learned at, subtask count,
/// weight bytes.
pub fn task_listing(r: &impl StoredRow) -> Result<TaskListing> {
    Ok(TaskListing {
        task: r.text(0)?,
        primitive_id: r.id(1)?,
        demonstration_id: r.id(2)?,
        learned_at: r.text(3)?,
        subtasks: r.index(4)?,
        parameter_bytes: r.int(5)?.max(0) as u64,
    })
}

pub const EXECUTION_COLUMNS: &str = "id, primitive_id, created_at, outcome, notes, task";

pub fn execution(r: &impl StoredRow) -> Result<Execution> {
    Ok(Execution {
        id: r.id(0)?,
        task: r.text(5)?,
        primitive_id: r.opt_id(1)?,
        created_at: r.text(2)?,
        outcome: Outcome::parse(&r.text(3)?).ok_or_else(|| corrupt("execution outcome"))?,
        notes: r.opt_text(4)?,
    })
}

/// The values of [`EXECUTION_COLUMNS`].
pub fn execution_values(e: &Execution) -> Vec<Value<'_>> {
    vec![
        Value::Id(e.id),
        Value::OptId(e.primitive_id),
        text(&e.created_at),
        text(e.outcome.as_str()),
        opt_text(e.notes.as_deref()),
        text(&e.task),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_upsert_replaces_every_column_it_names() {
        assert_eq!(
            set_excluded(LINK_COLUMNS),
            "report = excluded.report, reported_at = excluded.reported_at"
        );
    }
}
