"""scripts/la_stability.sh: <kBT> of a Lowe-Andersen fluid against Gamma dt and dt
(OUT/la-stability.md), from each run's /results/temperature."""
from pathlib import Path

from . import h5run
from .constants import LA_EQUILIBRATE_T, LA_POINTS, LA_RUN_T


def tag(rate, dt):
    return f"r{rate}-dt{dt}"


def plan(args):
    """Prints 'tag rate dt steps equilibrate' for each point, in the table's order."""
    for rate, dt in LA_POINTS:
        print(tag(rate, dt), rate, dt, int(LA_RUN_T / float(dt)), int(LA_EQUILIBRATE_T / float(dt)))


def row(out, rate, dt):
    gdt = float(rate) * float(dt)
    path = out / f"{tag(rate, dt)}.h5"
    try:
        with h5run.Run(path) as r:
            done, t, kt = r.completed(), r.result("temperature"), r.scene["kt"]
    except (OSError, KeyError):
        done = False
    if not done:  # the run failed (unstable, or did not start)
        return "| %s | %s | %.6g | unstable | - |" % (rate, dt, gdt)
    return "| %s | %s | %.3g | %.5f +- %.5f | %+.2f %% |" % (
        rate, dt, gdt, t.value, t.stderr, 100 * (t.value - kt) / kt)


def table(args):
    out = Path(args.out)
    md = [
        "# Lowe-Andersen: <kBT> (target 1) against Gamma dt and dt",
        "",
        "a = 25, n = 3, 8^3 box, %g time units after %g of equilibration, %s ranks; one standard error."
        % (LA_RUN_T, LA_EQUILIBRATE_T, args.ranks),
        "",
        "| Gamma | dt | Gamma dt | <kBT> | deviation |",
        "|---|---|---|---|---|",
    ]
    md += [row(out, rate, dt) for rate, dt in LA_POINTS]
    text = "\n".join(md) + "\n"
    (out / "la-stability.md").write_text(text)
    print(text, end="")
