//! `dmp-planner migrate`: a SQLite data directory of 3 clinics and 20 patients copied into
//! PostgreSQL loses nothing. Every primitive (every version of every task), demonstration,
//! execution, key and audit row is compared before and after, and the keys handed out on
//! SQLite work against PostgreSQL.
//!
//! Needs `DMP_TEST_POSTGRES_URL` (see `tests/service_postgres/main.rs`); without it the test is
//! reported as ignored, with the reason.

#[cfg(dmp_postgres_tests)]
#[path = "service/postgres_db.rs"]
mod postgres_db;

#[cfg(not(dmp_postgres_tests))]
#[test]
#[ignore = "SKIPPED: DMP_TEST_POSTGRES_URL is not set, so the SQLite-to-PostgreSQL migration test did not run"]
fn migration_skipped() {}

#[cfg(dmp_postgres_tests)]
mod with_postgres {
    use super::postgres_db::TestDatabase;
    use dmp_planner::server::migrate::{migrate, MigrateArgs};
    use dmp_planner::service::learning::{learn, LearnSettings};
    use dmp_planner::storage::postgres::PostgresStorage;
    use dmp_planner::storage::prelude::*;
    use dmp_planner::storage::robot_jobs::{JobKind, JobPatch, JobState, JobUpdate, RobotJob};
    use dmp_planner::storage::sqlite::records::DataDir;
    use dmp_planner::storage::sqlite::{SqliteConfig, SqliteStorage};
    use dmp_planner::storage::{
        now, ActivityWrite, Actor, AuditedRead, Demonstration, ExecutionReport, KeyWrite,
        ModelWrite, Outcome, PatientRef, RawTrial, Role, TaskRef,
    };
    use std::collections::BTreeMap;
    use uuid::Uuid;

    fn actor(role: Role) -> Actor {
        Actor {
            key_id: "migration-test".into(),
            role,
            request_id: Some("req-1".into()),
        }
    }

    fn min_jerk(s: f64) -> f64 {
        let s = s.clamp(0.0, 1.0);
        s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
    }

    /// A 7-joint reach, pause and return at 100 Hz (two subtasks), varied by `wobble`.
    fn trial(wobble: f64) -> RawTrial {
        let q0 = [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0];
        let q1 = [0.6, 0.7, -0.3, -0.6, 0.4, 0.2, 0.5];
        let times: Vec<f64> = (0..=350).map(|k| k as f64 / 100.0).collect();
        let joints = times
            .iter()
            .map(|&t| {
                let a = if t <= 1.5 {
                    min_jerk(t / 1.5)
                } else if t <= 2.0 {
                    1.0
                } else {
                    1.0 - min_jerk((t - 2.0) / 1.5)
                };
                let mut q = [0.0; 7];
                for (j, v) in q.iter_mut().enumerate() {
                    let bump = wobble * (std::f64::consts::PI * a).sin() * (j as f64 + 1.0) / 7.0;
                    *v = q0[j] + a * (q1[j] - q0[j]) + bump;
                }
                q
            })
            .collect();
        RawTrial {
            joint_names: (1..=7).map(|j| format!("j{j}")).collect(),
            times,
            joints,
            pose: None,
        }
    }

    fn settings(kernels: usize) -> LearnSettings {
        LearnSettings {
            kernels: Some(kernels),
            ..LearnSettings::default()
        }
    }

    /// Upload `task` for a patient: a new demonstration learned with `kernels` kernels.
    async fn upload(
        s: &SqliteStorage,
        clinic: Uuid,
        patient: Uuid,
        task: &str,
        wobble: f64,
        kernels: usize,
    ) -> Uuid {
        let trials = vec![trial(wobble), trial(wobble + 0.01)];
        let model = learn(&trials, None, &settings(kernels), None).expect("learns");
        let demo = Demonstration {
            id: Uuid::new_v4(),
            task: task.into(),
            created_at: now(),
            boundaries: None,
            objects: Some(serde_json::json!({ "cup": [0.4, 0.1, 0.2] })),
            trials,
        };
        let write = ModelWrite::upload(PatientRef::new(clinic, patient), &demo, &model);
        s.store_model(&actor(Role::Clinician), write)
            .await
            .expect("stored");
        demo.id
    }

