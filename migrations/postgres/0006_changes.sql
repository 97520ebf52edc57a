-- What replicas cache (verified keys, the current model of each task) is dropped when it
-- changes, on every replica: these triggers notify channel dmp_changes, whoever makes the
-- change (a replica, `dmp-planner migrate`, an operator's own SQL), and each replica's
-- listener drops what the payload names (src/storage/postgres/changes.rs). The payload is
-- '<token> <what>': the token is the writing replica's app.change ('-' when none is set), by
-- which it knows when every replica has acknowledged. Notifications are sent on commit only.
--
-- (Since these start-up checks, the service refuses to serve through a login that owns the
-- tables, so the single-role set-up 0001 mentions is no longer served.)

CREATE FUNCTION notify_change() RETURNS trigger
    LANGUAGE plpgsql
    AS $$
DECLARE
    token text := COALESCE(NULLIF(current_setting('app.change', true), ''), '-');
BEGIN
    IF TG_TABLE_NAME = 'keys' THEN
        PERFORM pg_notify('dmp_changes', format('%s key %s %s', token, OLD.clinic_id, OLD.id));
    ELSIF TG_TABLE_NAME = 'admin_keys' THEN
        PERFORM pg_notify('dmp_changes', format('%s admin %s', token, OLD.id));
    ELSIF TG_TABLE_NAME = 'primitives' THEN
        PERFORM pg_notify('dmp_changes',
            format('%s model %s %s %s', token, NEW.clinic_id, NEW.patient_id, NEW.task));
    ELSIF TG_TABLE_NAME = 'patients' THEN
        PERFORM pg_notify('dmp_changes', format('%s patient %s %s', token, OLD.clinic_id, OLD.id));
    END IF;
    RETURN NULL;
END
$$;

-- A key stops being valid by an UPDATE of revoked_at (or a DELETE, by hand).
CREATE TRIGGER keys_changed AFTER UPDATE OR DELETE ON keys
    FOR EACH ROW EXECUTE FUNCTION notify_change();
CREATE TRIGGER admin_keys_changed AFTER UPDATE OR DELETE ON admin_keys
    FOR EACH ROW EXECUTE FUNCTION notify_change();
-- A new primitive is a task's new current model (primitives are never updated, and go with
-- their patient, whose own notification covers them).
CREATE TRIGGER primitives_changed AFTER INSERT ON primitives
    FOR EACH ROW EXECUTE FUNCTION notify_change();
CREATE TRIGGER patients_changed AFTER DELETE ON patients
    FOR EACH ROW EXECUTE FUNCTION notify_change();

-- The lookup table of a task (the newest primitive of each demonstration) without a scan of
-- the patient's primitives per demonstration, however many a clinic holds.
CREATE INDEX primitives_demonstration ON primitives (clinic_id, patient_id, demonstration_id, seq);
