#!/usr/bin/env python3
"""PNG plots of dpd-par HDF5 output; run it through scripts/plots.sh, which provides the venv
(scripts/pyenv.sh --plots).

For each FILE.h5, one plot per kind of data it holds (a missing group skips that plot):
  <stem>-rdf.png            g(r) against r / R_SE (Pan et al., PRE 78, 046706 (2008), Fig. 1)
  <stem>-msd.png            MSD(t) with the 6 D t line fitted over the file's fit window
  <stem>-profile.png        reverse-Poiseuille velocity profile with the parabola of the measured mu
  <stem>-error-vs-time.png  relative standard error of each headline against wall-clock time
and with --fig2 CSV (header fluid,re,re_err,cs,cs_err) the drag coefficient against Re (Fig. 2).
Prints the path of each PNG written.
"""
import argparse
import csv
import math
import sys
import tomllib
from pathlib import Path

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from dpdpar_analysis import physics  # noqa: E402
from dpdpar_analysis.constants import FULL_SLIP_CS, STOKES_CS  # noqa: E402


def result(f, name):
    """(mean, stderr, attrs) of /results/<name>; None if absent or NaN (a run with no samples)."""
    ds = f.get(f"results/{name}")
    if ds is None or not math.isfinite(float(ds[()])):
        return None
    return float(ds[()]), float(ds.attrs.get("stderr", math.nan)), ds.attrs


def scene(f):
    """The resolved scene the run used, as a dict."""
    ds = f.get("parameters/resolved_toml")
    return tomllib.loads(ds.asstr()[()]) if ds is not None else {}


def samples(group):
    n = group.attrs.get("samples")
    return f" ({n} samples)" if n is not None else ""


def new_axes(width=7.0):
    return plt.subplots(figsize=(width, 5), layout="constrained")


def save(fig, path):
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(path)


def stokes_einstein_radius(f, sc, given):
    """(R_SE, where it came from), or (None, None) when nothing gives it."""
    if given is not None:
        return given, "from --r-se"
    ds = f.get("results/stokes_einstein_radius")
    if ds is not None and math.isfinite(float(ds[()])):
        return float(ds[()]), "from the file"
    mu, d = result(f, "viscosity"), result(f, "diffusion")
    if mu and d:
        return physics.stokes_einstein_radius(mu[0], d[0], sc.get("kt", 1.0)), r"$k_BT/6\pi\mu D$"
    return None, None


def plot_rdf(f, src, args):
    g = f["rdf"]
    r, gr = g["r"][()], g["g"][()]
    sc = scene(f)
    rc = sc.get("rc", 1.0)
    r_se, how = stokes_einstein_radius(f, sc, args.r_se)
    fig, ax = new_axes()
    if r_se:
        ax.plot(r / r_se, gr)
        ax.set_xlabel(rf"$r/R_{{SE}}$   ($R_{{SE}}$ = {r_se / rc:.4g} $r_c$, {how})")
    else:
        ax.plot(r / rc, gr)
        ax.set_xlabel(r"$r/r_c$   (no $R_{SE}$: the file has no viscosity and diffusion; see --r-se)")
    ax.axhline(1, color="0.6", lw=0.8, ls="--")
    ax.set_ylabel("g(r)")
    ax.set_xlim(left=0)
    ax.set_title(f"{src.name}: radial distribution function{samples(g)}")
    save(fig, args.out / f"{src.stem}-rdf.png")


def plot_msd(f, src, args):
    g = f["msd"]
    t = g["time"][()]
    curves = np.atleast_2d(g["msd"][()])
    if curves.shape[-1] != len(t):  # one column per window: make rows the curves
        curves = curves.T
    msd = curves.mean(axis=0)
    fig, ax = new_axes()
    if len(curves) > 1:
        for c in curves:
            ax.plot(t, c, color="0.75", lw=0.7)
    windows = g.attrs.get("windows", len(curves) if len(curves) > 1 else None)
    ax.plot(t, msd, "C0", label="MSD" + (f", mean of {windows} windows" if windows else ""))

    a, b = g.attrs.get("fit_from"), g.attrs.get("fit_to")
    in_fit = (t >= a) & (t <= b) if a is not None and b is not None else np.zeros(len(t), bool)
    d = result(f, "diffusion")
    if d:
        dval, derr, attrs = d
        label = rf"$6Dt + c$: D = {dval:.4g} $\pm$ {derr:.2g} (n_eff = {attrs.get('n_eff', math.nan):.3g})"
    elif in_fit.sum() >= 2:  # no headline D: fit the curve itself
        dval = np.polyfit(t[in_fit], msd[in_fit], 1)[0] / 6
        label = rf"least-squares $6Dt + c$ on the curve: D = {dval:.4g}"
    else:
        dval = None
    if dval is not None:
        # The code fits each window's slope only, so the intercept is the one that best
        # matches the mean curve over the fit window at that slope.
        c = float(np.mean(msd[in_fit] - 6 * dval * t[in_fit])) if in_fit.any() else 0.0
        ax.plot(t, 6 * dval * t + c, "C3--", label=label)
    if in_fit.any():
        ax.axvspan(a, b, color="C1", alpha=0.15, label=f"fit window [{a:g}, {b:g}]")
    ax.set_xlabel("t (DPD time units)")
    ax.set_ylabel(r"MSD ($r_c^2$)")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.legend()
    ax.set_title(f"{src.name}: mean-squared displacement")
    save(fig, args.out / f"{src.stem}-msd.png")


