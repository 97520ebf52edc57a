//! The audit logs are append-only and tamper-evident: the triggers refuse UPDATE, DELETE and
//! REPLACE; every reading of patient data is a row (task lists, learn jobs, refused plans
//! too); every row carries its link in the log's hash chain, listed with it; and rows edited,
//! replaced, deleted or re-inserted behind the service's back (triggers dropped first) are
//! named by `dmp-planner audit verify`.

use crate::support::{spawn_app, upload_json, Expect, TestApp};
use dmp_planner::storage::audit_chain::{self, Fields};
use serde_json::Value;
use sqlx::{Connection, Executor};
use std::path::Path;

/// A clinic with a patient, a learned task, reads and a refused plan: a log of some rows.
async fn busy_clinic(app: &TestApp) -> crate::support::Setup {
    let s = app.learned_setup("Audited").await;
    let p = s.patient_path();
    for url in [
        format!("{p}/tasks"),
        format!("{p}/tasks/drinking"),
        p.clone(),
    ] {
        let res = app.get(&url, &s.clinician).send().await.unwrap();
        assert_eq!(res.status(), 200, "{url}");
    }
    // Too fast by far, and asked to be refused rather than slowed: refused, and audited as
    // such.
    app.get(
        &format!("{p}/tasks/drinking/plan?duration=0.05&on_too_fast=refuse"),
        &s.bridge,
    )
    .expect_status(422)
    .await;
    s
}

async fn entries(app: &TestApp, key: &str) -> Vec<Value> {
    app.json("/v1/audit?limit=1000", key).await["entries"]
        .as_array()
        .unwrap()
        .clone()
}

fn fields(e: &Value) -> Fields<'_> {
    Fields {
        at: e["at"].as_str().unwrap(),
        actor: e["actor"].as_str().unwrap(),
        role: e["role"].as_str().unwrap(),
        action: e["action"].as_str().unwrap(),
        resource: e["resource"].as_str().unwrap(),
        request_id: e["request_id"].as_str(),
        detail: e["detail"].as_str(),
    }
}

#[tokio::test]
async fn reads_of_every_kind_and_refused_plans_are_listed_with_their_links() {
    let app = spawn_app().await;
    let s = busy_clinic(&app).await;
    let log = entries(&app, &s.clinician).await;
    let p = format!("patients/{}", s.patient);
    let has = |action: &str, resource: &str| {
        log.iter()
            .any(|e| e["action"] == action && e["resource"] == resource)
    };
    assert!(has("read", &format!("{p}/tasks")), "{log:#?}");
    assert!(
        has("plan_refused", &format!("{p}/tasks/drinking")),
        "{log:#?}"
    );
    // A client can check the chain itself from the listing.
    let mut prev: Option<Vec<u8>> = None;
    for e in &log {
        let hash = hex::decode(e["hash"].as_str().expect("every row has a hash")).unwrap();
        assert_eq!(
            audit_chain::next(prev.as_deref(), &fields(e)).to_vec(),
            hash,
            "{e}"
        );
        prev = Some(hash);
    }

    // A background learn's job, read back, is a read too.
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/eating/demonstrations", s.patient),
            &s.clinician,
        )
        .header("prefer", "respond-async")
        .json(&upload_json(1))
        .expect_status(202)
        .await;
    let location = res.headers()["location"].to_str().unwrap().to_string();
    app.get(&location, &s.clinician).expect_status(200).await;
    let log = entries(&app, &s.clinician).await;
    assert!(
        log.iter()
            .any(|e| e["action"] == "read" && location.ends_with(e["resource"].as_str().unwrap())),
        "{log:#?}"
    );
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

/// `dmp-planner audit verify` with `args`: its exit code and what it printed.
fn verify(args: &[&str]) -> (i32, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dmp-planner"))
        .arg("audit")
        .arg("verify")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
    )
}

/// The line of `log` in a verify report.
fn line<'a>(report: &'a str, log: &str) -> &'a str {
    report
        .lines()
        .find(|l| l.starts_with(log))
        .unwrap_or_else(|| panic!("no line for {log} in {report}"))
}

async fn sqlite(path: &Path) -> sqlx::SqliteConnection {
    sqlx::SqliteConnection::connect_with(&sqlx::sqlite::SqliteConnectOptions::new().filename(path))
        .await
        .unwrap()
}

