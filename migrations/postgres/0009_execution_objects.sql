-- Where a live execution's objects were last reported to stand, by the clinician's app or a
-- perception process over HTTP: a JSON object of object name to {"position": [x, y, z],
-- "sequence": n} (NULL: no update yet). (The objects column of the SQLite catalog's
-- robot_jobs.)
ALTER TABLE robot_jobs ADD COLUMN objects text;
GRANT UPDATE (objects) ON robot_jobs TO dmp_app;
