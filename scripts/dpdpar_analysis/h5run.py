"""One run's HDF5 file, read by name (README, "Output layout (HDF5)").

    with Run(path) as r:
        mu = r.result("viscosity")          # Estimate(value, stderr, n_eff, wall_seconds, plateau)
        r.scene["run"]["dt"]                # /parameters/resolved_toml, parsed
        r.attrs["status"]                   # /parameters attributes
        r.curve("msd")                      # {"time": array, "msd": array, "attrs": {...}}
"""
import math
import os
import tomllib
from dataclasses import dataclass

# A live file (a run still writing) is readable only without HDF5's file locking.
os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")
import h5py  # noqa: E402


@dataclass(frozen=True)
class Estimate:
    """A /results entry: the mean and its attributes (NaN where the file has none)."""

    value: float
    stderr: float = math.nan
    n_eff: float = math.nan
    wall_seconds: float = math.nan
    plateau: bool = False

    @classmethod
    def missing(cls):
        return cls(math.nan)


def _plain(v):
    """An HDF5 attribute as a Python value (str for strings, float or int for numbers)."""
    if isinstance(v, bytes):
        return v.decode()
    if hasattr(v, "item"):
        return v.item()
    return v


class Run:
    def __init__(self, path):
        self.path = str(path)
        self.f = h5py.File(self.path, "r")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        self.f.close()

    @property
    def attrs(self):
        """/parameters attributes: status, final_step, n_ranks, hasimoto_coefficient, ..."""
        return {k: _plain(v) for k, v in self.f["parameters"].attrs.items()}

    @property
    def scene(self):
        """The scene as the run resolved it (every default filled in)."""
        return tomllib.loads(self.f["parameters/resolved_toml"].asstr()[()])

    def has_result(self, name):
        return f"results/{name}" in self.f

    def result(self, name):
        """/results/<name>; Estimate.missing() (all NaN) when the file has no such entry."""
        ds = self.f.get(f"results/{name}")
        if ds is None:
            return Estimate.missing()
        a = ds.attrs
        return Estimate(
            float(ds[()]),
            float(a.get("stderr", math.nan)),
            float(a.get("n_eff", math.nan)),
            float(a.get("wall_seconds", math.nan)),
            bool(a.get("plateau", 0)),
        )

    def curve(self, group):
        """A curve group (/profile, /msd, /rdf) as {dataset: array, "attrs": {...}}."""
        g = self.f[group]
        out = {k: g[k][()] for k in g if isinstance(g[k], h5py.Dataset)}
        out["attrs"] = {k: _plain(v) for k, v in g.attrs.items()}
        return out

    def samples(self):
        """Sample steps the run took (one temperature row each)."""
        ds = self.f.get("observables/temperature/step")
        return 0 if ds is None else int(ds.shape[0])

    def sampled_time(self):
        """Simulated time over which the observables were sampled, from run.equilibrate to
        the last step: a continued run's results carry its earlier part too (the checkpoint
        holds the accumulators), though its series start at the restart."""
        sc = self.scene
        last = self.attrs.get("final_step")
        if last is None:
            return self.samples() * float(sc["observe"]["every"]) * sc["run"]["dt"]
        return max(0.0, float(last) - sc["run"]["equilibrate"]) * sc["run"]["dt"]

    def completed(self):
        """True when the run finished (not interrupted, not unstable) and wrote /results."""
        return self.attrs.get("status") == "completed" and "results" in self.f

    def hasimoto_coefficient(self):
        c = self.attrs.get("hasimoto_coefficient")
        if c is None:
            raise KeyError(f"{self.path}: no /parameters@hasimoto_coefficient (a scene without [reference])")
        return float(c)


def completed(path):
    """True when path is a finished run's file (for REUSE); False if absent or unreadable."""
    try:
        with Run(path) as r:
            return r.completed()
    except (OSError, KeyError):
        return False


def n_fluid(scene):
    """Free fluid particles: density times the box volume, rounded as the binary does."""
    lx, ly, lz = scene["box_length"]
    return int(math.floor(scene["density"] * lx * ly * lz + 0.5))


def total_body_force(scene, axis=0):
    """N_free f: the body force on every free particle (fluid, then placed non-frozen ones)."""
    species = scene["species"]
    total = species[0]["body_force"][axis] * n_fluid(scene)
    for p in scene.get("particles", []):
        s = species[p["species"]]
        if not s["frozen"]:
            total += s["body_force"][axis]
    return total


_HASIMOTO_PROBE = None


def hasimoto_coefficient(binary=None, scene=None):
    """Eq. 10's coefficient as the binary uses it, for the analysis that has no run file at hand
    (fig2 scenes, rereferenced rows): a zero-step run of a scene with [reference] writes it to
    /parameters. Cached for the process; DPD_HASIMOTO_FROM=run.h5 names a file that has it."""
    global _HASIMOTO_PROBE
    if _HASIMOTO_PROBE is not None:
        return _HASIMOTO_PROBE
    import subprocess
    import tempfile
    from pathlib import Path

    given = os.environ.get("DPD_HASIMOTO_FROM")
    if given:
        with Run(given) as r:
            _HASIMOTO_PROBE = r.hasimoto_coefficient()
        return _HASIMOTO_PROBE
    root = Path(__file__).resolve().parents[2]
    binary = binary or root / "target/release/dpd-par"
    scene = scene or root / "inputs/single-particle.toml"
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "probe.h5"
        p = subprocess.run([str(binary), str(scene), "--steps", "0", "--output", str(out)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if p.returncode != 0:
            raise RuntimeError(f"{binary} {scene} --steps 0 failed: {p.stderr.strip()}")
        with Run(out) as r:
            _HASIMOTO_PROBE = r.hasimoto_coefficient()
    return _HASIMOTO_PROBE


def latest_runs(out):
    """The newest file of each tag in OUT: {tag: path}."""
    runs = {}
    for name in os.listdir(out):
        if not name.endswith(".h5") or name.endswith(".checkpoint.h5"):
            continue
        stem = name[:-3]
        tag, _, n = stem.rpartition("-")
        if not n.isdigit():
            continue
        if tag not in runs or int(n) > runs[tag][0]:
            runs[tag] = (int(n), os.path.join(out, name))
    return {t: p for t, (_, p) in runs.items()}
