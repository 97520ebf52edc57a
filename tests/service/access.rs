//! Roles, keys and clinic scoping.

use crate::support::{problem, spawn_app, ADMIN_KEY};
use serde_json::{json, Value};

#[tokio::test]
async fn missing_wrong_and_revoked_keys_are_401() {
    let app = spawn_app().await;
    let res = app
        .client
        .get(app.url("/v1/patients"))
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 401).await, "unauthorized");
    let res = app
        .get("/v1/patients", "dmpk_nonsense")
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 401).await, "unauthorized");
    let res = app
        .get("/v1/clinics", "not-the-admin-key-but-long-enough-xxxxx")
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 401).await, "unauthorized");

    let clinic = app.create_clinic("Revoke").await;
    let key = app.create_key(&clinic, "clinician").await;
    assert_eq!(
        app.get("/v1/patients", &key).send().await.unwrap().status(),
        200
    );
    let keys: Value = app
        .get(&format!("/v1/clinics/{clinic}/keys"), ADMIN_KEY)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let id = keys["keys"][0]["id"].as_str().unwrap().to_string();
    assert!(
        !keys.to_string().contains(&key),
        "a listing never shows the secret"
    );
    let res = app
        .delete(&format!("/v1/clinics/{clinic}/keys/{id}"), ADMIN_KEY)
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 204);
    let res = app.get("/v1/patients", &key).send().await.unwrap();
    assert_eq!(problem(res, 401).await, "unauthorized");
}

#[tokio::test]
async fn roles_are_enforced() {
    let app = spawn_app().await;
    let s = app.clinic_setup("Roles").await;
    // The bridge plans and reports executions, nothing else.
    let res = app.get("/v1/patients", &s.bridge).send().await.unwrap();
    assert_eq!(problem(res, 403).await, "forbidden");
    let res = app
        .post("/v1/patients", &s.bridge)
        .json(&json!({}))
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 403).await, "forbidden");
    let res = app
        .get(&format!("/v1/patients/{}/export", s.patient), &s.bridge)
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 403).await, "forbidden");
    // Clinicians cannot operate the deployment.
    let res = app
        .post("/v1/clinics", &s.clinician)
        .json(&json!({"name": "x"}))
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 403).await, "forbidden");
    // Operators do not see patient data.
    let res = app.get("/v1/patients", ADMIN_KEY).send().await.unwrap();
    assert_eq!(problem(res, 403).await, "forbidden");
    let res = app
        .get(
            &format!("/v1/patients/{}/tasks/drinking/plan", s.patient),
            ADMIN_KEY,
        )
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 403).await, "forbidden");
}

#[tokio::test]
async fn another_clinics_patient_is_404() {
    let app = spawn_app().await;
    let a = app.clinic_setup("A").await;
    let b = app.clinic_setup("B").await;
    for path in [
        format!("/v1/patients/{}", a.patient),
        format!("/v1/patients/{}/export", a.patient),
        format!("/v1/patients/{}/tasks", a.patient),
    ] {
        let res = app.get(&path, &b.clinician).send().await.unwrap();
        assert_eq!(problem(res, 404).await, "unknown_patient", "{path}");
    }
    let res = app
        .get(
            &format!("/v1/patients/{}/tasks/drinking/plan", a.patient),
            &b.bridge,
        )
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 404).await, "unknown_patient");
    let res = app
        .delete(&format!("/v1/patients/{}", a.patient), &b.clinician)
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 404).await, "unknown_patient");
    let res = app
        .post(
            &format!("/v1/patients/{}/tasks/drinking/demonstrations", a.patient),
            &b.clinician,
        )
        .json(&crate::support::upload_json(1))
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 404).await, "unknown_patient");
    // A's patient is intact and B's list does not show it.
    let list: Value = app
        .get("/v1/patients", &b.clinician)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert!(!list.to_string().contains(&a.patient));
    let res = app
        .get(&format!("/v1/patients/{}", a.patient), &a.clinician)
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 200);
}

#[tokio::test]
async fn clinic_names_are_unique_and_keys_need_a_known_clinic() {
    let app = spawn_app().await;
    app.create_clinic("Same").await;
    let res = app
        .post("/v1/clinics", ADMIN_KEY)
        .json(&json!({"name": "Same"}))
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 409).await, "conflict");
    let res = app
        .post(
            "/v1/clinics/00000000-0000-4000-8000-000000000000/keys",
            ADMIN_KEY,
        )
        .json(&json!({"role": "clinician"}))
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 404).await, "unknown_clinic");
    let clinic = app.create_clinic("Roles2").await;
    let res = app
        .post(&format!("/v1/clinics/{clinic}/keys"), ADMIN_KEY)
        .json(&json!({"role": "admin"}))
        .send()
        .await
        .unwrap();
    assert_eq!(problem(res, 400).await, "malformed_json");
}

/// Reads are audited in batches, one INSERT of a JSON array per clinic and batch: a burst must
/// come back whole, once each, with the request ids, the key and the role of the reads.
#[tokio::test]
async fn every_read_of_a_burst_is_audited_once() {
    let app = spawn_app().await;
    let s = app.clinic_setup("Burst").await;
    let url = format!("/v1/patients/{}", s.patient);
    let reads = 300;
    let mut requests = tokio::task::JoinSet::new();
    for _ in 0..reads {
        requests.spawn(app.get(&url, &s.clinician).send());
    }
    while let Some(res) = requests.join_next().await {
        assert!(res.unwrap().unwrap().status().is_success());
    }
    let audit: Value = app
        .get("/v1/audit?limit=1000", &s.clinician)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let read_ids: Vec<&str> = audit["entries"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["action"] == "read" && e["resource"] == url.trim_start_matches("/v1/"))
        .inspect(|e| {
            assert_eq!(e["role"], "clinician", "{e}");
            assert!(e["actor"].as_str().is_some_and(|a| !a.is_empty()), "{e}");
            assert!(e["at"].as_str().is_some_and(|t| t.starts_with("20")), "{e}");
            assert!(e["detail"].is_null(), "{e}");
        })
        .map(|e| e["request_id"].as_str().expect("a read has its request id"))
        .collect();
    assert_eq!(read_ids.len(), reads);
    let distinct: std::collections::HashSet<&str> = read_ids.iter().copied().collect();
    assert_eq!(distinct.len(), reads, "each read once");
}

#[tokio::test]
async fn audit_log_records_who_did_what() {
    let app = spawn_app().await;
    let s = app.clinic_setup("Audit").await;
    app.get(&format!("/v1/patients/{}", s.patient), &s.clinician)
        .send()
        .await
        .unwrap();
    let audit: Value = app
        .get("/v1/audit", &s.clinician)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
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
    let same: Value = app
        .get(&format!("/v1/clinics/{}/audit", s.clinic), ADMIN_KEY)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(same["entries"], audit["entries"]);
}
