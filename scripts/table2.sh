#!/usr/bin/env bash
# Table II of Pan et al., PRE 78, 046706 (2008): viscosity mu (reverse Poiseuille) and
# self-diffusion D (MSD) of fluids 1-7 from inputs/fluids/, then R_SE = kBT / (6 pi mu D)
# (Eq. 7a) and Sc = mu / (rho D), each with its standard error and the wall time it cost,
# side by side with the paper. Writes OUT/table2.md and OUT/table2.csv. This script makes the
# runs; which runs, and the tables from their HDF5 files, are scripts/dpdpar_analysis/table2.py
# (in the venv of scripts/pyenv.sh).
#   scripts/table2.sh                    # full runs, 2 ranks (about 25 min on 2 cores)
#   scripts/table2.sh --quick            # 600 steps each: checks the pipeline (CI)
#   scripts/table2.sh --checks "5 6"     # also halve g and halve dt for these fluids
#   FLUIDS="6 7" RANKS=1 OUT=results/t2 scripts/table2.sh
#   REUSE=1 scripts/table2.sh --checks "1 5"   # keep finished runs, add the checks
#   DT=0.00125 FLUIDS=5 OUT=results/f5-dt scripts/table2.sh
#                                        # another dt, the same simulated times (steps and
#                                        # equilibration scaled); fig2.sh takes the table
#                                        # as TABLE2 with the same DT
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
quick=0
checks=""
while [ $# -gt 0 ]; do
    case "$1" in
        --quick) quick=1 ;;
        --checks) checks="$2"; shift ;;
        *) echo "table2.sh: unknown argument $1" >&2; exit 2 ;;
    esac
    shift
done
if [ -n "${DT:-}" ] && [ -n "$checks" ]; then
    echo "table2.sh: --checks halves the scenes' own dt; run it without DT" >&2
    exit 2
fi
bash scripts/setup.sh
. scripts/mpi-env.sh
. scripts/pyenv.sh
ranks="${RANKS:-2}"
fluids="${FLUIDS:-1 2 3 4 5 6 7}"
out="${OUT:-results/table2}"
mkdir -p "$out/runs"

# The runs (scene, quick-mode and DT arguments, the g/2 and dt/2 variants) come from
# scripts/dpdpar_analysis/table2.py; REUSE=1 leaves out the finished ones (HDF5 status).
opts=(--out "$out" --fluids "$fluids" --checks "$checks")
if [ "$quick" = 1 ]; then opts+=(--quick); fi
if [ -n "${DT:-}" ]; then opts+=(--dt "$DT"); fi
reuse=()
if [ "${REUSE:-0}" = 1 ]; then reuse=(--reuse); fi
analysis table2-plan "${opts[@]}" "${reuse[@]}" > "$out/runs/plan.tsv"
while IFS=$'\t' read -r -a job; do
    tag="${job[0]}" scene="${job[1]}"
    mpirun -n "$ranks" target/release/dpd-par "$scene" --output "$out/runs/$tag.h5" "${job[@]:2}" \
        < /dev/null > "$out/runs/$tag.log" 2> "$out/runs/$tag.err" || {
        echo "table2.sh: $scene failed:" >&2
        cat "$out/runs/$tag.err" >&2
        exit 1
    }
done < "$out/runs/plan.tsv"
# Table II, and the checks' table, from the runs' /results.
analysis table2 "${opts[@]}" --ranks "$ranks"
