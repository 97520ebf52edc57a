//! Roles, keys and clinic scoping.

use crate::support::{spawn_app, spawn_clinic, Expect, TestApp, ADMIN_KEY};
use serde_json::{json, Value};

#[tokio::test]
async fn missing_wrong_and_revoked_keys_are_401() {
    let app = spawn_app().await;
    app.anonymous("/v1/patients")
        .expect_problem(401, "unauthorized")
        .await;
    app.get("/v1/patients", "dmpk_nonsense")
        .expect_problem(401, "unauthorized")
        .await;
    app.get("/v1/clinics", "not-the-admin-key-but-long-enough-xxxxx")
        .expect_problem(401, "unauthorized")
        .await;

    let clinic = app.create_clinic("Revoke").await;
    let key = app.create_key(&clinic, "clinician").await;
    assert_eq!(
        app.get("/v1/patients", &key).send().await.unwrap().status(),
        200
    );
    let keys = app
        .json(&format!("/v1/clinics/{clinic}/keys"), ADMIN_KEY)
        .await;
    let id = keys["keys"][0]["id"].as_str().unwrap().to_string();
    assert!(
        !keys.to_string().contains(&key),
        "a listing never shows the secret"
    );
    app.delete(&format!("/v1/clinics/{clinic}/keys/{id}"), ADMIN_KEY)
        .expect_status(204)
        .await;
    app.get("/v1/patients", &key)
        .expect_problem(401, "unauthorized")
        .await;
}

#[tokio::test]
async fn roles_are_enforced() {
    let (app, s) = spawn_clinic("Roles").await;
    // The bridge plans and reports executions, nothing else.
    app.get("/v1/patients", &s.bridge)
        .expect_problem(403, "forbidden")
        .await;
    app.post("/v1/patients", &s.bridge)
        .json(&json!({}))
        .expect_problem(403, "forbidden")
        .await;
    app.get(&format!("/v1/patients/{}/export", s.patient), &s.bridge)
        .expect_problem(403, "forbidden")
        .await;
    // Clinicians cannot operate the deployment.
    app.post("/v1/clinics", &s.clinician)
        .json(&json!({"name": "x"}))
        .expect_problem(403, "forbidden")
        .await;
    // Operators do not see patient data.
    app.get("/v1/patients", ADMIN_KEY)
        .expect_problem(403, "forbidden")
        .await;
    app.get(
        &format!("/v1/patients/{}/tasks/drinking/plan", s.patient),
        ADMIN_KEY,
    )
    .expect_problem(403, "forbidden")
    .await;
}

#[tokio::test]
async fn another_clinics_patient_is_404() {
    let app = spawn_app().await;
    let a = app.clinic_setup("A").await;
    let b = app.clinic_setup("B").await;
    for path in [
        a.patient_path(),
        format!("/v1/patients/{}/export", a.patient),
        format!("/v1/patients/{}/tasks", a.patient),
    ] {
        assert_eq!(
            app.get(&path, &b.clinician).problem_code(404).await,
            "unknown_patient",
            "{path}"
        );
    }
    app.get(
        &format!("/v1/patients/{}/tasks/drinking/plan", a.patient),
        &b.bridge,
    )
    .expect_problem(404, "unknown_patient")
    .await;
    app.delete(&a.patient_path(), &b.clinician)
        .expect_problem(404, "unknown_patient")
        .await;
    app.post(
        &format!("/v1/patients/{}/tasks/drinking/demonstrations", a.patient),
        &b.clinician,
    )
    .json(&crate::support::upload_json(1))
    .expect_problem(404, "unknown_patient")
    .await;
    // A's patient is intact and B's list does not show it.
    let list = app.json("/v1/patients", &b.clinician).await;
    assert!(!list.to_string().contains(&a.patient));
    app.get(&a.patient_path(), &a.clinician)
        .expect_status(200)
        .await;
}

#[tokio::test]
async fn clinic_names_are_unique_and_keys_need_a_known_clinic() {
    let app = spawn_app().await;
    app.create_clinic("Same").await;
    app.post("/v1/clinics", ADMIN_KEY)
        .json(&json!({"name": "Same"}))
        .expect_problem(409, "conflict")
        .await;
    app.post(
        "/v1/clinics/00000000-0000-4000-8000-000000000000/keys",
        ADMIN_KEY,
    )
    .json(&json!({"role": "clinician"}))
    .expect_problem(404, "unknown_clinic")
    .await;
    let clinic = app.create_clinic("Roles2").await;
    app.post(&format!("/v1/clinics/{clinic}/keys"), ADMIN_KEY)
        .json(&json!({"role": "admin"}))
        .expect_problem(400, "malformed_json")
        .await;
}

