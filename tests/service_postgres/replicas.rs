//! Several replicas on one PostgreSQL database, as the central set-up runs them: each a real
//! `dmp-planner serve` process on 127.0.0.1:0 (`--no-migrate`, the service login), the
//! schema applied by the owner beforehand. What one replica writes, another serves; what one
//! revokes, relearns or erases, another no longer serves from its caches; a replica killed in
//! the middle of uploads loses none it acknowledged.

use crate::postgres_db::TestDatabase;
use crate::support::{upload_json, ADMIN_KEY};
use dmp_planner::storage::postgres::changes::{FRESH, LISTENER_NAME};
use serde_json::{json, Value};
use sqlx::{Connection, Executor, PgConnection};
use std::io::BufRead;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// One `dmp-planner serve` process.
struct Replica {
    child: Child,
    base: String,
    _dir: tempfile::TempDir,
}

impl Replica {
    async fn start(db: &TestDatabase) -> Replica {
        let dir = tempfile::tempdir().unwrap();
        let mut child = Command::new(env!("CARGO_BIN_EXE_dmp-planner"))
            .args([
                "serve",
                "--bind",
                "127.0.0.1:0",
                "--no-migrate",
                "--log-json",
            ])
            .arg("--data-dir")
            .arg(dir.path())
            .args(["--database-url", &db.service_url()])
            .args(["--admin-key", ADMIN_KEY])
            .env("DMP_LOG", "info")
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("the dmp-planner binary starts");
        // Its log, read on a thread of its own to the end (a full pipe would stall it): the
        // line that says where it listens.
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = tokio::sync::oneshot::channel();
        std::thread::spawn(move || {
            let mut tx = Some(tx);
            for line in std::io::BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                let Ok(v) = serde_json::from_str::<Value>(&line) else {
                    continue;
                };
                if v["fields"]["message"] == "listening" {
                    if let Some(tx) = tx.take() {
                        let _ = tx.send(v["fields"]["address"].as_str().unwrap().to_string());
                    }
                }
            }
        });
        let address = tokio::time::timeout(Duration::from_secs(60), rx)
            .await
            .expect("the replica listens within a minute")
            .expect("the replica exited before listening");
        Replica {
            child,
            base: format!("http://{address}"),
            _dir: dir,
        }
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    /// SIGKILL: no graceful shutdown, writes in flight cut wherever they are.
    fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Replica {
    fn drop(&mut self) {
        self.kill();
    }
}

/// The database with its schema, and `n` replicas serving it.
async fn replicas(n: usize) -> (TestDatabase, Vec<Replica>) {
    let db = TestDatabase::create().await;
    dmp_planner::storage::postgres::connect::migrate(&db.owner())
        .await
        .unwrap();
    let mut all = Vec::new();
    for _ in 0..n {
        all.push(Replica::start(&db).await);
    }
    (db, all)
}

fn client() -> reqwest::Client {
    reqwest::Client::builder()
        .timeout(Duration::from_secs(60))
        .build()
        .unwrap()
}

async fn send(req: reqwest::RequestBuilder, status: u16) -> Value {
    let res = req.send().await.unwrap();
    let got = res.status().as_u16();
    let text = res.text().await.unwrap();
    assert_eq!(got, status, "{text}");
    serde_json::from_str(&text).unwrap_or(Value::Null)
}

/// A clinic made through `r`: (clinic, clinician key, bridge key, bridge key id, patient).
struct Clinic {
    id: String,
    clinician: String,
    bridge: String,
    bridge_id: String,
    patient: String,
}

async fn clinic(c: &reqwest::Client, r: &Replica, name: &str) -> Clinic {
    let id = send(
        c.post(r.url("/v1/clinics"))
            .bearer_auth(ADMIN_KEY)
            .json(&json!({ "name": name })),
        201,
    )
    .await["id"]
        .as_str()
        .unwrap()
        .to_string();
    let key = |role: &'static str| {
        let req = c
            .post(r.url(&format!("/v1/clinics/{id}/keys")))
            .bearer_auth(ADMIN_KEY)
            .json(&json!({ "role": role }));
        send(req, 201)
    };
    let clinician = key("clinician").await["key"].as_str().unwrap().to_string();
    let bridge = key("bridge").await;
    let patient = send(c.post(r.url("/v1/patients")).bearer_auth(&clinician), 201).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    Clinic {
        id,
        clinician,
        bridge: bridge["key"].as_str().unwrap().to_string(),
        bridge_id: bridge["id"].as_str().unwrap().to_string(),
        patient,
    }
}

