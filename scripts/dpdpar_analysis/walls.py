"""python -m dpdpar_analysis walls FILE.h5 ...: the profile of a walled run (inputs/walls/)
fitted with its error bars, and the viscosity it implies.

Each file is one run with [walls]; its /profile (docs/output.md) holds per bin the density,
velocity and temperature with standard errors. What the run is follows from its resolved
scene (/parameters/resolved_toml):

- Couette (the walls' x velocities differ, no body force): u_x(z) = s z + c fitted over the
  interior bins, those whose centre lies more than --exclude from each surface. The wall
  shear stress is (wall_drag_lower_x - wall_drag_upper_x) / 2 / (Lx Ly): the fluid drags
  the slower (lower) wall forward and holds the faster one back, so with s > 0 the lower
  wall's force is positive and the upper one's negative; mu = stress / s. The walls' drags
  are sampled instantaneous forces, whose noise is white (n_eff = samples) and each wall's
  own, so the stress's error is their errors in quadrature over 2 Lx Ly.
- channel (a body force f along x, walls at rest): u_x(z) = A z (H - z) + c over the
  interior bins gives mu = n f / (2 A), n the fluid's mean number density; the flow rate per
  unit width Q = sum_b u_b dz over all bins, against the no-slip n f H^3 / (12 mu), gives
  mu_Q = n f H^3 / (12 Q). Q is the fluid's x momentum over rho Lx Ly, whose slow
  fluctuations move all bins together, so its error is dz sum_b err_b (the bins fully
  correlated, the most their errors allow; independent runs of inputs/walls/channel.toml
  scatter by about that much, the quadrature sum is sqrt(bins) times smaller). A slip
  length b raises Q by the factor 1 + 6 b / H, so mu_Q is that much below mu.

Both also print the largest |n_b / n0 - 1| over the bins within rc of a wall and over all
bins (n0 the mean density over the bins), the temperature spread max |T_b / T_mean - 1|,
and the slips /results/slip_lower, slip_upper.

The fits are weighted least squares with the per-bin standard errors; their errors are
(X^T W X)^-1, not scaled by chi2/dof, which is printed beside them. They treat the bins as
independent, which the profile's slow modes are not: over five seeds of the shipped scenes
run 20000 steps (5000 to settle), the channel's A scattered by about its stated error, but
the Couette slope by 2 to 3 times its. A bin's error is also a lower bound when the run is
short against the profile's relaxation time H^2 / (pi^2 nu).

--mu-ref VALUE[:ERR] prints each mu's relative deviation from VALUE; --csv FILE appends one
row per run (the header first when FILE is new or empty).
"""
import math
import os
import sys

import numpy as np

from . import h5run
from .text import csv_line, read_csv, shortest

CSV_COLUMNS = [
    "file", "kind", "samples", "exclude", "fit_bins",
    "slope", "slope_err", "amplitude", "amplitude_err", "chi2_dof",
    "mu", "mu_err", "q", "q_err", "mu_q", "mu_q_err", "mu_ref", "mu_ref_err",
    "mu_dev", "mu_dev_err", "mu_q_dev", "mu_q_dev_err",
    "density_dev_wall", "density_dev_all", "temperature_mean", "temperature_spread",
    "slip_lower", "slip_lower_err", "slip_upper", "slip_upper_err",
]


class Unusable(Exception):
    """A file this analysis cannot read (no walls, no profile errors)."""


def wls(columns, y, err):
    """Weighted least squares y = sum_k p_k columns[k]: (p, covariance, chi2, dof)."""
    if len(y) <= len(columns):
        raise Unusable(f"{len(y)} bins with errors to fit {len(columns)} parameters: lower --exclude")
    x = np.column_stack(columns)
    w = 1.0 / err**2
    a = x.T @ (x * w[:, None])
    cov = np.linalg.inv(a)
    p = cov @ (x.T @ (w * y))
    r = (y - x @ p) / err
    return p, cov, float(r @ r), len(y) - len(columns)


def ratio_err(num, num_err, den, den_err):
    """num / den and its error, the relative errors in quadrature."""
    q = num / den
    return q, abs(q) * math.hypot(num_err / num, den_err / den)


def parse_ref(text):
    """VALUE[:ERR] as (value, err); err 0 when not given."""
    if text is None:
        return None
    v, _, e = text.partition(":")
    return float(v), float(e) if e else 0.0


def args_text(ref):
    """(value, err) as --mu-ref gave it."""
    v, e = ref
    return shortest(v) + (":" + shortest(e) if e else "")


def deviation(mu, mu_err, ref):
    """(mu / ref - 1, its error) with the reference's error in quadrature."""
    r, r_err = ref
    return mu / r - 1, math.hypot(mu_err / r, mu * r_err / r**2)


