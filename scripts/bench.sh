#!/usr/bin/env bash
# Benchmark: inputs/bench.toml (fluid 6, 20^3 box, 24,000 particles, dt = 0.01, temperature
# only) on 1 and 2 ranks; prints particle-steps per second and the parallel efficiency.
#   scripts/bench.sh            # 2000 steps each
#   STEPS=500 REPEAT=1 scripts/bench.sh
# Each rank count runs REPEAT times (default 3); the best run counts, since this machine's
# speed varies from run to run by up to 30 %.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
. scripts/mpi-env.sh
steps="${STEPS:-2000}"
repeat="${REPEAT:-3}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
declare -A rate
for n in 1 2; do
    rate[$n]=0
    for ((k = 1; k <= repeat; k++)); do
        line="$(mpirun -n "$n" target/release/dpd-par inputs/bench.toml --steps "$steps" --output "$tmp/bench$n.h5" 2>/dev/null | grep '^performance:')"
        r="$(echo "$line" | sed -E 's/.*: ([0-9.e+]+) particle-steps\/s.*/\1/')"
        echo "ranks $n, run $k: $line"
        rate[$n]="$(awk -v a="${rate[$n]}" -v b="$r" 'BEGIN { print (b > a) ? b : a }')"
    done
done
awk -v r1="${rate[1]}" -v r2="${rate[2]}" 'BEGIN {
    printf "DPD, 24000 particles, best of runs: 1 rank %.2f M particle-steps/s, 2 ranks %.2f M particle-steps/s, parallel efficiency %.0f %%\n", r1/1e6, r2/1e6, 100*r2/(2*r1) }'
if cmp -s <(h5dump -d /particles/all/position/value "$tmp/bench1.h5" | tail -n +3) <(h5dump -d /particles/all/position/value "$tmp/bench2.h5" | tail -n +3); then
    echo "final positions on 1 and 2 ranks: identical"
else
    echo "final positions on 1 and 2 ranks: DIFFERENT" >&2
    exit 1
fi
