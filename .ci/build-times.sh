#!/usr/bin/env bash
# Build times from a fresh clone, as the README states them: clones the commit checked out here
# (or $1) into a new temporary directory, so that nothing of target/ is reused, then times
#   1. .ci/run (which prints the time of each of its phases: `cargo test` there builds the
#      tests from nothing, as a fresh `cargo test` does),
#   2. cargo build --release (the binary `cargo run --release` starts), in the same clone.
# Crates already downloaded into ~/.cargo are reused (a clone on a new machine downloads them
# first), and so are the system packages and linters .ci/run installed before.
#
#   .ci/build-times.sh            # HEAD
#   .ci/build-times.sh 1a2b3c4    # another commit
#
# The machine matters: run it when nothing else compiles, and state the commit and machine
# with the figures.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
rev=$(git -C "$repo" rev-parse "${1:-HEAD}")
clone=$(mktemp -d /tmp/dmp-build-times.XXXXXX)
trap 'rm -rf "$clone"' EXIT
git clone --quiet --no-local "$repo" "$clone/dmp-planner"
cd "$clone/dmp-planner"
git checkout --quiet "$rev"
echo "commit $(git log -1 --format='%h %cs %s' | cut -c1-72)"
echo "machine $(nproc) cores, $(uname -sr), load average $(cut -d' ' -f1-3 /proc/loadavg) at the start"

t0=$SECONDS
.ci/run >"$clone/ci.log" 2>&1 || { tail -n 40 "$clone/ci.log"; echo ".ci/run failed" >&2; exit 1; }
ci=$((SECONDS - t0))
sed -n '/^\.ci\/run took/,$p' "$clone/ci.log"

t0=$SECONDS
cargo build --release --quiet
release=$((SECONDS - t0))

printf '\nfrom a fresh clone of %s:\n' "${rev:0:7}"
printf '  .ci/run                %4d s (%d min %d s)\n' $ci $((ci / 60)) $((ci % 60))
printf '  cargo build --release  %4d s (%d min %d s)\n' $release $((release / 60)) $((release % 60))
echo "load average $(cut -d' ' -f1-3 /proc/loadavg) at the end"