#[tokio::test]
async fn rows_changed_behind_the_services_back_are_named_on_sqlite() {
    if crate::BACKEND != crate::support::Backend::Sqlite {
        return;
    }
    let app = spawn_app().await;
    let s = busy_clinic(&app).await;
    let listed = entries(&app, &s.clinician).await;
    let data = app.stop().await;
    let root = data.dir.path();
    let (code, report) = verify(&["--data-dir", root.to_str().unwrap()]);
    assert_eq!(code, 0, "{report}");
    let catalog_log = format!("clinics/{}/catalog.db", s.clinic);
    assert!(line(&report, &catalog_log).contains("intact"), "{report}");
    assert!(
        line(&report, "deployment.db").contains("intact"),
        "{report}"
    );

    // Through SQL, with the triggers in place, the log cannot be changed.
    let scratch = tempfile::tempdir().unwrap();
    copy_dir(root, scratch.path());
    let mut conn = sqlite(&scratch.path().join(&catalog_log)).await;
    for statement in [
        "UPDATE audit SET actor = 'intruder' WHERE seq = 2",
        "DELETE FROM audit WHERE seq = 2",
        "INSERT OR REPLACE INTO audit (seq, at, actor, role, action, resource, request_id, detail, hash) \
         SELECT seq, at, 'intruder', role, action, resource, request_id, detail, hash FROM audit WHERE seq = 2",
        "INSERT INTO audit (at, actor, role, action, resource) VALUES ('2026', 'x', 'clinician', 'read', 'patients')",
    ] {
        let e = conn.execute(statement).await.unwrap_err();
        assert!(e.to_string().contains("append-only"), "{statement}: {e}");
    }
    conn.close().await.unwrap();

    // Behind the service's back (triggers dropped), each change is named by its row.
    let tamper = |sql: String| {
        let root = root.to_path_buf();
        let catalog_log = catalog_log.clone();
        async move {
            let scratch = tempfile::tempdir().unwrap();
            copy_dir(&root, scratch.path());
            let mut conn = sqlite(&scratch.path().join(&catalog_log)).await;
            conn.execute(
                "DROP TRIGGER audit_no_update; DROP TRIGGER audit_no_delete; \
                 DROP TRIGGER audit_append_only;",
            )
            .await
            .unwrap();
            conn.execute(sql.as_str()).await.unwrap();
            conn.close().await.unwrap();
            let (code, report) = verify(&["--data-dir", scratch.path().to_str().unwrap()]);
            assert_eq!(code, 1, "{sql}: {report}");
            line(&report, &catalog_log).to_string()
        }
    };
    let edited = tamper("UPDATE audit SET actor = 'intruder' WHERE seq = 3".into()).await;
    assert!(edited.contains("BROKEN at seq 3"), "{edited}");
    let replaced = tamper(
        "INSERT OR REPLACE INTO audit (seq, at, actor, role, action, resource, request_id, detail, hash) \
         SELECT seq, at, actor, role, 'erase', resource, request_id, detail, hash FROM audit WHERE seq = 2"
            .into(),
    )
    .await;
    assert!(replaced.contains("BROKEN at seq 2"), "{replaced}");
    let deleted = tamper("DELETE FROM audit WHERE seq = 4".into()).await;
    assert!(deleted.contains("BROKEN at seq 4"), "{deleted}");
    assert!(deleted.contains("missing"), "{deleted}");

    // Re-inserted with other content and a hash recomputed to link to the row before it: that
    // row passes, and the next one, chained to the original, names it.
    let (before, mut row) = (&listed[1], listed[2].clone());
    assert_eq!(
        (before["seq"].as_i64(), row["seq"].as_i64()),
        (Some(2), Some(3))
    );
    row["resource"] = "patients/nobody".into();
    let forged = audit_chain::next(
        Some(&hex::decode(before["hash"].as_str().unwrap()).unwrap()),
        &fields(&row),
    );
    let text = |v: &Value| v.as_str().map_or("NULL".into(), |t| format!("'{t}'"));
    let reinserted = tamper(format!(
        "DELETE FROM audit WHERE seq = 3; \
         INSERT INTO audit (seq, at, actor, role, action, resource, request_id, detail, hash) \
         VALUES (3, {}, {}, {}, {}, {}, {}, {}, x'{}')",
        text(&row["at"]),
        text(&row["actor"]),
        text(&row["role"]),
        text(&row["action"]),
        text(&row["resource"]),
        text(&row["request_id"]),
        text(&row["detail"]),
        hex::encode(forged)
    ))
    .await;
    assert!(
        reinserted.contains("BROKEN at seq 4") && reinserted.contains("seq 3"),
        "{reinserted}"
    );

    // The operators' log too.
    let scratch = tempfile::tempdir().unwrap();
    copy_dir(root, scratch.path());
    let mut conn = sqlite(&scratch.path().join("deployment.db")).await;
    conn.execute("DROP TRIGGER audit_no_update; UPDATE audit SET resource = 'clinics/elsewhere' WHERE seq = 1")
        .await
        .unwrap();
    conn.close().await.unwrap();
    let (code, report) = verify(&["--data-dir", scratch.path().to_str().unwrap()]);
    assert_eq!(code, 1, "{report}");
    assert!(
        line(&report, "deployment.db").contains("BROKEN at seq 1"),
        "{report}"
    );
    assert!(line(&report, &catalog_log).contains("intact"), "{report}");
}

