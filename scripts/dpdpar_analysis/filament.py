"""Figs. 8 and 9 of Pan et al., PRE 78, 046706 (2008), Sec. V: the elastic filament of
inputs/filament/filament.toml driven through fluid 5 at bending numbers B, at kBT = 1 and
0.1, and the fixed straight filament (inputs/filament/stiff.toml) for gamma_stiff.

`plan` prints one run per line (tag, scene, then dpd-par --set values) for
scripts/filament.sh; `tabulate` reads the runs and writes the table (A/L from each end,
gamma/gamma_stiff with errors and wall times) beside the deterministic RPY references
(scripts/filament_reference.py: the isolated chain and the chain in the scene's periodic box,
REFERENCES) and draws Figs. 8 and 9.
"""
import csv
import math
import os
import sys
import zlib

from .h5run import Run, latest_runs

# The sweep: at least 8 values per temperature, 10 .. 10^4 (the paper's regimes: straight
# below 50, V to 100, U above, W beyond 2000, unstable beyond 4000).
B_VALUES = [10, 20, 50, 100, 200, 500, 1000, 2000, 4000, 10000]
TEMPERATURES = [1.0, 0.1]
# Time to sample per run, in time units, and to settle first (the bending relaxation of the
# 31-bead chain is of order a hundred time units in fluid 5). At kBT = 1, 1000 time units
# give A/L to about 0.01 (B = 500: +- 0.007 in 2000).
SAMPLE_T = {1.0: 1000.0, 0.1: 2000.0}
SETTLE_T = 200.0
DT = 0.00125
# The stiff chain's solvent body force (inputs/filament/stiff.toml: 0.01, N f = 60) and the
# larger ones of the gamma_stiff(F) rows: a Newtonian solvent gives one gamma_stiff at every
# F, a shear-thinning one (fluid 5 at kBT = 0.1) a smaller one at larger F, and each B is
# then also set against gamma_stiff at its own force N_f f. A row at body force b samples
# SAMPLE_T (0.02 / b)^2 (at least STIFF_MIN_T): the error of U goes as 1 / (F sqrt(T)).
STIFF_BASE = 0.01
# Solvent particles of inputs/filament/stiff.toml (n = 3 in 10 x 20 x 10).
STIFF_SOLVENT = 6000
STIFF_FORCES = [0.02, 0.04, 0.08, 0.16]
STIFF_MIN_T = 200.0
# The RPY curves (kBT, label, CSV), with fluid 5's mu and R_SE at each kBT; "box" is the
# scene's periodic 10 x 20 x 10 box (filament_reference.py --box "20 10 10").
# The box RPY chain's approach from the straight start (filament_reference.py --box "20 10
# 10" --history): a run that starts straight and samples from SETTLE_T averages this
# transient, which at B <= 100 lasts thousands of time units (tau_b = 367 at kBT = 1).
TRANSIENTS = {1.0: "data/filament-rpy-box-transient.csv",
              0.1: "data/filament-rpy-box-transient-kT0.1.csv"}
REFERENCES = [
    (1.0, "isolated", "data/filament-rpy-reference.csv"),
    (1.0, "box", "data/filament-rpy-box-reference.csv"),
    (0.1, "isolated", "data/filament-rpy-reference-kT0.1.csv"),
    (0.1, "box", "data/filament-rpy-box-reference-kT0.1.csv"),
]


def tag(kt, b=None):
    return f"kT{kt:g}-stiff" if b is None else f"kT{kt:g}-B{b:g}"


def stiff_tag(kt, force):
    return f"kT{kt:g}-stiff-f{force:g}"


def row_matches(t, spec):
    """A ROWS entry: a prefix of the tag, or the whole tag when it ends in '$'."""
    return t == spec[:-1] if spec.endswith("$") else t.startswith(spec)


