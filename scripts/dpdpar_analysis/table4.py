"""python -m dpdpar_analysis table4 FILE.h5 ...: Table IV (docs/results/walls.md) from runs of
inputs/walls/table4-uniform.toml and table4-poiseuille.toml, one row per file and one per
(boundary, flow) combining its runs by the error-weighted mean of Cs, with the paper's value
beside it. A file of an interrupted run counts (its /results cover what it sampled).

Two columns beyond the paper's convention (Cs with R_SE from D in the L = 10 box of Table II
and U_inf from Eq. 14 or 15):
- "images": U_inf also holds the far wall and the periodic images of the 15 x 6 box, at the
  point-force level (scripts/slit_reference.py): U_inf - F delta / mu, so that
  Cs x 1 / (1 - pi R_SE Cs delta);
- "R_SE,inf": and R_SE = kBT / (6 pi mu D_inf), D_inf fitted as D_inf - b / L to fluid 7's D
  at L = 10, 15 and 20 (data/fluid7-diffusion-box-size.csv, the MSD windows of Table II):
  a body's own radius, where R_SE carries the box D was measured in. The measured b is
  0.039 +- 0.012, below Yeh and Hummer's 2.837297 kBT / (6 pi mu) = 0.092 (J. Phys. Chem. B
  108, 15873 (2004)), whose R_inf (0.2024) would raise Cs by 6 % instead of 2.5 %.
`--from-csv data/table4.csv` recomputes the table from stored rows (the latest file of each
run) with the geometry of the shipped scenes.

A run of inputs/walls/table4-poiseuille-pair.toml (variant "pair": two particles, each at
h = 2 from its nearer wall, half a box apart) gives F as the mean of the two drags, Cs by
Eq. 15 as for one particle, and "images" then also holds the other particle's array
(slit_reference.py --partner)."""
import csv
import math
import os
import sys
import tomllib

from . import h5run, physics
from .text import csv_line

PAPER = {("fbc", "uniform"): 0.892, ("fbc", "poiseuille"): 0.902,
         ("ebc", "uniform"): 1.009, ("ebc", "poiseuille"): 0.971}
COLUMNS = ["file", "boundary", "flow", "seed", "status", "sampled_t", "wall_s",
           "drag", "drag_err", "u_inf", "u_inf_err", "re", "cs6", "cs6_err", "paper", "variant"]
# Fluid 7's R_SE from D_inf = 0.15434 +- 0.00078 (the 1/L fit to
# data/fluid7-diffusion-box-size.csv; chi2 0.24 for 1 dof) with mu = 1.641.
R_SE_INF = 0.20947
SCENES = {"uniform": "inputs/walls/table4-uniform.toml",
          "poiseuille": "inputs/walls/table4-poiseuille.toml"}
PAIR_SCENE = "inputs/walls/table4-poiseuille-pair.toml"


_DELTA = {}


def image_delta(flow, box, h, partner=None):
    """mu delta: the periodic slit's G_x at the body less the term Eq. 14 or 15 holds;
    `partner` (dx, dy, z): a second body of the same drag, whose array adds its flow."""
    key = (flow, tuple(box), h, partner)
    if key not in _DELTA:
        sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
        import slit_reference as slit
        lx, ly, gap = box
        own, images = slit.periodic_slit(h, gap, lx, ly)
        d = own + images - slit.eq_term(14 if flow == "uniform" else 15, h, gap)
        if partner:
            d += slit.partner_delta(h, partner[2], gap, lx, ly, partner[0], partner[1])
        _DELTA[key] = d
    return _DELTA[key]


def corrected(r, box, h, r_se, partner=None, r_se_inf=R_SE_INF):
    """Adds cs6_images and cs6_inf (with their errors, the same relative error) to row r."""
    d = image_delta(r["flow"], box, h, partner)
    factor = 1.0 / (1.0 - 6 * math.pi * r_se * r["cs6"] * d)
    r["cs6_images"] = r["cs6"] * factor
    r["cs6_inf"] = r["cs6_images"] * r_se / r_se_inf
    rel = r["cs6_err"] / r["cs6"] if r["cs6"] else float("nan")
    r["cs6_images_err"] = rel * r["cs6_images"]
    r["cs6_inf_err"] = rel * r["cs6_inf"]
    r["r_se"], r["r_se_inf"] = r_se, r_se_inf
    return r


