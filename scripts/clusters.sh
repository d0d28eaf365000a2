#!/usr/bin/env bash
# Tables V-VIII of Pan et al. (2008), Sec. IV (docs/results/clusters.md): fixed pairs across
# and along the flow, straight chains of N = 2-15 and hcp aggregates of N = 3, 5, 13 in
# fluid 5 (and fluid 3), from inputs/clusters/. Each row runs at the paper's Re to a target
# error (TARGET, 0.02) with a checkpoint every 40000 steps, two at a time; a row whose
# checkpoint is in OUT continues from it, and a row whose latest file reached its target (or
# ran all its planned steps) is kept.
# Then `analysis clusters` writes OUT/clusters.md (the tables beside the paper's, the
# box-size extrapolation of the N = 5 chain and the N = 13 aggregate, the orientation
# average), OUT/clusters.csv and one plot a table (OUT/table5.png ... table8.png).
#   scripts/clusters.sh                 # about 1.5 core-hours to 2 % (3.4 at most) on AMD EPYC
#   scripts/clusters.sh --quick         # 2000 steps a row: the pipeline only
#   ROWS="V- VI-" scripts/clusters.sh   # the rows whose tags start so
# Environment: OUT (results/clusters), TARGET (0.02), JOBS (2), ROWS (all), TABLE2 (a
# table2.csv with fluid 3 at dt = 0.0025 for the fluid-3 rows; without it they are left out),
# BIN (target/release/dpd-par; a copy lets a long sweep run while the tree is rebuilt),
# NO_PLOTS=1.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
quick=()
[ "${1:-}" = "--quick" ] && quick=(--quick)
bash scripts/setup.sh
. scripts/mpi-env.sh
. scripts/pyenv.sh
. scripts/rows.sh
target="${TARGET:-0.02}"
plan="$(analysis clusters-plan --target "$target" --table2 "${TABLE2:-}" --rows "${ROWS:-}" "${quick[@]}")"
clusters_done() { analysis clusters-done "$1" "$2"; }
sweep clusters clusters_done "$plan" --target-error "$target"