def plot_profile(f, src, args):
    g = f["profile"]
    z, v = g["position"][()], g["velocity"][()]
    axis = int(g.attrs.get("axis", 2))
    sc = scene(f)
    # The reverse-Poiseuille force pushes along x (src/physics/external.rs), so u_x is the flow.
    u = v[:, 0] if v.ndim == 2 else v
    fig, ax = new_axes()
    note = None
    # No per-bin spread is stored, so the points carry no error bars.
    ax.plot(z, u, "o", ms=4, label=f"measured mean per bin{samples(g)}")

    force, mu = sc.get("reverse_poiseuille_g"), result(f, "viscosity")
    if force and mu and axis == 2 and "box_length" in sc and "density" in sc:
        lz, n, rc = sc["box_length"][axis], sc["density"], sc.get("rc", 1.0)
        h = lz / 2
        zz = np.linspace(0, lz, 401)
        shape = np.where(zz <= h, zz * (h - zz), -(zz - h) * (lz - zz))
        mval, merr, _ = mu
        ax.plot(zz, n * force / (2 * mval) * shape, "C3-",
                label=rf"analytic with measured $\mu$ = {mval:.4g} $\pm$ {merr:.2g} (band: $\pm$1 stderr)")
        if 0 < merr < mval:
            ax.fill_between(zz, n * force / (2 * (mval - merr)) * shape,
                            n * force / (2 * (mval + merr)) * shape, color="C3", alpha=0.2, lw=0)
        # The viscosity fit leaves out bins within rc of the force switches; show which.
        for k, z0 in enumerate((0, h, lz)):
            ax.axvspan(max(z0 - rc, 0), min(z0 + rc, lz), color="0.9", zorder=0,
                       label=r"not fitted (within $r_c$ of a force switch)" if k == 0 else None)
        res = g.attrs.get("poiseuille_rms_residual_over_umax")
        note = f"n = {n:g}, g = {force:g}, $L_z$ = {lz:g}"
        if res is not None:
            note += f", rms residual / $u_{{max}}$ = {res:.3g}"
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_xlabel(f"{'xyz'[axis]} ($r_c$)")
    ax.set_ylabel(r"$u_x$ (DPD velocity units)")
    # Below the axes: the profile spans the whole box, so there is no empty corner.
    fig.legend(loc="outside lower center", ncols=2, fontsize=9, title=note, title_fontsize=9)
    ax.set_title(f"{src.name}: {'reverse-Poiseuille ' if force else ''}velocity profile")
    save(fig, args.out / f"{src.stem}-profile.png")


def plot_history(f, src, args):
    fig, ax = new_axes()
    ref = None  # first point of the longest series anchors the t^-1/2 line
    walls = []
    for name, g in sorted(f["history"].items()):
        val = g["value"][()]
        if val.ndim != 2 or val.shape[1] < 4:
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            wall, rel = val[:, 0], val[:, 3] / np.abs(val[:, 2])
        ok = np.isfinite(wall) & np.isfinite(rel) & (wall > 0) & (rel > 0)
        if not ok.any():
            continue
        ax.plot(wall[ok], rel[ok], "o-", ms=4, label=name)
        walls.extend(wall[ok])
        if ref is None or ok.sum() > ref[0]:
            ref = (ok.sum(), wall[ok][0], rel[ok][0])
    if ref is None:
        plt.close(fig)
        return
    w = np.geomspace(min(walls) / 1.5, max(walls) * 1.5, 50)
    ax.plot(w, ref[2] * np.sqrt(ref[1] / w), "k:", label=r"slope $-1/2$")
    ax.set_xscale("log")
    ax.set_yscale("log")
    # Over less than a decade matplotlib labels the minor ticks too, and they overlap.
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("wall-clock time (s)")
    ax.set_ylabel("relative error  stderr / |mean|")
    ax.legend()
    ax.set_title(f"{src.name}: relative error against run time")
    save(fig, args.out / f"{src.stem}-error-vs-time.png")


