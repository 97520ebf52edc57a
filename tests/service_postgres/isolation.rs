//! Clinics are isolated by the database itself: the row-level-security policies hold for any
//! query the service's role could send, not only for the queries the handlers happen to send.

use crate::support::{spawn_app, upload_json, Expect, Setup, TestApp};
// Every table holding clinic data (each has a `clinic_id` column; the tests check that no
// other table has one).
use dmp_planner::storage::postgres::connect::{APP_ROLE, CLINIC_TABLES};
use sqlx::postgres::PgConnectOptions;
use sqlx::{Connection, Executor, PgConnection};

async fn connect_as_service(options: &PgConnectOptions) -> PgConnection {
    let mut conn = PgConnection::connect_with(options).await.unwrap();
    // What the service's pool does with every connection.
    conn.execute(format!("SET ROLE {APP_ROLE}").as_str())
        .await
        .unwrap();
    conn
}

async fn count(conn: &mut PgConnection, table: &str, clinic: Option<&str>) -> i64 {
    let sql = match clinic {
        None => format!("SELECT COUNT(*) FROM {table}"),
        Some(c) => format!("SELECT COUNT(*) FROM {table} WHERE clinic_id = '{c}'"),
    };
    sqlx::query_scalar(&sql).fetch_one(conn).await.unwrap()
}

/// A clinic with a learned task, a reported execution, an execution queued on a robot, an
/// activity of its own and a robot's link report: a row in every clinic table.
async fn populated(app: &TestApp, name: &str) -> Setup {
    let s = app.clinic_setup(name).await;
    let base = s.task("drinking");
    let mut upload = upload_json(2);
    upload["options"] = serde_json::json!({ "kernels": 8 });
    app.post(&format!("{base}/demonstrations"), &s.clinician)
        .json(&upload)
        .expect_status(201)
        .await;
    app.post(&format!("{base}/executions"), &s.bridge)
        .json(&serde_json::json!({ "outcome": "succeeded" }))
        .expect_status(201)
        .await;
    app.post(&format!("{base}/executions"), &s.clinician)
        .json(&serde_json::json!({ "robot": "lwr-1" }))
        .expect_status(201)
        .await;
    let wiping = serde_json::json!({ "subtasks": [
        { "name": "reach the sponge", "goal": { "kind": "object", "object": "sponge" } },
        { "name": "return to rest", "goal": { "kind": "fixed", "place": "rest" } }
    ] });
    app.put("/v1/activities/wiping", &s.clinician)
        .json(&wiping)
        .expect_status(201)
        .await;
    let link = serde_json::json!({
        "state": "no_measurements", "report_every_s": 1.0,
        "counters": { "measurements": 0, "stale": 0, "missed": 0, "off_stream": 0,
            "implausible": 0, "foreign": 0, "rejected": 0, "sessions": 0, "resyncs": 0,
            "timeouts": 1 }
    });
    app.put("/v1/robots/lwr-1/link", &s.bridge)
        .json(&link)
        .expect_status(200)
        .await;
    s
}

