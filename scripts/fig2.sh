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
# OUT/fig2-pe.png (Cs against Pe) when the plotting environment can be set up.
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
n_free=3000

reference() { # fluid dt -> "mu mu_err r_se r_se_err source"
    local row=""
    [ -f "$table2" ] && row="$(awk -F, -v f="$1" '$1 == f && $4 != "nan" { print $3, $4, $5, $10, $11; exit }' "$table2")"
    if [ -n "$row" ]; then
        local at mu mue r re
        read -r at mu mue r re <<< "$row"
        # mu and D depend on dt (Lowe-Andersen): a reference from another dt is another fluid.
        if ! awk -v a="$at" -v b="$2" 'BEGIN { exit !(a == b) }'; then
            echo "fig2.sh: $table2 has fluid $1 at dt = $at, the runs use dt = $2; rerun it (FLUIDS=$1 DT=$2 scripts/table2.sh) or pass TABLE2" >&2
            return 2
        fi
        echo "$mu $mue $r $re table2.sh"
    else
        awk -v f="$1" 'BEGIN { split("4.291 20.96 34.81 40.61 64.48 0.848 1.622", mu, " ");
            split("0.203 0.213 0.206 0.214 0.206 0.209 0.215", r, " ");
            print mu[f], 0, r[f], 0, "Table II" }'
    fi
}
thermostat() { # fluid -> TOML lines
    case "$1" in
        1) printf '[thermostat]\nkind = "lowe-andersen"\nrate = 10.0\n' ;;
        2) printf '[thermostat]\nkind = "lowe-andersen"\nrate = 50.0\n' ;;
        3) printf '[thermostat]\nkind = "lowe-andersen"\nrate = 80.0\n' ;;
        4) printf '[thermostat]\nkind = "lowe-andersen"\nrate = 100.0\n' ;;
        5) printf '[thermostat]\nkind = "lowe-andersen"\nrate = 150.0\n' ;;
        6) printf '[thermostat]\nkind = "dpd"\ngamma = 4.5\nk = 1.0\n' ;;
        7) printf '[thermostat]\nkind = "dpd"\ngamma = 4.5\nk = 0.25\n' ;;
    esac
}
key() { sed -nE "s/^$2 = ([-0-9.e]+).*/\1/p" "$1" | head -1; }

# 1. One scene per point. The run's reference carries no error, so that --target-error
# measures the run's own statistics; the reference's error enters the tables below.
tags=()
for p in $points; do
    IFS=: read -r n re eps <<< "$p"
    case " $fluids " in *" $n "*) ;; *) continue ;; esac
    dt="${DT:-$(key "inputs/fluids/fluid$n-diffusion.toml" dt)}"
    ref="$(reference "$n" "$dt")" || exit 2
    read -r mu mue rse rsee src <<< "$ref"
    # U_inf for the target Re; the Stokes force at it; the Hasimoto U to start from (Eq. 10);
    # tau, the equilibration and the run length for eps.
    read -r f u0 eq steps tau t_pred < <(awk -v re="$re" -v eps="$eps" -v mu="$mu" -v r="$rse" \
        -v dt="$dt" -v n="$n" -v nf="$n_free" -v quick="$quick" 'BEGIN { pi = 3.141592653589793;
        u = re * mu / (2 * 3.0 * r); F = 6 * pi * mu * r * u; tau = nf / (6 * pi * mu * r);
        eq_t = (n <= 5) ? 3 * tau : 2 * tau; if (eq_t < 20) eq_t = 20;
        t = 2 / (F * u * eps * eps);
        eq = int(eq_t / dt + 1); steps = eq + int(1.3 * t / dt + 1);
        if (quick) { eq = 100; steps = 400 }
        printf "%.6g %.6g %d %d %.4g %.4g\n", F / nf, u - 1.7601 * F / (6 * pi * mu * 10), eq, steps, tau, t }')
    tag="fluid$n-re$re"
    scene="$out/runs/$tag.toml"
    {
        echo "# Generated by scripts/fig2.sh: fluid $n, target Re = $re, eps = $eps ($src reference)."
        echo "# Momentum relaxation tau = $tau; predicted run for eps: $t_pred time units."
        printf '[box]\nlength = [10, 10, 10]\n[fluid]\ndensity = 3.0\na = 25.0\n'
        echo "body_force = [$f, 0, 0]"
        echo "initial_velocity = [$u0, 0, 0]"
        printf '[[species]]\nname = "solid"\na = 25.0\nfrozen = true\n[[particles]]\nspecies = "solid"\nposition = [5, 5, 5]\n'
        thermostat "$n"
        # The seed follows from the point itself, so editing the list leaves the others alone.
        printf '[run]\ndt = %s\nsteps = %s\nequilibrate = %s\nseed = %s\n' "$dt" "$steps" "$eq" \
            "$(printf '%s' "$tag" | cksum | cut -d' ' -f1)"
        printf '[observe]\nevery = 10\n[reference]\n'
        echo "viscosity = $mu"
        echo "stokes_einstein_radius = $rse"
    } > "$scene"
    printf '%s %s %s %s %s %s %s\n' "$n" "$re" "$eps" "$mue" "$rsee" "$tau" "$src" > "$out/runs/$tag.point"
    tags+=("$tag")
