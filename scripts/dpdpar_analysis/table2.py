"""Table II (scripts/table2.sh): mu from reverse-Poiseuille runs, D from the MSD, R_SE (Eq. 7a)
and Sc for fluids 1-7 of inputs/fluids/, and the g/2 and dt/2 checks.

`plan` says which runs to make (table2.sh makes them), `tabulate` writes OUT/table2.md and
OUT/table2.csv from the runs' HDF5 files.
"""
import datetime
import math
import tomllib
from pathlib import Path

from . import h5run, physics
from .constants import PAPER_TABLE2, TABLE2_QUICK
from .text import shortest, wall1

ROOT = Path(__file__).resolve().parents[2]
CSV_HEADER = ("fluid,thermostat,dt,mu,mu_err,mu_paper,D,D_err,D_paper,R_SE,R_SE_err,Sc,Sc_err,"
              "wall_mu_s,wall_D_s")
LABEL = {"dpd": "DPD", "lowe-andersen": "Lowe-Andersen"}


def scene_file(n, what):
    return ROOT / "inputs" / "fluids" / f"fluid{n}-{what}.toml"


def _read(path):
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def _quick_args():
    eq, steps, window = TABLE2_QUICK
    return ["--steps", str(steps), "--set", f"run.equilibrate={eq}", "--set", f"observe.msd.window={window}"]


def _at_dt(path, dt, quick):
    """--set arguments that run a scene at dt over its own simulated time (quick: dt only)."""
    if dt is None:
        return []
    args = ["--set", f"run.dt={dt}"]
    if not quick:
        run = _read(path)["run"]
        for k in ("steps", "equilibrate"):
            args += ["--set", f"run.{k}={int(run[k] * run['dt'] / float(dt) + 0.5)}"]
    return args


def runs(fluids, checks, quick, dt):
    """[(tag, scene, extra args)] in the order table2.sh has always run them."""
    short = _quick_args() if quick else []
    out = []
    for n in fluids:
        for what in ("viscosity", "diffusion"):
            f = scene_file(n, what)
            out.append((f"fluid{n}-{what}", f, short + _at_dt(f, dt, quick)))
    for n in checks:
        v = scene_file(n, "viscosity")
        g = _read(v)["forcing"]["g"]
        out.append((f"fluid{n}-viscosity-halfg", v, short + ["--set", "forcing.g=%.10g" % (g / 2)]))
        for what in ("viscosity", "diffusion"):
            f = scene_file(n, what)
            run = _read(f)["run"]
            extra = ["--set", "run.dt=%.10g" % (run["dt"] / 2)]
            if not quick:
                extra += ["--set", "run.steps=%d" % (2 * run["steps"]),
                          "--set", "run.equilibrate=%d" % (2 * run["equilibrate"])]
            out.append((f"fluid{n}-{what}-halfdt", f, short + extra))
    return out


def plan(args):
    """Prints 'tag<TAB>scene<TAB>arg...' for each run to make (REUSE: not the finished ones)."""
    runs_dir = Path(args.out) / "runs"
    for tag, scene, extra in runs(args.fluids, args.checks, args.quick, args.dt):
        if args.reuse and h5run.completed(runs_dir / f"{tag}.h5"):
            continue
        print("\t".join([tag, str(scene.relative_to(ROOT))] + extra))


def _result(runs_dir, tag, name):
    path = runs_dir / f"{tag}.h5"
    with h5run.Run(path) as r:
        return r.result(name), r.scene


def fluid_row(runs_dir, n):
    """The numbers of one fluid's row (floats, and the strings the table prints as they are)."""
    mu, vs = _result(runs_dir, f"fluid{n}-viscosity", "viscosity")
    d, ds = _result(runs_dir, f"fluid{n}-diffusion", "diffusion")
    r = physics.stokes_einstein_radius(mu.value, d.value, ds["kt"])
    sc = physics.schmidt(mu.value, ds["density"], d.value)
    rel = physics.rel_quadrature((mu.value, mu.stderr), (d.value, d.stderr))
    return dict(n=n, kind=vs["thermostat"]["kind"], dt=shortest(vs["run"]["dt"]), mu=mu, d=d,
                r=r, r_err=r * rel, sc=sc, sc_err=sc * rel,
                wall_mu=wall1(mu.wall_seconds), wall_d=wall1(d.wall_seconds))


