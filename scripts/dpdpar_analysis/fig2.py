"""Fig. 2 and Table III (scripts/fig2.sh): a single fixed particle in a periodic cube of fluid 2,
5, 6 or 7, swept over Re.

`scenes` writes one scene per point (U_inf for the target Re, the Stokes force at it, the
Hasimoto U to start from, the equilibration and the run length for the point's error);
fig2.sh runs them; `tables` collects each run's /results into OUT/fig2.csv, adds the rows of
earlier sweeps (MERGE), derives the columns that follow from the others, and writes
OUT/fig2.md and OUT/table3.md. `rereference` recomputes a fluid's rows for another reference
(scripts/fig2_reference.py).

fig2.csv's columns are read and written by name. Those that hold a run's own numbers keep the
binary's summary form (five decimals, text.fixed5), as the archived sweeps in data/ have them.
"""
import math
import tomllib
from pathlib import Path

from . import h5run, physics
from .constants import (FIG2_BOX, FIG2_DENSITY, FIG2_EQUILIBRATE_MIN_T, FIG2_EQUILIBRATE_TAU,
                        FIG2_HASIMOTO_RE_MAX, FIG2_KT, FIG2_N_FREE, FIG2_OBSERVE_EVERY,
                        FIG2_QUICK_STEPS, FIG2_RUN_MARGIN, PAPER_TABLE2,
                        TABLE3_PE_ALL, TABLE3_PE_BINS, TABLE3_PE_SKIP_FLUID, TABLE3_RE_BINS,
                        YEH_HUMMER)
from .text import csv_line, fixed5, fixed5_err, num, read_csv, shortest, wall1

ROOT = Path(__file__).resolve().parents[2]
COLUMNS = (
    "fluid,re_target,eps,re,re_err,cs,cs_err,cs_fig2,cs_fig2_err,u,u_err,u_inf,u_inf_err,"
    "stokes_radius,stokes_radius_err,r_se,r_se_err,mu,mu_err,body_force,tau,sampled_t,wall_s,"
    "stopped,reference,cs_2837,stokes_radius_2837,r_se_inf,pe"
).split(",")
# The columns derived from the others (filled in for rows that lack them, e.g. data/ archives).
DERIVED = ("cs_2837", "stokes_radius_2837", "r_se_inf", "pe")


class Refused(Exception):
    """A request fig2.sh refuses (exit status 2), with the message to print."""


def fluid_scene(n):
    with open(ROOT / "inputs" / "fluids" / f"fluid{n}-diffusion.toml", "rb") as fh:
        return tomllib.load(fh)


# ---- references ------------------------------------------------------------------------

def reference(table2, n, dt):
    """(mu, mu_err, r_se, r_se_err, source) as text: the fluid's row of table2.sh's CSV at the
    same dt, else Table II (without errors). mu and D depend on dt (Lowe-Andersen), so a row at
    another dt is another fluid: Refused."""
    if table2 and Path(table2).is_file():
        _, rows = read_csv(table2)
        for row in rows:
            if int(num(row["fluid"])) == n and row["mu"] != "nan":
                if float(row["dt"]) != float(dt):
                    raise Refused(
                        f"fig2.sh: {table2} has fluid {n} at dt = {row['dt']}, the runs use dt = {dt}; "
                        f"rerun it (FLUIDS={n} DT={dt} scripts/table2.sh) or pass TABLE2")
                return row["mu"], row["mu_err"], row["R_SE"], row["R_SE_err"], "table2.sh"
    mu, _, r_se, _ = PAPER_TABLE2[n]
    return mu, "0", r_se, "0", "Table II"


# ---- scenes ----------------------------------------------------------------------------

def cksum(data):
    """POSIX cksum's CRC of bytes (the seed of a point follows from its tag, as it always has)."""
    crc = 0
    def feed(byte):
        nonlocal crc
        crc ^= byte << 24
        for _ in range(8):
            crc = ((crc << 1) ^ 0x04C11DB7) if crc & 0x80000000 else (crc << 1)
            crc &= 0xFFFFFFFF
    for b in data:
        feed(b)
    n = len(data)
    while n:
        feed(n & 0xFF)
        n >>= 8
    return crc ^ 0xFFFFFFFF


def _toml_value(v):
    if isinstance(v, str):
        return '"%s"' % v
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(float(v))


