#!/usr/bin/env bash
# Draws PNG plots of dpd-par HDF5 output (g(r), MSD, velocity profile, error against run time)
# and, with --fig2, the drag coefficient against Reynolds number from a CSV.
#   scripts/plots.sh [--out DIR] [--r-se R] [--fig2 runs.csv] FILE.h5 ...
# Prints one line per PNG written; DIR defaults to ./plots. See scripts/plots.py --help.
# Python: the analysis venv of scripts/pyenv.sh (target/py-venv) with matplotlib added.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
py="$(bash "$root/scripts/pyenv.sh" --plots)"
exec "$py" "$root/scripts/plots.py" "$@"