fn small_upload(kernels: usize) -> Value {
    let mut u = upload_json(1);
    u["options"] = json!({ "kernels": kernels, "spaces": ["joint"] });
    u
}

async fn upload(c: &reqwest::Client, r: &Replica, k: &Clinic, task: &str) -> String {
    let path = format!("/v1/patients/{}/tasks/{task}/demonstrations", k.patient);
    send(
        c.post(r.url(&path))
            .bearer_auth(&k.clinician)
            .json(&small_upload(8)),
        201,
    )
    .await["primitive_id"]
        .as_str()
        .unwrap()
        .to_string()
}

/// A plan through `r` with `key`: its status, and the primitive it was planned from.
async fn plan(c: &reqwest::Client, r: &Replica, k: &Clinic, key: &str) -> (u16, Option<String>) {
    let path = format!("/v1/patients/{}/tasks/drinking/plan?dt=0.02", k.patient);
    let res = c
        .get(r.url(&path))
        .bearer_auth(key)
        .header("accept", "application/json")
        .send()
        .await
        .unwrap();
    let status = res.status().as_u16();
    let body: Value = res.json().await.unwrap_or(Value::Null);
    let primitive = body["selection"]["primitive_id"]
        .as_str()
        .map(str::to_string);
    (status, primitive)
}

#[tokio::test]
async fn what_one_replica_stores_another_plans_and_a_relearn_or_erasure_is_served_next() {
    let (_db, r) = replicas(2).await;
    let (a, b) = (&r[0], &r[1]);
    let c = client();
    let k = clinic(&c, a, "Replicas A").await;
    let learned = upload(&c, a, &k, "drinking").await;

    // The clinic, its keys, the patient and the upload, all made through A, planned by B.
    assert_eq!(
        plan(&c, b, &k, &k.bridge).await,
        (200, Some(learned.clone()))
    );
    // B now holds the model (and the key) in its caches: a relearn through A is what B
    // plans next.
    let path = format!("/v1/patients/{}/tasks/drinking/relearn", k.patient);
    let relearned = send(
        c.post(a.url(&path))
            .bearer_auth(&k.clinician)
            .json(&json!({ "options": { "kernels": 12, "spaces": ["joint"] } })),
        201,
    )
    .await["primitive_id"]
        .as_str()
        .unwrap()
        .to_string();
    assert_ne!(relearned, learned);
    assert_eq!(
        plan(&c, b, &k, &k.bridge).await,
        (200, Some(relearned.clone()))
    );
    // And from A, which stored it.
    assert_eq!(plan(&c, a, &k, &k.bridge).await, (200, Some(relearned)));

    // An erasure through B: A no longer plans the patient.
    send(
        c.delete(b.url(&format!("/v1/patients/{}", k.patient)))
            .bearer_auth(&k.clinician),
        204,
    )
    .await;
    assert_eq!(plan(&c, a, &k, &k.bridge).await.0, 404);
}

