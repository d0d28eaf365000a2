"""python -m dpdpar_analysis COMMAND ...: the analysis steps the shell scripts call."""
import argparse
import sys

from . import clusters, fig2, filament, h5run, la_stability, stability, table2, table4, validate, walls


def fluid_list(text):
    return [int(x) for x in text.split()]


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m dpdpar_analysis", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    def table2_args(s):
        s.add_argument("--out", required=True)
        s.add_argument("--fluids", type=fluid_list, required=True)
        s.add_argument("--checks", type=fluid_list, default=[])
        s.add_argument("--quick", action="store_true")
        s.add_argument("--dt", default=None, help="DT: every run at this dt (text as given)")

    s = sub.add_parser("table2-plan", help="the runs table2.sh makes: tag, scene, arguments")
    table2_args(s)
    s.add_argument("--reuse", action="store_true", help="leave out finished runs")
    s.set_defaults(run=table2.plan)
    s = sub.add_parser("table2", help="OUT/table2.md and OUT/table2.csv from the runs")
    table2_args(s)
    s.add_argument("--ranks", default="2")
    s.set_defaults(run=table2.tabulate)

    s = sub.add_parser("fig2-scenes", help="one scene per Fig. 2 point; prints tag and eps")
    s.add_argument("--out", required=True)
    s.add_argument("--points", required=True, help='"fluid:Re:eps ..."')
    s.add_argument("--fluids", required=True)
    s.add_argument("--table2", default="")
    s.add_argument("--dt", default=None)
    s.add_argument("--quick", action="store_true")
    s.set_defaults(run=fig2.scenes)
    s = sub.add_parser("fig2-tables", help="OUT/fig2.csv, fig2.md and table3.md")
    s.add_argument("--out", required=True)
    s.add_argument("--tags", default="")
    s.add_argument("--merge", default="", help='"a/fig2.csv b/fig2.csv": rows of earlier sweeps')
    s.add_argument("--quick", action="store_true")
    s.set_defaults(run=fig2.tables)
    s = sub.add_parser("fig2-has-results", help="exit 0 when FILE.h5 holds a run's /results")
    s.add_argument("file")
    s.set_defaults(run=fig2.has_results)
    s = sub.add_parser("fig2-reference", help="a fluid's rows of a fig2.csv with another reference")
    s.add_argument("src")
    s.add_argument("dst")
    s.add_argument("fluid")
    for k in ("mu", "mu_err", "r_se", "r_se_err"):
        s.add_argument(k, type=float)
    s.set_defaults(run=lambda a: print(
        f"fig2_reference.py: {fig2.rereference_file(a.src, a.dst, a.fluid, a.mu, a.mu_err, a.r_se, a.r_se_err)} "
        f"row(s) of fluid {a.fluid} rewritten into {a.dst}"))

    s = sub.add_parser("completed", help="exit 0 when FILE.h5 is a finished run (REUSE)")
    s.add_argument("file")
    s.set_defaults(run=lambda a: 0 if h5run.completed(a.file) else 1)

    s = sub.add_parser("validate", help="validate.sh's checks from OUT/{equilibrium,poiseuille,drag}.h5")
    s.add_argument("--out", required=True)
    s.set_defaults(run=validate.validate)

    s = sub.add_parser("walls", help="walled runs: profile fits with error bars, mu, deviations, slips")
    s.add_argument("files", nargs="+", metavar="FILE.h5")
    s.add_argument("--exclude", type=float, default=1.0,
                   help="fit the bins more than this from each surface (default 1.0)")
    s.add_argument("--mu-ref", default=None, metavar="VALUE[:ERR]",
                   help="print each mu's relative deviation from this reference")
    s.add_argument("--csv", default=None, metavar="FILE", help="append one row per run")
    s.set_defaults(run=walls.report)

    s = sub.add_parser("table4", help="Table IV from runs of the table4 scenes, combined per row")
    s.add_argument("files", nargs="*", metavar="FILE.h5")
    s.add_argument("--csv", default=None, metavar="FILE", help="append one row per run")
    s.add_argument("--from-csv", default=None, metavar="FILE",
                   help="the rows of an earlier --csv (latest file of each run) instead of files")
    s.set_defaults(run=table4.report)

    s = sub.add_parser("clusters-plan", help="clusters.sh's runs: tag, scene, --set values")
    s.add_argument("--target", type=float, default=0.02)
    s.add_argument("--table2", default="")
    s.add_argument("--rows", default="", help='"V- VII-N5" (tag prefixes; all when empty)')
    s.add_argument("--quick", action="store_true")
    s.set_defaults(run=clusters.plan)
    s = sub.add_parser("clusters-done", help="exit 0 when a clusters run needs no more steps")
    s.add_argument("file")
    s.add_argument("steps", type=int)
    s.set_defaults(run=clusters.done)
    s = sub.add_parser("clusters", help="Tables V-VIII from the runs in OUT")
    s.add_argument("out")
    s.add_argument("--csv", default=None)
    s.add_argument("--plots", action="store_true")
    s.set_defaults(run=clusters.tabulate)

    s = sub.add_parser("filament-plan", help="filament.sh's runs: tag, scene, --set values")
    s.add_argument("--rows", default="")
    s.add_argument("--quick", action="store_true")
    s.set_defaults(run=filament.plan)
    s = sub.add_parser("filament", help="Figs. 8 and 9 from the runs in OUT")
    s.add_argument("out")
    s.add_argument("--reference", action="append", default=None, metavar="KT:LABEL:CSV",
                   help="an RPY reference curve (filament_reference.py --csv) for the runs at "
                        "KT; repeat for more (default: filament.REFERENCES, the isolated "
                        "chain and the chain in the scene's periodic box at each kBT)")
    s.add_argument("--csv", default=None)
    s.add_argument("--stiff-csv", default=None, metavar="CSV",
                   help="an earlier <csv>-stiff.csv: its gamma_stiff rows stand in for stiff "
                        "runs that OUT does not hold")
    s.add_argument("--shape-csv", default=None, metavar="CSV",
                   help="the snapshot sums of every run segment seen so far: read, merged with "
                        "OUT's files (each segment once) and written back, so a run's mean "
                        "shape keeps the snapshots of files that are gone")
    s.add_argument("--plots", action="store_true")
    s.set_defaults(run=filament.tabulate)

    s = sub.add_parser("la-plan", help="la_stability.sh's runs: tag rate dt steps equilibrate")
    s.set_defaults(run=la_stability.plan)
    s = sub.add_parser("la-table", help="OUT/la-stability.md from the runs")
    s.add_argument("--out", required=True)
    s.add_argument("--ranks", default="2")
    s.set_defaults(run=la_stability.table)

    s = sub.add_parser("stability-ok", help="exit 0 when a stability run finished near kT")
    s.add_argument("file")
    s.set_defaults(run=stability.ok)
    s = sub.add_parser("stability-table", help="OUT/stability.md and .csv from the runs")
    s.add_argument("--out", required=True)
    s.add_argument("--dts", required=True)
    s.add_argument("--combos", required=True)
    s.add_argument("--wall", default="?")
    s.add_argument("--t-run", default="200")
    s.set_defaults(run=stability.table)
    s = sub.add_parser("stability-plot", help="OUT/stability.png from OUT/stability.csv")
    s.add_argument("--out", required=True)
    s.set_defaults(run=stability.plot)

    args = p.parse_args(argv)
    try:
        status = args.run(args)
    except fig2.Refused as e:
        print(e, file=sys.stderr)
        return 2
    return status if isinstance(status, int) else 0


if __name__ == "__main__":
    sys.exit(main())