def plan(args):
    quick = args.quick
    for kt in TEMPERATURES:
        sample = SAMPLE_T[kt]
        rows = [(tag(kt), "inputs/filament/stiff.toml", [], sample)]
        rows += [(tag(kt, b), "inputs/filament/filament.toml", [f"filaments[0].B={b}"],
                  sample) for b in B_VALUES]
        # initial velocity: the scene's 0.03 scaled with the force; no spaces in a value
        # (rows.sh splits the values at them)
        rows += [(stiff_tag(kt, bf), "inputs/filament/stiff.toml",
                  [f"fluid.body_force=[{bf},0,0]",
                   f"fluid.initial_velocity=[{0.03 * bf / STIFF_BASE:g},0,0]"],
                  max(STIFF_MIN_T, sample * (0.02 / bf) ** 2)) for bf in STIFF_FORCES]
        for t, scene, extra, sample_t in rows:
            if args.rows and not any(row_matches(t, r) for r in args.rows.split()):
                continue
            settle = 500 if quick else int(SETTLE_T / DT)
            steps = settle + (1500 if quick else int(sample_t / DT))
            seed = 900 + zlib.crc32(t.encode()) % 100000
            sets = [f"fluid.kT={kt}", f"run.steps={steps}", f"run.equilibrate={settle}",
                    f"run.seed={seed}"] + extra
            print("\t".join([t, scene] + sets))


def read(path):
    with Run(path) as r:
        sc = r.scene
        if math.isnan(r.result("temperature").value):
            # Still running (or killed before its first results): nothing to tabulate.
            return {"kt": sc["kt"], "status": "running, no results yet"}
        out = {"kt": sc["kt"], "status": r.attrs.get("status", "?"),
               "sampled_t": r.sampled_time(), "wall_s": r.result("temperature").wall_seconds}
        if sc.get("filaments") and not any(s["frozen"] for s in sc["species"][1:]):
            out["b"] = None
            for k in ("filament_velocity", "friction", "amplitude_end1", "amplitude_end2",
                      "bond_length", "end_to_end", "bond_angle_cos"):
                e = r.result(k)
                out[k] = (e.value, e.stderr)
        else:
            # gamma_stiff = N f / U: the balance over the streaming velocity.
            u = r.result("streaming_velocity")
            nf = sum(s["body_force"][0] for s in sc["species"][:1]) * round(
                sc["density"] * math.prod(sc["box_length"]))
            out["gamma_stiff"] = (nf / u.value, nf * u.stderr / u.value ** 2)
            out["force"] = nf
            out["u"] = (u.value, u.stderr)
        return out


def stored_stiff(path):
    """Rows of an earlier `<csv>-stiff.csv` as stiff rows by tag: the plan's stiff rows
    (and hand runs at the plan's forces) whose files are gone but whose numbers stay."""
    out = {}
    with open(path) as f:
        for c in csv.DictReader(f):
            kt, force = float(c["kT"]), float(c["solvent_force"])
            bf = force / STIFF_SOLVENT
            t = tag(kt) if math.isclose(bf, STIFF_BASE) else stiff_tag(kt, round(bf, 6))
            status = c["status"] if c["status"].endswith("(stored)") else c["status"] + " (stored)"
            out[t] = {"kt": kt, "status": status, "force": force,
                      "gamma_stiff": (float(c["gamma_stiff"]), float(c["err"])),
                      "u": (float(c["streaming_velocity"]), float(c["err_u"])),
                      "sampled_t": float(c["sampled_t"]), "wall_s": float(c["wall_s"])}
    return out


