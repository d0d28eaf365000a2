#!/usr/bin/env python3
"""Recomputes the rows of one fluid in a fig2.sh CSV with another reference (mu, R_SE), for
instance one refined by more Table II runs at the same dt, without rerunning the points.

From each row's streaming velocity U and total body force F = N_free f (Pan et al., PRE 78,
046706 (2008)):
  U_inf = U + 1.7601 F / (6 pi mu L)         (Eq. 10)
  Cs    = F / (pi mu R_SE U_inf)
  R_S   = F / (6 pi mu U_inf)                (Eq. 7b)
  Re    = 2 U_inf rho R_SE / mu              (Eq. 12)
Errors scale with U's, as in the runs' own output. The rewritten rows end before the columns
fig2.sh derives (2.8373 R/L variants, R_SE at L -> inf, Pe); its MERGE fills them in.

    scripts/fig2_reference.py IN.csv OUT.csv FLUID MU MU_ERR R_SE R_SE_ERR
OUT.csv can go to fig2.sh as MERGE.
"""
import csv
import math
import sys

L, N_FREE, RHO = 10.0, 3000, 3.0  # as in fig2.sh


def rereference(row, ix, mu, mu_err, r_se, r_se_err):
    u, u_err = float(row[ix["u"]]), float(row[ix["u_err"]])
    f = float(row[ix["body_force"]]) * N_FREE
    u_inf = u + 1.7601 * f / (6 * math.pi * mu * L)
    rel = u_err / u_inf
    cs = f / (math.pi * mu * r_se * u_inf)
    r_s = f / (6 * math.pi * mu * u_inf)
    re = 2 * u_inf * RHO * r_se / mu
    values = {
        "re": "%.5g" % re, "re_err": "%.2g" % (re * rel),
        "cs": "%.6g" % cs, "cs_err": "%.5g" % (cs * rel),
        "cs_fig2": "%.5g" % cs, "cs_fig2_err": "%.3g" % (cs * rel),
        "u_inf": "%.5g" % u_inf, "u_inf_err": row[ix["u_err"]],
        "stokes_radius": "%.5g" % r_s, "stokes_radius_err": "%.5g" % (r_s * rel),
        "r_se": "%.6g" % r_se, "r_se_err": "%.6g" % r_se_err,
        "mu": "%.6g" % mu, "mu_err": "%.4g" % mu_err, "reference": "rereferenced",
    }
    if re > 0.1:  # the paper's Fig. 2 drops Eq. 10 there, as fig2.sh does
        values["cs_fig2"] = "%.5g" % (cs * u_inf / u)
        values["cs_fig2_err"] = "%.3g" % (cs * u_inf / u * rel)
    for k, v in values.items():
        row[ix[k]] = v
    if "cs_2837" in ix:  # rows already without them (data/, or rewritten before) stay as they are
        del row[ix["cs_2837"]:]


def main():
    if len(sys.argv) != 8:
        sys.exit(__doc__)
    src, dst, fluid = sys.argv[1:4]
    mu, mu_err, r_se, r_se_err = map(float, sys.argv[4:8])
    with open(src, newline="") as fh:
        rows = list(csv.reader(fh))
    ix = {k: i for i, k in enumerate(rows[0])}
    n = 0
    for row in rows[1:]:
        if row[ix["fluid"]] == fluid:
            rereference(row, ix, mu, mu_err, r_se, r_se_err)
            n += 1
    if n == 0:
        sys.exit(f"fig2_reference.py: no rows of fluid {fluid} in {src}")
    with open(dst, "w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)
    print(f"fig2_reference.py: {n} row(s) of fluid {fluid} rewritten into {dst}")


if __name__ == "__main__":
    main()