/// Reads are audited in batches, identical reads of a batch as one row whose detail lists each
/// read: a burst must come back whole, every read once, with its time and request id, and the
/// key and role of the reads. One resource: every batch is one run of reads.
#[tokio::test]
async fn every_read_of_a_burst_is_audited_once() {
    let (app, s) = spawn_clinic("Burst").await;
    let url = s.patient_path();
    audit_burst(&app, &s.clinician, &[url], 300).await;
}

/// The same with two patients read in turn: a batch holds a run of each, side by side.
#[tokio::test]
async fn every_read_of_a_mixed_burst_is_audited_once() {
    let (app, s) = spawn_clinic("Mixed burst").await;
    let other = app.create_patient(&s.clinician).await;
    let urls = [s.patient_path(), format!("/v1/patients/{other}")];
    audit_burst(&app, &s.clinician, &urls, 150).await;
}

/// `reads` concurrent reads of each of `urls` (in turn), then the audit: for each URL every
/// read once, by the request ids the reads were answered with, in fewer rows than reads.
async fn audit_burst(app: &TestApp, clinician: &str, urls: &[String], reads: usize) {
    let mut requests = tokio::task::JoinSet::new();
    for _ in 0..reads {
        for (u, url) in urls.iter().enumerate() {
            let read = app.get(url, clinician).send();
            requests.spawn(async move { (u, read.await) });
        }
    }
    let mut answered = vec![std::collections::HashSet::new(); urls.len()];
    while let Some(res) = requests.join_next().await {
        let (u, res) = res.unwrap();
        let res = res.unwrap();
        assert!(res.status().is_success());
        answered[u].insert(res.headers()["x-request-id"].to_str().unwrap().to_string());
    }
    let audit = app.json("/v1/audit?limit=1000", clinician).await;
    for (url, answered) in urls.iter().zip(answered) {
        let rows: Vec<&Value> = audit["entries"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|e| e["action"] == "read" && e["resource"] == url.trim_start_matches("/v1/"))
            .collect();
        let mut audited = Vec::new();
        for e in &rows {
            assert_eq!(e["role"], "clinician", "{e}");
            assert!(e["actor"].as_str().is_some_and(|a| !a.is_empty()), "{e}");
            let at = e["at"].as_str().expect("a time");
            assert!(at.starts_with("20"), "{e}");
            let id = e["request_id"].as_str().expect("a read has its request id");
            match e["detail"].as_str() {
                None => audited.push(id.to_string()),
                Some(detail) => {
                    let d: Value = serde_json::from_str(detail).expect("a run's detail is JSON");
                    let (times, ids) = (
                        d["at"].as_array().unwrap(),
                        d["request_id"].as_array().unwrap(),
                    );
                    assert_eq!(d["reads"].as_u64(), Some(times.len() as u64), "{e}");
                    assert_eq!(ids.len(), times.len(), "{e}");
                    assert_eq!(
                        (times[0].as_str(), ids[0].as_str()),
                        (Some(at), Some(id)),
                        "{e}"
                    );
                    assert!(
                        times.windows(2).all(|w| w[0].as_str() <= w[1].as_str()),
                        "{e}"
                    );
                    audited.extend(ids.iter().map(|i| i.as_str().unwrap().to_string()));
                }
            }
        }
        assert_eq!(audited.len(), reads, "every read of {url} once");
        let distinct: std::collections::HashSet<String> = audited.into_iter().collect();
        assert_eq!(
            distinct, answered,
            "the request ids the reads of {url} were answered with"
        );
        assert!(
            rows.len() < reads,
            "a burst of identical reads is fewer rows than reads"
        );
    }
}

#[tokio::test]
async fn audit_log_records_who_did_what() {
    let (app, s) = spawn_clinic("Audit").await;
    app.get(&s.patient_path(), &s.clinician)
        .send()
        .await
        .unwrap();
    let audit = app.json("/v1/audit", &s.clinician).await;
    let actions: Vec<(String, String)> = audit["entries"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["action"].as_str().unwrap().into(),
                e["resource"].as_str().unwrap().into(),
            )
        })
        .collect();
    assert!(
        actions.contains(&("create".into(), format!("patients/{}", s.patient))),
        "{actions:?}"
    );
    assert!(
        actions.contains(&("read".into(), format!("patients/{}", s.patient))),
        "{actions:?}"
    );
    assert!(actions
        .iter()
        .any(|(a, r)| a == "create" && r.starts_with("keys/")));
    let same = app
        .json(&format!("/v1/clinics/{}/audit", s.clinic), ADMIN_KEY)
        .await;
    assert_eq!(same["entries"], audit["entries"]);
}
