#!/usr/bin/env bash
# Fig. 2 and Table III of Pan et al., PRE 78, 046706 (2008): a single fixed DPD particle in
# a periodic cube (L = 10), swept over Re for fluids 2, 5, 6 and 7. Each run gives
# Cs = F/(pi mu R_SE U_inf) and Re = 2 U_inf rho R_SE / mu; mu and R_SE come from
# results/table2/table2.csv when scripts/table2.sh has run, else from Table II, and dt is the
# one of inputs/fluids/fluid<N>-diffusion.toml, so both tables use the same fluid.
#
# Cost. Only the fixed particle takes momentum from the driven fluid, so U relaxes over
# tau = N m U/F (12 time units for fluid 5, 900 for fluid 6) and its time average has the
# error sqrt(2 kT U/(F T)) (see MomentumRelaxation in src/observe/stokes.rs). A relative
# error eps therefore costs T = 2 kT/(F U eps^2) whatever the box, and F U grows as mu^3 Re^2:
# low Re is affordable only in the viscous fluids 2 and 5. Each point is "Re:eps"; its run
# equilibrates 3 tau (2 tau for the DPD fluids, started at the Stokes estimate of U), then
# stops at --target-error eps or after 1.3 times the predicted T.
#
# Writes OUT/fig2.csv, OUT/fig2.md and OUT/table3.md, and draws OUT/fig2.png and
# OUT/fig2-pe.png (Cs against Pe) when the plotting environment can be set up. This script
# makes the runs; the scenes, the CSV (read from the runs' HDF5 files) and the tables are
# scripts/dpdpar_analysis/fig2.py, in the venv of scripts/pyenv.sh.
#   scripts/fig2.sh                  # full sweep (about 105 min on 2 cores, estimated)
#   scripts/fig2.sh --quick          # 400 steps per run: checks the pipeline
#   FLUIDS="2 6" OUT=results/f2 scripts/fig2.sh      (NO_PLOTS=1: skip the PNG)
#   POINTS="5:0.004:0.02 7:0.3:0.05" scripts/fig2.sh  # fluid:Re:eps, instead of the defaults
#   REUSE=1 scripts/fig2.sh         # keep finished runs of unchanged scenes
#   COLLECT=1 scripts/fig2.sh       # tabulate OUT's runs as they are (also interrupted ones)
#   MERGE="results/a/fig2.csv results/b/fig2.csv" OUT=results/all scripts/fig2.sh
#                                    # tables over earlier sweeps (with POINTS: and new runs)
#   JOBS=2 RANKS=1                   # runs at a time and ranks per run (the defaults)
#   DT=0.0025 TABLE2=ref.csv         # another dt, with mu and R_SE measured at it (the
#                                    # table's dt must match: mu and D depend on it)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
quick=0
[ "${1:-}" = "--quick" ] && quick=1
bash scripts/setup.sh
. scripts/mpi-env.sh
. scripts/pyenv.sh
ranks="${RANKS:-1}"
jobs="${JOBS:-2}"
fluids="${FLUIDS:-2 5 6 7}"
# Re from about 0.001 to 1 (Mach <= 0.25 with c = 3.8); eps is what the budget allows.
# Listed longest first, so that the JOBS slots finish together.
points="${POINTS:-5:0.001:0.05 6:0.5:0.04 6:0.9:0.03 5:0.0018:0.04 5:0.003:0.025 2:0.009:0.04 \
2:0.005:0.05 7:0.1:0.1 7:0.2:0.05 5:0.0045:0.02 7:0.4:0.03 2:0.02:0.025 7:0.7:0.02 \
5:0.009:0.02 2:0.04:0.02}"
# MERGE="a/fig2.csv b/fig2.csv": also tabulate those earlier runs (then no default points).
[ -n "${MERGE:-}" ] && points="${POINTS:-}"
out="${OUT:-results/fig2}"
table2="${TABLE2:-results/table2/table2.csv}"
mkdir -p "$out/runs"
quick_opt=()
if [ "$quick" = 1 ]; then quick_opt=(--quick); fi

# 1. One scene per point (OUT/runs/<tag>.toml and .point), with the reference from TABLE2 at
# the runs' dt; exit status 2 when TABLE2 has the fluid at another dt.
dt_opt=()
if [ -n "${DT:-}" ]; then dt_opt=(--dt "$DT"); fi
rc=0
analysis fig2-scenes --out "$out" --points "$points" --fluids "$fluids" --table2 "$table2" \
    "${dt_opt[@]}" "${quick_opt[@]}" > "$out/runs/points.tsv" || rc=$?
[ "$rc" = 0 ] || exit "$rc"
tags=()
declare -A eps
while IFS=$'\t' read -r tag e; do
    tags+=("$tag")
    eps[$tag]="$e"
done < "$out/runs/points.tsv"

# 2. Runs, JOBS at a time.
run_point() {
    local tag="$1"
    local target=(--target-error "${eps[$tag]}")
    [ "$quick" = 1 ] && target=()
    # One rank runs without mpirun; mpirun would bind every job's rank 0 to the same core.
    local launch=(mpirun --bind-to none -n "$ranks")
    [ "$ranks" = 1 ] && launch=()
    "${launch[@]}" target/release/dpd-par "$out/runs/$tag.toml" --output "$out/runs/$tag.h5" \
        "${target[@]}" < /dev/null > "$out/runs/$tag.log" 2> "$out/runs/$tag.err" || {
        echo "fig2.sh: $out/runs/$tag.toml failed:" >&2
        cat "$out/runs/$tag.err" >&2
        return 1
    }
    cp "$out/runs/$tag.toml" "$out/runs/$tag.ran.toml"
}
running=0
failed=0
for tag in "${tags[@]}"; do
    h5="$out/runs/$tag.h5"
    if [ "${COLLECT:-0}" = 1 ]; then
        analysis fig2-has-results "$h5" || { echo "fig2.sh: COLLECT=1, but $h5 has no results" >&2; exit 1; }
        continue
    fi
    # A finished run is kept only if it ran the very scene written above.
    if [ "${REUSE:-0}" = 1 ] && cmp -s "$out/runs/$tag.toml" "$out/runs/$tag.ran.toml" \
        && analysis completed "$h5"; then
        continue
    fi
    run_point "$tag" &
    running=$((running + 1))
    if [ "$running" -ge "$jobs" ]; then
        wait -n || failed=1
        running=$((running - 1))
    fi
done
while [ "$running" -gt 0 ]; do
    wait -n || failed=1
    running=$((running - 1))
done
[ "$failed" = 0 ] || exit 1

# 3. fig2.csv from the runs' /results and the MERGE rows, fig2.md and table3.md.
csv="$out/fig2.csv"
analysis fig2-tables --out "$out" --tags "${tags[*]}" --merge "${MERGE:-}" "${quick_opt[@]}"
if [ "${NO_PLOTS:-0}" = 1 ]; then
    echo "fig2.sh: wrote $csv, $out/fig2.md and $out/table3.md (plots skipped: NO_PLOTS=1)"
elif bash scripts/plots.sh --out "$out" --fig2 "$csv" > /dev/null 2>&1; then
    echo "fig2.sh: wrote $csv, $out/fig2.md, $out/table3.md, $out/fig2.png and $out/fig2-pe.png"
else
    echo "fig2.sh: wrote $csv, $out/fig2.md and $out/table3.md (no plot: scripts/plots.sh could not run)"
fi
