//! Copying a SQLite data directory into PostgreSQL (`dmp-planner migrate`): every clinic (or
//! the ones chosen), its keys, patients, audit log and robot jobs (executions on a named
//! robot, recordings), and every patient's demonstrations, primitives (all of them, not only
//! the current ones) and executions, with their ids, times and order. Key hashes are copied, so the keys handed out keep working.
//! The robots' link reports are not copied: they are the newest telemetry of a device, and the
//! bridges send them again within a second ([`crate::service::robot_link`]).
//!
//! A clinic is copied in one transaction: it lands whole or not at all, and a clinic already
//! in the target is refused rather than merged. After each clinic commits, it is read back
//! and compared with the source field by field; any difference fails the command. Audit rows
//! keep their content and order but are numbered by the target.
//!
//! Copy from a stopped service, or from a restored backup: the source must not change while
//! it is read.

use super::postgres::records::{write_clinic, write_patient};
use super::postgres::PostgresStorage;
use super::records::ClinicRecords;
use super::sqlite::records::DataDir;
use super::{AuditEntry, PatientRef, Result, StorageError};
use uuid::Uuid;

/// What to copy.
#[derive(Debug, Clone, Default)]
pub struct Selection {
    /// Only these clinics (`None`: all of them).
    pub clinics: Option<Vec<Uuid>>,
    /// Also the deployment's admin keys and the operators' audit log: for a whole deployment
    /// moving, not for one clinic joining a hosted one (its operators would become the
    /// host's).
    pub operators: bool,
}

/// What was copied (and verified).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Report {
    pub clinics: usize,
    pub keys: usize,
    pub patients: usize,
    pub demonstrations: usize,
    pub primitives: usize,
    pub executions: usize,
    pub robot_jobs: usize,
    pub audit_rows: usize,
    pub admin_keys: usize,
    pub parameter_bytes: u64,
}

/// Audit rows are equal but for the number the target gave them.
fn same_audit(a: &[AuditEntry], b: &[AuditEntry]) -> bool {
    let renumbered = |e: &AuditEntry| AuditEntry {
        seq: 0,
        ..e.clone()
    };
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| renumbered(x) == renumbered(y))
}

fn mismatch(what: String) -> StorageError {
    StorageError::Internal(format!("verification failed after copying: {what} differs"))
}

/// Copy `selection` of `source` into `target`, calling `progress` after each clinic.
pub async fn copy(
    source: &DataDir,
    target: &PostgresStorage,
    selection: &Selection,
    mut progress: impl FnMut(&ClinicRecords),
) -> Result<Report> {
    let mut report = Report::default();
    let clinics = source.clinics().await?;
    if let Some(wanted) = &selection.clinics {
        if let Some(missing) = wanted.iter().find(|w| !clinics.iter().any(|c| c.id == **w)) {
            return Err(StorageError::Internal(format!(
                "clinic {missing} is not in the source data directory"
            )));
        }
    }
    if selection.operators {
        let operators = source.operators().await?;
        target.write_operators(&operators).await?;
        report.admin_keys = operators.admin_keys.len();
        report.audit_rows += operators.audit.len();
    }
    for clinic in &clinics {
        if let Some(wanted) = &selection.clinics {
            if !wanted.contains(&clinic.id) {
                continue;
            }
        }
        let records = source.clinic(clinic).await?;
        copy_clinic(source, target, &records, &mut report).await?;
        progress(&records);
    }
    Ok(report)
}

async fn copy_clinic(
    source: &DataDir,
    target: &PostgresStorage,
    records: &ClinicRecords,
    report: &mut Report,
) -> Result<()> {
    let id = records.clinic.id;
    let mut tx = target.begin_clinic_write(id).await?;
    write_clinic(&mut tx, records).await?;
    for p in &records.patients {
        let patient = source.patient(id, p.id).await?;
        write_patient(&mut tx, PatientRef::new(id, p.id), &patient).await?;
    }
    tx.commit().await?;

    // Read everything back and compare.
    let copied = target.read_clinic(id).await?;
    if copied.clinic != records.clinic {
        return Err(mismatch(format!("clinic {id}")));
    }
    if copied.keys != records.keys {
        return Err(mismatch(format!("the keys of clinic {id}")));
    }
    if copied.patients != records.patients {
        return Err(mismatch(format!("the patient list of clinic {id}")));
    }
    if copied.activities != records.activities {
        return Err(mismatch(format!("the activities of clinic {id}")));
    }
    if copied.robot_jobs != records.robot_jobs {
        return Err(mismatch(format!("the robot jobs of clinic {id}")));
    }
    if !same_audit(&copied.audit, &records.audit) {
        return Err(mismatch(format!("the audit log of clinic {id}")));
    }
    for p in &records.patients {
        let original = source.patient(id, p.id).await?;
        if target.read_patient(id, p.id).await? != original {
            return Err(mismatch(format!("patient {} of clinic {id}", p.id)));
        }
        report.demonstrations += original.demonstrations.len();
        report.primitives += original.primitives.len();
        report.executions += original.executions.len();
        report.parameter_bytes += original.parameter_bytes();
    }
    report.clinics += 1;
    report.keys += records.keys.len();
    report.patients += records.patients.len();
    report.robot_jobs += records.robot_jobs.len();
    report.audit_rows += records.audit.len();
    Ok(())
}