def read_run(path):
    """What the analysis needs from one walled run's file."""
    with h5run.Run(path) as r:
        sc = r.scene
        walls = sc.get("walls")
        if walls is None:
            raise Unusable("not a run with [walls]")
        if "profile/temperature_err" not in r.f:
            raise Unusable("/profile has no error bars (a run of an older dpd-par)")
        prof = r.curve("profile")
        if prof["attrs"]["samples"] < 2:
            raise Unusable("the profile has fewer than 2 samples (run.equilibrate >= run.steps?)")
        return {
            "scene": sc,
            "walls": walls,
            "z": prof["position"],
            "n": prof["density"],
            "n_err": prof["density_err"],
            "u": prof["velocity"][:, 0],
            "u_err": prof["velocity_err"][:, 0],
            "t": prof["temperature"],
            "t_err": prof["temperature_err"],
            "samples": prof["attrs"]["samples"],
            "results": {k: r.result(k) for k in (
                "wall_drag_lower_x", "wall_drag_upper_x", "slip_lower", "slip_upper")},
            "n_fluid": h5run.n_fluid(sc),
        }


def interior(d, exclude):
    """Bins whose centre is more than `exclude` from each surface and which have an error."""
    h = d["scene"]["box_length"][2]
    z, err = d["z"], d["u_err"]
    return (z > exclude) & (h - z > exclude) & np.isfinite(err) & (err > 0)


def couette(d, exclude):
    lx, ly, h = d["scene"]["box_length"]
    sel = interior(d, exclude)
    z, u, err = d["z"][sel], d["u"][sel], d["u_err"][sel]
    (s, c), cov, chi2, dof = wls([z, np.ones_like(z)], u, err)
    s_err = math.sqrt(cov[0, 0])
    lo, up = d["results"]["wall_drag_lower_x"], d["results"]["wall_drag_upper_x"]
    stress = (lo.value - up.value) / 2 / (lx * ly)
    stress_err = math.hypot(lo.stderr, up.stderr) / 2 / (lx * ly)
    mu, mu_err = ratio_err(stress, stress_err, s, s_err)
    du = d["walls"]["upper_velocity"][0] - d["walls"]["lower_velocity"][0]
    print("  u_x = s z + c over %d bins (|z - wall| > %s): s = %.5f +- %.5f (no-slip 2U/H = %.5f),"
          " c = %.5f +- %.5f, chi2/dof = %.2f (%d dof)" % (
              len(z), shortest(exclude), s, s_err, du / h, c, math.sqrt(cov[1, 1]), chi2 / dof, dof))
    print("  wall shear stress (F_lower - F_upper) / 2 / (Lx Ly) = %.5f +- %.5f (F_lower %.4f +- %.4f,"
          " F_upper %.4f +- %.4f)" % (stress, stress_err, lo.value, lo.stderr, up.value, up.stderr))
    print("  mu = stress / s = %.5f +- %.5f" % (mu, mu_err))
    return {"fit_bins": len(z), "slope": s, "slope_err": s_err, "chi2_dof": chi2 / dof,
            "mu": mu, "mu_err": mu_err}


def channel(d, exclude):
    sc = d["scene"]
    lx, ly, h = sc["box_length"]
    f = sc["species"][0]["body_force"][0]
    n = d["n_fluid"] / (lx * ly * h)
    sel = interior(d, exclude)
    z, u, err = d["z"][sel], d["u"][sel], d["u_err"][sel]
    (a, c), cov, chi2, dof = wls([z * (h - z), np.ones_like(z)], u, err)
    a_err = math.sqrt(cov[0, 0])
    mu, mu_err = ratio_err(n * f, 0.0, 2 * a, 2 * a_err)
    dz = h / len(d["z"])
    q = float(np.sum(d["u"]) * dz)
    q_err = float(np.sum(d["u_err"]) * dz)
    mu_q, mu_q_err = ratio_err(n * f * h**3 / 12, 0.0, q, q_err)
    print("  u_x = A z (H - z) + c over %d bins (|z - wall| > %s): A = %.6f +- %.6f, c = %.5f +- %.5f,"
          " chi2/dof = %.2f (%d dof)" % (len(z), shortest(exclude), a, a_err, c, math.sqrt(cov[1, 1]),
                                          chi2 / dof, dof))
    print("  mu = n f / (2 A) = %.5f +- %.5f (n = %.5f, f = %s)" % (mu, mu_err, n, shortest(f)))
    print("  flow rate per unit width Q = sum u dz = %.5f +- %.5f; mu_Q = n f H^3 / (12 Q) = %.5f +- %.5f"
          % (q, q_err, mu_q, mu_q_err))
    return {"fit_bins": len(z), "amplitude": a, "amplitude_err": a_err, "chi2_dof": chi2 / dof,
            "mu": mu, "mu_err": mu_err, "q": q, "q_err": q_err, "mu_q": mu_q, "mu_q_err": mu_q_err,
            "q_per_mu": n * f * h**3 / 12}


