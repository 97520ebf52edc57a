#!/usr/bin/env bash
# The README's walkthrough, run as written against a real service: a fresh data directory, the
# admin key the first start prints, then every command of the README's parts marked
# "examples/walkthrough.sh" (a test, tests/readme.rs, checks that they are these lines), from
# the clinic and its keys to recording and executing on the simulated KRC, twice, and the
# patient's erasure last. Any answer other than 2xx stops it (curl is --fail-with-body here).
#
#   examples/walkthrough.sh                                  # the release build (built if missing)
#   DMP_BIN=target/debug/dmp-planner examples/walkthrough.sh   # what .ci/run does
#
# Needs curl, jq and python3 (to find free ports). The figures, plans and the export land in
# target/walkthrough/ to be looked at; the service's, bridge's and simulator's logs too.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

bin=${DMP_BIN:-target/release/dmp-planner}
case "$bin" in /*) ;; *) bin="$root/$bin" ;; esac
if [[ ! -x "$bin" ]]; then
    cargo build --release --quiet --bin dmp-planner
fi
for tool in curl jq python3; do
    command -v "$tool" >/dev/null || { echo "walkthrough: $tool is needed" >&2; exit 1; }
done

out="$root/target/walkthrough"
rm -rf "$out"
mkdir -p "$out"
cd "$out"
EX="$root/examples"

free_port() {
    python3 -c "import socket; s=socket.socket(socket.AF_INET, socket.SOCK_$1); s.bind(('127.0.0.1', 0)); print(s.getsockname()[1])"
}
port=$(free_port STREAM)
S=http://127.0.0.1:$port

# The commands as the README writes them: `dmp-planner` is the binary (on PATH, so that a
# process started in the background is the binary itself), curl fails on errors.
mkdir -p "$out/bin"
ln -s "$bin" "$out/bin/dmp-planner"
export PATH="$out/bin:$PATH"
curl() { command curl --fail-with-body --silent --show-error "$@"; }

pids=()
cleanup() {
    local status=$?
    for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
    for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
    if ((status != 0)); then
        echo "walkthrough failed (exit $status); logs in $out:" >&2
        tail -n 20 "$out"/*.log >&2 || true
    fi
    exit "$status"
}
trap cleanup EXIT
step() { printf '\n== %s\n' "$*"; }

# The first start: no admin key configured, so one is generated and printed once.
dmp-planner serve --bind "127.0.0.1:$port" --data-dir "$out/data" >"$out/service.log" 2>"$out/service.err" &
pids+=($!)
for _ in $(seq 1 200); do
    command curl -fs "$S/readyz" >/dev/null 2>&1 && break
    sleep 0.1
done
A=$(grep -o 'dmpa_[0-9a-f]*' "$out/service.err")
step "the service at $S, its admin key printed once: ${A:0:12}..."

# >>> api
curl -s $S/healthz; curl -s $S/readyz; curl -s $S/metrics | grep -c '^http_requests_total'

# operators: a clinic and its keys (a key is shown once, only its hash is stored)
C=$(curl -s -X POST $S/v1/clinics -H "Authorization: Bearer $A" -H 'content-type: application/json' -d '{"name":"Clinic A"}' | jq -r .id)
K=$(curl -s -X POST $S/v1/clinics/$C/keys -H "Authorization: Bearer $A" -H 'content-type: application/json' -d '{"role":"clinician"}' | jq -r .key)
B=$(curl -s -X POST $S/v1/clinics/$C/keys -H "Authorization: Bearer $A" -H 'content-type: application/json' -d '{"role":"bridge"}' | jq -r .key)
curl -s $S/v1/clinics -H "Authorization: Bearer $A" | jq -c '.clinics[] | {id, name}'
# rotating a key: hand out a new one, then revoke the old one by its id
OLD=$(curl -s -X POST $S/v1/clinics/$C/keys -H "Authorization: Bearer $A" -H 'content-type: application/json' -d '{"role":"bridge","label":"old bridge"}' | jq -r .id)
curl -s -X DELETE $S/v1/clinics/$C/keys/$OLD -H "Authorization: Bearer $A"
curl -s $S/v1/clinics/$C/keys -H "Authorization: Bearer $A" | jq -c '.keys[] | {id, role, revoked_at}'
curl -s $S/v1/clinics/$C/audit -H "Authorization: Bearer $A" | jq -c '.entries[] | {seq, action, resource}'

# clinicians: a patient (the label is the clinic's pseudonym; the body may be empty)
P=$(curl -s -X POST $S/v1/patients -H "Authorization: Bearer $K" | jq -r .id)
curl -s $S/v1/patients -H "Authorization: Bearer $K" | jq -c '.patients[]'
T=$S/v1/patients/$P/tasks

# a demonstration as CSV (header t,j1..j7; a leading `trial` column for several trials;
# optional pose columns x,y,z,qw,qx,qy,qz); options as query parameters
curl -s -X POST "$T/drinking/demonstrations?boundaries=1.8" -H "Authorization: Bearer $K" \
     -H 'content-type: text/csv' --data-binary @$EX/trial.csv | jq -c '{task, parameter_bytes, subtasks: [.subtasks[] | {index, samples, bytes}]}'
# ... or as JSON (trials, boundaries, options, and for an activity "objects")
curl -s -X POST $T/drinking/demonstrations -H "Authorization: Bearer $K" \
     -H 'content-type: application/json' --data-binary @$EX/demo.json | jq -c '{demonstration_id, options: .options.settings}'
# ... or one trial as raw little-endian f32 rows of 7 joints, the time step in a header
curl -s -X POST "$T/eating/demonstrations?spaces=joint" -H "Authorization: Bearer $K" \
     -H 'content-type: application/octet-stream' -H 'x-time-step: 0.01' --data-binary @$EX/trial.f32 | jq -c '{task, parameter_bytes}'

curl -s $S/v1/patients/$P -H "Authorization: Bearer $K" | jq -c '{database_bytes, parameter_bytes, tasks: [.tasks[].task]}'
curl -s $T -H "Authorization: Bearer $K" | jq -c '.tasks[] | {task, subtasks}'
curl -s $T/drinking -H "Authorization: Bearer $K" | jq -c '.subtasks[] | {index, samples, kernels: [.dimensions[].kernels], nde_max: ([.dimensions[].nde_max] | max)}'
# learned again with the paper's method (the optimized layout and LWR)
curl -s -X POST $T/drinking/relearn -H "Authorization: Bearer $K" -H 'content-type: application/json' \
     -d '{"options":{"layout":"optimized","regression":"lwr"}}' | jq -c '{options: .options.settings | {layout, regression}, parameter_bytes}'

# plans (bridge or clinician): JSON by default, CSV or raw little-endian f32 by Accept
curl -s "$T/drinking/plan?start=0,0.3,0,-1.2,0,0.6,0&dt=0.01" -H "Authorization: Bearer $B" | jq -c '{space, dt, samples, names}'
curl -s "$T/drinking/plan?goal=0.1,0.3,0,-1.2,0,0.6,0&duration=5" -H "Authorization: Bearer $B" -H 'accept: text/csv' -o plan.csv
curl -s -D - "$T/drinking/plan?space=cartesian&start_joints=0,0.3,0,-1.2,0,0.6,0" -H "Authorization: Bearer $B" \
     -H 'accept: application/octet-stream' -o plan.f32 | grep -i '^x-'
curl -s -X POST $T/drinking/plan -H "Authorization: Bearer $B" -H 'content-type: application/json' \
     -d '{"start":[0,0.3,0,-1.2,0,0.6,0],"goals":[[0.6,0.7,-0.3,-0.6,0.4,0.2,0.5],null],"dt":0.004}' | jq -c '{samples, subtask_starts}'
# how an execution went, when it ran without the bridge's reports (listed and fetched like theirs)
E=$(curl -s -X POST $T/drinking/executions -H "Authorization: Bearer $B" -H 'content-type: application/json' \
     -d '{"outcome":"succeeded","notes":"drank without spilling"}' | jq -r .id)
curl -s $T/drinking/executions -H "Authorization: Bearer $B" | jq -c '.executions[] | {id, outcome}'
curl -s $T/drinking/executions/$E -H "Authorization: Bearer $B" | jq -c '{id, outcome, notes}'

curl -s "$S/v1/audit?limit=1000" -H "Authorization: Bearer $K" | jq -c '.entries[-3:][] | {seq, action, resource, hash}'
curl -s $S/v1/patients/$P/export -H "Authorization: Bearer $K" -o patient.db   # the SQLite file
# <<< api

# >>> figures
# demonstration (as learned: filtered, segmented, averaged) against the learned primitive
curl -s "$T/drinking/plots/reproduction.svg" -H "Authorization: Bearer $K" -o reproduction.svg
curl -s "$T/drinking/plots/error.svg?space=joint" -H "Authorization: Bearer $K" -o error.svg
curl -s "$T/drinking/plots/kernels.svg?dimension=j2&subtask=0" -H "Authorization: Bearer $K" -o kernels.svg
curl -s "$T/drinking/plots/fan.svg?size=5&spacing=0.1" -H "Authorization: Bearer $K" -o fan.svg
curl -s "$T/drinking/plots/plan.svg?goal=0.6,0.7,-0.3,-0.6,0.4,0.2,0.5&duration=4" -H "Authorization: Bearer $K" -o plan.svg
ls -l *.svg
# <<< figures

# >>> learn-job
# learned in the background: 202 and a job to poll for progress
JOB=$(curl -s -o /dev/null -D - -X POST "$T/pouring/demonstrations?regression=lwr" -H "Authorization: Bearer $K" \
     -H 'content-type: text/csv' -H 'prefer: respond-async' --data-binary @$EX/trial.csv | tr -d '\r' | sed -n 's/^location: //Ip')
until curl -s $S$JOB -H "Authorization: Bearer $K" | jq -e '.state != "running"' >/dev/null; do sleep 0.2; done
curl -s $S$JOB -H "Authorization: Bearer $K" | jq -c '{state, done, total}'
# <<< learn-job

# >>> activities
curl -s $S/v1/activities -H "Authorization: Bearer $K" | jq -c '.activities[] | {name, objects}'
curl -s -X PUT $S/v1/activities/wiping -H "Authorization: Bearer $K" -H 'content-type: application/json' \
     -d '{"subtasks":[{"name":"reach the sponge","goal":{"kind":"object","object":"sponge"}},{"name":"back","goal":{"kind":"fixed","place":"rest"}}]}' | jq -c '{name, objects}'
dmp-planner generate drinking --trials 5 -o drinking.json     # the service's upload format, with objects
curl -s -X POST $T/drinking/demonstrations -H "Authorization: Bearer $K" \
     -H 'content-type: application/json' --data-binary @drinking.json | jq -c '{subtasks: [.subtasks[] | .index], parameter_bytes}'
curl -s -X POST $T/drinking/plan -H "Authorization: Bearer $B" -H 'content-type: application/json' \
     -d '{"objects":{"glass":[0.5,-0.1,-0.24]},"start_joints":[0.45,-1.6,0.4,1.6,0.6,1.25,-0.35]}' | jq -c '{samples, generalisation: .activity.generalisation, distance_m: .selection.distance_m}'
curl -s "$T/drinking/plan?objects=glass:0.5,-0.1,-0.24" -H "Authorization: Bearer $B" | jq -c '{samples, moved: [.activity.subtasks[].moved]}'
curl -s -X POST $T/drinking/generalisation -H "Authorization: Bearer $K" | jq -c '{positions, succeeded, succeeded_stretched}'
# <<< activities

# Recording on the simulated KRC, then executing what was learned, twice: bridge and simulator
# started afresh each time, as after a restart of the robot's PC.
for run in 1 2; do
    step "robot, run $run of 2"
    U=127.0.0.1:$(free_port DGRAM)
    # >>> robot
    # the bridge for robot lwr-1 (polling the service), and a simulated KRC sending to it every
    # 2 ms: in MON it plays a guided reach back from 4 s, friStart puts it in CMD at 12 s
    dmp-planner krc-sim --write-demo guided.csv
    DMP_BRIDGE_KEY=$B dmp-planner bridge --service $S --robot lwr-1 --bind $U --poll-ms 100 >bridge.log 2>&1 &
    pids+=($!)
    dmp-planner krc-sim --remote $U --cycle-ms 2 --playback guided.csv --playback-after-ms 4000 --start-after-ms 12000 >krc-sim.log 2>&1 &
    pids+=($!)
    # record while the arm is guided, then stop: the bridge uploads the trial, which is learned
    R=$(curl -s -X POST $T/reaching/recordings -H "Authorization: Bearer $K" -H 'content-type: application/json' \
         -d '{"robot":"lwr-1","max_seconds":30}' | jq -r .id)
    until curl -s $T/reaching/recordings/$R -H "Authorization: Bearer $K" | jq -e '.state == "recording"' >/dev/null; do sleep 0.2; done
    sleep 8
    curl -s -X POST $T/reaching/recordings/$R/stop -H "Authorization: Bearer $K" | jq -c '{state, stop_requested}'
    until curl -s $T/reaching/recordings/$R -H "Authorization: Bearer $K" | jq -e '.state != "recording"' >/dev/null; do sleep 0.2; done
    curl -s $T/reaching/recordings/$R -H "Authorization: Bearer $K" | jq -c '{state, demonstration_id, reason, detail}'
    # execute it on the robot: queued, then streamed by the bridge once the KRC is in CMD
    X=$(curl -s -X POST $T/reaching/executions -H "Authorization: Bearer $K" -H 'content-type: application/json' \
         -d '{"robot":"lwr-1","goal":[0.5,0.7,-0.2,-0.7,0.3,0.3,0.4]}' | jq -r .id)
    until curl -s $T/reaching/executions/$X -H "Authorization: Bearer $K" | jq -e '.state | IN("queued", "running") | not' >/dev/null; do sleep 0.2; done
    curl -s $T/reaching/executions/$X -H "Authorization: Bearer $K" | jq -c '{state, progress, tracking_error_max, missed_cycles, reason}'
    curl -s $T/reaching/executions/$X/tracking.svg -H "Authorization: Bearer $K" -o tracking.svg
    # <<< robot
    [[ $(curl -s $T/reaching/executions/$X -H "Authorization: Bearer $K" | jq -r .state) == succeeded ]]
    kill -TERM "${pids[@]:1}"
    wait "${pids[@]:1}" || true
    pids=("${pids[0]}")
done

# >>> audit
# every audit log's hash chain, on the data directory (--database-url for PostgreSQL)
dmp-planner audit verify --data-dir "$out/data"
# erasure: the patient's file and everything of it, last (the audit log keeps that it happened)
curl -s -X DELETE $S/v1/patients/$P -H "Authorization: Bearer $K"
curl -s $S/v1/patients/$P -H "Authorization: Bearer $K" || echo   # 404 unknown_patient now
# <<< audit
step "walkthrough done; its files are in $out"
