-- Every audit row carries its link in the log's hash chain (src/storage/audit_chain.rs):
-- SHA-256 of the previous row's hash and its own fields, computed by the service when it
-- appends the row. Rows written before this migration are chained once when the service
-- opens the catalog (the only UPDATE the triggers below allow: a missing hash set, nothing
-- else changed).
ALTER TABLE audit ADD COLUMN hash BLOB;

DROP TRIGGER audit_no_update;
CREATE TRIGGER audit_no_update BEFORE UPDATE ON audit
WHEN OLD.hash IS NOT NULL OR NEW.hash IS NULL
  OR NEW.seq IS NOT OLD.seq OR NEW.at IS NOT OLD.at OR NEW.actor IS NOT OLD.actor
  OR NEW.role IS NOT OLD.role OR NEW.action IS NOT OLD.action
  OR NEW.resource IS NOT OLD.resource OR NEW.request_id IS NOT OLD.request_id
  OR NEW.detail IS NOT OLD.detail
BEGIN SELECT RAISE(ABORT, 'audit log is append-only'); END;

-- An INSERT must carry a hash and the next number. INSERT OR REPLACE of an existing row
-- deletes it without firing audit_no_delete (SQLite fires delete triggers on REPLACE only with
-- recursive triggers on), so it is refused here, before the row is written.
CREATE TRIGGER audit_append_only BEFORE INSERT ON audit
WHEN NEW.hash IS NULL
  OR NEW.seq IS NOT COALESCE((SELECT MAX(seq) FROM audit), 0) + 1
BEGIN SELECT RAISE(ABORT, 'audit log is append-only: each row carries its hash and the next number'); END;
