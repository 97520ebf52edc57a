#!/usr/bin/env bash
# What the cost limits bound, measured (the README's "Cost limits"): one CSV upload near the
# 16 MiB body limit (one trial of 180,000 samples at 1 kHz) and one Cartesian plan with joint
# setpoints (inverse kinematics of every sample), each timed with curl on a service with the
# default limits and on one whose limits are raised out of the way.
#
#   .ci/cost-limits.sh                                  # the release build (built if missing)
#   DMP_BIN=target/debug/dmp-planner .ci/cost-limits.sh
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${DMP_BIN:-$root/target/release/dmp-planner}
[[ -x "$bin" ]] || (cd "$root" && cargo build --release --quiet --bin dmp-planner)
work=$(mktemp -d)
pid=
trap '[[ -n "$pid" ]] && kill "$pid" 2>/dev/null; wait 2>/dev/null; rm -rf "$work"' EXIT

python3 - "$work/long.csv" <<'PY'
import math, sys
rest = [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0]
with open(sys.argv[1], "w") as f:
    f.write("t,j1,j2,j3,j4,j5,j6,j7\n")
    for k in range(180_000):
        t = k / 1000
        row = [r + 0.4 * math.sin(2 * math.pi * (0.05 + 0.01 * j) * t) for j, r in enumerate(rest)]
        f.write("%.3f,%s\n" % (t, ",".join("%.6f" % v for v in row)))
PY
echo "upload: $(wc -c <"$work/long.csv") bytes, 180,000 samples"

measure() {
    local label=$1
    shift
    local port
    port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
    local S=http://127.0.0.1:$port A="cost-admin-$(python3 -c 'import secrets; print(secrets.token_hex(24))')"
    DMP_LOG=warn "$bin" serve --bind "127.0.0.1:$port" --data-dir "$work/data-$label" --admin-key "$A" "$@" >"$work/$label.log" 2>&1 &
    pid=$!
    for _ in $(seq 1 100); do curl -fs "$S/readyz" >/dev/null 2>&1 && break; sleep 0.1; done
    local C K P
    C=$(curl -fsS -X POST "$S/v1/clinics" -H "Authorization: Bearer $A" -H 'content-type: application/json' -d '{"name":"cost"}' | jq -r .id)
    K=$(curl -fsS -X POST "$S/v1/clinics/$C/keys" -H "Authorization: Bearer $A" -H 'content-type: application/json' -d '{"role":"clinician"}' | jq -r .key)
    P=$(curl -fsS -X POST "$S/v1/patients" -H "Authorization: Bearer $K" | jq -r .id)
    local T=$S/v1/patients/$P/tasks/long
    local up
    up=$(curl -sS -o "$work/up.json" -w '%{http_code} %{time_total}' -X POST "$T/demonstrations?boundaries=90&keep_poor_fit=true" \
        -H "Authorization: Bearer $K" -H 'content-type: text/csv' --data-binary @"$work/long.csv")
    local learned
    learned=$(jq -r '[.subtasks[]?.samples] | add // .code' "$work/up.json")
    local plan
    plan=$(curl -sS -o /dev/null -w '%{http_code} %{time_total} %{size_download}' \
        "$T/plan?space=cartesian&joint_setpoints=true&start_joints=0,0.3,0,-1.2,0,0.6,0&duration=200&dt=0.01" \
        -H "Authorization: Bearer $K" -H 'accept: application/octet-stream')
    printf '%-10s upload: HTTP %s s, learned on %s samples | 20,000-sample IK plan: HTTP %s bytes\n' \
        "$label" "$up" "$learned" "$plan"
    kill "$pid"
    wait "$pid" 2>/dev/null || true
    pid=
}

measure limited
measure unlimited --cost-limit clinician.learn_samples=1000000,clinician.ik_plan_samples=1000000
