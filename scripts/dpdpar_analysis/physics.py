"""The formulas of the analysis (Pan et al., PRE 78, 046706 (2008)), each written once.

The order of the floating-point operations is the one the shell scripts used, so that the
tables come out digit for digit as before.
"""
import math

from .constants import PI, STOKES_CS, YEH_HUMMER


def stokes_einstein_radius(mu, d, kt):
    """R_SE = kBT / (6 pi mu D) (Eq. 7a)."""
    return kt / (6 * PI * mu * d)


def schmidt(mu, rho, d):
    """Sc = mu / (rho D)."""
    return mu / (rho * d)


def rel_quadrature(*pairs):
    """Relative error of a product or quotient of independent (value, error) pairs."""
    return math.sqrt(sum((e / v) ** 2 for v, e in pairs))


def stokes_force(mu, r, u):
    """F = 6 pi mu R U."""
    return 6 * PI * mu * r * u


def u_from_reynolds(re, mu, rho, r_se):
    """U_inf for a target Re = 2 U_inf rho R_SE / mu (Eq. 12)."""
    return re * mu / (2 * rho * r_se)


def reynolds(u_inf, rho, r_se, mu):
    """Re = 2 U_inf rho R_SE / mu (Eq. 12)."""
    return 2 * u_inf * rho * r_se / mu


def hasimoto_u_inf(u, f, mu, box, coefficient):
    """U_inf = U + c F / (6 pi mu L): Eq. 10 with c = 1.7601 (the binary's), or the 2.8373
    of Yeh and Hummer for F/(6 pi mu L) itself."""
    return u + coefficient * f / (6 * PI * mu * box)


def wall_poiseuille_u_inf(f, mu, r_se, h, gap, nf):
    """Eq. 15: U_inf = u(h) + (0.6526 F / (6 pi mu h)) (1 - 0.1703 s - 0.3731 s^2 + 0.3708 s^3),
    s = R_SE / h, with the parabola u(h) = n f h (H - h) / (2 mu) (src/observe/stokes.rs)."""
    s = r_se / h
    series = 1.0 - 0.1703 * s - 0.3731 * s * s + 0.3708 * s ** 3
    return nf * h * (gap - h) / (2 * mu) + 0.6526 * f / (6 * PI * mu * h) * series


def hasimoto_u(u_inf, f, mu, box, coefficient):
    """U = U_inf - c F / (6 pi mu L): Eq. 10 solved for the streaming velocity."""
    return u_inf - coefficient * f / (6 * PI * mu * box)


def drag_coefficient(f, mu, r_se, u_inf):
    """Cs = F / (pi mu R_SE U_inf) (6 for a Stokes sphere of radius R_SE)."""
    return f / (PI * mu * r_se * u_inf)


def stokes_radius(f, mu, u_inf):
    """R_S = F / (6 pi mu U_inf) (Eq. 7b)."""
    return f / (6 * PI * mu * u_inf)


def r_se_infinite_box(r_se, box):
    """R_SE from D extrapolated to an infinite box (Yeh and Hummer): 1/R_SE_inf = 1/R_SE +
    2.8373/L_D, L_D the box of the diffusion run."""
    return r_se / (1 + YEH_HUMMER * r_se / box)


def peclet(re, mu, r_se, rho, kt):
    """Pe = Re Sc (Eq. 13), with Sc = mu/(rho D) = 6 pi mu^2 R_SE / (rho kBT)."""
    return re * 6 * PI * mu * mu * r_se / (rho * kt)


def oseen_cs(re):
    """Oseen's drag, Cs = 6 (1 + 3 Re / 16)."""
    return STOKES_CS * (1 + 3 * re / 16)


def momentum_relaxation_time(n_free, mu, r_se):
    """tau = N m / (6 pi mu R_SE): the fluid's momentum relaxes through the fixed particle
    only (MomentumRelaxation in src/observe/stokes.rs), m = 1."""
    return n_free / (6 * PI * mu * r_se)


def run_time_for_error(f, u, eps, kt):
    """T = 2 kBT / (F U eps^2): the simulated time for relative error eps on U."""
    return 2 * kt / (f * u * eps * eps)
