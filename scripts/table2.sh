#!/usr/bin/env bash
# Table II of Pan et al., PRE 78, 046706 (2008): viscosity mu (reverse Poiseuille) and
# self-diffusion D (MSD) of fluids 1-7 from inputs/fluids/, then R_SE = kBT / (6 pi mu D)
# (Eq. 7a) and Sc = mu / (rho D), each with its standard error and the wall time it cost,
# side by side with the paper. Writes OUT/table2.md and OUT/table2.csv.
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
ranks="${RANKS:-2}"
fluids="${FLUIDS:-1 2 3 4 5 6 7}"
out="${OUT:-results/table2}"
mkdir -p "$out/runs"
short=()
if [ "$quick" = 1 ]; then
    short=(--steps 600 --set run.equilibrate=100 --set observe.msd.window=1.0)
fi

key() { sed -nE "s/^$2 = ([-0-9.e]+).*/\1/p" "$1" | head -1; }
run() { # scene tag [extra args] -> OUT/runs/tag.log (REUSE=1 keeps a finished one)
    local scene="$1" tag="$2"
    shift 2
    local log="$out/runs/$tag.log"
    if [ "${REUSE:-0}" = 1 ] && grep -q '^results' "$log" 2> /dev/null && ! grep -q '^interrupted' "$log"; then
        return
    fi
    mpirun -n "$ranks" target/release/dpd-par "$scene" --output "$out/runs/$tag.h5" "${short[@]}" "$@" \
        > "$out/runs/$tag.log" 2> "$out/runs/$tag.err" || {
        echo "table2.sh: $scene failed:" >&2
        cat "$out/runs/$tag.err" >&2
        exit 1
    }
}
value() { # run.h5 name -> "mean stderr" of /results/name, every digit (nan nan when absent)
    h5dump -m %.17g -d "/results/$2" "$1" 2> /dev/null | awk '/ATTRIBUTE/ { a = $2 }
        /\(0\):/ { if (a == "") m = $2; else if (a == "\"stderr\"") e = $2 }
        END { if (m == "") print "nan", "nan"; else print m, e }'
}
wall() { sed -nE 's/^results .*wall ([0-9.]+) s.*/\1/p' "$1"; }
paper() { # fluid column (mu D R_SE Sc) from reference values of Table II
    awk -v f="$1" -v c="$2" 'BEGIN {
        split("4.291 20.96 34.81 40.61 64.48 0.848 1.622", mu, " ");
        split("0.0609 0.0119 0.0074 0.0061 0.0040 0.299 0.152", d, " ");
        split("0.203 0.213 0.206 0.214 0.206 0.209 0.215", r, " ");
        split("23.487 587.17 1567.8 2218.9 5373.3 0.945 3.557", sc, " ");
        if (c == "mu") print mu[f]; else if (c == "D") print d[f]; else if (c == "R") print r[f]; else print sc[f] }'
}

