-- Every audit row carries its link in its log's hash chain (src/storage/audit_chain.rs):
-- hash = SHA-256(the previous row's hash || the row's fields), the first row of a log chained
-- to 32 zero bytes. Here the database computes it, in a trigger that every INSERT passes
-- through, whoever sends it: the operators' log is one chain, each clinic's log another.
--
-- The field encoding is the one src/storage/audit_chain.rs computes for the SQLite backend
-- (and `audit verify` checks on both): per text field, byte 0 for NULL, or byte 1, the UTF-8
-- length as 8 bytes big-endian, and the bytes; at, actor, role, action, resource, request_id,
-- detail, in that order. seq is not hashed, so a log copied from SQLite keeps its hashes.

ALTER TABLE operator_audit ADD COLUMN hash bytea;
ALTER TABLE audit ADD COLUMN hash bytea;

CREATE FUNCTION audit_field(v text) RETURNS bytea
    LANGUAGE sql IMMUTABLE PARALLEL SAFE
    AS $$ SELECT CASE WHEN v IS NULL THEN '\x00'::bytea
                 ELSE '\x01'::bytea || int8send(octet_length(convert_to(v, 'UTF8'))::bigint)
                      || convert_to(v, 'UTF8') END $$;

CREATE FUNCTION audit_link(prev bytea, at text, actor text, role text, action text,
                           resource text, request_id text, detail text) RETURNS bytea
    LANGUAGE sql IMMUTABLE PARALLEL SAFE
    AS $$ SELECT sha256(COALESCE(prev, '\x0000000000000000000000000000000000000000000000000000000000000000'::bytea)
                        || audit_field(at) || audit_field(actor) || audit_field(role)
                        || audit_field(action) || audit_field(resource)
                        || audit_field(request_id) || audit_field(detail)) $$;

-- Appends chain in the order they take a lock on their log (held to the end of the
-- transaction), and take their seq under it: seq order is chain order, whatever number the
-- row was given when it was formed. A row's hash and seq are always the trigger's own (an
-- INSERT naming them, OVERRIDING SYSTEM VALUE or not, cannot replace or forge one).
CREATE FUNCTION chain_audit() RETURNS trigger
    LANGUAGE plpgsql
    AS $$
DECLARE
    prev bytea;
BEGIN
    IF TG_TABLE_NAME = 'audit' THEN
        PERFORM pg_advisory_xact_lock(hashtextextended('dmp-planner audit ' || NEW.clinic_id::text, 0));
        SELECT a.hash INTO prev FROM audit a WHERE a.clinic_id = NEW.clinic_id
            ORDER BY a.seq DESC LIMIT 1;
        NEW.seq := nextval(pg_get_serial_sequence('audit', 'seq'));
    ELSE
        PERFORM pg_advisory_xact_lock(hashtextextended('dmp-planner operator audit', 0));
        SELECT a.hash INTO prev FROM operator_audit a ORDER BY a.seq DESC LIMIT 1;
        NEW.seq := nextval(pg_get_serial_sequence('operator_audit', 'seq'));
    END IF;
    NEW.hash := audit_link(prev, NEW.at, NEW.actor, NEW.role, NEW.action, NEW.resource,
                           NEW.request_id, NEW.detail);
    RETURN NEW;
END
$$;

-- The rows written before this migration, chained in order. The update triggers are off for
-- this one statement per row; the forced row security needs each clinic set in turn.
ALTER TABLE operator_audit DISABLE TRIGGER operator_audit_append_only;
ALTER TABLE audit DISABLE TRIGGER audit_append_only;
DO $$
DECLARE
    c uuid;
    r record;
    prev bytea;
BEGIN
    prev := NULL;
    FOR r IN SELECT * FROM operator_audit ORDER BY seq LOOP
        prev := audit_link(prev, r.at, r.actor, r.role, r.action, r.resource, r.request_id, r.detail);
        UPDATE operator_audit SET hash = prev WHERE seq = r.seq;
    END LOOP;
    FOR c IN SELECT id FROM clinics ORDER BY id LOOP
        PERFORM set_config('app.clinic', c::text, true);
        prev := NULL;
        FOR r IN SELECT * FROM audit WHERE clinic_id = c ORDER BY seq LOOP
            prev := audit_link(prev, r.at, r.actor, r.role, r.action, r.resource, r.request_id, r.detail);
            UPDATE audit SET hash = prev WHERE clinic_id = c AND seq = r.seq;
        END LOOP;
    END LOOP;
    PERFORM set_config('app.clinic', '', true);
END
$$;
ALTER TABLE operator_audit ENABLE TRIGGER operator_audit_append_only;
ALTER TABLE audit ENABLE TRIGGER audit_append_only;

CREATE TRIGGER operator_audit_chain BEFORE INSERT ON operator_audit
    FOR EACH ROW EXECUTE FUNCTION chain_audit();
CREATE TRIGGER audit_chain BEFORE INSERT ON audit
    FOR EACH ROW EXECUTE FUNCTION chain_audit();

GRANT EXECUTE ON FUNCTION audit_field(text), audit_link(bytea, text, text, text, text, text, text, text),
    chain_audit() TO dmp_app;
DO $$
BEGIN
    EXECUTE format('GRANT USAGE ON SEQUENCE %s, %s TO dmp_app',
                   pg_get_serial_sequence('audit', 'seq'),
                   pg_get_serial_sequence('operator_audit', 'seq'));
END
$$;