def tabulate(args):
    import filament_reference as ref_model
    rows = {t: read(p) for t, p in latest_runs(args.out).items()}
    segments = shape_segments(args.out, args.shape_csv)
    for t, r in rows.items():
        if "friction" in r:
            r["mean_shape"] = merged_shape(segments.get(t, []))
            r["untilted_al"] = math.nan
            if r["mean_shape"]:
                r["mean_shape"], r["untilted_al"] = untilted(r["mean_shape"])
            r["shape"] = shape_name(r["mean_shape"])
    if args.stiff_csv:
        for t, r in stored_stiff(args.stiff_csv).items():
            if "gamma_stiff" not in rows.get(t, {}):
                rows[t] = r
    # Each temperature against the RPY curves with fluid 5's mu and R_SE at that kBT.
    specs = REFERENCES
    if args.reference:
        specs = [(float(k), label, path) for k, label, path in
                 (r.split(":", 2) for r in args.reference)]
    refs = {}
    for kt, label, path in specs:
        table = read_reference(path)
        if table:
            refs.setdefault(kt, []).append((label, table))
    transients = {kt: read_transient(p) for kt, p in TRANSIENTS.items()}
    out_rows = []
    stiff_rows = []
    print("# Figs. 8 and 9: the elastic filament in fluid 5\n")
    for kt in TEMPERATURES:
        st = rows.get(tag(kt), {})
        stiff = st.get("gamma_stiff")
        print(f"## kBT = {kt:g} (gamma_stiff = "
              f"{'%.1f +- %.1f' % stiff if stiff else st.get('status', 'not run')})\n")
        curve = stiff_curve(rows, kt)
        labels = [label for label, _ in refs.get(kt, [])]
        ref_head = lambda what: "".join(f" {what} RPY {label} |" for label in labels)  # noqa: E731
        if curve:
            print("gamma_stiff against the solvent's total force N_s f (the same in a Newtonian "
                  "solvent):\n")
            print("| N_s f | gamma_stiff | U | sampled t | wall |")
            print("|---|---|---|---|---|")
            for force, g, e, r in curve:
                stiff_rows.append([kt, force, g, e, r["u"][0], r["u"][1], r["sampled_t"],
                                   r["wall_s"], r["status"]])
                print(f"| {force:.1f} | {g:.0f} +- {e:.0f} | {r['u'][0]:.5f} +- {r['u'][1]:.5f} | "
                      f"{r['sampled_t']:.0f} | {r['wall_s']:.0f} s |")
            print()
        print(f"| B | A/L end 1 | A/L end 2 | A/L mean shape, untilted |{ref_head('A/L')} "
              f"A/L RPY box, same window | shape (snapshots) |{ref_head('shape')} "
              f"gamma / gamma_stiff | gamma / gamma_stiff(N_f f) |{ref_head('ratio')} "
              "ratio RPY box, same window | bond length | sampled t | wall |")
        print("|---" * (12 + 3 * len(labels)) + "|")
        for b in B_VALUES:
            r = rows.get(tag(kt, b))

            def num(k):
                return "".join(f" {float(t[float(b)][k]):.3f} |" if float(b) in t else " - |"
                               for _, t in refs.get(kt, []))

            def word(k):
                return "".join(f" {t[float(b)][k]} |" if float(b) in t else " - |"
                               for _, t in refs.get(kt, []))
            if r is None or "friction" not in r:
                what = r["status"] if r else "not run"
                print(f"| {b} | {what} | | |{num('A_end1_over_L')} | |{word('shape')} | |"
                      f"{num('gamma_over_gamma_stiff')} | | | |")
                continue
            tr = transients.get(kt, {}).get(float(b))
            if tr is not None:
                win_a, win_ratio = window_mean(tr, SETTLE_T, SETTLE_T + r["sampled_t"])
                win_text = (f" {win_a:.3f} |", f" {win_ratio:.3f} |")
            else:
                win_a, win_ratio = math.nan, math.nan
                win_text = (" - |", " - |")
            g = r["friction"]
            v = r["filament_velocity"]
            if stiff:
                ratio = g[0] / stiff[0]
                ratio_e = ratio * math.hypot(g[1] / g[0], stiff[1] / stiff[0])
            else:
                ratio, ratio_e = math.nan, math.nan
            # gamma = f N / v means nothing while v is within two errors of zero (low B at
            # kBT = 1, where the drive is small against the noise).
            resolved = abs(v[0]) > 2 * v[1]
            if not resolved:
                friction = f"not resolved (v = {v[0]:.2g} +- {v[1]:.1g})"
                ratio, ratio_e = math.nan, math.nan
            elif stiff:
                friction = f"{ratio:.3f} +- {ratio_e:.3f}"
            else:
                friction = "no gamma_stiff yet"
            # against the stiff chain at the same total force (shear thinning)
            same, same_e, same_text = math.nan, math.nan, "-"
            at = stiff_at(curve, 31 * ref_model.force_per_bead(b))  # N_f f, Table IX
            if at and resolved:
                same = g[0] / at[0]
                same_e = same * math.hypot(g[1] / g[0], at[1] / at[0])
                same_text = f"{same:.3f} +- {same_e:.3f}"
            a1, a2 = r["amplitude_end1"], r["amplitude_end2"]
            snaps = r["mean_shape"][2] if r["mean_shape"] else 0
            print(f"| {b} | {a1[0]:.3f} +- {a1[1]:.3f} | {a2[0]:.3f} +- {a2[1]:.3f} | "
                  f"{r['untilted_al']:.3f} |"
                  f"{num('A_end1_over_L')}{win_text[0]} {r['shape']} ({snaps}) |{word('shape')} "
                  f"{friction} | {same_text} |"
                  f"{num('gamma_over_gamma_stiff')}{win_text[1]} "
                  f"{r['bond_length'][0]:.4f} | {r['sampled_t']:.0f} | {r['wall_s']:.0f} s |")
            out_rows.append([kt, b, a1[0], a1[1], a2[0], a2[1], ratio, ratio_e,
                             r["bond_length"][0], r["sampled_t"], r["wall_s"], r["status"],
                             same, same_e, win_a, win_ratio, r["untilted_al"]])
        print()
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["kT", "B", "A_end1_over_L", "err1", "A_end2_over_L", "err2",
                        "gamma_over_gamma_stiff", "err", "bond_length", "sampled_t", "wall_s",
                        "status", "gamma_over_gamma_stiff_same_force", "err_same_force",
                        "A_rpy_box_same_window", "ratio_rpy_box_same_window",
                        "A_mean_shape_untilted"])
            w.writerows(out_rows)
        # gamma_stiff against the force beside it: <csv stem>-stiff.csv
        with open(os.path.splitext(args.csv)[0] + "-stiff.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["kT", "solvent_force", "gamma_stiff", "err", "streaming_velocity",
                        "err_u", "sampled_t", "wall_s", "status"])
            w.writerows(stiff_rows)
    if args.plots:
        plots(out_rows, refs, args.out)
        shape_plot(rows, args.out)


