#!/usr/bin/env bash
# Physics validation against Pan et al., PRE 78, 046706 (2008), Table II, fluid 6:
#   <kBT> within 1 % of 1; D = 0.299 and mu = 0.848 within 3 %; drag balances the body force.
# Runs the full scenes in inputs/ on 2 ranks (about 5 minutes on 2 cores) and prints each
# number with its standard error and the wall time it cost. Exit status 1 if a check fails.
#   scripts/validate.sh [ranks]
# The checks, from each run's /results, are scripts/dpdpar_analysis/validate.py.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
. scripts/mpi-env.sh
. scripts/pyenv.sh
n="${1:-2}"
out="${OUT:-results/validate}"
mkdir -p "$out"
run() { # scene -> OUT/<name>.h5 and .log
    local scene="$1" name; name="$(basename "$scene" .toml)"
    mpirun -n "$n" target/release/dpd-par "$scene" --output "$out/$name.h5" 2>/dev/null < /dev/null > "$out/$name.log"
}
run inputs/equilibrium.toml
run inputs/poiseuille.toml
run inputs/drag.toml
fail=0
analysis validate --out "$out" || fail=1
grep "^performance" "$out"/*.log | sed 's/^/  /'
exit "$fail"
