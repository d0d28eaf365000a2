#!/usr/bin/env bash
# Stability map of the DPD integrator (issue 21, docs/results/stability.md): <kBT> / kT - 1
# over a = 25, 100, 400, 1000, k = 1 and 0.25, lambda = 0.5 and 0.65, dt from 0.005 up to
# the first unstable value (exit 3, or <kBT> more than 50 % off). Fluid: n = 3, gamma = 4.5,
# kT = 1, a 6^3 box (648 particles), 200 time units sampled after 10, one rank per run, two
# sequences at a time. Writes OUT/stability.md, OUT/stability.csv (and OUT/stability.png
# unless NO_PLOTS is set).
#   scripts/stability.sh          # about 10 min on 2 cores (AMD EPYC, 2026-12-18)
#   scripts/stability.sh --quick  # a = 25 and 1000, k = 1, lambda = 0.65, 20 time units
# Environment: OUT (results/stability), JOBS (2), T_RUN (200), DTS (the dt ladder).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
. scripts/pyenv.sh
out="${OUT:-results/stability}"
mkdir -p "$out"
t_run="${T_RUN:-200}"
t_eq=10
dts="${DTS:-0.005 0.01 0.015 0.02 0.025 0.03 0.04 0.05 0.06 0.07 0.08 0.1 0.12 0.15}"
combos="25:1:0.5 25:1:0.65 25:0.25:0.5 25:0.25:0.65 100:1:0.5 100:1:0.65 100:0.25:0.5
    100:0.25:0.65 400:1:0.5 400:1:0.65 400:0.25:0.5 400:0.25:0.65 1000:1:0.5 1000:1:0.65
    1000:0.25:0.5 1000:0.25:0.65"
if [ "${1:-}" = "--quick" ]; then
    t_run=20
    combos="25:1:0.65 1000:1:0.65"
    dts="0.01 0.04 0.08"
fi
cat > "$out/scene.toml" <<'TOML'
[box]
length = [6, 6, 6]
[fluid]
density = 3.0
kT = 1.0
a = 25.0
[thermostat]
kind = "dpd"
gamma = 4.5
k = 1.0
[run]
dt = 0.01
steps = 21000
equilibrate = 1000
seed = 7
[observe]
every = 10
TOML
# One sequence: a k lambda; runs dt up the ladder until a run is unstable.
sequence() {
    local a="${1%%:*}" rest="${1#*:}" k lambda dt tag steps eq rc
    k="${rest%%:*}"
    lambda="${rest#*:}"
    for dt in $dts; do
        tag="a$a-k$k-l$lambda-dt$dt"
        steps="$(awk -v t="$t_run" -v e="$t_eq" -v d="$dt" 'BEGIN { printf "%d", (t + e) / d + 0.5 }')"
        eq="$(awk -v e="$t_eq" -v d="$dt" 'BEGIN { printf "%d", e / d + 0.5 }')"
        rc=0
        target/release/dpd-par "$out/scene.toml" --quiet --output "$out/$tag.h5" \
            --set "fluid.a=$a" --set "thermostat.k=$k" --set "run.lambda=$lambda" \
            --set "run.dt=$dt" --set "run.steps=$steps" --set "run.equilibrate=$eq" \
            < /dev/null > "$out/$tag.log" 2>&1 || rc=$?
        echo "$rc" > "$out/$tag.rc"
        [ "$rc" = 0 ] || break
        analysis stability-ok "$out/$tag.h5" || break
    done
}
export -f sequence
export out dts t_run t_eq
t0="$(date +%s)"
echo $combos | tr ' ' '\n' | xargs -P "${JOBS:-2}" -I{} bash -c '. scripts/pyenv.sh; sequence "$1"' _ {}
echo "map: $(($(date +%s) - t0)) s on ${JOBS:-2} cores"
analysis stability-table --out "$out" --dts "$dts" --combos "$combos" --wall "$(($(date +%s) - t0))" \
    --t-run "$t_run"
if [ -z "${NO_PLOTS:-}" ]; then
    PYTHONPATH=scripts "$(bash scripts/pyenv.sh --plots)" -m dpdpar_analysis stability-plot --out "$out" \
        || echo "stability.sh: no plot (matplotlib missing)"
fi