done

# 2. Runs, JOBS at a time.
run_point() {
    local tag="$1" eps
    eps="$(awk '{ print $3 }' "$out/runs/$tag.point")"
    local target=(--target-error "$eps")
    [ "$quick" = 1 ] && target=()
    # One rank runs without mpirun; mpirun would bind every job's rank 0 to the same core.
    local launch=(mpirun --bind-to none -n "$ranks")
    [ "$ranks" = 1 ] && launch=()
    "${launch[@]}" target/release/dpd-par "$out/runs/$tag.toml" --output "$out/runs/$tag.h5" \
        "${target[@]}" > "$out/runs/$tag.log" 2> "$out/runs/$tag.err" || {
        echo "fig2.sh: $out/runs/$tag.toml failed:" >&2
        cat "$out/runs/$tag.err" >&2
        return 1
    }
    cp "$out/runs/$tag.toml" "$out/runs/$tag.ran.toml"
}
running=0
failed=0
for tag in "${tags[@]}"; do
    log="$out/runs/$tag.log"
    if [ "${COLLECT:-0}" = 1 ]; then
        grep -q '^results' "$log" 2> /dev/null || { echo "fig2.sh: COLLECT=1, but $log has no results" >&2; exit 1; }
        continue
    fi
    # A finished run is kept only if it ran the very scene written above.
    if [ "${REUSE:-0}" = 1 ] && cmp -s "$out/runs/$tag.toml" "$out/runs/$tag.ran.toml" \
        && grep -q '^results' "$log" 2> /dev/null && ! grep -q '^interrupted' "$log"; then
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

# 3. Collect. cs_fig2 drops the Hasimoto correction above Re = 0.1, as the paper's Fig. 2.
csv="$out/fig2.csv"
echo "fluid,re_target,eps,re,re_err,cs,cs_err,cs_fig2,cs_fig2_err,u,u_err,u_inf,u_inf_err,stokes_radius,stokes_radius_err,r_se,r_se_err,mu,mu_err,body_force,tau,sampled_t,wall_s,stopped,reference,cs_2837,stokes_radius_2837,r_se_inf,pe" > "$csv"
for tag in "${tags[@]}"; do
    read -r n re eps mue rsee tau src < "$out/runs/$tag.point"
    log="$out/runs/$tag.log"
    v() { awk -v k="$1" '$1 == k && $3 == "+-" { print $2, $4; exit }' "$log"; }
    read -r rem reme < <(v reynolds)
    read -r cs cse < <(v cs)
    read -r u ue < <(v streaming_velocity)
    read -r ui uie < <(v u_inf)
    read -r rs rse_m < <(v stokes_radius)
    mu="$(key "$out/runs/$tag.toml" viscosity)"
    rse="$(key "$out/runs/$tag.toml" stokes_einstein_radius)"
    f="$(sed -nE 's/^body_force = \[([-0-9.e]+),.*/\1/p' "$out/runs/$tag.toml")"
    w="$(sed -nE 's/^results .*wall ([0-9.]+) s.*/\1/p' "$log")"
    st="$(sed -nE 's/.*sampled ([0-9.]+) t .*/\1/p' "$log")"
    stopped="steps"
    grep -q '^target error .* reached at step' "$log" && stopped="target"
    grep -q '^interrupted at step' "$log" && stopped="signal"
    awk -v n="$n" -v ret="$re" -v eps="$eps" -v re="$rem" -v ree="$reme" -v cs="$cs" -v cse="$cse" \
        -v u="$u" -v ue="$ue" -v ui="$ui" -v uie="$uie" -v rs="$rs" -v rsem="$rse_m" -v rse="$rse" \
        -v rsee="$rsee" -v mu="$mu" -v mue="$mue" -v f="$f" -v tau="$tau" -v st="$st" -v w="$w" \
        -v stopped="$stopped" -v src="$src" 'BEGIN {
        c2 = cs; c2e = cse; if (re > 0.1) { c2 = cs * ui / u; c2e = cse * ui / u }
        printf "%s,%s,%s,%s,%s,%s,%s,%.5g,%.3g,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s\n",
            n, ret, eps, re, ree, cs, cse, c2, c2e, u, ue, ui, uie, rs, rsem, rse, rsee, mu, mue,
            f, tau, st, w, stopped, src }' >> "$csv"
    echo "fluid $n, Re $re: Re = $rem +- $reme, Cs = $cs +- $cse, R_S = $rs +- $rse_m (R_SE $rse), sampled $st t, wall $w s, stopped by $stopped"
