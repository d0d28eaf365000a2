#!/usr/bin/env bash
# Lowe-Andersen stability: <kBT> against Gamma*dt (Gamma varied at dt = 0.01) and against dt
# at fixed Gamma (fluid 1, Gamma = 10, and fluid 5, Gamma = 150), a = 25, n = 3, 8^3 box.
# Writes OUT/la-stability.md. The points and the table (from each run's /results) are
# scripts/dpdpar_analysis/la_stability.py.
#   scripts/la_stability.sh            # about 1 min on 2 cores (56 s on 2026-12-15)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
. scripts/mpi-env.sh
. scripts/pyenv.sh
out="${OUT:-results/la-stability}"
mkdir -p "$out"
scene="$out/scene.toml"
cat > "$scene" <<'TOML'
[box]
length = [8, 8, 8]
[fluid]
density = 3.0
a = 25.0
[thermostat]
kind = "lowe-andersen"
rate = 10.0
[run]
dt = 0.01
steps = 6000
equilibrate = 1000
seed = 3
[observe]
every = 10
TOML
# A run that fails (unstable: the temperature runs away) leaves no completed file: its row
# says "unstable".
analysis la-plan > "$out/plan.txt"
while read -r tag g d steps eq; do
    rm -f "$out/$tag.h5"
    mpirun -n 2 target/release/dpd-par "$scene" --output "$out/$tag.h5" --set "thermostat.rate=$g" \
        --set "run.dt=$d" --set "run.steps=$steps" --set "run.equilibrate=$eq" < /dev/null \
        > "$out/$tag.log" 2> /dev/null || true
done < "$out/plan.txt"
analysis la-table --out "$out" --ranks 2
