-- The newest state of each robot's FRI link, as the robot's bridge last reported it (the
-- robot_links table of the SQLite clinic catalog, keyed by clinic first). Telemetry of a
-- device, not patient data: replaced by every report and not audited.

CREATE TABLE robot_links (
    clinic_id   uuid NOT NULL REFERENCES clinics (id),
    robot       text COLLATE "C" NOT NULL,
    -- JSON text: state, quality, the controller answered, counters
    report      text NOT NULL,
    reported_at text NOT NULL,
    PRIMARY KEY (clinic_id, robot)
);

ALTER TABLE robot_links ENABLE ROW LEVEL SECURITY;
ALTER TABLE robot_links FORCE ROW LEVEL SECURITY;
CREATE POLICY clinic_isolation ON robot_links USING (clinic_id = app_clinic())
    WITH CHECK (clinic_id = app_clinic());

REVOKE ALL ON robot_links FROM PUBLIC;
GRANT SELECT, INSERT ON robot_links TO dmp_app;
-- a report replaces the previous one in place
GRANT UPDATE (report, reported_at) ON robot_links TO dmp_app;
