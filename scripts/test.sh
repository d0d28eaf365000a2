#!/usr/bin/env bash
# The whole test suite: installs what is missing, builds, runs unit and integration tests
# (the integration tests run the real binary under mpirun on 1-4 ranks).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
. scripts/mpi-env.sh
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
status=0
cargo test --release -- --test-threads=2 "$@" 2>&1 | tee "$log" || status=$?
passed="$(awk '/^test result:/ { for (i = 1; i <= NF; i++) if ($i ~ /^passed;?$/) s += $(i-1) } END { print s + 0 }' "$log")"
failed="$(awk '/^test result:/ { for (i = 1; i <= NF; i++) if ($i ~ /^failed;?$/) s += $(i-1) } END { print s + 0 }' "$log")"
echo "tests: $passed passed, $failed failed"
exit "$status"