done

# Rows of earlier sweeps, as they are.
for m in ${MERGE:-}; do
    tail -n +2 "$m" >> "$csv"
done
# The derived columns, for the new rows and for merged ones that lack them (files older than
# r_se_inf and pe; rows rewritten by fig2_reference.py):
# cs_2837 and stokes_radius_2837 use Hasimoto's coefficient for F/(6 pi mu L) itself:
# 1.7601 c^(1/3) with c = (4 pi/3)(R/L)^3 is 2.8373 R/L, where Eq. 10 has 1.7601 R/L.
# r_se_inf is R_SE from D extrapolated to an infinite box with the same constant (Yeh and
# Hummer, J. Phys. Chem. B 108, 15873 (2004)): D_inf = D_L + 2.8373 kBT/(6 pi mu L_D), so
# 1/R_SE_inf = 1/R_SE + 2.8373/L_D, with L_D = 10 the box of table2.sh's diffusion runs.
# pe is the Peclet number of Eq. 13, Re Sc, with Sc = mu/(rho D) = 6 pi mu^2 R_SE/(rho kBT).
sorted="$(awk -F, -v OFS=, -v nf="$n_free" 'NR > 1 { pi = 3.141592653589793
        if (NF < 26) { F = $20 * nf; u2 = $10 + 2.8373 * F / (6 * pi * $18 * 10)
            $26 = sprintf("%.5g", F / (pi * $18 * $16 * u2)); $27 = sprintf("%.5g", F / (6 * pi * $18 * u2)) }
        if (NF < 28) $28 = sprintf("%.5g", $16 / (1 + 2.8373 * $16 / 10))
        if (NF < 29) $29 = sprintf("%.4g", $4 * 6 * pi * $18 * $18 * $16 / 3)
        print }' "$csv" | sort -t, -k1,1n -k2,2g)"
{ head -1 "$csv"; echo "$sorted"; } > "$csv.tmp" && mv "$csv.tmp" "$csv"

