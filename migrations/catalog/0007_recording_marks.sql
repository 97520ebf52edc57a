-- Marks a clinician sets while a recording runs, where one subtask ends and the next begins:
-- when the bridge reported that the recording began (RFC 3339, the service's clock; NULL
-- until then), and the marks as a JSON list of seconds from then (NULL: none).
ALTER TABLE robot_jobs ADD COLUMN began_at TEXT;
ALTER TABLE robot_jobs ADD COLUMN marks TEXT;
