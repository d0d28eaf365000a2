#!/usr/bin/env bash
# Physics validation against Pan et al., PRE 78, 046706 (2008), Table II, fluid 6:
#   <kBT> within 1 % of 1; D = 0.299 and mu = 0.848 within 3 %; drag balances the body force.
# Runs the full scenes in inputs/ on 2 ranks (about 5 minutes on 2 cores) and prints each
# number with its standard error and the wall time it cost. Exit status 1 if a check fails.
#   scripts/validate.sh [ranks]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
. scripts/mpi-env.sh
n="${1:-2}"
out="${OUT:-results/validate}"
mkdir -p "$out"
fail=0

run() { # scene -> log
    local scene="$1" name; name="$(basename "$scene" .toml)"
    mpirun -n "$n" target/release/dpd-par "$scene" --output "$out/$name.h5" 2>/dev/null > "$out/$name.log"
}
value() { # log name -> "mean stderr"
    awk -v k="$2" '$1 == k && $3 == "+-" { print $2, $4; exit }' "$1"
}
wall() { sed -nE 's/^results .*wall ([0-9.]+) s.*/\1/p' "$1"; }
check() { # label mean err expected tolerance_fraction wall
    awk -v l="$1" -v m="$2" -v e="$3" -v x="$4" -v t="$5" -v w="$6" 'BEGIN {
        dev = (m - x) / x; ok = (dev < t && dev > -t);
        printf "%-34s %9.5f +- %.5f   paper %-7s  deviation %+6.2f %% (limit %.0f %%)  wall %6.1f s  %s\n",
               l, m, e, x, 100 * dev, 100 * t, w, ok ? "ok" : "FAIL";
        exit ok ? 0 : 1 }' || fail=1
}

run inputs/equilibrium.toml
log="$out/equilibrium.log"
read -r t te < <(value "$log" temperature)
read -r d de < <(value "$log" diffusion)
check "equilibrium: <kBT>" "$t" "$te" 1 0.01 "$(wall "$log")"
check "equilibrium: D (MSD slope)" "$d" "$de" 0.299 0.03 "$(wall "$log")"

run inputs/poiseuille.toml
log="$out/poiseuille.log"
read -r mu mue < <(value "$log" viscosity)
read -r t te < <(value "$log" temperature)
check "reverse Poiseuille: mu" "$mu" "$mue" 0.848 0.03 "$(wall "$log")"
check "reverse Poiseuille: <kBT> (peculiar)" "$t" "$te" 1 0.01 "$(wall "$log")"
grep "Poiseuille fit" "$log" | sed 's/^ */  /'

run inputs/drag.toml
log="$out/drag.log"
read -r fx fxe < <(value "$log" drag_x)
read -r u ue < <(value "$log" streaming_velocity)
total="$(sed -nE 's/.*\(N_free f_x = ([-0-9.e+]+),.*/\1/p' "$log")"
awk -v f="$fx" -v e="$fxe" -v tot="$total" -v w="$(wall "$log")" -v u="$u" -v ue="$ue" 'BEGIN {
    b = f - tot; ok = (b < 3 * e && b > -3 * e);
    printf "%-34s %9.5f +- %.5f   N f = %.5f  drag - N f = %+.5f (limit 3 stderr)  wall %6.1f s  %s\n",
           "drag: time-averaged drag_x", f, e, tot, b, w, ok ? "ok" : "FAIL";
    printf "%-34s %9.5f +- %.5f\n", "drag: streaming velocity U", u, ue;
    exit ok ? 0 : 1 }' || fail=1
grep "^performance" "$out"/*.log | sed 's/^/  /'
exit "$fail"
