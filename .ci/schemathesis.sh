#!/usr/bin/env bash
# Property-based contract test: schemathesis (PyPI) against the served /openapi.yaml.
# Starts the service on a temporary data directory, creates a clinic, keys, a patient with a
# learned task, and runs schemathesis with the operator key and with the clinician key.
# Checks: not_a_server_error, response_schema_conformance, and negative_data_rejection: of the
# requests generated to violate the schema (the default mode generates both kinds), each must
# be refused with a 4xx.
#
# With DMP_TEST_POSTGRES_URL (a PostgreSQL superuser's URL, as for the tests) the same run
# goes on at the same time on PostgreSQL: a scratch database owned by an ordinary role that
# applies the schema (`dmp-planner schema`), served by a login that is only a member of
# dmp_app (needs psql).
#
#   .ci/schemathesis.sh                 # builds and uses the debug binary
#   DMP_BIN=target/release/dmp-planner .ci/schemathesis.sh
#   ST_MAX_EXAMPLES=50 .ci/schemathesis.sh
#   ST_BACKENDS=postgres .ci/schemathesis.sh   # one backend (default: sqlite, and postgres
#                                              # when DMP_TEST_POSTGRES_URL is set)
set -euo pipefail
cd "$(dirname "$0")/.."

venv=${ST_VENV:-target/schemathesis-venv}
case "$venv" in /*) ;; *) venv="$(pwd)/$venv" ;; esac
if [ ! -x "$venv/bin/schemathesis" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check 'schemathesis>=4,<5'
fi

bin=${DMP_BIN:-}
if [ -z "$bin" ]; then
  cargo build --quiet --bin dmp-planner
  bin=target/debug/dmp-planner
fi

work=$(mktemp -d)
server=
pgdb=
cleanup() {
  if [ -n "$server" ]; then
    kill "$server" 2>/dev/null || true
    wait "$server" 2>/dev/null || true
  fi
  if [ -n "$pgdb" ]; then
    psql "$DMP_TEST_POSTGRES_URL" -qc "DROP DATABASE IF EXISTS $pgdb WITH (FORCE)" >/dev/null || true
  fi
  rm -rf "$work"
}
trap cleanup EXIT

# A scratch PostgreSQL database with the schema applied by its owner; sets pgurl to the
# service login's URL.
postgres_database() {
  command -v psql >/dev/null || { echo "schemathesis on PostgreSQL needs psql" >&2; exit 1; }
  local root=$DMP_TEST_POSTGRES_URL hostport
  hostport=$(python3 -c 'import sys, urllib.parse as u; p = u.urlsplit(sys.argv[1]); print(f"{p.hostname}:{p.port or 5432}")' "$root")
  pgdb="dmp_st_$(python3 -c 'import secrets; print(secrets.token_hex(8))')"
  psql "$root" -v ON_ERROR_STOP=1 -q >/dev/null <<SQL
SELECT pg_advisory_lock(727001);
DO \$\$ BEGIN
  IF NOT EXISTS (SELECT FROM pg_roles WHERE rolname = 'dmp_app') THEN CREATE ROLE dmp_app NOLOGIN; END IF;
  IF NOT EXISTS (SELECT FROM pg_roles WHERE rolname = 'dmp_st_owner') THEN CREATE ROLE dmp_st_owner LOGIN PASSWORD 'dmp-st-owner'; END IF;
  IF NOT EXISTS (SELECT FROM pg_roles WHERE rolname = 'dmp_st_service') THEN CREATE ROLE dmp_st_service LOGIN PASSWORD 'dmp-st-service' IN ROLE dmp_app; END IF;
END \$\$;
SELECT pg_advisory_unlock(727001);
SQL
  psql "$root" -v ON_ERROR_STOP=1 -qc "CREATE DATABASE $pgdb OWNER dmp_st_owner" >/dev/null
  "$bin" schema --database-owner-url "postgres://dmp_st_owner:dmp-st-owner@$hostport/$pgdb"
  pgurl="postgres://dmp_st_service:dmp-st-service@$hostport/$pgdb"
}

# The whole run against one backend: `fuzz <name> [serve options]`; a failed check makes it
# return 1 (the set-up failing ends it at once).
fuzz() {
local backend=$1; shift
local work="$work/$backend"
mkdir -p "$work"
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
base="http://127.0.0.1:$port"
admin="st-admin-$(python3 -c 'import secrets; print(secrets.token_hex(24))')"
rm -rf "$work/data"

"$bin" serve --bind "127.0.0.1:$port" --data-dir "$work/data" --admin-key "$admin" "$@" >"$work/server.log" 2>&1 &
server=$!

for _ in $(seq 1 100); do
  curl -fsS "$base/readyz" >/dev/null 2>&1 && break
  sleep 0.1
done
curl -fsS "$base/readyz" >/dev/null

json() { python3 -c "import json,sys; print(json.load(sys.stdin)$1)"; }
clinic=$(curl -fsS -X POST "$base/v1/clinics" -H "Authorization: Bearer $admin" \
  -H 'content-type: application/json' -d '{"name":"schemathesis"}' | json "['id']")
clinician=$(curl -fsS -X POST "$base/v1/clinics/$clinic/keys" -H "Authorization: Bearer $admin" \
  -H 'content-type: application/json' -d '{"role":"clinician"}' | json "['key']")
patient=$(curl -fsS -X POST "$base/v1/patients" -H "Authorization: Bearer $clinician" | json "['id']")
python3 - "$work/demo.json" <<'PY'
import json, math, sys
t = [k / 100 for k in range(301)]
def blend(s):
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10 - 15 * s + 6 * s * s)
q0 = [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0]
q1 = [0.6, 0.7, -0.3, -0.6, 0.4, 0.2, 0.5]
joints = [[a + blend(x / 3) * (b - a) for a, b in zip(q0, q1)] for x in t]
json.dump({"trials": [{"t": t, "joints": joints}]}, open(sys.argv[1], "w"))
PY
curl -fsS -X POST "$base/v1/patients/$patient/tasks/drinking/demonstrations" \
  -H "Authorization: Bearer $clinician" -H 'content-type: application/json' \
  --data-binary @"$work/demo.json" >/dev/null

# Path parameters point at the real clinic, patient and task (generated ones are all 404).
cat >"$work/schemathesis.toml" <<TOML
[parameters]
"path.clinic_id" = "$clinic"
"path.patient_id" = "$patient"
"path.task" = "drinking"
TOML

run() {
  local key=$1; shift
  # From the work directory, so schemathesis' own cache stays out of the tree.
  (cd "$work" && "$venv/bin/schemathesis" --config-file "$work/schemathesis.toml" run "$base/openapi.yaml" \
    --url "$base" \
    -H "Authorization: Bearer $key" \
    --checks not_a_server_error,response_schema_conformance,negative_data_rejection \
    --max-examples "${ST_MAX_EXAMPLES:-25}" \
    --workers 1 \
    --no-color \
    --generation-database none \
    --seed "${ST_SEED:-2026}" \
    "$@")
}

local failed=0
echo "== schemathesis ($backend): operator key"
run "$admin" --include-tag operators || failed=1
echo "== schemathesis ($backend): clinician key"
run "$clinician" --exclude-tag operators --exclude-operation-id erasePatient || failed=1
echo "== schemathesis ($backend): clinician key, erasure last"
run "$clinician" --include-operation-id erasePatient || failed=1
if [ $failed -ne 0 ]; then
  echo "--- server log ($backend, tail)"
  tail -n 50 "$work/server.log"
fi
kill "$server" 2>/dev/null || true
wait "$server" 2>/dev/null || true
server=
return $failed
}

# The backends are fuzzed side by side (each its own server, data and log, printed in order
# afterwards): schemathesis and the service each keep about one core busy.
backends=$(echo "${ST_BACKENDS:-sqlite${DMP_TEST_POSTGRES_URL:+,postgres}}" | tr ',' ' ')
pids=()
for backend in $backends; do
  case $backend in
    sqlite) ;;
    postgres) postgres_database ;;
    *) echo "ST_BACKENDS: unknown backend $backend (sqlite, postgres)" >&2; exit 2 ;;
  esac
  (
    trap 'kill "$server" 2>/dev/null || true' EXIT
    case $backend in
      sqlite) fuzz sqlite ;;
      postgres) fuzz postgres --database-url "$pgurl" --no-migrate ;;
    esac
  ) >"$work/$backend.log" 2>&1 &
  pids+=($!)
done
status=0
i=0
for backend in $backends; do
  wait "${pids[$i]}" || status=1
  cat "$work/$backend.log"
  i=$((i + 1))
done
exit $status
