#!/usr/bin/env bash
# Benchmark: inputs/bench.toml (fluid 6, 20^3 box, 24,000 particles, dt = 0.01, temperature
# only) and inputs/bench-la.toml (the same box with the Lowe-Andersen thermostat of fluid 1)
# on 1 and 2 ranks; prints particle-steps per second, the parallel efficiency, the cost of
# a Lowe-Andersen step relative to a DPD step, and an md5 of each final state; then
# inputs/bench-walls.toml (the same fluid between EBC walls) against the periodic box, per
# fluid particle-step; and inputs/filament/filament.toml against its box without the chain.
#   scripts/bench.sh            # 2000 steps each
#   STEPS=500 REPEAT=1 scripts/bench.sh
# Each case runs REPEAT times (default 3), interleaved; the best run counts, since this
# machine's speed varies from run to run by up to 30 %. Two independent 1-rank runs at once
# measure what the hardware itself allows two processes, the ceiling of the efficiency.
# Every run also prints the share of its busy CPU time that the host took (steal, from
# /proc/stat): on a shared virtual machine that share decides the figures, and a rank that
# loses its CPU stalls the other at the next exchange.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
. scripts/mpi-env.sh
steps="${STEPS:-2000}"
repeat="${REPEAT:-3}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
declare -A rate
# steal_start; CMD; steal_end BUSY_CPUS  -> "host steal X % of the busy CPU time"
steal_start() { s0="$(awk '/^cpu /{ print $9 }' /proc/stat 2>/dev/null || echo 0)"; w0="$(date +%s.%N)"; }
steal_end() {
    local s1 w1
    s1="$(awk '/^cpu /{ print $9 }' /proc/stat 2>/dev/null || echo 0)"; w1="$(date +%s.%N)"
    awk -v s="$((s1 - s0))" -v hz="$(getconf CLK_TCK)" -v w="$(awk -v a="$w0" -v b="$w1" 'BEGIN { print b - a }')" -v n="$1" \
        'BEGIN { printf "host steal %.1f %% of the busy CPU time", 100 * s / hz / (n * w) }'
}
target/release/dpd-par inputs/bench.toml --steps 0 --output "$tmp/zero.h5" 2>/dev/null | grep -m1 'vector kernels' | sed 's/^ *//' || true
for k in $(seq 1 "$repeat"); do
    for scene in bench bench-la; do
        for n in 1 2; do
            steal_start
            mpirun -n "$n" target/release/dpd-par "inputs/$scene.toml" --steps "$steps" --output "$tmp/$scene$n.h5" 2>/dev/null > "$tmp/run.out"
            line="$(grep '^performance:' "$tmp/run.out")"
            r="$(echo "$line" | sed -E 's/.*: ([0-9.e+]+) particle-steps\/s.*/\1/')"
            echo "$scene, ranks $n, run $k: $line; $(steal_end "$n")"
            if awk -v a="${rate[$scene$n]:-0}" -v b="$r" 'BEGIN { exit !(b > a) }'; then
                rate[$scene$n]="$r"
                cp "$tmp/run.out" "$tmp/$scene$n.best"
            fi
        done
    done
done
# The machine's own ceiling for 2-rank efficiency: two independent 1-rank runs at once (no
# MPI, nothing shared but the hardware), against one alone.
pair=0
for k in $(seq 1 "$repeat"); do
    steal_start
    target/release/dpd-par inputs/bench.toml --steps "$steps" --output "$tmp/pa.h5" 2>/dev/null > "$tmp/pa" &
    target/release/dpd-par inputs/bench.toml --steps "$steps" --output "$tmp/pb.h5" 2>/dev/null > "$tmp/pb"
    wait
    r="$(grep -h '^performance:' "$tmp/pa" "$tmp/pb" | sed -E 's/.*: ([0-9.e+]+) particle-steps\/s.*/\1/' | awk '{ s += $1 } END { print s }')"
    echo "bench, two independent 1-rank runs at once, run $k: $r particle-steps/s together; $(steal_end 2)"
    if awk -v a="$pair" -v b="$r" 'BEGIN { exit !(b > a) }'; then
        pair="$r"
        cat "$tmp/pa" "$tmp/pb" > "$tmp/pair.best"
    fi
done
awk -v p="$pair" -v r1="${rate[bench1]}" -v r2="${rate[bench2]}" 'BEGIN {
    printf "two independent 1-rank DPD runs at once: %.2f M particle-steps/s together, %.0f %% of twice one alone (the ceiling for the 2-rank efficiency on this machine; 2 ranks reach %.0f %% of it)\n",
        p/1e6, 100*p/(2*r1), 100*r2/p }'
