-- Marks a clinician sets while a recording runs, where one subtask ends and the next begins:
-- when the bridge reported that the recording began (RFC 3339, the service's clock; NULL
-- until then), and the marks as a JSON list of seconds from then (NULL: none). (The began_at
-- and marks columns of the SQLite catalog's robot_jobs.)
ALTER TABLE robot_jobs ADD COLUMN began_at text;
ALTER TABLE robot_jobs ADD COLUMN marks text;
GRANT UPDATE (began_at, marks) ON robot_jobs TO dmp_app;
