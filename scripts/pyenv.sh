#!/usr/bin/env bash
# The Python of the analysis scripts: a venv under target/ with what scripts/requirements*.txt
# list, made on first use and reused after (pip from PyPI; about 30 s for numpy and h5py).
#   . scripts/pyenv.sh                 # sets PY, the venv's python, and the function
#                                      # `analysis ARGS` (python -m dpdpar_analysis ARGS)
#   bash scripts/pyenv.sh              # prints the venv's python (numpy, h5py)
#   bash scripts/pyenv.sh --plots      # the same venv with matplotlib too (scripts/plots.sh)
#   bash scripts/pyenv.sh --mda        # target/mda-venv: MDAnalysis and h5py, for the H5MD
#                                      # check of scripts/test.sh; exit status 1 if pip fails
# PY_VENV and MDA_VENV override the two directories. Each requirements file is installed once
# per venv: a stamp holding the file's contents is written only after pip succeeds, so an
# interrupted or failed install is redone, and an edited file is installed again. A lock keeps
# two first runs from building a venv at once.
_pyenv_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

# venv requirements-file...: creates the venv if needed and installs each file not yet stamped.
_pyenv_make() {
    local venv="$1" req name
    shift
    mkdir -p "$(dirname "$venv")"
    {
        flock 9
        if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c '' 2> /dev/null; then
            python3 -c 'import sys; sys.exit(sys.version_info < (3, 11))' ||
                { echo "pyenv.sh: need Python >= 3.11 (tomllib) as python3" >&2; return 1; }
            rm -rf "$venv"
            echo "pyenv.sh: creating $venv" >&2
            python3 -m venv "$venv" >&2 || return 1
        fi
        for req in "$@"; do
            name="$(basename "$req")"
            if ! cmp -s "$req" "$venv/.stamp-$name"; then
                echo "pyenv.sh: installing $(grep -v '^#' "$req" | tr '\n' ' ')into $venv" >&2
                "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req" >&2 || return 1
                cp "$req" "$venv/.stamp-$name"
            fi
        done
    } 9> "$venv.lock"
}

_pyenv_main() {
    local venv="${PY_VENV:-$_pyenv_root/target/py-venv}" reqs=("$_pyenv_root/scripts/requirements.txt")
    case "${1:-}" in
        "") ;;
        --plots) reqs+=("$_pyenv_root/scripts/requirements-plots.txt") ;;
        --mda)
            venv="${MDA_VENV:-$_pyenv_root/target/mda-venv}"
            reqs=("$_pyenv_root/scripts/requirements-mda.txt")
            ;;
        *) echo "pyenv.sh: unknown argument $1" >&2; return 2 ;;
    esac
    _pyenv_make "$venv" "${reqs[@]}" || { echo "pyenv.sh: could not set up $venv" >&2; return 1; }
    echo "$venv/bin/python"
}

if [ "${BASH_SOURCE[0]}" = "$0" ]; then
    set -euo pipefail
    _pyenv_main "$@"
else
    PY="$(_pyenv_main)" || return 1
    analysis() { PYTHONPATH="$_pyenv_root/scripts${PYTHONPATH:+:$PYTHONPATH}" "$PY" -m dpdpar_analysis "$@"; }
fi
