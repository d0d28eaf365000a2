#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs a scene on N ranks.
#   scripts/run.sh                          # mpirun -n 2 dpd-par inputs/poiseuille.toml
#   scripts/run.sh -n 1 inputs/drag.toml --steps 2000
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
. scripts/mpi-env.sh
n=2
if [ "${1:-}" = "-n" ]; then n="$2"; shift 2; fi
scene="${1:-inputs/poiseuille.toml}"
[ $# -gt 0 ] && shift
exec mpirun -n "$n" target/release/dpd-par "$scene" "$@"