def point_scene(n, re, eps, dt, ref, quick, hasimoto):
    """(tag, scene text, .point text) for fluid n at target Re (texts as given)."""
    mu_s, mue_s, rse_s, rsee_s, src = ref
    fluid = fluid_scene(n)
    if fluid["fluid"]["density"] != FIG2_DENSITY:
        raise Refused(f"fig2.sh: inputs/fluids/fluid{n}-diffusion.toml has density "
                      f"{fluid['fluid']['density']}, the Fig. 2 scenes {FIG2_DENSITY}")
    th = fluid["thermostat"]
    mu, r, dtf = float(mu_s), float(rse_s), float(dt)
    u = physics.u_from_reynolds(float(re), mu, FIG2_DENSITY, r)
    f = physics.stokes_force(mu, r, u)
    tau = physics.momentum_relaxation_time(FIG2_N_FREE, mu, r)
    eq_t = FIG2_EQUILIBRATE_TAU[th["kind"]] * tau
    if eq_t < FIG2_EQUILIBRATE_MIN_T:
        eq_t = FIG2_EQUILIBRATE_MIN_T
    t_pred = physics.run_time_for_error(f, u, float(eps), FIG2_KT)
    eq = int(eq_t / dtf + 1)
    steps = eq + int(FIG2_RUN_MARGIN * t_pred / dtf + 1)
    if quick:
        eq, steps = FIG2_QUICK_STEPS
    u0 = physics.hasimoto_u(u, f, mu, FIG2_BOX, hasimoto)
    tag = f"fluid{n}-re{re}"
    tau_s = "%.4g" % tau
    box, centre, a = "%g" % FIG2_BOX, "%g" % (FIG2_BOX / 2), _toml_value(fluid["fluid"]["a"])
    lines = [
        f"# Generated by scripts/fig2.sh: fluid {n}, target Re = {re}, eps = {eps} ({src} reference).",
        f"# Momentum relaxation tau = {tau_s}; predicted run for eps: {'%.4g' % t_pred} time units.",
        "[box]",
        f"length = [{box}, {box}, {box}]",
        "[fluid]",
        f"density = {_toml_value(FIG2_DENSITY)}",
        f"a = {a}",
        "body_force = [%.6g, 0, 0]" % (f / FIG2_N_FREE),
        "initial_velocity = [%.6g, 0, 0]" % u0,
        "[[species]]",
        'name = "solid"',
        f"a = {a}",
        "frozen = true",
        "[[particles]]",
        'species = "solid"',
        f"position = [{centre}, {centre}, {centre}]",
        "[thermostat]",
    ]
    lines += [f"{k} = {_toml_value(v)}" for k, v in th.items()]
    lines += [
        "[run]",
        f"dt = {dt}",
        f"steps = {steps}",
        f"equilibrate = {eq}",
        f"seed = {cksum(tag.encode())}",
        "[observe]",
        f"every = {FIG2_OBSERVE_EVERY}",
        "[reference]",
        f"viscosity = {mu_s}",
        f"stokes_einstein_radius = {rse_s}",
    ]
    point = f"{n} {re} {eps} {mue_s} {rsee_s} {tau_s} {src}\n"
    return tag, "\n".join(lines) + "\n", point


def scenes(args):
    """Writes OUT/runs/<tag>.toml and .point for each point of a selected fluid; prints
    'tag<TAB>eps' for each. The run's reference carries no error, so that --target-error
    measures the run's own statistics; the reference's error enters the tables."""
    runs = Path(args.out) / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    fluids = args.fluids.split()
    hasimoto = None
    for p in args.points.split():
        n_s, re, eps = p.split(":")
        if n_s not in fluids:
            continue
        n = int(n_s)
        dt = args.dt or shortest(fluid_scene(n)["run"]["dt"])
        ref = reference(args.table2, n, dt)
        if hasimoto is None:  # the initial U: Eq. 10 with the binary's coefficient
            hasimoto = h5run.hasimoto_coefficient()
        tag, text, point = point_scene(n, re, eps, dt, ref, args.quick, hasimoto)
        (runs / f"{tag}.toml").write_text(text)
        (runs / f"{tag}.point").write_text(point)
        print(f"{tag}\t{eps}")


# ---- collecting ------------------------------------------------------------------------

def stopped(attrs):
    """steps, target or signal: what ended the run."""
    if attrs.get("status") == "interrupted":
        return "signal"
    if attrs.get("stopped_by") == "target_error":
        return "target"
    return "steps"