    fn job(kind: JobKind, robot: &str, patient: Uuid, task: &str) -> RobotJob {
        let request = serde_json::json!({ "robot": robot, "duration": 4.5 });
        RobotJob {
            trace: Some(r#"{"t":[0.0,0.01],"commanded":[[0,0,0,0,0,0,0],[0,0,0,0,0,0,0]],"measured":[[0,0,0,0,0,0,0],[0,0,0,0,0,0,0]]}"#.into()),
            began_at: (kind == JobKind::Recording).then(now),
            marks: match kind {
                JobKind::Execution => Vec::new(),
                JobKind::Recording => vec![1.25, 2.5],
            },
            objects: match kind {
                JobKind::Execution => [(
                    "glass".to_string(),
                    dmp_planner::storage::robot_jobs::ObjectAt {
                        position: [0.5, 0.1, -0.24],
                        sequence: 1_797_000_000_000_000,
                    },
                )]
                .into_iter()
                .collect(),
                JobKind::Recording => Default::default(),
            },
            ..RobotJob::new(kind, robot.into(), (patient, task), request)
        }
    }

    /// Create `job` in `clinic` as a clinician does.
    async fn create(s: &SqliteStorage, clinic: Uuid, job: &RobotJob) {
        s.create_robot_job(&actor(Role::Clinician), clinic, job)
            .await
            .expect("job created");
    }

    /// Report on a job as the bridge does, with no precondition.
    async fn report(
        s: &SqliteStorage,
        clinic: Uuid,
        id: Uuid,
        patch: JobPatch,
        history: Option<(Outcome, Option<String>)>,
    ) {
        let update = JobUpdate {
            clinic,
            id,
            patch,
            check: &|_| Ok(()),
            history,
        };
        s.update_robot_job(&actor(Role::Bridge), update)
            .await
            .expect("job updated");
    }

    #[tokio::test]
    async fn three_clinics_and_twenty_patients_lose_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let sqlite = SqliteStorage::open(SqliteConfig {
            data_dir: dir.path().into(),
            max_open_patients: 8,
        })
        .await
        .unwrap();
        let admin = actor(Role::Admin);
        let clinician = actor(Role::Clinician);
        sqlite
            .ensure_admin_key("admin-key-id", &[7u8; 32], "configured")
            .await
            .unwrap();
        let mut patients: Vec<(Uuid, Uuid)> = Vec::new();
        let mut key_hashes = Vec::new();
        for c in 0..3 {
            let clinic = sqlite
                .create_clinic(&admin, &format!("Clinic {c}"))
                .await
                .unwrap();
            for (k, role) in [Role::Clinician, Role::Bridge].into_iter().enumerate() {
                let hash = vec![c as u8 * 16 + k as u8; 32];
                let id = format!("key-{c}-{k}");
                let key = KeyWrite {
                    id: &id,
                    hash: &hash,
                    role,
                    label: "",
                };
                sqlite.create_key(&admin, clinic.id, key).await.unwrap();
                key_hashes.push((clinic.id, id, hash));
            }
            sqlite
                .revoke_key(&admin, clinic.id, &format!("key-{c}-1"))
                .await
                .unwrap();
            // The clinic's own activities: one defined, one defined and then replaced.
            for (name, object) in [
                ("wiping", "sponge"),
                ("watering", "can"),
                ("watering", "jug"),
            ] {
                let definition = serde_json::json!({ "subtasks": [
                    { "name": format!("reach the {object}"), "goal": { "kind": "object", "object": object } },
                    { "name": "return to rest", "goal": { "kind": "fixed", "place": "rest" } }
                ] });
                let write = ActivityWrite {
                    clinic: clinic.id,
                    name: name.into(),
                    definition,
                };
                sqlite.put_activity(&clinician, write).await.unwrap();
            }
            // 7 + 7 + 6 patients, and one more in each clinic that is erased before the move.
            let count = if c == 2 { 6 } else { 7 };
            for p in 0..=count {
                let patient = sqlite
                    .create_patient(&clinician, clinic.id, &format!("C{c}-P{p:02}"))
                    .await
                    .unwrap();
                if p == count {
                    let gone = job(JobKind::Execution, "lwr-erased", patient.id, "drinking");
                    create(&sqlite, clinic.id, &gone).await;
                    sqlite
                        .delete_patient(&clinician, PatientRef::new(clinic.id, patient.id))
                        .await
                        .unwrap();
                    continue;
                }
                patients.push((clinic.id, patient.id));
            }
        }
        assert_eq!(patients.len(), 20);
        for (i, (clinic, patient)) in patients.iter().enumerate() {
            let wobble = 0.01 * i as f64;
            let demo = upload(&sqlite, *clinic, *patient, "drinking", wobble, 8).await;
            // A relearned version: two primitives of one demonstration.
            let drinking = TaskRef::new(*clinic, *patient, "drinking");
            let trials = sqlite.latest_demonstration(drinking).await.unwrap().trials;
            let relearned = learn(&trials, None, &settings(12), None).unwrap();
            sqlite
                .store_model(&clinician, ModelWrite::relearn(drinking, demo, &relearned))
                .await
                .unwrap();
            if i % 2 == 0 {
                upload(&sqlite, *clinic, *patient, "pouring", wobble, 6).await;
                let report = ExecutionReport {
                    task: TaskRef::new(*clinic, *patient, "pouring"),
                    outcome: Outcome::Aborted,
                    notes: Some("stopped by the therapist".into()),
                };
                sqlite
                    .record_execution(&actor(Role::Bridge), report)
                    .await
                    .unwrap();
            }
            // Robot jobs: executions queued, running, finished (into the patient's history),
            // and recordings that became a demonstration.
            if i % 3 == 0 {
                let e = job(JobKind::Execution, "lwr-1", *patient, "drinking");
                create(&sqlite, *clinic, &e).await;
                let running = JobPatch {
                    state: Some(JobState::Running),
                    progress: Some(0.25 + 0.01 * i as f64),
                    tracking_error: Some(1e-3 * i as f64),
                    tracking_error_max: Some(2e-3 * i as f64),
                    missed_cycles: Some(i as u64),
                    krc_missed_answers: Some(1),
                    ..JobPatch::default()
                };
                report(&sqlite, *clinic, e.id, running, None).await;
                if i % 6 == 0 {
                    let done = JobPatch {
                        state: Some(JobState::Succeeded),
                        progress: Some(1.0),
                        ..JobPatch::default()
                    };
                    report(
                        &sqlite,
                        *clinic,
                        e.id,
                        done,
                        Some((Outcome::Succeeded, None)),
                    )
                    .await;
                }
            }
            if i % 5 == 1 {
                let r = job(JobKind::Recording, "lwr-2", *patient, "drinking");
                create(&sqlite, *clinic, &r).await;
                let uploaded = JobPatch {
                    state: Some(JobState::Uploaded),
                    stop_requested: Some(true),
                    reason: Some("stopped".into()),
                    detail: Some("stopped by the clinician".into()),
                    demonstration_id: Some(demo),
                    ..JobPatch::default()
                };
                report(&sqlite, *clinic, r.id, uploaded, None).await;
            }
            let read = AuditedRead {
                action: "plan",
                resource: "drinking",
            };
            sqlite
                .audit_read(&actor(Role::Bridge), *clinic, read)
                .await
                .unwrap();
        }
        // What the bridges would be given, before the move.
        let mut work = BTreeMap::new();
        for (clinic, _) in &patients {
            for robot in ["lwr-1", "lwr-2", "lwr-erased"] {
                let jobs = sqlite.robot_work(*clinic, robot).await.unwrap();
                work.insert((*clinic, robot), jobs);
            }
        }
        // What plans are made from, before the move.
        let mut current = BTreeMap::new();
        for (clinic, patient) in &patients {
            let p = PatientRef::new(*clinic, *patient);
            for task in sqlite.list_tasks(p).await.unwrap() {
                let m = sqlite.current_model(p.task(&task.task)).await.unwrap();
                current.insert((*clinic, *patient, task.task), (*m).clone());
            }
        }
        sqlite.close().await;

        // Everything in the source, as records.
        let source = DataDir::open(dir.path()).await.unwrap();
        let mut before = Vec::new();
        for c in source.clinics().await.unwrap() {
            let records = source.clinic(&c).await.unwrap();
            let mut ps = Vec::new();
            for p in &records.patients {
                ps.push(source.patient(c.id, p.id).await.unwrap());
            }
            before.push((records, ps));
        }
        let operators_before = source.operators().await.unwrap();
        source.close().await;
        let primitives: usize = before
            .iter()
            .flat_map(|(_, ps)| ps)
            .map(|p| p.primitives.len())
            .sum();
        assert_eq!(primitives, 50, "20 drinking x 2 versions + 10 pouring");
        let jobs: usize = before.iter().map(|(c, _)| c.robot_jobs.len()).sum();
        assert_eq!(
            jobs,
            7 + 4,
            "7 executions and 4 recordings; the erased patient's job is gone"
        );

        // The command, as an operator runs it.
        let db = TestDatabase::create().await;
        let report = migrate(MigrateArgs {
            from: dir.path().into(),
            to: db.service_url(),
            owner_url: Some(db.owner_url()),
            clinics: Vec::new(),
            operators: true,
        })
        .await
        .expect("migrates");
        assert_eq!(report.clinics, 3);
        assert_eq!(report.patients, 20);
        assert_eq!(report.primitives, 50);
        assert_eq!(report.demonstrations, 30);
        assert_eq!(
            report.executions,
            10 + 4,
            "4 finished robot executions among them"
        );
        assert_eq!(report.robot_jobs, 11);
        assert_eq!(report.keys, 6);
        assert_eq!(report.admin_keys, 1);

        // Every record, read back independently of the command's own check.
        let pg = PostgresStorage::open(db.config(&dir.path().join("export")))
            .await
            .unwrap();
        for (records, ps) in &before {
            let copied = pg.read_clinic(records.clinic.id).await.unwrap();
            assert_eq!(copied.clinic, records.clinic);
            assert_eq!(copied.keys, records.keys);
            assert_eq!(copied.patients, records.patients);
            assert_eq!(copied.robot_jobs, records.robot_jobs);
            assert_eq!(copied.activities.len(), 2);
            assert_eq!(copied.activities, records.activities);
            assert_eq!(copied.audit.len(), records.audit.len());
            for (a, b) in copied.audit.iter().zip(&records.audit) {
                assert_eq!(
                    (
                        &a.at,
                        &a.actor,
                        &a.role,
                        &a.action,
                        &a.resource,
                        &a.request_id,
                        &a.detail
                    ),
                    (
                        &b.at,
                        &b.actor,
                        &b.role,
                        &b.action,
                        &b.resource,
                        &b.request_id,
                        &b.detail
                    )
                );
            }
            for (p, original) in records.patients.iter().zip(ps) {
                let after = pg.read_patient(records.clinic.id, p.id).await.unwrap();
                assert_eq!(after.primitives.len(), original.primitives.len());
                for (x, y) in after.primitives.iter().zip(&original.primitives) {
                    assert_eq!(x, y, "primitive {}", y.stored.primitive_id);
                }
                assert_eq!(after.demonstrations, original.demonstrations);
                assert_eq!(after.executions, original.executions);
            }
        }
        let operators_after = pg.read_operators().await.unwrap();
        assert_eq!(operators_after.admin_keys, operators_before.admin_keys);
        assert_eq!(operators_after.audit.len(), operators_before.audit.len());

        // Through the storage trait, as the service sees them: the same current models,
        // the same keys (revoked stays revoked), nothing of the erased patients.
        for ((clinic, patient, task), model) in &current {
            let m = pg
                .current_model(TaskRef::new(*clinic, *patient, task))
                .await
                .unwrap();
            assert_eq!(*m, *model, "{patient}/{task}");
        }
        for ((clinic, robot), jobs) in &work {
            let after = pg.robot_work(*clinic, robot).await.unwrap();
            assert_eq!(&after, jobs, "work of {robot} in clinic {clinic}");
        }
        for (clinic, id, hash) in &key_hashes {
            let k = pg.find_clinic_key(*clinic, id).await.unwrap().unwrap();
            assert_eq!(&k.hash, hash);
            assert_eq!(k.record.revoked_at.is_some(), id.ends_with("-1"));
        }
        for (records, _) in &before {
            assert_eq!(
                pg.list_patients(records.clinic.id).await.unwrap().len(),
                records.patients.len()
            );
        }

        // Copying again is refused, and leaves what is there.
        let again = migrate(MigrateArgs {
            from: dir.path().into(),
            to: db.service_url(),
            owner_url: Some(db.owner_url()),
            clinics: vec![before[0].0.clinic.id],
            operators: false,
        })
        .await
        .unwrap_err();
        assert!(
            format!("{again:#}").contains("already has clinic"),
            "{again:#}"
        );
        assert_eq!(pg.list_clinics().await.unwrap().len(), 3);
        pg.close().await;
    }
}
