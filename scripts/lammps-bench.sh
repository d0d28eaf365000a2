#!/usr/bin/env bash
# dpd-par against LAMMPS `pair_style dpd` on the benchmark box of inputs/bench.toml (fluid 6:
# n = 3, a = 25, gamma = 4.5, kBT = 1, rc = 1, 20^3 box, 24,000 particles, dt = 0.01, skin
# 0.3, a neighbour check every step), on 1 and 2 ranks, runs interleaved so that both see
# the same phase of this machine's varying speed. Prints the host and dpd-par's vector
# unit, then the ratio for the loops (each code's own particle-steps/s) and for whole
# processes (each does 300 + STEPS steps from a random start; 1 rank without mpirun).
#   scripts/lammps-bench.sh                 # 1000 timed steps, 3 rounds
#   STEPS=500 REPEAT=1 scripts/lammps-bench.sh
# LAMMPS comes from PyPI (the `lammps` wheel, built with DPD-BASIC and OPENMP, and the
# `mpich` wheel it links against), installed into a virtual environment under target/;
# Debian's lammps package lacks DPD-BASIC. Not part of CI.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
. scripts/mpi-env.sh
steps="${STEPS:-1000}"
repeat="${REPEAT:-3}"
venv="${LAMMPS_VENV:-target/lammps-venv}"
if [ ! -x "$venv/bin/lmp" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet lammps mpich
fi
export LD_LIBRARY_PATH="$PWD/$venv/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
# The same fluid: random start, 300 steps to relax it, then the timed run.
cat > "$tmp/in.dpd" <<EOF
units lj
atom_style atomic
comm_modify vel yes
region box block 0 20 0 20 0 20
create_box 1 box
create_atoms 1 random 24000 7 NULL
mass 1 1.0
pair_style dpd 1.0 1.0 12345
pair_coeff 1 1 25.0 4.5 1.0
neighbor 0.3 bin
neigh_modify every 1 delay 0 check yes
velocity all create 1.0 4928459
timestep 0.01
fix 1 all nve
thermo 100
run 300
run $steps
EOF
now() { date +%s.%N; }
# run RANKS CMD...: the command alone on 1 rank (as a user runs a serial job), under its
# mpirun on more; its output in $tmp/out, its wall seconds (the whole process) in $tmp/wall.
run() {
    local n="$1" t0
    shift
    t0="$(now)"
    if [ "$n" = 1 ]; then "$@"; else "${launcher[@]}" -n "$n" "$@"; fi > "$tmp/out" 2>/dev/null
    awk -v a="$t0" -v b="$(now)" 'BEGIN { print b - a }' > "$tmp/wall"
}
lmp_rate() { # ranks, extra flags: atom-steps/s of the timed run (LAMMPS prints katom-step/s
    # below a million, Matom-step/s above)
    local n="$1"
    shift
    launcher=("$venv/bin/mpirun")
    run "$n" "$venv/bin/lmp" -log none -in "$tmp/in.dpd" "$@"
    grep -E '[kM]atom-step/s' "$tmp/out" | tail -1 | sed -E 's/.* ([0-9.]+) ([kM])atom-step\/s.*/\1 \2/' |
        awk '{ printf "%.4e\n", $1 * ($2 == "M" ? 1e6 : 1e3) }'
}
ours_rate() { # ranks: particle-steps/s of the loop; the process runs 300 + STEPS steps from
    # its random start, as LAMMPS does
    launcher=(mpirun)
    run "$1" target/release/dpd-par inputs/bench.toml --steps "$((steps + 300))" --output "$tmp/ours.h5"
    grep '^performance:' "$tmp/out" | sed -E 's/.*: ([0-9.e+]+) particle-steps\/s.*/\1/'
}
best() { awk -v a="${1:-0}" -v b="$2" 'BEGIN { print (b > a) ? b : a }'; }
least() { awk -v a="${1:-1e30}" -v b="$2" 'BEGIN { print (b < a) ? b : a }'; }
host="$(grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //')"
unit="$(target/release/dpd-par inputs/bench.toml --steps 0 --output "$tmp/zero.h5" 2>/dev/null | grep -m1 'vector kernels' | sed 's/^ *//' || true)"
echo "host: $host; dpd-par's $unit"
declare -A rate wall
for k in $(seq 1 "$repeat"); do
    for n in 1 2; do
        l="$(lmp_rate "$n")"
        wall[lmp$n]="$(least "${wall[lmp$n]:-}" "$(cat "$tmp/wall")")"
        lo="$(lmp_rate "$n" -sf omp -pk omp 1)"
        wall[omp$n]="$(least "${wall[omp$n]:-}" "$(cat "$tmp/wall")")"
        o="$(ours_rate "$n")"
        wall[ours$n]="$(least "${wall[ours$n]:-}" "$(cat "$tmp/wall")")"
        echo "round $k, $n rank(s): LAMMPS dpd $l, LAMMPS dpd/omp (1 thread) $lo, dpd-par $o particle-steps/s; whole processes ${wall[lmp$n]} / ${wall[omp$n]} / ${wall[ours$n]} s (best so far)"
        rate[lmp$n]="$(best "${rate[lmp$n]:-}" "$l")"
        rate[omp$n]="$(best "${rate[omp$n]:-}" "$lo")"
        rate[ours$n]="$(best "${rate[ours$n]:-}" "$o")"
    done
done
for n in 1 2; do
    awk -v n="$n" -v l="${rate[lmp$n]}" -v lo="${rate[omp$n]}" -v o="${rate[ours$n]}" \
        -v wl="${wall[lmp$n]}" -v wlo="${wall[omp$n]}" -v wo="${wall[ours$n]}" \
        -v s="$((steps + 300))" -v h="$host, $unit" 'BEGIN {
        m = (lo > l) ? lo : l
        w = (wlo < wl) ? wlo : wl
        printf "%s; %d rank(s), best of runs: loop: LAMMPS dpd %.2f M, dpd/omp %.2f M, dpd-par %.2f M particle-steps/s: dpd-par is %.2fx the faster LAMMPS\n",
            h, n, l / 1e6, lo / 1e6, o / 1e6, o / m
        printf "%s; %d rank(s), whole processes of %d steps: LAMMPS dpd %.2f s, dpd/omp %.2f s, dpd-par %.2f s: dpd-par is %.2fx the faster LAMMPS\n",
            h, n, s, wl, wlo, wo, w / wo }'
done
awk -v l1="${rate[lmp1]}" -v l2="${rate[lmp2]}" -v o1="${rate[ours1]}" -v o2="${rate[ours2]}" 'BEGIN {
    printf "2-rank efficiency (loops): LAMMPS dpd %.0f %%, dpd-par %.0f %%\n", 50 * l2 / l1, 50 * o2 / o1 }'
