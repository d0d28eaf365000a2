#!/usr/bin/env bash
# The walls' checks (docs/results/walls.md): Couette and channel flow of fluid 6 between
# walls of each boundary kind, each run analysed by `analysis walls` (the profile's fits
# with their errors, mu from the wall stress, the parabola and the flow rate, the density
# next to the walls, the temperature spread, the slips) into OUT/walls.csv and OUT/walls.txt.
#   scripts/walls.sh            # the shipped scenes (600 time units each), 2 at a time
#   scripts/walls.sh --quick    # 6^3 boxes, 120 time units: the pipeline only
# Environment: OUT (results/walls), BOUNDARIES ("particles fbc ebc"), SCENES
# ("couette channel"), BINS (profile bins over H, default 80: 8 within rc of each wall),
# STEPS and EQUILIBRATE (override the scenes'), JOBS (runs at once, 2), MU_REF (the
# reverse-Poiseuille mu at dt = 0.01, docs/results/table2.md: 0.8569:0.0087), SLIP_LENGTH
# (walls.slip_length of the EBC runs, 0.08: fluid 6's near-wall layer; 0 is the paper's).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
. scripts/mpi-env.sh
. scripts/pyenv.sh
out="${OUT:-results/walls}"
mkdir -p "$out"
quick=()
if [ "${1:-}" = "--quick" ]; then
    quick=(--set "box.length=[6,6,6]" --set run.steps=12000 --set run.equilibrate=4000)
    BINS="${BINS:-24}"
fi
bins="${BINS:-80}"
extra=()
[ -n "${STEPS:-}" ] && extra+=(--set "run.steps=$STEPS")
[ -n "${EQUILIBRATE:-}" ] && extra+=(--set "run.equilibrate=$EQUILIBRATE")
jobs="${JOBS:-2}"
t0="$(date +%s)"
files=()
for s in ${SCENES:-couette channel}; do
    for b in ${BOUNDARIES:-particles fbc ebc}; do
        tag="$s-$b"
        files+=("$out/$tag.h5")
        slip=()
        [ "$b" = ebc ] && slip=(--set "walls.slip_length=${SLIP_LENGTH:-0.08}")
        while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n; done
        target/release/dpd-par "inputs/walls/$s.toml" --output "$out/$tag.h5" \
            --set "walls.boundary=\"$b\"" --set "observe.profile.bins=$bins" \
            --set "output.checkpoint=\"$out/$tag.checkpoint.h5\"" "${slip[@]}" \
            "${quick[@]}" "${extra[@]}" < /dev/null > "$out/$tag.log" 2>&1 &
    done
done
wait
rm -f "$out/walls.csv"
analysis walls "${files[@]}" --mu-ref "${MU_REF:-0.8569:0.0087}" --csv "$out/walls.csv" \
    > "$out/walls.txt"
cat "$out/walls.txt"
echo "walls.sh: ${#files[@]} runs in $(($(date +%s) - t0)) s wall time on $jobs at once ($(grep -m1 -o 'vector kernels: .*' "$out/${tag}.log" 2>/dev/null || true))"