# Fig. 2 as a table, with Stokes 6 and Oseen 6 (1 + 3 Re / 16) beside each point.
{
    echo "# Fig. 2: Cs = F/(pi mu R_SE U_inf) against Re ($( [ "$quick" = 1 ] && echo "QUICK MODE: numbers meaningless" || echo "full runs"))"
    echo
    echo "Errors: the run's own (U, with the momentum-relaxation floor); the reference's mu and R_SE"
    echo "add their own, the same for every run of a fluid. Cs (Fig. 2) drops Hasimoto above Re = 0.1."
    echo
    echo "Cs (L -> inf) has U_inf with 2.837 R/L and R_SE from D extrapolated to an infinite box."
    echo
    echo "| fluid | Re | Pe | Cs | Cs (Fig. 2) | Cs (2.837 R/L) | Cs (L -> inf) | Oseen 6(1 + 3 Re/16) | R_S | R_S / R_SE | tau | sampled t | stop | wall |"
    echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    awk -F, 'NR > 1 { o = 6 * (1 + 3 * $4 / 16);
        printf "| %d | %.4g +- %.2g | %.3g | %.4g +- %.2g | %.4g +- %.2g | %.4g | %.4g | %.4g | %.4g +- %.2g | %.4f +- %.4f | %.0f | %.0f | %s | %.0f s |\n",
            $1, $4, $5, $29, $6, $7, $8, $9, $26, $26 * $16 / $28, o, $14, $15, $14 / $16, $15 / $16, $21, $22, $24, $23 }' "$csv"
} > "$out/fig2.md"
# Table III: R_S against R_SE over the runs below each Re bound (weighted by the run's own
# error). R_S/R_SE = F D/(kBT U_inf): mu cancels but for Eq. 10's Hasimoto term, which passes
# on 1.76 R_S/L (4 %) of mu's relative error, so the reference enters through D alone, whose
# relative error is R_SE's without mu's. It is common to a fluid's runs, so it is averaged
# over them, not divided down; the fluids' references are independent measurements, so their
# parts add in quadrature, weighted by the fluid's share of the bin.
refd='function reld(   x) { x = ($17 / $16) ^ 2 - ($19 / $18) ^ 2; return (x > 0) ? sqrt(x) : 0 }'
{
    echo "# Table III: Stokes radius R_S (Eq. 7b) against R_SE, runs with Re below each bound"
    echo
    echo "| Re range | runs | R_SE | R_S | difference | paper difference | difference with 2.837 R/L | both at L -> inf |"
    echo "|---|---|---|---|---|---|---|---|"
    for b in 1.0:4.8 0.1:1.9 0.01:1.5 0.005:0.97 0.002:0.0; do
        awk -F, -v b="${b%%:*}" -v p="${b##*:}" "$refd"'
            NR > 1 && $4 < b && $15 > 0 {
                w = 1 / ($15 * $15); sw += w; s += w * $14; sr += w * $16; s2 += w * $27; si += w * $28;
                ref[$1] += w * $14 * reld(); n++ }
            END { if (n == 0) { printf "| < %s | 0 | - | - | - | %s %% | - | - |\n", b, p; exit }
                rs = s / sw; r = sr / sw; v = 0; for (f in ref) v += (ref[f] / sw) ^ 2;
                e = sqrt(1 / sw + v);
                printf "| < %s | %d | %.4f | %.4f +- %.4f | %.1f +- %.1f %% | %s %% | %.1f %% | %.1f %% |\n",
                    b, n, r, rs, 1 / sqrt(sw), 100 * (r - rs) / r, 100 * e / r, p, 100 * (r - s2 / sw) / r,
                    100 * (si - s2) / si }' "$csv"
    done
    # The same by Pe (Eq. 13): the departure follows Pe across fluids, not Re.
    echo
    echo "By Peclet number Pe = Re Sc (Eq. 13), R_S / R_SE weighted as above, fluids 2, 5 and 7"
    echo "(fluid 6, Sc < 1, is the paper's own exception to Oseen's law):"
    echo
    echo "| Pe range | runs | R_S / R_SE (Eq. 10, D at L = 10) | both at L -> inf |"
    echo "|---|---|---|---|"
    for b in 3 10 30 1e9; do
        awk -F, -v b="$b" "$refd"'
            NR > 1 && $1 != 6 && $29 < b && $15 > 0 {
                w = 1 / ($15 * $15); sw += w; q += w * $14 / $16; qi += w * $27 / $28;
                st += w / ($16 * $16); ref[$1] += w * $14 / $16 * reld(); n++ }
            END { lab = (b > 1e8) ? "all" : "< " b
                if (n == 0) { printf "| %s | 0 | - | - |\n", lab; exit }
                r = q / sw; v = 0; for (f in ref) v += (ref[f] / sw) ^ 2;
                e = sqrt(st / (sw * sw) + v);
                printf "| %s | %d | %.3f +- %.3f | %.3f |\n", lab, n, r, e, qi / sw }' "$csv"
    done
} > "$out/table3.md"
cat "$out/fig2.md" "$out/table3.md"
if [ "${NO_PLOTS:-0}" = 1 ]; then
    echo "fig2.sh: wrote $csv, $out/fig2.md and $out/table3.md (plots skipped: NO_PLOTS=1)"
elif bash scripts/plots.sh --out "$out" --fig2 "$csv" > /dev/null 2>&1; then
    echo "fig2.sh: wrote $csv, $out/fig2.md, $out/table3.md, $out/fig2.png and $out/fig2-pe.png"
else
    echo "fig2.sh: wrote $csv, $out/fig2.md and $out/table3.md (no plot: scripts/plots.sh could not run)"
fi