md="$out/table2.md"
csv="$out/table2.csv"
echo "fluid,thermostat,dt,mu,mu_err,mu_paper,D,D_err,D_paper,R_SE,R_SE_err,Sc,Sc_err,wall_mu_s,wall_D_s" > "$csv"
{
    echo "# Table II reproduced ($( [ "$quick" = 1 ] && echo "QUICK MODE: 600 steps, numbers meaningless" || echo "full runs"), $ranks rank(s), $(date -u +%Y-%m-%d))"
    echo
    echo "mu from reverse-Poiseuille flow (10 x 10 x 20), D from the MSD (L = 10); R_SE = kBT/(6 pi mu D),"
    echo "Sc = mu/(rho D), rho = 3. Errors are one standard error (block averaging, propagated)."
    echo
    echo "| fluid | thermostat | dt | mu | paper | dev | D | paper | dev | R_SE | paper | Sc | paper | wall (mu + D) |"
    echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
} > "$md"
# DT: every run at that dt, over the scene's simulated time (quick mode keeps its steps).
at_dt() { # scene -> --set arguments for DT (none without it)
    [ -n "${DT:-}" ] || return 0
    printf '%s\n' --set "run.dt=$DT"
    [ "$quick" = 1 ] && return 0
    local k
    for k in steps equilibrate; do
        printf '%s\n' --set "run.$k=$(awk -v n="$(key "$1" "$k")" -v a="$(key "$1" dt)" -v b="$DT" \
            'BEGIN { printf "%d", n * a / b + 0.5 }')"
    done
}
for n in $fluids; do
    v="inputs/fluids/fluid$n-viscosity.toml"
    d="inputs/fluids/fluid$n-diffusion.toml"
    mapfile -t vdt < <(at_dt "$v")
    mapfile -t ddt < <(at_dt "$d")
    run "$v" "fluid$n-viscosity" "${vdt[@]}"
    run "$d" "fluid$n-diffusion" "${ddt[@]}"
    read -r mu mue < <(value "$out/runs/fluid$n-viscosity.h5" viscosity)
    read -r dd de < <(value "$out/runs/fluid$n-diffusion.h5" diffusion)
    th="$(sed -nE 's/^kind = "(dpd|lowe-andersen)".*/\1/p' "$v")"
    dt="${DT:-$(key "$v" dt)}"
    awk -v n="$n" -v th="$th" -v dt="$dt" -v mu="$mu" -v mue="$mue" -v d="$dd" -v de="$de" \
        -v pm="$(paper "$n" mu)" -v pd="$(paper "$n" D)" -v pr="$(paper "$n" R)" -v ps="$(paper "$n" Sc)" \
        -v wm="$(wall "$out/runs/fluid$n-viscosity.log")" -v wd="$(wall "$out/runs/fluid$n-diffusion.log")" \
        -v md="$md" -v csv="$csv" 'BEGIN {
        pi = 3.141592653589793;
        r = 1 / (6 * pi * mu * d); sc = mu / (3 * d);
        rel = sqrt((mue / mu) ^ 2 + (de / d) ^ 2);
        label = (th == "dpd") ? "DPD" : "Lowe-Andersen";
        printf "| %d | %s | %s | %.4g +- %.2g | %s | %+.1f %% | %.4g +- %.2g | %s | %+.1f %% | %.4f +- %.4f | %s | %.4g +- %.2g | %s | %.0f + %.0f s |\n",
            n, label, dt, mu, mue, pm, 100 * (mu - pm) / pm, d, de, pd, 100 * (d - pd) / pd,
            r, r * rel, pr, sc, sc * rel, ps, wm, wd >> md;
        printf "%d,%s,%s,%.6g,%.3g,%s,%.6g,%.3g,%s,%.6g,%.3g,%.6g,%.3g,%s,%s\n",
            n, th, dt, mu, mue, pm, d, de, pd, r, r * rel, sc, sc * rel, wm, wd >> csv }'
done

if [ -n "$checks" ]; then
    {
        echo
        echo "## Independence of the forcing g and of dt"
        echo
        echo "Each variant against the base run; diff in units of the combined standard error."
        echo
        echo "| fluid | quantity | base | g/2 | diff | dt/2 | diff |"
        echo "|---|---|---|---|---|---|---|"
    } >> "$md"
    for n in $checks; do
        v="inputs/fluids/fluid$n-viscosity.toml"
        d="inputs/fluids/fluid$n-diffusion.toml"
        g="$(key "$v" g)"
        half() { awk -v x="$1" 'BEGIN { printf "%.10g", x / 2 }'; }
        twice() { awk -v x="$1" 'BEGIN { printf "%d", 2 * x }'; }
        run "$v" "fluid$n-viscosity-halfg" --set "forcing.g=$(half "$g")"
        for s in "$v:viscosity" "$d:diffusion"; do
            f="${s%%:*}"
            what="${s##*:}"
            extra=(--set "run.dt=$(half "$(key "$f" dt)")")
            if [ "$quick" = 0 ]; then
                extra+=(--set "run.steps=$(twice "$(key "$f" steps)")" --set "run.equilibrate=$(twice "$(key "$f" equilibrate)")")
            fi
            run "$f" "fluid$n-$what-halfdt" "${extra[@]}"
        done
        for what in viscosity diffusion; do
            read -r b be < <(value "$out/runs/fluid$n-$what.h5" "$what")
            if [ "$what" = viscosity ]; then
                read -r hg hge < <(value "$out/runs/fluid$n-viscosity-halfg.h5" viscosity)
            else
                hg=nan hge=nan
            fi
            read -r hd hde < <(value "$out/runs/fluid$n-$what-halfdt.h5" "$what")
            awk -v n="$n" -v w="$what" -v b="$b" -v be="$be" -v hg="$hg" -v hge="$hge" -v hd="$hd" -v hde="$hde" 'BEGIN {
                sg = (hg == "nan") ? "-" : sprintf("%.4g +- %.2g", hg, hge);
                dg = (hg == "nan") ? "-" : sprintf("%+.1f sigma", (hg - b) / sqrt(be ^ 2 + hge ^ 2));
                printf "| %d | %s | %.4g +- %.2g | %s | %s | %.4g +- %.2g | %+.1f sigma |\n",
                    n, w, b, be, sg, dg, hd, hde, (hd - b) / sqrt(be ^ 2 + hde ^ 2) }' >> "$md"
        done
    done
fi
cat "$md"
echo "table2.sh: wrote $md and $csv"