#[tokio::test]
async fn rows_changed_behind_the_services_back_are_named_on_postgres() {
    if crate::BACKEND != crate::support::Backend::Postgres {
        return;
    }
    let app = spawn_app().await;
    let s = busy_clinic(&app).await;
    let db = app.db.clone().unwrap();
    let data = app.stop().await;
    let url = db.service_url();
    let (code, report) = verify(&["--database-url", &url]);
    assert_eq!(code, 0, "{report}");
    let clinic_log = format!("clinic {}", s.clinic);
    assert!(line(&report, &clinic_log).contains("intact"), "{report}");

    let mut su = sqlx::PgConnection::connect_with(&db.superuser())
        .await
        .unwrap();
    let clinic: uuid::Uuid = s.clinic.parse().unwrap();
    let seqs: Vec<i64> =
        sqlx::query_scalar("SELECT seq FROM audit WHERE clinic_id = $1 ORDER BY seq")
            .bind(clinic)
            .fetch_all(&mut su)
            .await
            .unwrap();
    assert!(seqs.len() >= 5, "{seqs:?}");
    // A replacement through SQL is an UPDATE, refused; an INSERT naming a number appends.
    let e = su
        .execute(
            format!(
                "INSERT INTO audit (clinic_id, seq, at, actor, role, action, resource) \
                 OVERRIDING SYSTEM VALUE VALUES ('{clinic}', {}, 'x', 'x', 'clinician', 'read', 'x') \
                 ON CONFLICT (clinic_id, seq) DO UPDATE SET actor = 'intruder'",
                seqs[1]
            )
            .as_str(),
        )
        .await;
    // The trigger numbers the row anew, so there is no conflict: it is appended, chained.
    assert!(e.is_ok(), "{e:?}");
    let (code, report) = verify(&["--database-url", &url]);
    assert_eq!(code, 0, "{report}");
    let e = su
        .execute(
            format!(
                "UPDATE audit SET actor = 'intruder' WHERE seq = {}",
                seqs[1]
            )
            .as_str(),
        )
        .await
        .unwrap_err();
    assert!(e.to_string().contains("append-only"), "{e}");

    // The owner (or a superuser) can turn the triggers off: what it then changes is named.
    su.execute("ALTER TABLE audit DISABLE TRIGGER USER")
        .await
        .unwrap();
    su.execute(
        format!(
            "UPDATE audit SET actor = 'intruder' WHERE seq = {}",
            seqs[2]
        )
        .as_str(),
    )
    .await
    .unwrap();
    let (code, report) = verify(&["--database-url", &url]);
    assert_eq!(code, 1, "{report}");
    assert!(
        line(&report, &clinic_log).contains(&format!("BROKEN at seq {}", seqs[2])),
        "{report}"
    );
    su.execute(format!("DELETE FROM audit WHERE seq = {}", seqs[2]).as_str())
        .await
        .unwrap();
    let (_, report) = verify(&["--database-url", &url]);
    assert!(
        line(&report, &clinic_log).contains(&format!("BROKEN at seq {}", seqs[3])),
        "{report}"
    );
    let _ = su.close().await;
    drop(data);
}