def tabulate(args):
    out = Path(args.out)
    runs_dir = out / "runs"
    md_path, csv_path = out / "table2.md", out / "table2.csv"
    mode = "QUICK MODE: %d steps, numbers meaningless" % TABLE2_QUICK[1] if args.quick else "full runs"
    today = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d")
    md = [
        f"# Table II reproduced ({mode}, {args.ranks} rank(s), {today})",
        "",
        "mu from reverse-Poiseuille flow (10 x 10 x 20), D from the MSD (L = 10); R_SE = kBT/(6 pi mu D),",
        "Sc = mu/(rho D), rho = 3. Errors are one standard error (block averaging, propagated).",
        "",
        "| fluid | thermostat | dt | mu | paper | dev | D | paper | dev | R_SE | paper | Sc | paper | wall (mu + D) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    csv = [CSV_HEADER]
    for n in args.fluids:
        row = fluid_row(runs_dir, n)
        pm, pd, pr, ps = PAPER_TABLE2[n]
        mu, d = row["mu"], row["d"]
        md.append(
            "| %d | %s | %s | %.4g +- %.2g | %s | %+.1f %% | %.4g +- %.2g | %s | %+.1f %% | %.4f +- %.4f | %s | %.4g +- %.2g | %s | %.0f + %.0f s |"
            % (n, LABEL[row["kind"]], row["dt"], mu.value, mu.stderr, pm,
               100 * (mu.value - float(pm)) / float(pm), d.value, d.stderr, pd,
               100 * (d.value - float(pd)) / float(pd), row["r"], row["r_err"], pr, row["sc"],
               row["sc_err"], ps, float(row["wall_mu"]), float(row["wall_d"])))
        csv.append("%d,%s,%s,%.6g,%.3g,%s,%.6g,%.3g,%s,%.6g,%.3g,%.6g,%.3g,%s,%s" % (
            n, row["kind"], row["dt"], mu.value, mu.stderr, pm, d.value, d.stderr, pd, row["r"],
            row["r_err"], row["sc"], row["sc_err"], row["wall_mu"], row["wall_d"]))
    if args.checks:
        md += [
            "",
            "## Independence of the forcing g and of dt",
            "",
            "Each variant against the base run; diff in units of the combined standard error.",
            "",
            "| fluid | quantity | base | g/2 | diff | dt/2 | diff |",
            "|---|---|---|---|---|---|---|",
        ]
        for n in args.checks:
            for what in ("viscosity", "diffusion"):
                md.append(check_row(runs_dir, n, what))
    md_path.write_text("\n".join(md) + "\n")
    csv_path.write_text("\n".join(csv) + "\n")
    print(md_path.read_text(), end="")
    print(f"table2.sh: wrote {md_path} and {csv_path}")


def sigmas(a, b):
    """(b - a) in units of the combined standard error of two independent estimates."""
    return (b.value - a.value) / math.sqrt(a.stderr**2 + b.stderr**2)


def check_row(runs_dir, n, what):
    base, _ = _result(runs_dir, f"fluid{n}-{what}", what)
    half_dt, _ = _result(runs_dir, f"fluid{n}-{what}-halfdt", what)
    if what == "viscosity":
        half_g, _ = _result(runs_dir, f"fluid{n}-viscosity-halfg", what)
        sg = "%.4g +- %.2g" % (half_g.value, half_g.stderr)
        dg = "%+.1f sigma" % sigmas(base, half_g)
    else:  # g is the viscosity runs' forcing
        sg = dg = "-"
    return "| %d | %s | %.4g +- %.2g | %s | %s | %.4g +- %.2g | %+.1f sigma |" % (
        n, what, base.value, base.stderr, sg, dg, half_dt.value, half_dt.stderr, sigmas(base, half_dt))
