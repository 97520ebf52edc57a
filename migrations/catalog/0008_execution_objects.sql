-- Where a live execution's objects were last reported to stand, by the clinician's app or a
-- perception process over HTTP: a JSON object of object name to {"position": [x, y, z],
-- "sequence": n} (NULL: no update yet). The bridge forwards each newer sequence to its loop.
ALTER TABLE robot_jobs ADD COLUMN objects TEXT;