def scene_geometry(sc):
    """(box, h, R_SE, partner) of a resolved scene: h the body's height above the lower
    wall; partner (dx, dy, z) of a second particle, or None."""
    ref = sc.get("observe", {}).get("reference", {})
    bodies = sc.get("particles", [])
    h = bodies[0]["position"][2] if bodies else float("nan")
    return sc["box_length"], h, ref.get("stokes_einstein_radius"), partner_of(bodies)


def partner_of(particles):
    """(dx, dy, z) of the second of two placed particles relative to the first, or None."""
    if len(particles) != 2:
        return None
    (x0, y0, _), (x1, y1, z1) = (p["position"] for p in particles)
    return (x1 - x0, y1 - y0, z1)


def pair_cs(sc, f, f_err):
    """(u_inf, its error, Cs, Cs error, Re) of one particle of a pair run by Eq. 15 (as the
    engine gives them for one particle, src/observe/stokes.rs), F the mean of the two drags;
    the errors of F, mu and R_SE propagated by central differences, taken as independent."""
    ref = sc["observe"]["reference"]
    h, gap = ref["height"], sc["box_length"][2]
    nf = sc["density"] * sc["species"][0]["body_force"][0]
    rho = sc["density"] * sc["species"][0]["mass"]

    def numbers(f, mu, r_se):
        u_inf = physics.wall_poiseuille_u_inf(f, mu, r_se, h, gap, nf)
        return (u_inf, physics.drag_coefficient(f, mu, r_se, u_inf),
                physics.reynolds(u_inf, rho, r_se, mu))

    x = [f, ref["viscosity"], ref["stokes_einstein_radius"]]
    sig = [f_err, ref.get("viscosity_err", 0.0), ref.get("stokes_einstein_radius_err", 0.0)]
    u_inf, cs, re = numbers(*x)
    var_u, var = 0.0, 0.0
    for k in range(3):
        up, down = list(x), list(x)
        up[k] += sig[k]
        down[k] -= sig[k]
        hi, lo = numbers(*up), numbers(*down)
        var_u += ((hi[0] - lo[0]) / 2) ** 2
        var += ((hi[1] - lo[1]) / 2) ** 2
    return u_inf, math.sqrt(var_u), cs, math.sqrt(var), re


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
        box, h, r_se, partner = scene_geometry(sc)
        f = r.result("drag_x")
        row = {"file": os.path.basename(path), "boundary": boundary, "flow": flow,
               "seed": sc["run"]["seed"], "status": r.attrs.get("status", ""),
               "sampled_t": sampled(r, sc), "wall_s": f.wall_seconds,
               "paper": PAPER[(boundary, flow)], "variant": ""}
        if partner:
            if flow != "poiseuille":
                raise SystemExit(f"{path}: a pair run is for Poiseuille flow (Eq. 15)")
            # drag_x is the sum over both particles; their mean is one particle's drag.
            fm, fe = f.value / 2, f.stderr / 2
            u_inf, u_err, cs, cs_err, re = pair_cs(sc, fm, fe)
            row.update(drag=fm, drag_err=fe, u_inf=u_inf, u_inf_err=u_err, re=re,
                       cs6=cs / 6, cs6_err=cs_err / 6, variant="pair")
        else:
            cs, u = r.result("cs"), r.result("u_inf")
            row.update(drag=f.value, drag_err=f.stderr, u_inf=u.value, u_inf_err=u.stderr,
                       re=r.result("reynolds").value, cs6=cs.value / 6, cs6_err=cs.stderr / 6)
        return corrected(row, box, h, r_se, partner)


def rows_from_csv(path):
    """The latest file (most sampled time) of each run (boundary, flow, seed, variant) in a
    CSV of `--csv`, with the shipped scenes' geometry."""
    geometry = {}
    for key, scene in list(SCENES.items()) + [(("poiseuille", "pair"), PAIR_SCENE)]:
        with open(scene, "rb") as f:
            t = tomllib.load(f)
        geometry[key] = (t["box"]["length"], t["particles"][0]["position"][2],
                         t["reference"]["stokes_einstein_radius"], partner_of(t["particles"]))
    latest = {}
    with open(path) as f:
        for c in csv.DictReader(f):
            key = (c["boundary"], c["flow"], c["seed"], c.get("variant", "").split(",")[0])
            if key not in latest or float(c["sampled_t"]) > float(latest[key]["sampled_t"]):
                latest[key] = c
    rows = []
    for (b, flow, seed, variant), c in sorted(latest.items()):
        r = {k: c[k] for k in ("file", "boundary", "flow", "seed", "status")}
        for k in ("sampled_t", "wall_s", "drag", "drag_err", "u_inf", "u_inf_err", "re", "cs6",
                  "cs6_err", "paper"):
            r[k] = float(c[k])
        r["variant"] = variant
        rows.append(corrected(r, *geometry[(flow, variant) if variant == "pair" else flow]))
    return rows


