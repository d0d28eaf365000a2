"""scripts/stability.sh: the DPD integrator's <kBT> / kT - 1 against dt for each a, k and
lambda (OUT/stability.md, .csv, .png), from each run's /results/temperature and exit code."""
import csv
import math
import re
from pathlib import Path

from . import h5run

# A run this far from kT counts as unstable even when it finished.
RUNAWAY = 0.5


def tag(a, k, lam, dt):
    return f"a{a}-k{k}-l{lam}-dt{dt}"


def ok(args):
    """Exit 0 when the run finished with <kBT> within RUNAWAY of kT (the ladder goes on)."""
    with h5run.Run(args.file) as r:
        t, kt = r.result("temperature"), r.scene["kt"]
    return 0 if math.isfinite(t.value) and abs(t.value / kt - 1) < RUNAWAY else 1


def point(out, a, k, lam, dt):
    """One ladder point: None when it was not run (beyond the first unstable dt)."""
    name = tag(a, k, lam, dt)
    rc_file = out / f"{name}.rc"
    if not rc_file.exists():
        return None
    p = {"a": a, "k": k, "lambda": lam, "dt": dt, "rc": int(rc_file.read_text())}
    if p["rc"] == 0:
        with h5run.Run(out / f"{name}.h5") as r:
            t, kt = r.result("temperature"), r.scene["kt"]
        p.update(kbt=t.value, err=t.stderr, dev=t.value / kt - 1, wall=t.wall_seconds)
        p["state"] = "ok" if abs(p["dev"]) < RUNAWAY else "runaway"
    else:
        log = (out / f"{name}.log").read_text(errors="replace")
        m = re.search(r"step (\d+)", log)
        p.update(state="unstable", step=int(m.group(1)) if m else -1)
    return p


def largest_within(points, limit):
    """The largest dt up to which every point is stable and within `limit` (one standard error
    allowed on top), or None."""
    best = None
    for p in points:
        if p["state"] != "ok" or abs(p["dev"]) > limit + p["err"]:
            break
        best = p["dt"]
    return best


def sequences(args):
    out = Path(args.out)
    dts = args.dts.split()
    for combo in args.combos.split():
        a, k, lam = combo.split(":")
        pts = [p for p in (point(out, a, k, lam, dt) for dt in dts) if p]
        yield (a, k, lam), pts


def table(args):
    out = Path(args.out)
    seqs = list(sequences(args))
    rows = [p for _, pts in seqs for p in pts]
    with open(out / "stability.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["a", "k", "lambda", "dt", "state", "kbt", "kbt_err", "deviation", "wall_s", "unstable_step"])
        for p in rows:
            w.writerow([p["a"], p["k"], p["lambda"], p["dt"], p["state"], p.get("kbt", ""),
                        p.get("err", ""), p.get("dev", ""), p.get("wall", ""), p.get("step", "")])
    md = [
        "# DPD integrator: <kBT> / kT - 1 against dt",
        "",
        "n = 3, gamma = 4.5, kT = 1, 6^3 box (648 particles), %s time units sampled after 10, "
        "one rank per run; one standard error. Whole map: %s s on 2 cores." % (args.t_run, args.wall),
        "",
        "| a | k | lambda | largest dt within 1 % | within 3 % | first unstable dt |",
        "|---|---|---|---|---|---|",
    ]
    for (a, k, lam), pts in seqs:
        bad = next((p for p in pts if p["state"] != "ok"), None)
        if bad is None:
            first = "none up to %s" % pts[-1]["dt"] if pts else "-"
        elif bad["state"] == "unstable":
            first = "%s (stopped at step %d)" % (bad["dt"], bad["step"])
        else:
            first = "%s (<kBT> = %.3g)" % (bad["dt"], bad["kbt"])
        fmt = lambda x: "-" if x is None else str(x)  # noqa: E731
        md.append("| %s | %s | %s | %s | %s | %s |" % (
            a, k, lam, fmt(largest_within(pts, 0.01)), fmt(largest_within(pts, 0.03)), first))
    md += ["", "Every point:", "", "| a | k | lambda | dt | <kBT> | deviation | wall s |", "|---|---|---|---|---|---|---|"]
    for p in rows:
        if p["state"] == "unstable":
            md.append("| %s | %s | %s | %s | unstable at step %d | | |" % (p["a"], p["k"], p["lambda"], p["dt"], p["step"]))
        else:
            md.append("| %s | %s | %s | %s | %.4f +- %.4f | %+.2f %% | %.0f |" % (
                p["a"], p["k"], p["lambda"], p["dt"], p["kbt"], p["err"], 100 * p["dev"], p["wall"]))
    text = "\n".join(md) + "\n"
    (out / "stability.md").write_text(text)
    print(text, end="")


def plot(args):
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(args.out)
    rows = list(csv.DictReader(open(out / "stability.csv")))
    fig, axes = plt.subplots(1, 4, figsize=(16, 4), sharey=True)
    for ax, a in zip(axes, ["25", "100", "400", "1000"]):
        for k, lam, style in [("1", "0.5", "o-"), ("1", "0.65", "s-"), ("0.25", "0.5", "o--"), ("0.25", "0.65", "s--")]:
            pts = [r for r in rows if (r["a"], r["k"], r["lambda"]) == (a, k, lam) and r["state"] != "unstable"]
            if not pts:
                continue
            dt = [float(r["dt"]) for r in pts]
            dev = [100 * float(r["deviation"]) for r in pts]
            err = [100 * float(r["kbt_err"]) for r in pts]
            ax.errorbar(dt, dev, yerr=err, fmt=style, ms=4, capsize=2, label=f"k = {k}, lambda = {lam}")
        for y in (-3, -1, 1, 3):
            ax.axhline(y, color="grey", lw=0.5, ls=":")
        ax.set_title(f"a = {a}")
        ax.set_xlabel("dt")
        ax.set_xscale("log")
        # Over less than a decade matplotlib labels the minor ticks too, and they overlap.
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_ylim(-10, 10)
    axes[0].set_ylabel("<kBT> / kT - 1 (%)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "stability.png", dpi=120)
    print(out / "stability.png")