# Where the 2-rank DPD step's time goes, from the best runs' section means ("time by
# section", seconds over the loop): a rank's half of the 1-rank step, slowed by sharing the
# hardware as much as the two independent runs were; the compute beyond that (ghost pairs,
# which owner-computes evaluates on both ranks, and the ghosts' cells and lists); and the
# communication with its waits beyond the 1-rank run's own periodic copies.
budget() { awk '/^time by section/ { on = 1; next } on && NF == 6 && $6 == "%" { if ($1 == "comm") c += $3; else w += $3 }
    END { print w, c }' "$1"; }
read -r w1 c1 < <(budget "$tmp/bench1.best")
read -r w2 c2 < <(budget "$tmp/bench2.best")
read -r wp cp < <(budget "$tmp/pair.best")
awk -v w1="$w1" -v c1="$c1" -v w2="$w2" -v c2="$c2" -v wp="$wp" -v cp="$cp" 'BEGIN {
    t1 = w1 + c1; h = (wp + cp) / (2 * t1); t2 = w2 + c2; half = t1 / 2
    printf "2-rank DPD step against half a 1-rank step (%.3f s): hardware sharing %+.1f %%, compute beyond half (ghost pairs and lists; the cores also differ from run to run) %+.1f %%, communication and waits %+.1f %% (2-rank loop %.3f s, efficiency %.0f %%)\n",
        half, 100 * (h - 1), 100 * (w2 - w1 * h / 2) / half, 100 * (c2 - c1 * h / 2) / half, t2, 100 * half / t2 }'
# The ceiling for any synchronous code: fixed arithmetic of about a 2-rank DPD step (no
# memory traffic, no imbalance), two max-reductions a step, on 1 rank and on 2.
cargo build --release --quiet --example sync_ceiling
declare -A sync
for k in $(seq 1 "$repeat"); do
    for n in 1 2; do
        steal_start
        line="$(mpirun -n "$n" target/release/examples/sync_ceiling 500000 "$steps" 2)"
        echo "$line; $(steal_end "$n")"
        s="$(echo "$line" | sed -E 's/.*reductions per step: ([0-9.]+) s.*/\1/')"
        sync[$n]="$(awk -v a="${sync[$n]:-1e30}" -v b="$s" 'BEGIN { print (b < a) ? b : a }')"
    done
done
awk -v a="${sync[1]}" -v b="${sync[2]}" 'BEGIN {
    printf "a synchronous program with fixed work and 2 reductions a step: %.0f %% efficiency on 2 ranks (best of runs; the ceiling for any synchronous code on this machine now)\n", 100 * a / b }'
for scene in bench bench-la; do
    awk -v s="$scene" -v r1="${rate[${scene}1]}" -v r2="${rate[${scene}2]}" 'BEGIN {
        printf "%s, 24000 particles, best of runs: 1 rank %.2f M particle-steps/s, 2 ranks %.2f M particle-steps/s, parallel efficiency %.0f %%\n",
            (s == "bench") ? "DPD" : "Lowe-Andersen", r1/1e6, r2/1e6, 100*r2/(2*r1) }'
done
awk -v d="${rate[bench1]}" -v l="${rate[bench-la1]}" -v d2="${rate[bench2]}" -v l2="${rate[bench-la2]}" 'BEGIN {
    printf "Lowe-Andersen step cost / DPD step cost: %.2f on 1 rank, %.2f on 2 ranks\n", d / l, d2 / l2 }'
# A walled channel against the periodic box, the same fluid and 24,000 fluid particles on 1
# rank: time per fluid particle-step of the loop (the frozen wall particles count as cost,
# not as particles). Both run at the same time, one core each, so each round sees one phase
# of the host (run after run it swings by 10-30 %); the launch order alternates. Prints each
# round's ratio, their mean with its standard error, and best against best.
best_walls=1e30
best_bulk=1e30
ratios=()
for k in $(seq 1 "$repeat"); do
    order="bench bench-walls"
    [ $((k % 2)) = 0 ] && order="bench-walls bench"
    for scene in $order; do
        target/release/dpd-par "inputs/$scene.toml" --steps "$steps" --output "$tmp/w-$scene.h5" 2>/dev/null > "$tmp/w-$scene.out" &
    done
    wait
    declare -A ns=()
    for scene in bench bench-walls; do
        s="$(grep '^performance:' "$tmp/w-$scene.out" | sed -E 's/.* steps in ([0-9.]+) s.*/\1/')"
        ns[$scene]="$(awk -v s="$s" -v n="$steps" 'BEGIN { printf "%.2f", 1e9 * s / (n * 24000) }')"
    done
    best_bulk="$(awk -v a="$best_bulk" -v b="${ns[bench]}" 'BEGIN { print (b < a) ? b : a }')"
    best_walls="$(awk -v a="$best_walls" -v b="${ns[bench-walls]}" 'BEGIN { print (b < a) ? b : a }')"
    ratios+=("$(awk -v w="${ns[bench-walls]}" -v b="${ns[bench]}" 'BEGIN { printf "%.3f", w / b }')")
    echo "walls round $k (both at once): periodic ${ns[bench]}, walled ${ns[bench-walls]} ns per fluid particle-step, ratio ${ratios[-1]}"
