#!/usr/bin/env python3
"""Recomputes the rows of one fluid in a fig2.sh CSV with another reference (mu, R_SE), for
instance one refined by more Table II runs at the same dt, without rerunning the points.

From each row's streaming velocity U and total body force F = N_free f (Pan et al., PRE 78,
046706 (2008)): U_inf = U + 1.7601 F / (6 pi mu L) (Eq. 10, with the coefficient the binary
writes to /parameters), Cs = F / (pi mu R_SE U_inf), R_S = F / (6 pi mu U_inf) (Eq. 7b) and
Re = 2 U_inf rho R_SE / mu (Eq. 12); errors scale with U's. The rewritten rows end before the
columns fig2.sh derives (2.8373 R/L variants, R_SE at L -> inf, Pe); its MERGE fills them in.
The work is scripts/dpdpar_analysis/fig2.py (rereference_rows); this is its command line.

    scripts/fig2_reference.py IN.csv OUT.csv FLUID MU MU_ERR R_SE R_SE_ERR
OUT.csv can go to fig2.sh as MERGE. Runs in the venv of scripts/pyenv.sh (made if missing).
"""
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main():
    if len(sys.argv) != 8:
        sys.exit(__doc__)
    try:
        import h5py  # noqa: F401
    except ImportError:  # not in the venv: run again there
        py = subprocess.run(["bash", str(HERE / "pyenv.sh")], stdout=subprocess.PIPE, text=True,
                            check=True).stdout.strip()
        os.execv(py, [py, __file__] + sys.argv[1:])
    sys.path.insert(0, str(HERE))
    from dpdpar_analysis.__main__ import main as analysis

    sys.exit(analysis(["fig2-reference"] + sys.argv[1:]))


if __name__ == "__main__":
    main()