#[tokio::test]
async fn a_key_revoked_through_one_replica_is_refused_by_the_other() {
    let (db, r) = replicas(2).await;
    let (a, b) = (&r[0], &r[1]);
    let c = client();
    let k = clinic(&c, a, "Replicas keys").await;
    upload(&c, a, &k, "drinking").await;
    assert_eq!(plan(&c, b, &k, &k.bridge).await.0, 200);

    // Through the API: refused by B from the revocation's answer on.
    send(
        c.delete(a.url(&format!("/v1/clinics/{}/keys/{}", k.id, k.bridge_id)))
            .bearer_auth(ADMIN_KEY),
        204,
    )
    .await;
    assert_eq!(plan(&c, b, &k, &k.bridge).await.0, 401);
    assert_eq!(plan(&c, a, &k, &k.bridge).await.0, 401);

    // By an operator's own SQL, with both replicas' listeners cut off first: the key B has
    // cached is refused within a second all the same (the listener reconnects and empties
    // the caches, and meanwhile they are not used).
    let second = send(
        c.post(a.url(&format!("/v1/clinics/{}/keys", k.id)))
            .bearer_auth(ADMIN_KEY)
            .json(&json!({ "role": "bridge" })),
        201,
    )
    .await;
    let key = second["key"].as_str().unwrap();
    assert_eq!(plan(&c, b, &k, key).await.0, 200);
    let mut root = PgConnection::connect_with(&db.superuser()).await.unwrap();
    let cut: i64 = sqlx::query_scalar(
        "SELECT count(*) FROM (SELECT pg_terminate_backend(pid) FROM pg_stat_activity \
         WHERE application_name = $1 AND datname = current_database()) t",
    )
    .bind(LISTENER_NAME)
    .fetch_one(&mut root)
    .await
    .unwrap();
    assert_eq!(cut, 2, "one listener per replica");
    let revoked = Instant::now();
    root.execute(
        sqlx::query("UPDATE keys SET revoked_at = '2026-01-01T00:00:00Z' WHERE id = $1")
            .bind(second["id"].as_str().unwrap()),
    )
    .await
    .unwrap();
    let _ = root.close().await;
    loop {
        let status = plan(&c, b, &k, key).await.0;
        if status == 401 {
            break;
        }
        assert_eq!(status, 200);
        assert!(
            revoked.elapsed() < Duration::from_secs(1),
            "a key revoked by SQL was still accepted after {:?} (caches fresh for {FRESH:?})",
            revoked.elapsed()
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_replica_killed_during_uploads_loses_none_it_acknowledged() {
    const CLIENTS: usize = 4;
    let (_db, mut r) = replicas(2).await;
    let c = client();
    let k = Arc::new(clinic(&c, &r[0], "Replicas kill").await);
    let a_base = Arc::new(r[0].base.clone());

    // Clients upload through A without pause, each a task of its own per upload.
    let stop = Arc::new(tokio::sync::Notify::new());
    let mut clients = Vec::new();
    for id in 0..CLIENTS {
        let (c, k, base, stop) = (c.clone(), k.clone(), a_base.clone(), stop.clone());
        clients.push(tokio::spawn(async move {
            let mut acknowledged = Vec::new();
            for n in 0.. {
                let task = format!("t{id}-{n}");
                let path = format!(
                    "{base}/v1/patients/{}/tasks/{task}/demonstrations",
                    k.patient
                );
                let send = c
                    .post(path)
                    .bearer_auth(&k.clinician)
                    .json(&small_upload(8))
                    .send();
                let res = tokio::select! {
                    res = send => res,
                    _ = stop.notified() => break,
                };
                match res {
                    Ok(res) if res.status() == 201 => {
                        let body: Value = res.json().await.unwrap();
                        acknowledged
                            .push((task, body["primitive_id"].as_str().unwrap().to_string()));
                    }
                    // Killed: the connection is gone, nothing more is acknowledged.
                    _ => break,
                }
            }
            acknowledged
        }));
    }
    tokio::time::sleep(Duration::from_secs(3)).await;
    r[0].kill();
    stop.notify_waiters();
    let mut acknowledged = Vec::new();
    for h in clients {
        acknowledged.extend(h.await.unwrap());
    }
    assert!(
        acknowledged.len() >= CLIENTS,
        "only {} uploads before the kill",
        acknowledged.len()
    );

    // Every acknowledged upload is served by B, with the primitive A answered; and whatever
    // B lists (an upload cut off after its commit, before its answer, included) is whole.
    let b = &r[1];
    for (task, primitive) in &acknowledged {
        let path = format!("/v1/patients/{}/tasks/{task}", k.patient);
        let summary = send(c.get(b.url(&path)).bearer_auth(&k.clinician), 200).await;
        assert_eq!(summary["primitive_id"], primitive.as_str(), "{task}");
    }
    let tasks = send(
        c.get(b.url(&format!("/v1/patients/{}/tasks", k.patient)))
            .bearer_auth(&k.clinician),
        200,
    )
    .await;
    let listed = tasks["tasks"].as_array().unwrap();
    assert!(listed.len() >= acknowledged.len());
    for t in listed {
        let path = format!(
            "/v1/patients/{}/tasks/{}",
            k.patient,
            t["task"].as_str().unwrap()
        );
        let summary = send(c.get(b.url(&path)).bearer_auth(&k.clinician), 200).await;
        assert_eq!(
            summary["subtasks"].as_array().unwrap().len() as u64,
            t["subtasks"]
        );
    }
    eprintln!(
        "killed with {} uploads acknowledged, {} stored",
        acknowledged.len(),
        listed.len()
    );
}