def sampled(r, sc):
    """Simulated time sampled by the whole run, a continuation's earlier part included."""
    last = float(r.attrs.get("final_step", 0))
    return max(0.0, last - sc["run"]["equilibrate"]) * sc["run"]["dt"]


def combine(rows, column="cs6"):
    """Error-weighted mean of Cs/6 (or a corrected column) per (boundary, flow, variant); the
    walls' times add."""
    out = {}
    for r in rows:
        v, e = r[column], r[column + "_err"]
        if not (e > 0 and math.isfinite(v)):
            continue
        k = (r["boundary"], r["flow"], r.get("variant", ""))
        w = 1.0 / e ** 2
        a = out.setdefault(k, [0.0, 0.0, 0.0, 0.0, 0, 0.0])
        a[0] += w * v
        a[1] += w
        a[2] += r["wall_s"]
        a[3] += r["sampled_t"]
        a[4] += 1
        a[5] += w * r["re"]
    return {k: (a[0] / a[1], a[1] ** -0.5, a[2], a[3], a[4], a[5] / a[1]) for k, a in out.items()}


def report(a):
    rows = rows_from_csv(a.from_csv) if a.from_csv else [row(p) for p in a.files]
    for r in rows:
        print(f"{r['file']}: {r['boundary']} {r['flow']}, seed {r['seed']}, {r['status']}, "
              f"t = {r['sampled_t']:.0f}, Re = {r['re']:.4f}, Cs/6 = {r['cs6']:.4f} +- {r['cs6_err']:.4f} "
              f"(paper {r['paper']}); with images {r['cs6_images']:.4f}, with R_SE,inf "
              f"{r['cs6_inf']:.4f}; wall {r['wall_s']:.0f} s")
    print()
    r_se = {r["r_se"] for r in rows}
    r_inf = {round(r["r_se_inf"], 4) for r in rows}
    print(f"Cs/6: the paper's convention (R_SE = {', '.join(map(str, sorted(r_se)))} from D at L = "
          f"10, Eq. 14 or 15); + images: the far wall and the box's periodic images "
          f"(scripts/slit_reference.py); + R_SE,inf: and R_SE = {', '.join(map(str, sorted(r_inf)))} "
          f"from D_inf.\n")
    print("| boundary | flow | variant | runs | Re | Cs/6 | + images | + R_SE,inf | paper | sampled t | wall (core-s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    images, inf = combine(rows, "cs6_images"), combine(rows, "cs6_inf")
    for k, (m, e, wall, t, n, re) in sorted(combine(rows).items()):
        b, flow, variant = k
        print(f"| {b.upper()} | {flow} | {variant} | {n} | {re:.3f} | {m:.3f} +- {e:.3f} | "
              f"{images[k][0]:.3f} +- {images[k][1]:.3f} | {inf[k][0]:.3f} +- {inf[k][1]:.3f} | "
              f"{PAPER[(b, flow)]} | {t:.0f} | {wall:.0f} |")
    # One particle at the default controllers and pairs: the same Cs once both corrections
    # hold, so their error-weighted mean is the row's best value.
    paired = {(r["boundary"], r["flow"]) for r in rows if r.get("variant") == "pair"}
    both = [dict(r, variant="one and pairs") for r in rows
            if r.get("variant", "") in ("", "defaults", "pair")
            and (r["boundary"], r["flow"]) in paired]
    if both:
        for (b, flow, _), (m, e, wall, t, n, re) in sorted(combine(both, "cs6_inf").items()):
            print(f"\n{b.upper()} {flow}, single particles and pairs ({n} runs, {t:.0f} time "
                  f"units sampled, {wall:.0f} core-s): Cs/6 + images + R_SE,inf = {m:.3f} +- {e:.3f}")
    if a.csv:
        new = not os.path.exists(a.csv) or os.path.getsize(a.csv) == 0
        with open(a.csv, "a") as f:
            if new:
                f.write(",".join(COLUMNS) + "\n")
            for r in rows:
                f.write(csv_line([str(r[c]) for c in COLUMNS]) + "\n")
    return 0
