//! Where the batched read audit ([`crate::storage::read_audit`]) writes on SQLite: a batch of
//! one clinic (its runs of reads, one row each) goes into that clinic's catalog in one
//! transaction, as one INSERT.

use super::audit;
use super::catalogs::Catalogs;
pub use crate::storage::read_audit::ReadAudit;
use crate::storage::read_audit::{ReadRun, ReadSink};
use crate::storage::Result;
use async_trait::async_trait;
use uuid::Uuid;

#[async_trait]
impl ReadSink for Catalogs {
    async fn write(&self, clinic: Uuid, runs: &[ReadRun]) -> Result<()> {
        let db = self.get(clinic).await?;
        let mut tx = db.begin_write().await?;
        audit::append_reads(&mut tx.tx, runs).await?;
        tx.commit().await
    }
}
