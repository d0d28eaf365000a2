"""The H5MD check of scripts/test.sh: MDAnalysis 2.x opens a run's snapshots and reads every
frame's positions and box as h5py does.

    python -m dpdpar_analysis.mda_check RUN.h5     (in target/mda-venv: scripts/pyenv.sh --mda)

DPD's reduced units are not units MDAnalysis knows (the file carries no `unit` attributes), so
the reader is asked not to convert them (convert_units=False); with conversion on, it refuses a
file without units.
"""
import sys

import h5py
import MDAnalysis
import numpy as np


def main(path):
    with h5py.File(path, "r") as f:
        pos = f["particles/all/position/value"][()]
        edges = f["particles/all/box/edges/value"][()]
        steps = f["particles/all/position/step"][()]
    n_frames, n = pos.shape[:2]
    if n_frames < 2:
        sys.exit(f"mda_check: {path} has {n_frames} frame(s); the check wants at least 2")
    u = MDAnalysis.Universe.empty(n, trajectory=True)
    u.load_new(path, format="H5MD", convert_units=False)
    if len(u.trajectory) != n_frames:
        sys.exit(f"mda_check: MDAnalysis reads {len(u.trajectory)} frames, h5py {n_frames}")
    for k, ts in enumerate(u.trajectory):
        # MDAnalysis keeps positions and box in float32.
        if not np.allclose(ts.positions, pos[k], rtol=1e-6, atol=1e-5):
            worst = np.abs(ts.positions - pos[k]).max()
            sys.exit(f"mda_check: frame {k} (step {steps[k]}): positions differ by up to {worst}")
        want = np.concatenate([edges[k], [90.0, 90.0, 90.0]])
        if not np.allclose(ts.dimensions, want, rtol=1e-6):
            sys.exit(f"mda_check: frame {k}: box {ts.dimensions}, the file's edges {edges[k]}")
    print(f"mda_check: MDAnalysis {MDAnalysis.__version__} reads {n_frames} frames of {n} particles "
          f"from {path}: positions and box as h5py reads them")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
