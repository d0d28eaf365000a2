#!/usr/bin/env bash
# Draws PNG plots of dpd-par HDF5 output (g(r), MSD, velocity profile, error against run time)
# and, with --fig2, the drag coefficient against Reynolds number from a CSV.
#   scripts/plots.sh [--out DIR] [--r-se R] [--fig2 runs.csv] FILE.h5 ...
# Prints one line per PNG written; DIR defaults to ./plots. See scripts/plots.py --help.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv-plots"

# A private venv keeps h5py/matplotlib out of the system Python. The stamp is written only
# after pip succeeds, so an interrupted install is redone rather than half-used; the lock
# keeps two first runs from building it at once.
if [[ ! -f "$venv/.installed" ]]; then
  {
    flock 9
    if [[ ! -f "$venv/.installed" ]]; then
      python3 -c 'import sys; sys.exit(sys.version_info < (3, 11))' ||
        { echo "plots.sh: need Python >= 3.11 (tomllib) as python3" >&2; exit 1; }
      rm -rf "$venv"
      echo "plots.sh: creating $venv (h5py, matplotlib, numpy)" >&2
      python3 -m venv "$venv"
      "$venv/bin/python" -m pip install --quiet --disable-pip-version-check h5py matplotlib numpy >&2
      touch "$venv/.installed"
    fi
  } 9<"${BASH_SOURCE[0]}"
fi
# A venv points at the interpreter that made it, which another user may not be able to run
# (e.g. a pyenv Python under /root).
"$venv/bin/python" -c '' 2>/dev/null ||
  { echo "plots.sh: $venv cannot be run by $(id -un); remove it or run as its owner" >&2; exit 1; }
exec "$venv/bin/python" "$root/scripts/plots.py" "$@"
