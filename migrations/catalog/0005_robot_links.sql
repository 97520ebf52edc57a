-- The newest state of each robot's FRI link, as the robot's bridge last reported it (JSON: the
-- link's state and quality, the controller it answers, its counters), and when. Telemetry of
-- a device, not patient data: replaced by every report and not audited.
CREATE TABLE robot_links (
    robot       TEXT PRIMARY KEY NOT NULL,
    report      TEXT NOT NULL,
    reported_at TEXT NOT NULL
);