#[tokio::test]
async fn a_query_without_the_clinic_set_returns_nothing() {
    let app = spawn_app().await;
    let a = populated(&app, "Isolation A").await;
    let b = populated(&app, "Isolation B").await;
    let db = app.db.as_ref().expect("a PostgreSQL test");

    // The superuser (past the policies) sees rows of both clinics in every table.
    let mut root = PgConnection::connect_with(&db.superuser()).await.unwrap();
    let mut with_clinic: Vec<String> = sqlx::query_scalar(
        "SELECT table_name::text FROM information_schema.columns \
         WHERE table_schema = 'public' AND column_name = 'clinic_id' ORDER BY 1",
    )
    .fetch_all(&mut root)
    .await
    .unwrap();
    let mut listed = CLINIC_TABLES.map(String::from).to_vec();
    listed.sort();
    with_clinic.sort();
    assert_eq!(
        with_clinic, listed,
        "every table with a clinic_id is under test"
    );
    let mut rows_of_a = Vec::new();
    for t in CLINIC_TABLES {
        let n_a = count(&mut root, t, Some(&a.clinic)).await;
        let n_b = count(&mut root, t, Some(&b.clinic)).await;
        assert!(n_a > 0 && n_b > 0, "{t}: {n_a} rows of A, {n_b} of B");
        rows_of_a.push(n_a);
    }

    // The service's role, no clinic set: nothing, even when the query names a clinic.
    let mut conn = connect_as_service(&db.service()).await;
    for t in CLINIC_TABLES {
        assert_eq!(count(&mut conn, t, None).await, 0, "{t} without a clinic");
        assert_eq!(
            count(&mut conn, t, Some(&a.clinic)).await,
            0,
            "{t} asked for A without a clinic"
        );
    }
    let deleted = conn.execute("DELETE FROM patients").await.unwrap();
    assert_eq!(
        deleted.rows_affected(),
        0,
        "no clinic set, nothing to delete"
    );

    // Clinic A set for one transaction: A's rows, all of them, and none of B's.
    let mut tx = conn.begin().await.unwrap();
    sqlx::query("SELECT set_config('app.clinic', $1, true)")
        .bind(&a.clinic)
        .execute(&mut *tx)
        .await
        .unwrap();
    for (t, n_a) in CLINIC_TABLES.iter().zip(&rows_of_a) {
        assert_eq!(count(&mut tx, t, None).await, *n_a, "{t} as A");
        assert_eq!(count(&mut tx, t, Some(&b.clinic)).await, 0, "{t}: B as A");
    }
    let erased = sqlx::query("DELETE FROM patients WHERE id = $1::uuid")
        .bind(&b.patient)
        .execute(&mut *tx)
        .await
        .unwrap();
    assert_eq!(erased.rows_affected(), 0, "A cannot erase B's patient");
    let revoked = sqlx::query("UPDATE keys SET revoked_at = 'now' WHERE clinic_id = $1::uuid")
        .bind(&b.clinic)
        .execute(&mut *tx)
        .await
        .unwrap();
    assert_eq!(revoked.rows_affected(), 0, "A cannot revoke B's keys");
    let cancelled = sqlx::query(
        "UPDATE robot_jobs SET state = 'cancelled', stop_requested = true WHERE clinic_id = $1::uuid",
    )
    .bind(&b.clinic)
    .execute(&mut *tx)
    .await
    .unwrap();
    assert_eq!(
        cancelled.rows_affected(),
        0,
        "A cannot cancel B's robot jobs"
    );
    let overwritten =
        sqlx::query("UPDATE robot_links SET report = '{}' WHERE clinic_id = $1::uuid")
            .bind(&b.clinic)
            .execute(&mut *tx)
            .await
            .unwrap();
    assert_eq!(
        overwritten.rows_affected(),
        0,
        "A cannot overwrite B's robot links"
    );
    let planted = sqlx::query(
        "INSERT INTO patients (clinic_id, id, label, created_at) VALUES ($1::uuid, gen_random_uuid(), 'planted', 'now')",
    )
    .bind(&b.clinic)
    .execute(&mut *tx)
    .await
    .unwrap_err();
    assert!(
        planted.to_string().contains("row-level security"),
        "a row for B written as A: {planted}"
    );
    tx.rollback().await.unwrap();

    // The setting was the transaction's: on the same connection, nothing again.
    for t in CLINIC_TABLES {
        assert_eq!(
            count(&mut conn, t, None).await,
            0,
            "{t} after the transaction"
        );
    }
    let _ = conn.close().await;

    // The policies bind the tables' owner too (FORCE), and the service's role owns nothing.
    let mut owner = PgConnection::connect_with(&db.owner()).await.unwrap();
    for t in CLINIC_TABLES {
        assert_eq!(count(&mut owner, t, None).await, 0, "{t} as the owner");
    }
    let _ = owner.close().await;
    let unforced: Vec<String> = sqlx::query_scalar(
        "SELECT relname::text FROM pg_class WHERE relname = ANY($1) AND NOT (relrowsecurity AND relforcerowsecurity)",
    )
    .bind(&CLINIC_TABLES[..])
    .fetch_all(&mut root)
    .await
    .unwrap();
    assert!(unforced.is_empty(), "not forced: {unforced:?}");
    let owned: i64 = sqlx::query_scalar(
        "SELECT COUNT(*) FROM pg_tables WHERE schemaname = 'public' AND tableowner = 'dmp_app'",
    )
    .fetch_one(&mut root)
    .await
    .unwrap();
    assert_eq!(owned, 0, "dmp_app owns no table");
    let _ = root.close().await;
}

#[tokio::test]
async fn the_audit_log_is_append_only_even_for_its_owner() {
    let app = spawn_app().await;
    let s = populated(&app, "Append only").await;
    let db = app.db.as_ref().expect("a PostgreSQL test");
    let mut owner = PgConnection::connect_with(&db.owner()).await.unwrap();
    let mut tx = owner.begin().await.unwrap();
    sqlx::query("SELECT set_config('app.clinic', $1, true)")
        .bind(&s.clinic)
        .execute(&mut *tx)
        .await
        .unwrap();
    for statement in [
        "UPDATE audit SET actor = 'someone else'",
        "DELETE FROM audit",
        "TRUNCATE audit",
        "UPDATE operator_audit SET actor = 'someone else'",
    ] {
        let mut sp = tx.begin().await.unwrap();
        let refused = sp.execute(statement).await.unwrap_err();
        assert!(
            refused.to_string().contains("append-only"),
            "{statement}: {refused}"
        );
        sp.rollback().await.unwrap();
    }
    tx.rollback().await.unwrap();
    let _ = owner.close().await;
}

async fn robot_jobs_of(root: &mut PgConnection, patient: &str) -> i64 {
    sqlx::query_scalar("SELECT COUNT(*) FROM robot_jobs WHERE patient_id = $1::uuid")
        .bind(patient)
        .fetch_one(root)
        .await
        .unwrap()
}

/// Erasure takes the patient's robot jobs with it (ON DELETE CASCADE from patients), as the
/// SQLite backend deletes them from the catalog: counted as the superuser, past the policies.
#[tokio::test]
async fn erasure_takes_the_patients_robot_jobs() {
    let app = spawn_app().await;
    let s = populated(&app, "Erasure").await;
    let db = app.db.as_ref().expect("a PostgreSQL test");
    let mut root = PgConnection::connect_with(&db.superuser()).await.unwrap();
    assert_eq!(
        robot_jobs_of(&mut root, &s.patient).await,
        1,
        "the queued execution"
    );
    app.delete(&s.patient_path(), &s.clinician)
        .expect_status(204)
        .await;
    assert_eq!(
        robot_jobs_of(&mut root, &s.patient).await,
        0,
        "jobs of an erased patient"
    );
    assert!(!app.patient_data_exists(&s.clinic, &s.patient).await);
    let _ = root.close().await;
}
