#!/usr/bin/env bash
# Figs. 8 and 9 of Pan et al. (2008), Sec. V: inputs/filament/filament.toml at B = 10 ..
# 10^4 (ten values) at kBT = 1 and 0.1, and inputs/filament/stiff.toml (the fixed straight
# chain) at each kBT for gamma_stiff; 1000 (kBT = 1) or 2000 (kBT = 0.1) time units sampled
# a run after 200 to settle, with a checkpoint every 40000 steps: a run whose checkpoint is
# in OUT continues from it.
# Then `analysis filament` writes OUT/filament.md (A/L from each end and gamma/gamma_stiff
# with errors and wall times, beside the deterministic RPY reference of each temperature,
# data/filament-rpy-reference.csv and -kT0.1.csv), OUT/filament.csv, OUT/fig8.png and
# OUT/fig9.png.
#   scripts/filament.sh               # 30 runs of up to 1.9 M steps: tens of core-hours
#   scripts/filament.sh --quick       # 2000 steps a run: the pipeline only
#   ROWS="kT0.1-" scripts/filament.sh # the runs whose tags start so ('kT1-stiff$': that tag)
# Environment: OUT (results/filament), JOBS (2), ROWS (all), BIN (target/release/dpd-par),
# NO_PLOTS=1.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
quick=()
[ "${1:-}" = "--quick" ] && quick=(--quick)
bash scripts/setup.sh
. scripts/mpi-env.sh
. scripts/pyenv.sh
. scripts/rows.sh
plan="$(analysis filament-plan --rows "${ROWS:-}" "${quick[@]}")"
filament_done() { analysis completed "$1"; }
sweep filament filament_done "$plan"
