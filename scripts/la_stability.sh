#!/usr/bin/env bash
# Lowe-Andersen stability: <kBT> against Gamma*dt (Gamma varied at dt = 0.01) and against dt
# at fixed Gamma (fluid 1, Gamma = 10, and fluid 5, Gamma = 150), a = 25, n = 3, 8^3 box.
# Writes OUT/la-stability.md.
#   scripts/la_stability.sh            # about 1 min on 2 cores (56 s on 2026-12-15)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
. scripts/mpi-env.sh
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
md="$out/la-stability.md"
row() { # rate dt -> table row
    local log="$out/r$1-dt$2.log"
    local steps; steps="$(awk -v dt="$2" 'BEGIN { printf "%d", 60 / dt }')"
    local eq; eq="$(awk -v dt="$2" 'BEGIN { printf "%d", 10 / dt }')"
    mpirun -n 2 target/release/dpd-par "$scene" --output "$out/r$1-dt$2.h5" --set "thermostat.rate=$1" \
        --set "run.dt=$2" --set "run.steps=$steps" --set "run.equilibrate=$eq" > "$log" 2>/dev/null || {
        echo "| $1 | $2 | $(awk -v g="$1" -v d="$2" 'BEGIN { print g * d }') | unstable | - |" >> "$md"; return; }
    awk -v g="$1" -v d="$2" '$1 == "temperature" && $3 == "+-" {
        printf "| %s | %s | %.3g | %.5f +- %.5f | %+.2f %% |\n", g, d, g * d, $2, $4, 100 * ($2 - 1); exit }' "$log" >> "$md"
}
{
    echo "# Lowe-Andersen: <kBT> (target 1) against Gamma dt and dt"
    echo
    echo "a = 25, n = 3, 8^3 box, 60 time units after 10 of equilibration, 2 ranks; one standard error."
    echo
    echo "| Gamma | dt | Gamma dt | <kBT> | deviation |"
    echo "|---|---|---|---|---|"
} > "$md"
for g in 5 10 25 50 75 100; do row "$g" 0.01; done
for d in 0.0025 0.005 0.02 0.03 0.04 0.05 0.07 0.1; do row 10 "$d"; done
for d in 0.15 0.2; do row 5 "$d"; done
for d in 0.0025 0.005 0.00666; do row 150 "$d"; done
cat "$md"