def collect(runs, tag):
    """A fig2.csv row (without the derived columns) from a run's file and its .point."""
    n, re_t, eps, mue, rsee, tau, src = (runs / f"{tag}.point").read_text().rstrip("\n").split(" ", 6)
    with h5run.Run(runs / f"{tag}.h5") as r:
        est = {k: r.result(k) for k in ("reynolds", "cs", "streaming_velocity", "u_inf", "stokes_radius")}
        sc = r.scene
        attrs = r.attrs
        sampled = r.sampled_time()
    t = {k: (fixed5(e.value), fixed5_err(e.stderr)) for k, e in est.items()}
    re, re_e = t["reynolds"]
    cs, cs_e = t["cs"]
    u, u_e = t["streaming_velocity"]
    ui, ui_e = t["u_inf"]
    rs, rs_e = t["stokes_radius"]
    wall = wall1(est["cs"].wall_seconds)
    st = "%.1f" % sampled
    c2, c2e = num(cs), num(cs_e)
    if num(re) > FIG2_HASIMOTO_RE_MAX:  # the paper's Fig. 2 drops Eq. 10 there
        c2, c2e = num(cs) * num(ui) / num(u), num(cs_e) * num(ui) / num(u)
    ref = sc["observe"]["reference"]
    mu, rse = shortest(ref["viscosity"]), shortest(ref["stokes_einstein_radius"])
    f = shortest(sc["species"][0]["body_force"][0])
    how = stopped(attrs)
    row = dict(zip(COLUMNS, [
        n, re_t, eps, re, re_e, cs, cs_e, "%.5g" % c2, "%.3g" % c2e, u, u_e, ui, ui_e, rs, rs_e,
        rse, rsee, mu, mue, f, tau, st, wall, how, src]))
    print(f"fluid {n}, Re {re_t}: Re = {re} +- {re_e}, Cs = {cs} +- {cs_e}, R_S = {rs} +- {rs_e} "
          f"(R_SE {rse}), sampled {st} t, wall {wall} s, stopped by {how}")
    return row


def derive(row):
    """Fills in the derived columns a row lacks (archived rows, rows of rereference()).
    cs_2837 and stokes_radius_2837 use Hasimoto's coefficient for F/(6 pi mu L) itself (2.8373 R/L
    where Eq. 10 has 1.7601 R/L); r_se_inf is R_SE from D extrapolated to an infinite box with
    the same constant; pe is Pe = Re Sc (Eq. 13)."""
    mu, r_se = num(row.get("mu")), num(row.get("r_se"))
    if row.get("cs_2837") is None:
        f = num(row.get("body_force")) * FIG2_N_FREE
        u2 = physics.hasimoto_u_inf(num(row.get("u")), f, mu, FIG2_BOX, YEH_HUMMER)
        row["cs_2837"] = "%.5g" % physics.drag_coefficient(f, mu, r_se, u2)
        row["stokes_radius_2837"] = "%.5g" % physics.stokes_radius(f, mu, u2)
    if row.get("r_se_inf") is None:
        row["r_se_inf"] = "%.5g" % physics.r_se_infinite_box(r_se, FIG2_BOX)
    if row.get("pe") is None:
        row["pe"] = "%.4g" % physics.peclet(num(row.get("re")), mu, r_se, FIG2_DENSITY, FIG2_KT)
    return row


def _line(row):
    return csv_line([row[c] if row.get(c) is not None else "" for c in COLUMNS])


def sort_rows(rows):
    """By fluid, then target Re (ties as whole lines, bytewise)."""
    return sorted(rows, key=lambda r: (num(r["fluid"]), num(r["re_target"]), _line(r).encode()))


# ---- tables ----------------------------------------------------------------------------