done
printf '%s\n' "${ratios[@]}" | awk -v w="$best_walls" -v b="$best_bulk" '
    { r[NR] = $1; s += $1 }
    END {
        m = s / NR; v = 0
        for (i = 1; i <= NR; i++) v += (r[i] - m) ^ 2
        se = NR > 1 ? sqrt(v / (NR - 1) / NR) : 0
        printf "walled channel (EBC) / periodic box, time per fluid particle-step: mean of %d rounds %.3f +- %.3f, best against best %.2f / %.2f ns = %.3f (goal <= 1.15)\n", NR, m, se, w, b, w / b
    }'
# Table IX's 31-bead filament in a fluid-5 box (inputs/filament/filament.toml, 6000 fluid
# particles, driven at B = 144) against the same box without the chain and its tables, on
# 1 rank, paired: time per step of the loop (issue 19's goal: the bonded terms cost <= 5 %).
awk '/^\[\[filaments\]\]|^\[bonds\]|^\[angles\]/ { skip = 1; next } /^\[/ { skip = 0 } !skip' \
    inputs/filament/filament.toml > "$tmp/no-filament.toml"
best_with=1e30
best_without=1e30
for k in $(seq 1 "$repeat"); do
    for scene in inputs/filament/filament.toml "$tmp/no-filament.toml"; do
        target/release/dpd-par "$scene" --steps "$steps" --set run.equilibrate=0 \
            --output "$tmp/f.h5" 2>/dev/null > "$tmp/f.out"
        s="$(grep '^performance:' "$tmp/f.out" | sed -E 's/.* steps in ([0-9.]+) s.*/\1/')"
        ms="$(awk -v s="$s" -v n="$steps" 'BEGIN { printf "%.4f", 1e3 * s / n }')"
        echo "$(basename "$scene" .toml), 1 rank, run $k: $ms ms per step"
        if [ "$scene" = "$tmp/no-filament.toml" ]; then
            best_without="$(awk -v a="$best_without" -v b="$ms" 'BEGIN { print (b < a) ? b : a }')"
        else
            best_with="$(awk -v a="$best_with" -v b="$ms" 'BEGIN { print (b < a) ? b : a }')"
        fi
    done
done
awk -v w="$best_with" -v b="$best_without" 'BEGIN {
    printf "filament / no filament, time per step, best of runs: %.4f / %.4f ms = %.3f (goal <= 1.05)\n", w, b, w / b }'
# Every bit: 17 significant digits (h5dump's default of 6 would hide a last-bit change).
state() {
    for d in position velocity; do
        h5dump -m %.17g -d "/particles/all/$d/value" "$1" | tail -n +3
    done
}
# A fingerprint of each final state (the first 8 hex digits of the md5 of the dump above), so
# that runs of different commits can be compared bit for bit from this output alone.
for scene in bench bench-la; do
    for n in 1 2; do
        echo "$scene, ranks $n, $steps steps: final state md5 $(state "$tmp/$scene$n.h5" | md5sum | cut -c1-8) (h5dump -m %.17g of /particles/all/{position,velocity}/value)"
    done
done
for scene in bench bench-la; do
    if cmp -s <(state "$tmp/${scene}1.h5") <(state "$tmp/${scene}2.h5"); then
        echo "$scene: final positions and velocities on 1 and 2 ranks identical to the bit"
    else
        echo "$scene: final positions or velocities on 1 and 2 ranks DIFFERENT" >&2
        exit 1
    fi
done
# What a user pays for the whole process: 1000 steps of the bench alone (no mpirun) and on 2
# ranks, the process's wall time against its loop, start-up and finish (the last two are
# printed by the run itself; the rest is the process's and MPI's own start and exit).
for n in 1 2; do
    launch=(target/release/dpd-par)
    [ "$n" = 1 ] || launch=(mpirun -n "$n" target/release/dpd-par)
    w0="$(date +%s.%N)"
    "${launch[@]}" inputs/bench.toml --steps 1000 --output "$tmp/whole$n.h5" 2>/dev/null > "$tmp/whole.out"
    w1="$(date +%s.%N)"
    loop="$(grep '^performance:' "$tmp/whole.out" | sed -E 's/.* steps in ([0-9.]+) s.*/\1/')"
    up="$(grep '^start-up' "$tmp/whole.out" | sed -E 's/^start-up ([0-9.]+) s.*/\1/')"
    fin="$(grep '^start-up' "$tmp/whole.out" | sed -E 's/.* finish ([0-9.]+) s.*/\1/')"
    awk -v n="$n" -v w="$(awk -v a="$w0" -v b="$w1" 'BEGIN { print b - a }')" -v l="$loop" -v u="$up" -v f="$fin" 'BEGIN {
        printf "bench, 1000 steps, %d rank(s)%s: whole process %.2f s = loop %.2f s + start-up %.2f s + finish %.2f s + process and MPI start and exit %.2f s; start-up and finish %.1f %% of the loop (goal < 5 %%), all but the loop %.1f %%\n",
            n, n == 1 ? " without mpirun" : " under mpirun", w, l, u, f, w - l - u - f, 100 * (u + f) / l, 100 * (w - l) / l }'
done