def structure(d):
    """Density deviations near the walls and overall, the temperature spread, the slips."""
    sc = d["scene"]
    h, rc = sc["box_length"][2], sc["rc"]
    z, n, n_err = d["z"], d["n"], d["n_err"]
    n0 = float(np.mean(n))
    dev = np.abs(n / n0 - 1)
    wall = (z < rc) | (h - z < rc)
    out = {}
    for label, key, sel in (("within rc of a wall", "density_dev_wall", wall),
                            ("over all bins", "density_dev_all", np.ones_like(wall))):
        i = np.flatnonzero(sel)[np.argmax(dev[sel])]
        out[key] = float(dev[i])
        print("  max |n/n0 - 1| %-19s = %.4f +- %.4f (bin at z = %.3f; n0 = %.4f)" % (
            label, dev[i], n_err[i] / n0, z[i], n0))
    t, t_err = d["t"], d["t_err"]
    ok = np.isfinite(t)
    t_mean = float(np.mean(t[ok]))
    tdev = np.abs(t / t_mean - 1)
    i = np.flatnonzero(ok)[np.argmax(tdev[ok])]
    out["temperature_mean"], out["temperature_spread"] = t_mean, float(tdev[i])
    print("  temperature: mean over bins %.5f, spread max |T/T_mean - 1| = %.4f +- %.4f (bin at z = %.3f)"
          % (t_mean, tdev[i], t_err[i] / t_mean, z[i]))
    for w in ("lower", "upper"):
        e = d["results"]["slip_" + w]
        out["slip_" + w], out["slip_" + w + "_err"] = e.value, e.stderr
    print("  slip: lower %.5f +- %.5f, upper %.5f +- %.5f" % (
        out["slip_lower"], out["slip_lower_err"], out["slip_upper"], out["slip_upper_err"]))
    return out


def kind(d):
    """couette, channel, or rest (neither: walls at rest, no force); None for both at once."""
    du = d["walls"]["upper_velocity"][0] - d["walls"]["lower_velocity"][0]
    f = d["scene"]["species"][0]["body_force"][0]
    if du != 0 and f != 0:
        return None
    return "couette" if du != 0 else "channel" if f != 0 else "rest"


def analyse(path, exclude, ref):
    d = read_run(path)
    k = kind(d)
    print("%s: %s, %d samples" % (path, k or "moving walls and a body force", d["samples"]))
    row = {"file": path, "kind": k or "mixed", "samples": d["samples"], "exclude": exclude}
    if k == "couette":
        row.update(couette(d, exclude))
    elif k == "channel":
        row.update(channel(d, exclude))
    else:
        print("  no viscosity: %s" % ("nothing drives the flow" if k else
                                       "neither a Couette nor a channel profile"))
    if ref is not None:
        row["mu_ref"], row["mu_ref_err"] = ref
        for name, key in (("mu", "mu"), ("mu_Q", "mu_q")):
            if key in row:
                dev, dev_err = deviation(row[key], row[key + "_err"], ref)
                row[key + "_dev"], row[key + "_dev_err"] = dev, dev_err
                print("  %-4s against mu_ref = %s: %+.2f +- %.2f %%" % (
                    name, args_text(ref), 100 * dev, 100 * dev_err))
        if "q_per_mu" in row:
            print("  no-slip Q at mu_ref: %.5f" % (row["q_per_mu"] / ref[0]))
    row.update(structure(d))
    return row


def cell(v):
    if v is None:
        return ""
    if isinstance(v, str):
        return v
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return "%.6g" % v


def append_csv(path, rows):
    new = not os.path.exists(path) or os.path.getsize(path) == 0
    if not new:
        header, _ = read_csv(path)
        if header != CSV_COLUMNS:
            raise Unusable("its header is not this analysis' columns")
    with open(path, "a") as fh:
        if new:
            fh.write(csv_line(CSV_COLUMNS) + "\n")
        for r in rows:
            fh.write(csv_line([cell(r.get(c)) for c in CSV_COLUMNS]) + "\n")


def report(args):
    ref = parse_ref(args.mu_ref)
    rows = []
    path = None
    try:
        for path in args.files:
            rows.append(analyse(path, args.exclude, ref))
        if args.csv:
            path = args.csv
            append_csv(args.csv, rows)
    except Unusable as e:
        print(f"{path}: {e}", file=sys.stderr)
        return 2
    return 0
