#!/usr/bin/env bash
# The architecture, as the dependency graph enforces it (README, "Layout"): the pure crates
# link no async runtime, database driver, web server or plotting library, and the bridge's
# binary, which runs on the robot's PC, none of the service's. Fails naming the crate and
# what it pulls in.
set -euo pipefail
cd "$(dirname "$0")/.."

status=0
# Crate, then the packages it must not depend on (normal dependencies, any depth).
check() {
    local crate=$1
    shift
    local tree found=()
    tree=$(cargo tree --offline -q -p "$crate" -e normal --prefix none 2>/dev/null ||
        cargo tree -q -p "$crate" -e normal --prefix none)
    for banned in "$@"; do
        if grep -qE "^$banned v" <<<"$tree"; then
            found+=("$banned")
        fi
    done
    if ((${#found[@]})); then
        echo "crate-deps: $crate depends on ${found[*]}" >&2
        cargo tree -q -p "$crate" -e normal -i "${found[0]}" >&2 || true
        status=1
    else
        echo "crate-deps: $crate is free of $*"
    fi
}

pure=(tokio sqlx sqlx-core axum hyper plotters reqwest)
check dmp-core "${pure[@]}"
check dmp-fri "${pure[@]}"
check dmp-wire "${pure[@]}"
check dmp-planning "${pure[@]}"
check dmp-plots tokio sqlx sqlx-core axum hyper reqwest
check dmp-rt tokio sqlx sqlx-core axum hyper plotters reqwest
check dmp-krc-sim tokio sqlx sqlx-core axum hyper plotters reqwest
check dmp-bridge sqlx sqlx-core axum plotters
exit $status