def fig2_table(rows, quick):
    mode = "QUICK MODE: numbers meaningless" if quick else "full runs"
    out = [
        f"# Fig. 2: Cs = F/(pi mu R_SE U_inf) against Re ({mode})",
        "",
        "Errors: the run's own (U, with the momentum-relaxation floor); the reference's mu and R_SE",
        "add their own, the same for every run of a fluid. Cs (Fig. 2) drops Hasimoto above Re = 0.1.",
        "",
        "Cs (L -> inf) has U_inf with 2.837 R/L and R_SE from D extrapolated to an infinite box.",
        "",
        "| fluid | Re | Pe | Cs | Cs (Fig. 2) | Cs (2.837 R/L) | Cs (L -> inf) | Oseen 6(1 + 3 Re/16) | R_S | R_S / R_SE | tau | sampled t | stop | wall |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        v = {k: num(row.get(k)) for k in COLUMNS if k not in ("stopped", "reference")}
        out.append(
            "| %d | %.4g +- %.2g | %.3g | %.4g +- %.2g | %.4g +- %.2g | %.4g | %.4g | %.4g | %.4g +- %.2g | %.4f +- %.4f | %.0f | %.0f | %s | %.0f s |"
            % (v["fluid"], v["re"], v["re_err"], v["pe"], v["cs"], v["cs_err"], v["cs_fig2"],
               v["cs_fig2_err"], v["cs_2837"], v["cs_2837"] * v["r_se"] / v["r_se_inf"],
               physics.oseen_cs(v["re"]), v["stokes_radius"], v["stokes_radius_err"],
               v["stokes_radius"] / v["r_se"], v["stokes_radius_err"] / v["r_se"], v["tau"],
               v["sampled_t"], row["stopped"], v["wall_s"]))
    return out


def reference_d_error(v):
    """Relative error of the reference's D (R_SE's without mu's, which cancels in R_S/R_SE but
    for Eq. 10's Hasimoto term: 1.76 R_S/L, 4 %, of mu's relative error)."""
    x = (v["r_se_err"] / v["r_se"]) ** 2 - (v["mu_err"] / v["mu"]) ** 2
    return math.sqrt(x) if x > 0 else 0


def table3(rows):
    """R_S against R_SE over the runs below each Re bound, weighted by the run's own error. The
    reference's error is common to a fluid's runs, so it is averaged over them, not divided
    down; the fluids' references are independent measurements, so their parts add in
    quadrature, weighted by the fluid's share of the bin."""
    vals = [{k: num(r.get(k)) for k in ("fluid", "re", "stokes_radius", "stokes_radius_err", "r_se",
                                        "r_se_err", "mu", "mu_err", "stokes_radius_2837", "r_se_inf", "pe")}
            for r in rows]
    out = [
        "# Table III: Stokes radius R_S (Eq. 7b) against R_SE, runs with Re below each bound",
        "",
        "| Re range | runs | R_SE | R_S | difference | paper difference | difference with 2.837 R/L | both at L -> inf |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for b, paper in TABLE3_RE_BINS:
        sw = s = sr = s2 = si = 0.0
        ref, n = {}, 0
        for v in vals:
            if v["re"] < float(b) and v["stokes_radius_err"] > 0:
                w = 1 / (v["stokes_radius_err"] * v["stokes_radius_err"])
                sw += w
                s += w * v["stokes_radius"]
                sr += w * v["r_se"]
                s2 += w * v["stokes_radius_2837"]
                si += w * v["r_se_inf"]
                ref[v["fluid"]] = ref.get(v["fluid"], 0.0) + w * v["stokes_radius"] * reference_d_error(v)
                n += 1
        if n == 0:
            out.append(f"| < {b} | 0 | - | - | - | {paper} % | - | - |")
            continue
        rs, r = s / sw, sr / sw
        e = math.sqrt(1 / sw + sum((x / sw) ** 2 for x in ref.values()))
        out.append("| < %s | %d | %.4f | %.4f +- %.4f | %.1f +- %.1f %% | %s %% | %.1f %% | %.1f %% |" % (
            b, n, r, rs, 1 / math.sqrt(sw), 100 * (r - rs) / r, 100 * e / r, paper,
            100 * (r - s2 / sw) / r, 100 * (si - s2) / si))
    out += [
        "",
        "By Peclet number Pe = Re Sc (Eq. 13), R_S / R_SE weighted as above, fluids 2, 5 and 7",
        "(fluid 6, Sc < 1, is the paper's own exception to Oseen's law):",
        "",
        "| Pe range | runs | R_S / R_SE (Eq. 10, D at L = 10) | both at L -> inf |",
        "|---|---|---|---|",
    ]
    for b in TABLE3_PE_BINS:
        sw = q = qi = st = 0.0
        ref, n = {}, 0
        for v in vals:
            if v["fluid"] != TABLE3_PE_SKIP_FLUID and v["pe"] < float(b) and v["stokes_radius_err"] > 0:
                w = 1 / (v["stokes_radius_err"] * v["stokes_radius_err"])
                sw += w
                q += w * v["stokes_radius"] / v["r_se"]
                qi += w * v["stokes_radius_2837"] / v["r_se_inf"]
                st += w / (v["r_se"] * v["r_se"])
                ref[v["fluid"]] = ref.get(v["fluid"], 0.0) + w * v["stokes_radius"] / v["r_se"] * reference_d_error(v)
                n += 1
        lab = "all" if float(b) > TABLE3_PE_ALL else f"< {b}"
        if n == 0:
            out.append(f"| {lab} | 0 | - | - |")
            continue
        r = q / sw
        e = math.sqrt(st / (sw * sw) + sum((x / sw) ** 2 for x in ref.values()))
        out.append("| %s | %d | %.3f +- %.3f | %.3f |" % (lab, n, r, e, qi / sw))
    return out


def tables(args):
    out = Path(args.out)
    runs = out / "runs"
    rows = [collect(runs, tag) for tag in args.tags.split()]
    for m in args.merge.split():
        _, merged = read_csv(m)
        rows += merged
    rows = sort_rows([derive(r) for r in rows])
    csv_path = out / "fig2.csv"
    csv_path.write_text("\n".join([",".join(COLUMNS)] + [_line(r) for r in rows]) + "\n")
    fig2_md = "\n".join(fig2_table(rows, args.quick)) + "\n"
    table3_md = "\n".join(table3(rows)) + "\n"
    (out / "fig2.md").write_text(fig2_md)
    (out / "table3.md").write_text(table3_md)
    print(fig2_md + table3_md, end="")


def has_results(args):
    """Exit status 0 when the run file exists and holds /results (COLLECT)."""
    try:
        with h5run.Run(args.file) as r:
            return 0 if r.has_result("cs") else 1
    except OSError:
        return 1


# ---- another reference -----------------------------------------------------------------

def rereference_rows(rows, fluid, mu, mu_err, r_se, r_se_err, hasimoto):
    """Rewrites the rows (lists; rows[0] the header, which names the columns) of one fluid in
    place with another reference (mu, R_SE), from each row's streaming velocity U and total body
    force F = N_free f: U_inf (Eq. 10, the binary's coefficient), Cs, R_S (Eq. 7b), Re (Eq. 12).
    Errors scale with U's, as in the runs' own output. A rewritten row ends before the derived
    columns, which fig2.sh's MERGE fills in. Returns how many rows."""
    ix = {k: i for i, k in enumerate(rows[0])}
    n = 0
    for row in rows[1:]:
        if row[ix["fluid"]] != fluid:
            continue
        u, u_err = float(row[ix["u"]]), float(row[ix["u_err"]])
        f = float(row[ix["body_force"]]) * FIG2_N_FREE
        u_inf = physics.hasimoto_u_inf(u, f, mu, FIG2_BOX, hasimoto)
        rel = u_err / u_inf
        cs = physics.drag_coefficient(f, mu, r_se, u_inf)
        r_s = physics.stokes_radius(f, mu, u_inf)
        re = physics.reynolds(u_inf, FIG2_DENSITY, r_se, mu)
        values = {
            "re": "%.5g" % re, "re_err": "%.2g" % (re * rel),
            "cs": "%.6g" % cs, "cs_err": "%.5g" % (cs * rel),
            "cs_fig2": "%.5g" % cs, "cs_fig2_err": "%.3g" % (cs * rel),
            "u_inf": "%.5g" % u_inf, "u_inf_err": row[ix["u_err"]],
            "stokes_radius": "%.5g" % r_s, "stokes_radius_err": "%.5g" % (r_s * rel),
            "r_se": "%.6g" % r_se, "r_se_err": "%.6g" % r_se_err,
            "mu": "%.6g" % mu, "mu_err": "%.4g" % mu_err, "reference": "rereferenced",
        }
        if re > FIG2_HASIMOTO_RE_MAX:
            values["cs_fig2"] = "%.5g" % (cs * u_inf / u)
            values["cs_fig2_err"] = "%.3g" % (cs * u_inf / u * rel)
        for k, v in values.items():
            row[ix[k]] = v
        if "cs_2837" in ix:  # rows already without them (data/, or rewritten before) stay so
            del row[ix["cs_2837"]:]
        n += 1
    return n


def rereference_file(src, dst, fluid, mu, mu_err, r_se, r_se_err):
    import csv

    with open(src, newline="") as fh:
        rows = list(csv.reader(fh))
    n = rereference_rows(rows, fluid, mu, mu_err, r_se, r_se_err, h5run.hasimoto_coefficient())
    if n == 0:
        raise Refused(f"fig2_reference.py: no rows of fluid {fluid} in {src}")
    with open(dst, "w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)
    return n

