//! The start-up check of the login role: a login that row-level security would not bind, or
//! that could turn it off, is refused with a message saying so (not a pool time-out), before
//! anything is served; the login a deployment should use serves.

use crate::postgres_db::TestDatabase;
use dmp_planner::storage::postgres::{Migrations, PostgresStorage};
use dmp_planner::storage::Storage;
use sqlx::{Connection, Executor, PgConnection};

async fn refusal(config: dmp_planner::storage::postgres::PostgresConfig) -> String {
    match PostgresStorage::open(config).await {
        Ok(storage) => {
            storage.close().await;
            panic!("the storage opened")
        }
        Err(e) => e.to_string(),
    }
}

#[tokio::test]
async fn a_superuser_or_owner_login_is_refused_with_its_own_message() {
    let db = TestDatabase::create().await;
    let dir = tempfile::tempdir().unwrap();
    let config = db.config(dir.path());

    let mut as_superuser = config.clone();
    as_superuser.connect = db.superuser();
    let e = refusal(as_superuser).await;
    assert!(
        e.contains("refusing to serve") && e.contains("superuser"),
        "{e}"
    );

    // The owner of the database (and so of its schema) as the login, before and after the
    // schema is applied (then it owns the tables too).
    for migrations in [Migrations::Skip, config.migrations.clone()] {
        let mut as_owner = config.clone();
        as_owner.connect = db.owner();
        as_owner.migrations = migrations;
        let e = refusal(as_owner).await;
        assert!(e.contains("owns the schema or its tables"), "{e}");
        assert!(!e.contains("timed out"), "{e}");
    }
    dmp_planner::storage::postgres::connect::migrate(&db.owner())
        .await
        .unwrap();
    let mut as_owner = config.clone();
    as_owner.connect = db.owner();
    let e = refusal(as_owner).await;
    assert!(e.contains("dmp_test_owner"), "{e}");

    // A login that is a member of dmp_app but could also become the owner.
    let role = format!("dmp_test_both_{}", &db.name[9..21]);
    let mut root = PgConnection::connect_with(&db.superuser()).await.unwrap();
    root.execute(
        format!(
            "CREATE ROLE {role} LOGIN PASSWORD 'both-password' IN ROLE dmp_app, dmp_test_owner"
        )
        .as_str(),
    )
    .await
    .unwrap();
    let mut as_both = config.clone();
    as_both.connect = db.service().username(&role).password("both-password");
    as_both.migrations = Migrations::Skip;
    let e = refusal(as_both).await;
    root.execute(format!("DROP ROLE {role}").as_str())
        .await
        .unwrap();
    let _ = root.close().await;
    assert!(e.contains(&role) && e.contains("owner"), "{e}");

    // The service's own login (a member of dmp_app only) serves.
    let storage = PostgresStorage::open(config)
        .await
        .expect("the service login serves");
    storage.ready().await.unwrap();
    storage.close().await;
}