def plot_fig2(path, args):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    missing = {"fluid", "re", "re_err", "cs", "cs_err"} - set(rows[0] if rows else ())
    if missing:
        raise ValueError(f"{path}: no rows or missing columns {sorted(missing)}")

    def column(sel, key):  # an empty cell (e.g. no error estimate) becomes NaN
        return np.array([float(r[key]) if r[key].strip() else math.nan for r in sel])

    fig, ax = new_axes(9.0)
    fluids = sorted({int(r["fluid"]) for r in rows})
    for k, fluid in enumerate(fluids):
        sel = [r for r in rows if int(r["fluid"]) == fluid]
        # fig2.sh's cs_fig2 drops the Hasimoto correction above Re = 0.1, as the paper does.
        cs = "cs_fig2" if "cs_fig2" in sel[0] else "cs"
        ax.errorbar(column(sel, "re"), column(sel, cs), xerr=column(sel, "re_err"),
                    yerr=column(sel, f"{cs}_err"), fmt="osD^v<>p*"[k % 9], ms=5, capsize=2,
                    ls="none", label=f"fluid {fluid}")
    re = column(rows, "re")
    re = re[np.isfinite(re) & (re > 0)]
    lo = min(1e-3, re.min() / 1.5) if re.size else 1e-3
    hi = max(1.0, re.max() * 1.5) if re.size else 1.0
    x = np.geomspace(lo, hi, 200)
    ax.axhline(STOKES_CS, color="k", lw=1, label=r"Stokes (no slip), $C_s = 6$")
    ax.axhline(FULL_SLIP_CS, color="k", lw=1, ls="--", label=r"full slip, $C_s = 4$")
    ax.plot(x, physics.oseen_cs(x), "k-.", lw=1, label=r"Oseen, $C_s = 6(1 + 3Re/16)$")
    ax.set_xscale("log")
    ax.set_xlim(lo, hi)
    ax.set_xlabel("Re")
    ax.set_ylabel(r"$C_s = F_D / (\pi \mu R U)$")  # so that Stokes' 6 pi mu R U is C_s = 6
    ax.legend(fontsize=9, loc="upper left", bbox_to_anchor=(1.01, 1))  # outside: keeps the points clear
    ax.set_title(f"{path.name}: drag coefficient against Reynolds number")
    save(fig, args.out / "fig2.png")
    if "pe" in rows[0]:
        plot_fig2_pe(rows, column, path, args)


def plot_fig2_pe(rows, column, path, args):
    """Cs (Eq. 10) against the Peclet number Re Sc (Eq. 13): the departure from 6 follows Pe."""
    fig, ax = new_axes(9.0)
    for k, fluid in enumerate(sorted({int(r["fluid"]) for r in rows})):
        sel = [r for r in rows if int(r["fluid"]) == fluid]
        ax.errorbar(column(sel, "pe"), column(sel, "cs"), yerr=column(sel, "cs_err"),
                    fmt="osD^v<>p*"[k % 9], ms=5, capsize=2, ls="none", label=f"fluid {fluid}")
    ax.axhline(STOKES_CS, color="k", lw=1, label=r"Stokes (no slip), $C_s = 6$")
    ax.set_xscale("log")
    ax.set_xlabel("Pe = Re Sc (Eq. 13)")
    ax.set_ylabel(r"$C_s = F_D / (\pi \mu R_{SE} U_\infty)$ (Eq. 10)")
    ax.legend(fontsize=9, loc="upper left", bbox_to_anchor=(1.01, 1))
    ax.set_title(f"{path.name}: drag coefficient against Peclet number")
    save(fig, args.out / "fig2-pe.png")


PLOTS = [("rdf", plot_rdf), ("msd", plot_msd), ("profile", plot_profile), ("history", plot_history)]


def main():
    p = argparse.ArgumentParser(prog="plots.sh", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("files", nargs="*", type=Path, metavar="FILE.h5")
    p.add_argument("--out", type=Path, default=Path("plots"), help="output directory (default: ./plots)")
    p.add_argument("--r-se", type=float, help="Stokes-Einstein radius for g(r), overriding the file")
    p.add_argument("--fig2", type=Path, metavar="CSV", help="runs for Fig. 2: fluid,re,re_err,cs,cs_err")
    args = p.parse_args()
    if not args.files and not args.fig2:
        p.error("give at least one FILE.h5 or --fig2 CSV")
    args.out.mkdir(parents=True, exist_ok=True)

    failed = False
    for path in args.files:
        try:
            f = h5py.File(path, "r")
        except OSError as e:
            print(f"plots: cannot open {path}: {e}", file=sys.stderr)
            failed = True
            continue
        with f:
            for group, plot in PLOTS:
                if group in f:
                    try:
                        plot(f, path, args)
                    except (KeyError, ValueError, IndexError, tomllib.TOMLDecodeError) as e:
                        print(f"plots: {path}: skipping /{group}: {e}", file=sys.stderr)
    if args.fig2:
        try:
            plot_fig2(args.fig2, args)
        except (OSError, ValueError, KeyError) as e:
            print(f"plots: cannot plot Fig. 2 from {args.fig2}: {e}", file=sys.stderr)
            failed = True
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
