"""scripts/validate.sh: fluid 6 against Table II of Pan et al., PRE 78, 046706 (2008): <kBT>
within 1 % of kT, D and mu within 3 %, and the drag on the fixed particle balancing the body
force, from the runs' /results."""
from pathlib import Path

from . import h5run
from .constants import (PAPER_TABLE2, VALIDATE_DRAG_SIGMAS, VALIDATE_FLUID,
                        VALIDATE_KT_TOLERANCE, VALIDATE_TABLE2_TOLERANCE)
from .text import shortest


def check(label, e, expected, tolerance):
    """Prints one line; True when e is within tolerance (a fraction) of expected (text)."""
    x = float(expected)
    dev = (e.value - x) / x
    ok = -tolerance < dev < tolerance
    print("%-34s %9.5f +- %.5f   paper %-7s  deviation %+6.2f %% (limit %.0f %%)  wall %6.1f s  %s" % (
        label, e.value, e.stderr, expected, 100 * dev, 100 * tolerance, e.wall_seconds,
        "ok" if ok else "FAIL"))
    return ok


def validate(args):
    out = Path(args.out)
    mu_paper, d_paper, _, _ = PAPER_TABLE2[VALIDATE_FLUID]
    ok = True
    with h5run.Run(out / "equilibrium.h5") as r:
        kt = shortest(r.scene["kt"])
        ok &= check("equilibrium: <kBT>", r.result("temperature"), kt, VALIDATE_KT_TOLERANCE)
        ok &= check("equilibrium: D (MSD slope)", r.result("diffusion"), d_paper, VALIDATE_TABLE2_TOLERANCE)
    with h5run.Run(out / "poiseuille.h5") as r:
        kt = shortest(r.scene["kt"])
        ok &= check("reverse Poiseuille: mu", r.result("viscosity"), mu_paper, VALIDATE_TABLE2_TOLERANCE)
        ok &= check("reverse Poiseuille: <kBT> (peculiar)", r.result("temperature"), kt, VALIDATE_KT_TOLERANCE)
        prof = r.curve("profile")["attrs"]
        if "poiseuille_rms_residual_over_umax" in prof:
            print("  Poiseuille fit: A = %.6f, rms residual / u_max = %.4f" % (
                prof["poiseuille_amplitude"], prof["poiseuille_rms_residual_over_umax"]))
    with h5run.Run(out / "drag.h5") as r:
        f, u = r.result("drag_x"), r.result("streaming_velocity")
        total = h5run.total_body_force(r.scene)
    b = f.value - total
    good = -VALIDATE_DRAG_SIGMAS * f.stderr < b < VALIDATE_DRAG_SIGMAS * f.stderr
    print("%-34s %9.5f +- %.5f   N f = %.5f  drag - N f = %+.5f (limit %g stderr)  wall %6.1f s  %s" % (
        "drag: time-averaged drag_x", f.value, f.stderr, total, b, VALIDATE_DRAG_SIGMAS,
        f.wall_seconds, "ok" if good else "FAIL"))
    print("%-34s %9.5f +- %.5f" % ("drag: streaming velocity U", u.value, u.stderr))
    return 0 if ok and good else 1
