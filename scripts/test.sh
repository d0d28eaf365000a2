#!/usr/bin/env bash
# The whole test suite: installs what is missing, builds, runs unit and integration tests
# (the integration tests run the real binary under mpirun on 1-4 ranks).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
started="$(date +%s)"
bash scripts/setup.sh
. scripts/mpi-env.sh
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
status=0
cargo test --release -- --test-threads=2 "$@" 2>&1 | tee "$log" || status=$?
# The reproduction scripts in their short modes: the pipelines run and write their tables.
# Their analysis runs in the venv of scripts/pyenv.sh (target/py-venv: numpy, h5py).
scripts_dir="$(mktemp -d)"
trap 'rm -f "$log"; rm -rf "$scripts_dir"' EXIT
short() { # name, then the command
    local name="$1"
    shift
    if "$@" > "$scripts_dir/$name.log" 2>&1; then
        echo "test result: ok. 1 passed; 0 failed; $name" | tee -a "$log"
    else
        echo "test result: FAILED. 0 passed; 1 failed; $name" | tee -a "$log"
        tail -20 "$scripts_dir/$name.log"
        status=1
    fi
}
# Formatting and lints: the code stays rustfmt-clean and clippy-clean (where installed).
if cargo fmt --version > /dev/null 2>&1; then
    short "cargo fmt --check" cargo fmt --all -- --check
else
    echo "cargo fmt not installed: format check skipped"
fi
if cargo clippy --version > /dev/null 2>&1; then
    short "cargo clippy -D warnings" cargo clippy --release --all-targets --quiet -- -D warnings
else
    echo "cargo clippy not installed: lint check skipped"
fi
t0="$(date +%s)"
short "analysis venv" bash scripts/pyenv.sh
echo "analysis venv ready in $(($(date +%s) - t0)) s"
short "table2.sh --quick" env OUT="$scripts_dir/table2" FLUIDS="1 6" bash scripts/table2.sh --quick --checks 6
short "fig2.sh --quick" env OUT="$scripts_dir/fig2" POINTS="2:0.02:0.05 6:0.5:0.05" NO_PLOTS=1 \
    TABLE2="$scripts_dir/table2/table2.csv" bash scripts/fig2.sh --quick
short "fig2.sh MERGE" env OUT="$scripts_dir/fig2-merged" MERGE="$scripts_dir/fig2/fig2.csv" NO_PLOTS=1 \
    bash scripts/fig2.sh --quick
# Another dt: table2.sh runs the scene at DT, and fig2.sh takes that table at the same DT but
# refuses one made at another dt (mu and D of a Lowe-Andersen fluid depend on it).
short "table2.sh and fig2.sh at DT" bash -c '
    set -e
    env OUT="$1/table2-dt" FLUIDS=6 DT=0.005 bash scripts/table2.sh --quick
    grep -Eq "^6,dpd,0.005,[0-9.e-]+,[0-9.e-]+,0.848,[0-9.e-]+,[0-9.e-]+," "$1/table2-dt/table2.csv"
    env OUT="$1/fig2-dt" POINTS=6:0.5:0.05 NO_PLOTS=1 DT=0.005 TABLE2="$1/table2-dt/table2.csv" \
        bash scripts/fig2.sh --quick
    grep -q "^dt = 0.005$" "$1/fig2-dt/runs/fluid6-re0.5.toml"
    rc=0
    env OUT="$1/fig2-wrong-dt" POINTS=6:0.5:0.05 NO_PLOTS=1 DT=0.005 TABLE2="$1/table2/table2.csv" \
        bash scripts/fig2.sh --quick 2> "$1/wrong-dt.err" || rc=$?
    [ "$rc" = 2 ] && grep -q "has fluid 6 at dt = 0.01, the runs use dt = 0.005" "$1/wrong-dt.err"
' _ "$scripts_dir"
# fig2_reference.py with a row's own reference gives that row back (to the log's rounding),
# for a fresh fig2.sh CSV and for the archived rows of data/ (which lack the derived columns);
# the columns are read by name.
short "fig2_reference.py" bash -c '
    set -e
    . scripts/pyenv.sh
    for c in "$1/fig2/fig2.csv:2" data/fig2-v7d.csv:5; do
        "$PY" -c "
