"""python -m dpdpar_analysis table4 FILE.h5 ...: Table IV (docs/results/walls.md) from runs of
inputs/walls/table4-uniform.toml and table4-poiseuille.toml, one row per file and one per
(boundary, flow) combining its runs by the error-weighted mean of Cs, with the paper's value
beside it. A file of an interrupted run counts (its /results cover what it sampled)."""
import math
import os

from . import h5run
from .text import csv_line

PAPER = {("fbc", "uniform"): 0.892, ("fbc", "poiseuille"): 0.902,
         ("ebc", "uniform"): 1.009, ("ebc", "poiseuille"): 0.971}
COLUMNS = ["file", "boundary", "flow", "seed", "status", "sampled_t", "wall_s",
           "drag", "drag_err", "u_inf", "u_inf_err", "re", "cs6", "cs6_err", "paper"]


def row(path):
    with h5run.Run(path) as r:
        if "parameters/resolved_toml" not in r.f:
            raise SystemExit(f"{path}: not a dpd-par output file (a checkpoint?)")
        sc = r.scene
        ref = sc.get("observe", {}).get("reference", {})
        correction = ref.get("correction", "")
        flow = {"wall-uniform": "uniform", "wall-poiseuille": "poiseuille"}.get(correction)
        if flow is None:
            raise SystemExit(f"{path}: not a Table IV run (reference.correction = {correction!r})")
        boundary = sc["walls"]["boundary"]
        cs, f, u = r.result("cs"), r.result("drag_x"), r.result("u_inf")
        return {
            "file": os.path.basename(path), "boundary": boundary, "flow": flow,
            "seed": sc["run"]["seed"], "status": r.attrs.get("status", ""),
            "sampled_t": sampled(r, sc), "wall_s": cs.wall_seconds,
            "drag": f.value, "drag_err": f.stderr, "u_inf": u.value, "u_inf_err": u.stderr,
            "re": r.result("reynolds").value, "cs6": cs.value / 6, "cs6_err": cs.stderr / 6,
            "paper": PAPER[(boundary, flow)],
        }


def sampled(r, sc):
    """Simulated time sampled by the whole run, a continuation's earlier part included."""
    last = float(r.attrs.get("final_step", 0))
    return max(0.0, last - sc["run"]["equilibrate"]) * sc["run"]["dt"]


def combine(rows):
    """Error-weighted mean of Cs/6 per (boundary, flow); the walls' times add."""
    out = {}
    for r in rows:
        if not (r["cs6_err"] > 0 and math.isfinite(r["cs6"])):
            continue
        k = (r["boundary"], r["flow"])
        w = 1.0 / r["cs6_err"] ** 2
        a = out.setdefault(k, [0.0, 0.0, 0.0, 0.0, 0, 0.0])
        a[0] += w * r["cs6"]
        a[1] += w
        a[2] += r["wall_s"]
        a[3] += r["sampled_t"]
        a[4] += 1
        a[5] += w * r["re"]
    return {k: (a[0] / a[1], a[1] ** -0.5, a[2], a[3], a[4], a[5] / a[1]) for k, a in out.items()}


def report(a):
    rows = [row(p) for p in a.files]
    for r in rows:
        print(f"{r['file']}: {r['boundary']} {r['flow']}, seed {r['seed']}, {r['status']}, "
              f"t = {r['sampled_t']:.0f}, Re = {r['re']:.4f}, Cs/6 = {r['cs6']:.4f} +- {r['cs6_err']:.4f} "
              f"(paper {r['paper']}), wall {r['wall_s']:.0f} s")
    print()
    print("| boundary | flow | runs | Re | Cs/6 | paper | sampled t | wall (core-s) |")
    print("|---|---|---|---|---|---|---|---|")
    for (b, flow), (m, e, wall, t, n, re) in sorted(combine(rows).items()):
        print(f"| {b.upper()} | {flow} | {n} | {re:.3f} | {m:.3f} +- {e:.3f} | {PAPER[(b, flow)]} | {t:.0f} | {wall:.0f} |")
    if a.csv:
        new = not os.path.exists(a.csv) or os.path.getsize(a.csv) == 0
        with open(a.csv, "a") as f:
            if new:
                f.write(",".join(COLUMNS) + "\n")
            for r in rows:
                f.write(csv_line([str(r[c]) for c in COLUMNS]) + "\n")
    return 0