def snapshot_sums(path):
    """One run segment's snapshots after SETTLE_T: (t_first, t_last, n, sum along the force,
    sum along the chain), the sums over the snapshots of each bead's position (unwrapped by
    its images) less the chain's centroid; None without snapshots. A snapshot's shape is what
    the thermal chain looks like at that instant; their mean is its steady shape."""
    import numpy as np
    with Run(path) as r:
        f = r.f
        if "particles/all/position" not in f or "connectivity/filament_bonds" not in f:
            return None
        t = f["particles/all/position/time"][:]
        box = f["particles/all/box/edges/value"][0]
        keep = [i for i in range(len(t)) if t[i] >= SETTLE_T]
        if not keep:
            return None
        beads = sorted(set(f["connectivity/filament_bonds"][:].ravel().tolist()))
        acc = np.zeros((len(beads), 3))
        for i in keep:
            ids = f["particles/all/id/value"][i]
            where = {int(k): n for n, k in enumerate(ids)}
            rows = [where[b] for b in beads]
            pos = f["particles/all/position/value"][i][rows] + f[
                "particles/all/image/value"][i][rows] * box
            acc += pos - pos.mean(axis=0)
        return (float(t[keep[0]]), float(t[keep[-1]]), len(keep), acc[:, 0], acc[:, 1])


