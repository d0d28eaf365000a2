#!/usr/bin/env bash
# Sourced by the sweep scripts (clusters.sh, filament.sh): the runs of a plan, JOBS at once.
#   run_rows OUT JOBS QUICK DONE PLAN [DPD-PAR ARGS...]
# PLAN has one run a line: tag, scene, then --set values, tab-separated. Each run writes
# OUT/<tag>-<n>.h5 (n one past the newest) and a checkpoint every 40000 steps to
# OUT/<tag>.checkpoint.h5, which a later call continues (not when QUICK is 1); a tag whose
# newest file passes `DONE FILE STEPS` (STEPS its run.steps) is left alone. BIN is the
# binary (target/release/dpd-par).
run_rows() {
    local out="$1" jobs="$2" quick="$3" done_cmd="$4" plan="$5"
    shift 5
    local tag scene rest latest steps ck n s
    while IFS=$'\t' read -r tag scene rest; do
        [ -z "$tag" ] && continue
        local -a sets args restart
        IFS=$'\t' read -r -a sets <<< "$rest"  # a value may hold spaces
        args=()
        for s in "${sets[@]}"; do args+=(--set "$s"); done
        ck="$out/$tag.checkpoint.h5"
        latest="$(ls -v "$out/$tag"-[0-9]*.h5 2>/dev/null | tail -1 || true)"
        steps="$(printf '%s\n' "${sets[@]}" | sed -n 's/^run\.steps=//p')"
        if [ -n "$latest" ] && [ "$quick" != 1 ] && $done_cmd "$latest" "$steps"; then
            continue
        fi
        restart=()
        [ -f "$ck" ] && [ "$quick" != 1 ] && restart=(--restart "$ck")
        n=1
        while [ -e "$out/$tag-$n.h5" ]; do n=$((n + 1)); done
        while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n; done
        echo "$(basename "$0"): $tag ($scene${restart[*]:+, continuing $ck})"
        "${BIN:-target/release/dpd-par}" "$scene" "${restart[@]}" "${args[@]}" \
            --set "output.checkpoint=\"$ck\"" --set output.checkpoint_every=40000 \
            --set output.progress_every=100000 "$@" --output "$out/$tag-$n.h5" < /dev/null \
            > "$out/$tag-$n.log" 2>&1 &
    done <<< "$plan"
    wait
}

# The sweep scripts' tail: sweep NAME DONE PLAN [DPD-PAR ARGS...] runs PLAN with run_rows
# into OUT (results/NAME), JOBS (2) at once, QUICK from the script's --quick, then `analysis
# NAME OUT` writes OUT/NAME.md, OUT/NAME.csv and the plots (none with NO_PLOTS=1).
sweep() {
    local name="$1" done_cmd="$2" plan="$3"
    shift 3
    local out="${OUT:-results/$name}"
    mkdir -p "$out"
    run_rows "$out" "${JOBS:-2}" "$(( ${#quick[@]} ))" "$done_cmd" "$plan" "$@"
    local -a plots=(--plots)
    [ -n "${NO_PLOTS:-}" ] && plots=()
    analysis "$name" "$out" --csv "$out/$name.csv" "${plots[@]}" | tee "$out/$name.md"
}