import csv, subprocess, sys
src, fluid, dst = sys.argv[1:]
rows = [r for r in csv.DictReader(open(src)) if r[\"fluid\"] == fluid]
ref = [rows[0][k] for k in (\"mu\", \"mu_err\", \"r_se\", \"r_se_err\")]
subprocess.run([sys.executable, \"scripts/fig2_reference.py\", src, dst, fluid] + ref, check=True)
new = [r for r in csv.DictReader(open(dst)) if r[\"fluid\"] == fluid]
assert len(new) == len(rows) > 0
for a, b in zip(rows, new):
    assert abs(float(a[\"cs\"]) - float(b[\"cs\"])) <= 1e-3 * float(a[\"cs\"]), (a[\"cs\"], b[\"cs\"])
" "${c%%:*}" "${c##*:}" "$1/reref.csv"
    done
' _ "$scripts_dir"
# Table III's error (fig2.sh): two runs with R_S = R_SE = 0.2, each 1 % statistical error and
# 1 % in R_SE. From two fluids the references' parts add in quadrature (1.0 %); from one
# fluid they are one error (1.2 %); when R_SE's error is all mu's, which cancels in R_S/R_SE,
# none is left (0.7 %). And the archived runs of data/ still tabulate.
short "fig2.sh Table III errors" bash -c '
    set -e
    d="$1"
    head -1 data/fig2-v7d.csv > "$d/head.csv"
    row() { echo "$1,0.005,,0.005,0.0001,6,0.06,6,0.06,0.1,0.001,0.1,0.001,0.2,0.002,0.2,0.002,20,$2,0.002,40,1000,100,steps,synthetic"; }
    check() { # name, expected % error of the Re < 0.01 row, the two rows
        { cat "$d/head.csv"; echo "$3"; echo "$4"; } > "$d/$1.csv"
        env OUT="$d/t3-$1" MERGE="$d/$1.csv" NO_PLOTS=1 bash scripts/fig2.sh > /dev/null
        grep -q "^| < 0.01 | 2 | 0.2000 | 0.2000 +- 0.0014 | 0.0 +- $2 % |" "$d/t3-$1/table3.md"
    }
    check two 1.0 "$(row 2 0)" "$(row 5 0)"
    check one 1.2 "$(row 2 0)" "$(row 2 0)"
    check mu 0.7 "$(row 2 0.2)" "$(row 5 0.2)"
    env OUT="$d/t3-archive" MERGE=data/fig2-v7d.csv NO_PLOTS=1 bash scripts/fig2.sh > /dev/null
    grep -q "^| < 0.01 | 6 | " "$d/t3-archive/table3.md"
' _ "$scripts_dir"
# Table IV's pipeline: four 2000-step runs and the table, then a pair run.
short "table4.sh --quick" bash -c '
    set -e
    env OUT="$1/table4" bash scripts/table4.sh --quick > "$1/table4.txt"
    [ "$(grep -c "^| [EF]BC |" "$1/table4.txt")" = 4 ]
    [ "$(wc -l < "$1/table4/table4.csv")" = 5 ]
    # The two-particle Poiseuille scene beside the one-particle row it joins.
    env OUT="$1/table4" ROWS="ebc-poiseuille ebc-poiseuille-pair" bash scripts/table4.sh --quick \
        > "$1/table4-pair.txt"
    grep -q "^| EBC | poiseuille | pair | 1 |" "$1/table4-pair.txt"
    grep -q "^EBC poiseuille, single particles and pairs (2 runs" "$1/table4-pair.txt"
    # Every number of every row is a number, the u_inf error of the pair row included.
    if grep -qi nan "$1/table4/table4.csv"; then echo "a NaN in table4.csv" >&2; exit 1; fi
' _ "$scripts_dir"
# Tables V-VIII's pipeline on a subset: 2000-step rows, the tables, both box-size fits and
# the orientation average.
short "clusters.sh --quick" bash -c '
    set -e
    env OUT="$1/clusters" NO_PLOTS=1 ROWS="V-f5-s0.5 VI-f5-s0.343 VII-N5 VIII-N13" \
        bash scripts/clusters.sh --quick > "$1/clusters.txt"
    grep -q "^| 5 | 0.5 | 0.0[0-9]* | 0.0266 | " "$1/clusters.txt"
    grep -q "^| 5 | 0.343 | 0.0[0-9]* | 0.0148 | " "$1/clusters.txt"
    [ "$(grep -c "Ks_inf = [0-9]" "$1/clusters.txt")" = 2 ]
    grep -Eq "^\| 13 \| 0\.[0-9]+ \(paper 0.0146\) \| [0-9.]+ \+- " "$1/clusters.txt"
    [ "$(wc -l < "$1/clusters/clusters.csv")" = 11 ]
' _ "$scripts_dir"
# Figs. 8 and 9's pipeline: the fixed chain (at five forces) and a driven one, 2000 steps
# each, the table.
short "filament.sh --quick" bash -c '
    set -e
    env OUT="$1/filament" NO_PLOTS=1 ROWS="kT1-stiff kT1-B50" \
        bash scripts/filament.sh --quick > "$1/filament.txt"
    grep -Eq "^## kBT = 1 \(gamma_stiff = [0-9.]+ \+- " "$1/filament.txt"
    grep -Eq "^\| 50 \| [0-9.]+ \+- [0-9.]+ \| [0-9.]+ \+- [0-9.]+ \| (nan|[0-9.]+) \| 0.097 \| " \
        "$1/filament.txt"
    [ "$(wc -l < "$1/filament/filament.csv")" = 3 ]
' _ "$scripts_dir"
# The filaments' mean shapes: each run segment's snapshots once, across files and through
# the stored sums after a file is gone (synthetic files of three beads); the RPY transient's
# window means.
short "analysis filament: mean shapes over segments" bash -c '
    set -e
    . scripts/pyenv.sh
    "$PY" - "$1" <<"PYEOF"
import os, sys
import h5py, numpy as np
sys.path.insert(0, "scripts")
from dpdpar_analysis import filament
d = os.path.join(sys.argv[1], "shapes")
os.makedirs(d, exist_ok=True)
def write(name, times, bump):
    with h5py.File(os.path.join(d, name), "w") as f:
        n = len(times)
        base = np.array([[0.0, 0.0, 0.0], [0.0, 0.45, 0.0], [0.0, 0.9, 0.0]])
        pos = np.stack([base + [[0, 0, 0], [bump, 0, 0], [0, 0, 0]]] * n) + 1.0
        f["particles/all/position/time"] = np.array(times, dtype=float)
        f["particles/all/position/value"] = pos
        f["particles/all/image/value"] = np.zeros((n, 3, 3), dtype=np.int32)
        f["particles/all/id/value"] = np.tile(np.array([2, 0, 1], dtype=np.int32), (n, 1))
        f["particles/all/box/edges/value"] = np.full((n, 3), 10.0)
        f["connectivity/filament_bonds"] = np.array([[0, 1], [1, 2]], dtype=np.int32)
# ids 2, 0, 1 at rows 0, 1, 2: bead 0 (id 0) is the row that bulges by `bump`
write("t-1.h5", [100, 210, 220, 230], 0.3)   # 100 is before the settling time
write("t-2.h5", [240, 250.123456789], 0.6)  # a time that no short format keeps
write("t-3.h5", [250.123456789], 9.0)        # a restart in 0 steps: a snapshot seen again
csv = os.path.join(d, "shapes.csv")
seg = filament.shape_segments(d, csv)["t"]
shape = filament.merged_shape(seg)
assert [s[2] for s in seg] == [3, 2], seg
assert shape[2] == 5 and abs(shape[0][0] - (2 * 0.3 * 3 + 2 * 0.6 * 2) / 3 / 5) < 1e-12, shape
os.remove(os.path.join(d, "t-1.h5"))
again = filament.merged_shape(filament.shape_segments(d, csv)["t"])
assert again[2] == 5 and np.allclose(again[0], shape[0]) and np.allclose(again[1], shape[1])
assert [s[2] for s in filament.shape_segments(d, csv)["t"]] == [3, 2]  # stored once each
print("mean shapes: 5 snapshots in 2 segments, kept after a file is gone")
# The RPY transient over the window of a run: A/L by time, the friction by the mean velocity,
# the steady values past the end of the transient.
tr = (np.array([0.0, 100.0, 200.0]), np.array([0.0, 0.1, 0.2]), np.array([1.0, 0.5, 0.5]))
a, ratio = filament.window_mean(tr, 0.0, 200.0)
assert abs(a - 0.1) < 1e-9 and abs(ratio - 1 / 1.75) < 1e-6, (a, ratio)
assert np.allclose(filament.window_mean(tr, 200.0, 400.0), (0.2, 0.5), rtol=1e-12)
print("transient window means: ok")
PYEOF
' _ "$scripts_dir"
# The filament's deterministic reference (RPY bead-spring model): its own checks (RPY
# positive definite, forces against the energy, Newton's third law, the rigid limits; the
# periodic sum independent of its split, Hasimoto's lattice, the large-box limit).
short "filament_reference.py --selftest" bash -c '
    . scripts/pyenv.sh
    "$PY" scripts/filament_reference.py --selftest > "$1/filament-selftest.txt"
' _ "$scripts_dir"
# The periodic slit's point-force mobility (Table IV's images and far wall): its free-space
# limits, Lorentz's one wall, Faxen's quarter plane and midplane, the image sum's window.
short "slit_reference.py --selftest" bash -c '
    . scripts/pyenv.sh
    "$PY" scripts/slit_reference.py --selftest > "$1/slit-selftest.txt"
' _ "$scripts_dir"
# The stability map's pipeline: two dt ladders, the second stops as unstable.
short "stability.sh --quick" bash -c '
    set -e
    env OUT="$1/stability" NO_PLOTS=1 bash scripts/stability.sh --quick > "$1/stability.txt"
    grep -q "^| 25 | 1 | 0.65 | " "$1/stability.txt"
    grep -Eq "^\| 1000 \| 1 \| 0.65 \| .*stopped at step [0-9]+" "$1/stability.txt"
' _ "$scripts_dir"
# A walled channel and a Couette flow, small and short: the walls analysis fits their
# profiles with the per-bin error bars and prints a finite mu for each.
short "walls analysis" bash -c '
    set -e
    . scripts/pyenv.sh
    for s in channel couette; do
        target/release/dpd-par inputs/walls/$s.toml --quiet --set "box.length=[6,6,6]" \
            --set run.steps=12000 --set run.equilibrate=4000 --output "$1/walls-$s.h5" > /dev/null
    done
    analysis walls "$1/walls-channel.h5" "$1/walls-couette.h5" --mu-ref 0.848 \
        --csv "$1/walls.csv" > "$1/walls.txt"
    cat "$1/walls.txt"
    grep -Eq "^  mu = n f / \(2 A\) = -?[0-9]+\.[0-9]+ \+- [0-9]+\.[0-9]+ " "$1/walls.txt"
    grep -Eq "^  mu = stress / s = -?[0-9]+\.[0-9]+ \+- [0-9]+\.[0-9]+$" "$1/walls.txt"
    [ "$(wc -l < "$1/walls.csv")" = 3 ]
' _ "$scripts_dir"
# MDAnalysis 2.x, the most used Python reader of H5MD, opens the snapshots: every frame's
# positions and box as h5py reads them. Its venv (target/mda-venv, about a minute to install,
# reused after) is optional: where pip cannot install it, the check is skipped.
t0="$(date +%s)"
if mda_py="$(bash scripts/pyenv.sh --mda 2> "$scripts_dir/mda-venv.log")"; then
    echo "MDAnalysis venv ready in $(($(date +%s) - t0)) s"
    short "H5MD opens in MDAnalysis" bash -c '
        set -e
        target/release/dpd-par inputs/equilibrium.toml --steps 20 --set output.snapshot_every=10 \
            --output "$1/mda.h5" > "$1/mda.log"
        PYTHONPATH=scripts "$2" -m dpdpar_analysis.mda_check "$1/mda.h5"
    ' _ "$scripts_dir" "$mda_py"
else
    echo "MDAnalysis could not be installed: H5MD check skipped"
    tail -3 "$scripts_dir/mda-venv.log"
fi
passed="$(awk '/^test result:/ { for (i = 1; i <= NF; i++) if ($i ~ /^passed;?$/) s += $(i-1) } END { print s + 0 }' "$log")"
failed="$(awk '/^test result:/ { for (i = 1; i <= NF; i++) if ($i ~ /^failed;?$/) s += $(i-1) } END { print s + 0 }' "$log")"
# Which vector kernels each vector test ran on this host (each test writes its line past the
# harness's capture), and the host they hold for.
flags="$(grep -m1 '^flags' /proc/cpuinfo 2> /dev/null || true)"
best=none
case " $flags " in *" avx2 "*) best=AVX2 ;; esac
case " $flags " in *" avx512f "*) best=AVX-512F ;; esac
echo "host: $(grep -m1 'model name' /proc/cpuinfo 2> /dev/null | cut -d: -f2 | sed 's/^ //'), best vector unit $best"
grep '^vector path: ' "$log" | sort -u
if ! grep -q '^vector path: ' "$log"; then
    echo "no vector test said which kernels it ran"
    status=1
fi
echo "tests: $passed passed, $failed failed"
echo "test.sh took $(($(date +%s) - started)) s"
exit "$status"
