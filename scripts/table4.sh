#!/usr/bin/env bash
# Table IV (docs/results/walls.md): a fixed particle near no-slip walls, fluid 7, uniform and
# Poiseuille flow, FBC and EBC: four runs of inputs/walls/table4-{uniform,poiseuille}.toml,
# two at a time, each to a target error with a checkpoint every 100000 steps; a run whose
# checkpoint is in OUT continues from it (so a later session goes on where one stopped).
# Each run's output is a new file OUT/<tag>-<n>.h5 (a continuation's /results cover the
# whole run); `analysis table4` tabulates them into OUT/table4.md and OUT/table4.csv.
#   scripts/table4.sh            # to TARGET = 0.03: about 30 core-hours per row on AMD EPYC
#   scripts/table4.sh --quick    # 2000 steps each: the pipeline only
# Environment: OUT (results/table4), U (walls' speed for uniform flow, 0.2; the paper's
# 0.04 costs 25 times as long), F (body force for Poiseuille flow, 0.0225; the paper's Re
# needs about 0.0045), TARGET (0.03), JOBS (2), ROWS ("ebc-uniform ebc-poiseuille
# fbc-uniform fbc-poiseuille"; "ebc-poiseuille-pair" runs table4-poiseuille-pair.toml, two
# particles a run), SEED0 (410: the rows take seeds SEED0 + 1, + 2, ...; another SEED0 with
# another OUT makes independent runs of the same rows).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
. scripts/mpi-env.sh
. scripts/pyenv.sh
out="${OUT:-results/table4}"
mkdir -p "$out"
u="${U:-0.2}"
f="${F:-0.0225}"
steps=(--set run.steps=20000000)
if [ "${1:-}" = "--quick" ]; then
    steps=(--set run.steps=2000 --set run.equilibrate=1000)
fi
jobs="${JOBS:-2}"
seed="${SEED0:-410}"
for tag in ${ROWS:-ebc-uniform ebc-poiseuille fbc-uniform fbc-poiseuille}; do
    seed=$((seed + 1))
    boundary="${tag%%-*}"
    flow="${tag#*-}"
    case "$flow" in
        uniform) drive=(--set "walls.lower_velocity=[$u,0,0]" --set "walls.upper_velocity=[$u,0,0]"
                        --set "fluid.initial_velocity=[$u,0,0]") ;;
        poiseuille | poiseuille-pair) drive=(--set "fluid.body_force=[$f,0,0]"
                           --set "fluid.initial_velocity=[$(awk -v f="$f" 'BEGIN { print f * 22 / 3 }'),0,0]") ;;
        *) echo "table4.sh: unknown row $tag" >&2; exit 2 ;;
    esac
    ck="$out/$tag.checkpoint.h5"
    restart=()
    [ -f "$ck" ] && restart=(--restart "$ck")
    n=1
    while [ -e "$out/$tag-$n.h5" ]; do n=$((n + 1)); done
    while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n; done
    target/release/dpd-par "inputs/walls/table4-$flow.toml" "${restart[@]}" \
        --set "walls.boundary=\"$boundary\"" "${drive[@]}" --set "run.seed=$seed" "${steps[@]}" \
        --set "output.checkpoint=\"$ck\"" --set output.checkpoint_every=100000 \
        --set output.progress_every=100000 --target-error "${TARGET:-0.03}" \
        --output "$out/$tag-$n.h5" < /dev/null > "$out/$tag-$n.log" 2>&1 &
done
wait
# The latest file of each row holds its whole run so far.
latest=()
for tag in ${ROWS:-ebc-uniform ebc-poiseuille fbc-uniform fbc-poiseuille}; do
    file="$(ls -v "$out/$tag"-[0-9]*.h5 2>/dev/null | tail -1)"
    [ -n "$file" ] && latest+=("$file")
done
rm -f "$out/table4.csv"
analysis table4 "${latest[@]}" --csv "$out/table4.csv" | tee "$out/table4.md"
