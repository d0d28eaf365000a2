#!/usr/bin/env bash
# The whole test suite: installs what is missing, builds, runs unit and integration tests
# (the integration tests run the real binary under mpirun on 1-4 ranks).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
. scripts/mpi-env.sh
cargo test --release -- --test-threads=2 "$@"