SHAPE_COLUMNS = ["tag", "t_first", "t_last", "snapshots", "bead", "sum_along_force",
                 "sum_along_chain"]


def shape_segments(out, csv_path=None):
    """{tag: [segment]} from every numbered file in OUT and, with csv_path, the segments
    stored there (then written back with OUT's added). A segment whose snapshot times lie
    within another's is the same snapshots seen again (a continuation that restarted at the
    final step): it is dropped. A continuation's first snapshot, at its restart step, may
    repeat its predecessor's last: one snapshot in a run's hundreds counts twice. The CSV
    belongs to one set of runs: a tag run afresh needs a fresh CSV."""
    import numpy as np
    seen = {}
    if csv_path and os.path.exists(csv_path):
        with open(csv_path) as f:
            parts = {}
            for c in csv.DictReader(f):
                key = (c["tag"], float(c["t_first"]), float(c["t_last"]), int(c["snapshots"]))
                parts.setdefault(key, []).append(
                    (int(c["bead"]), float(c["sum_along_force"]), float(c["sum_along_chain"])))
        for (t, a, b, n), beads in parts.items():
            beads.sort()
            seen.setdefault(t, []).append((a, b, n, np.array([q[1] for q in beads]),
                                           np.array([q[2] for q in beads])))
    for name in sorted(os.listdir(out)):
        stem, _, n = name[:-3].rpartition("-")
        if not name.endswith(".h5") or name.endswith(".checkpoint.h5") or not n.isdigit():
            continue
        s = snapshot_sums(os.path.join(out, name))
        if s is not None:
            seen.setdefault(stem, []).append(s)
    merged = {}
    for t, segs in seen.items():
        # the longest first; keep a segment unless its times lie within a kept one's
        kept = []
        for s in sorted(segs, key=lambda s: (-s[2], s[0] - s[1], s[0])):
            if not any(k[0] - 1e-6 <= s[0] and s[1] <= k[1] + 1e-6 for k in kept):
                kept.append(s)
        merged[t] = sorted(kept, key=lambda s: s[0])
    if csv_path:
        with open(csv_path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(SHAPE_COLUMNS)
            for t in sorted(merged):
                for a, b, n, sf, sc in merged[t]:
                    for k in range(len(sf)):
                        w.writerow([t, repr(float(a)), repr(float(b)), n, k, repr(float(sf[k])),
                                    repr(float(sc[k]))])
    return merged


def merged_shape(segments):
    """(mean along the force, mean along the chain, snapshots) over the segments, or None."""
    n = sum(s[2] for s in segments)
    if not n:
        return None
    return (sum(s[3] for s in segments) / n, sum(s[4] for s in segments) / n, n)


def untilted(sh):
    """A mean shape turned in its (force, chain) plane so that its end-to-end line is normal
    to the force, and its A/L then (the same from both ends). A nearly straight chain keeps
    the tilt it had when a run started for longer than the run (its rotational time is some
    10^4 time units at kBT = 1), and a tilt alone gives one end's A/L the sine of its angle."""
    import numpy as np
    import filament_reference as ref_model
    p, c = sh[0], sh[1]
    angle = math.atan2(p[-1] - p[0], c[-1] - c[0])
    cs, sn = math.cos(angle), math.sin(angle)
    p2, c2 = cs * p - sn * c, sn * p + cs * c
    length = ref_model.DELTA_L_PAPER * (len(p) - 1)
    return (p2, c2, sh[2]), float((np.max(p2) - p2[0]) / length)


def shape_name(sh):
    """A mean shape's regime by the deterministic reference's rule (straight, V, U, W;
    filament_reference.classify), or "-" without snapshots (sh None)."""
    if sh is None:
        return "-"
    import numpy as np
    import filament_reference as ref_model
    along_force, along_chain, _ = sh
    # the reference's frame: chain along x, force along -z
    x = np.stack([along_chain, np.zeros_like(along_chain), -along_force], axis=1)
    return ref_model.classify(x, ref_model.DELTA_L_PAPER * (len(x) - 1))[0]


def shape_plot(rows, out, path="filament-shapes.png"):
    """One panel per kBT: each run's mean shape (read()'s; force along x, drawn downwards as
    in the paper's pictures) beside the others, labelled with B."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    shapes = {t: r["mean_shape"] for t, r in rows.items() if r.get("mean_shape") is not None}
    temps = [kt for kt in TEMPERATURES if any(tag(kt, b) in shapes for b in B_VALUES)]
    if not temps:
        return
    fig, axes = plt.subplots(len(temps), 1, figsize=(11, 2.6 * len(temps)), squeeze=False)
    for ax, kt in zip(axes[:, 0], temps):
        x0 = 0.0
        for b in B_VALUES:
            if tag(kt, b) not in shapes:
                continue
            along_force, along_chain, _ = shapes[tag(kt, b)]
            ax.plot(along_chain + x0, -along_force, ".-", ms=3, lw=0.8)
            ax.annotate(f"B = {b}", (x0, 1.0 - along_force.min()), ha="center", fontsize=7)
            x0 += 16.0
        ax.set_title(f"kBT = {kt:g}: mean shape after {SETTLE_T:g} t (force downwards)",
                     fontsize=8)
        ax.set_aspect("equal")
        ax.margins(y=0.3)
        ax.set_xticks([])
        ax.set_ylabel("position along the force")
    fig.tight_layout()
    fig.savefig(os.path.join(out, path), dpi=120)
    plt.close(fig)
    print(f"plots: {out}/{path}", file=sys.stderr)


def stiff_curve(rows, kt):
    """gamma_stiff against the total force: [(F, gamma, err, row)], by F."""
    pts = []
    for t in [tag(kt)] + [stiff_tag(kt, bf) for bf in STIFF_FORCES]:
        r = rows.get(t, {})
        if "gamma_stiff" in r and math.isfinite(r["gamma_stiff"][0]):
            pts.append((r["force"], r["gamma_stiff"][0], r["gamma_stiff"][1], r))
    return sorted(pts, key=lambda p: p[0])


def stiff_at(curve, force):
    """gamma_stiff at this total force: log-log interpolation between the measured forces
    (relative errors interpolated linearly), within 5 % beyond the ends; None outside."""
    if not curve or not curve[0][0] / 1.05 <= force <= curve[-1][0] * 1.05:
        return None
    if force <= curve[0][0]:
        return curve[0][1], curve[0][2]
    for (f0, g0, e0, _), (f1, g1, e1, _) in zip(curve, curve[1:]):
        if force <= f1:
            w = math.log(force / f0) / math.log(f1 / f0)
            g = math.exp((1 - w) * math.log(g0) + w * math.log(g1))
            return g, g * ((1 - w) * e0 / g0 + w * e1 / g1)
    return curve[-1][1], curve[-1][2]


def read_transient(path):
    """B -> (t, A/L, gamma/gamma_stiff) arrays of a --history CSV; empty when missing."""
    import numpy as np
    out = {}
    if os.path.exists(path):
        with open(path) as f:
            for r in csv.DictReader(f):
                out.setdefault(float(r["B"]), []).append(
                    (float(r["t"]), max(float(r["A_end1_over_L"]), float(r["A_end2_over_L"])),
                     float(r["gamma_over_gamma_stiff"])))
    return {b: tuple(np.array(c) for c in zip(*rows)) for b, rows in out.items()}


def window_mean(tr, lo, hi):
    """(A/L, gamma/gamma_stiff) of a transient averaged over the times [lo, hi] as a run
    averages them: A/L by time, the friction from the mean velocity (1 / <1 / ratio>); past
    the transient's end the steady values hold."""
    import numpy as np
    t, a, ratio = tr
    grid = np.linspace(lo, hi, 2001)
    aa = np.interp(grid, t, a)
    inv = np.interp(grid, t, 1.0 / ratio)
    return float(np.trapezoid(aa, grid) / (hi - lo)), float((hi - lo) / np.trapezoid(inv, grid))


def read_reference(path):
    """B -> row of a filament_reference.py CSV; empty when the file is missing."""
    ref = {}
    if os.path.exists(path):
        with open(path) as f:
            for r in csv.DictReader(f):
                ref[float(r["B"])] = r
    return ref


def plots(rows, refs, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def curve(ax, kt, key, style):
        for (label, ref), dash in zip(refs.get(kt, []), ("-", ":", "-.", (0, (5, 1)))):
            bs = sorted(ref)
            ax.plot(bs, [float(ref[b][key]) for b in bs], color=style, linestyle=dash,
                    label=f"RPY {label}, no noise (kBT = {kt:g}'s mu, R_SE)")

    def save(fig, ax, ylabel, title, name):
        ax.set_xscale("log")
        ax.set_xlabel("B")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        # beside the axes: the points span the whole plot
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
        fig.tight_layout()
        fig.savefig(os.path.join(out, name), dpi=120)
        plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 3.6))
    for kt, mark in ((1.0, "o"), (0.1, "s")):
        pts = [r for r in rows if r[0] == kt]
        for end, col in ((2, "C0"), (4, "C1")):
            ax.errorbar([r[1] for r in pts], [r[end] for r in pts], [r[end + 1] for r in pts],
                        fmt=mark, color=col, mfc="none" if kt == 0.1 else col, capsize=2,
                        label=f"kBT = {kt:g}, end {1 if end == 2 else 2}")
    curve(ax, 1.0, "A_end1_over_L", "k")
    curve(ax, 0.1, "A_end1_over_L", "0.5")
    for kt, col in ((1.0, "C2"), (0.1, "C3")):
        flat = [r for r in rows if r[0] == kt and math.isfinite(r[16])]
        if flat:
            ax.plot([r[1] for r in flat], [r[16] for r in flat], "+", color=col, ms=8,
                    label=f"kBT = {kt:g}, mean shape untilted")
    for kt, col in ((1.0, "k"), (0.1, "0.5")):
        win = [r for r in rows if r[0] == kt and math.isfinite(r[14])]
        if win:
            ax.plot([r[1] for r in win], [r[14] for r in win], "x", color=col, ms=7,
                    label=f"RPY box over each run's window from a straight start (kBT = {kt:g})")
    save(fig, ax, "A / L", "Fig. 8: bending amplitude", "fig8.png")
    fig, ax = plt.subplots(figsize=(9, 3.6))
    pts = [r for r in rows if r[0] == 0.1]
    ax.errorbar([r[1] for r in pts], [r[6] for r in pts], [r[7] for r in pts], fmt="s",
                capsize=2, label="dpd-par, kBT = 0.1")
    same = [r for r in pts if math.isfinite(r[12])]
    if same:
        ax.errorbar([r[1] for r in same], [r[12] for r in same], [r[13] for r in same],
                    fmt="D", mfc="none", capsize=2,
                    label="dpd-par, kBT = 0.1, against gamma_stiff at the same force")
    curve(ax, 0.1, "gamma_over_gamma_stiff", "0.5")
    win = [r for r in pts if math.isfinite(r[15])]
    if win:
        ax.plot([r[1] for r in win], [r[15] for r in win], "x", color="0.5", ms=7,
                label="RPY box over each run's window from a straight start")
    ax.set_ylim(bottom=0.0)
    save(fig, ax, "gamma / gamma_stiff", "Fig. 9: friction", "fig9.png")
    print(f"plots: {out}/fig8.png, {out}/fig9.png", file=sys.stderr)
