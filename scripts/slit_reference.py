#!/usr/bin/env python3
"""Point-force mobility in a periodic slit: what the wall corrections of Table IV (Pan et
al., PRE 78, 046706 (2008), Eqs. 14 and 15) leave out for the simulated box.

Eqs. 14 and 15 give the drag of one sphere near one wall (Eq. 14) or midway between the
centre and a wall of a channel (Eq. 15, Faxen's coefficient 0.6526). The simulated box is
periodic along x and y (Lx = 15, Ly = 6, H = 8 for Table IV): the body has images, and the
array of bodies slows the channel's mean flow (the k = 0 mode, a Couette response to the
sheet of force F / (Lx Ly) at the body's height). This script computes, at the point-force
level, the regular part of the flow a force F e_x at height h induces at its own position,

  G_x(h) = u_x(r0) - (the free Stokeslet's singular self-part),

(1) for the slit alone (both walls, no images) and (2) for the periodic slit (walls and
images), and the difference between (2) and the one-wall or Faxen term that Eq. 14 or 15
already holds. The corrected undisturbed velocity is then

  U_inf = U_inf(Eq. 14 or 15) - F (G_x,periodic slit(h) - G_x,eq(h)),   G_x,eq < 0:

the body pushes -F on the fluid, whose regular flow at the body, -F G_x, adds to the
undisturbed flow (Eq. 14 is U_inf = U - F G_x with Lorentz's one-wall G_x). The images and the
mean-flow deficit make G_x less negative, so U_inf falls and Cs rises.

Method (derived here; the Stokes equations in a slit, Fourier-transformed along the walls):
for a lateral wave vector k at angle theta to the force, the flow along k (u_par), across
k in the wall plane (u_perp), normal to the walls (w) and the pressure satisfy
  mu (D^2 - k^2) u_perp = -F_perp delta(z - h),
  (D^2 - k^2)^2 w = i k F_par delta'(z - h) / mu,   u_par = (i / k) D w,
with u = 0 at z = 0 and z = H (no-slip, in the walls' frame), F_par = F cos theta,
F_perp = -F sin theta. So
  u_x(k, h) = F [cos^2 theta a_par(k) + sin^2 theta a_perp(k)],
  a_perp = sinh(k h) sinh(k (H - h)) / (mu k sinh(k H))          (a_perp(0) = h (H - h) / (mu H)),
  a_par  = -w1'(h) / mu, w1 the biharmonic solution with w, w' = 0 at both walls and at h
           [w] = [w'] = [w'''] = 0, [w''] = 1 (solved as an 8 x 8 linear system).
Far from the walls (k h, k (H - h) large) a_par -> 1 / (4 mu k), a_perp -> 1 / (2 mu k), the
free Stokeslet's lateral transform. Then
  (1) G_x,slit(h) = (1 / 4 pi) int_0^inf k [a_par + a_perp - 3 / (4 mu k)] dk,
  (2) G_x,periodic(h) = G_x,slit(h) + sum_{n != 0} G_slit(n)   (images at lattice vectors n),
      the image sum from Poisson's formula with a window w = exp(-(k/K)^8) on both sides
      (flat near k = 0, so the smoothing it stands for leaves the images' field alone):
      sum_n!=0 = lim_K [ (1/A) sum_k u_x(k) w(k) - (1 / 4 pi) int k (a_par + a_perp) w dk ],
      A = Lx Ly, the k = 0 term a_perp(0) (a periodic pressure has no mean gradient).
Checks (--selftest): the free-space limits of a_par and a_perp; one wall (H >> h) gives
Lorentz's -9 / (16 6 pi mu h); the quarter plane h = H/4 Faxen's -0.6526 / (6 pi mu h) and the
midplane -1.004 / (6 pi mu h) (Happel & Brenner, Low Reynolds Number Hydrodynamics, 1965,
Sec. 7-4); the image sum does not depend on the window K, and in a large square box it is
(a_perp(0) - a_par(0+)) / (2 mu A): the k = 0 mode less the cell's share near k = 0.

Usage:
  slit_reference.py --selftest
  slit_reference.py --box "15 6 8" --height 1.5 --eq 14    # Table IV, uniform flow
  slit_reference.py --box "15 6 8" --height 2 --eq 15      # Table IV, Poiseuille flow
  slit_reference.py --box "15 6 8" --height 2 --eq 15 --partner "-7.5 -3 6"
      # and a second body of the same drag at that offset and height (its array's flow at
      # the first: the same Poisson sum with the phase exp(i k.d) and the field at z; the
      # checks: reciprocity in (h, z), k -> 0, the free Stokeslet far from the walls)
"""
import argparse
import math
import sys

import numpy as np


def a_perp(k, h, gap):
    """mu * a_perp(k): the transverse response, exact, stable for large k."""
    k = np.asarray(k, dtype=float)
    out = np.empty_like(k)
    small = k * gap < 1e-8
    out[small] = h * (gap - h) / gap
    kk = k[~small]
    # sinh(kh) sinh(k(H-h)) / sinh(kH) in exponentials that never overflow
    num = (-np.expm1(-2 * kk * h)) * (-np.expm1(-2 * kk * (gap - h)))
    den = 2 * (-np.expm1(-2 * kk * gap))
    out[~small] = num / den / kk
    return out


def _basis(z, k, z0, z1, s, m):
    """(f, f', f'', f''') of f = (z - z0)^m exp(s k (z - z1)), m in {0, 1}."""
    e = math.exp(s * k * (z - z1))
    sk = s * k
    if m == 0:
        return [e, sk * e, sk * sk * e, sk ** 3 * e]
    t = z - z0
    return [(sk ** n * t + n * sk ** (n - 1)) * e if n else t * e for n in range(4)]


def a_par_one(k, h, gap):
    """mu * a_par(k) from the 8 x 8 biharmonic system (k > 0)."""
    if k * min(h, gap - h) > 36:
        return 1.0 / (4 * k)  # the walls' reflection is below exp(-72)
    if k * gap < 1e-4:
        return a_par_zero(h, gap)  # the basis degenerates; the error is O((k H)^2)
    c, lower, _ = _w1(k, h, gap)
    wp = sum(c[j] * _basis(h, k, *lower[j])[1] for j in range(4))
    return -wp


def a_par_at(k, h, z, gap):
    """mu * a_par(k) at height z of a force at h (k > 0): -w1'(z), w1 as in a_par_one."""
    if k * abs(z - h) > 40:
        return 0.0  # below exp(-40) of the self term
    if k * gap < 1e-4:
        return a_par_zero_at(h, z, gap)
    c, lower, upper = _w1(k, h, gap)
    side, off = (lower, 0) if z <= h else (upper, 4)
    return -sum(c[off + j] * _basis(z, k, *side[j])[1] for j in range(4))


def a_perp_at(k, h, z, gap):
    """mu * a_perp(k) at height z of a force at h: sinh(k z<) sinh(k (H - z>)) / (k sinh(kH))."""
    k = np.asarray(k, dtype=float)
    lo, hi = min(h, z), max(h, z)
    out = np.empty_like(k)
    small = k * gap < 1e-8
    out[small] = lo * (gap - hi) / gap
    kk = k[~small]
    num = np.exp(-kk * (hi - lo)) * (-np.expm1(-2 * kk * lo)) * (-np.expm1(-2 * kk * (gap - hi)))
    out[~small] = num / (2 * (-np.expm1(-2 * kk * gap))) / kk
    return out


def _w1(k, h, gap):
    """The coefficients of w1 on both sides of h, and the two sides' bases."""
    # lower side [0, h]: exp(k(z-h)), (z-h) exp(k(z-h)), exp(-kz), z exp(-kz)
    lower = [(h, h, 1, 0), (h, h, 1, 1), (0, 0, -1, 0), (0, 0, -1, 1)]
    # upper side [h, H]: exp(-k(z-h)), (z-h) exp(-k(z-h)), exp(k(z-H)), (z-H) exp(k(z-H))
    upper = [(h, h, -1, 0), (h, h, -1, 1), (gap, gap, 1, 0), (gap, gap, 1, 1)]
    m = np.zeros((8, 8))
    rhs = np.zeros(8)
    for j, (z0, z1, s, p) in enumerate(lower):
        f0 = _basis(0.0, k, z0, z1, s, p)
        fh = _basis(h, k, z0, z1, s, p)
        m[0, j], m[1, j] = f0[0], f0[1]
        for n in range(4):
            m[4 + n, j] = -fh[n]
    for j, (z0, z1, s, p) in enumerate(upper):
        fg = _basis(gap, k, z0, z1, s, p)
        fh = _basis(h, k, z0, z1, s, p)
        m[2, 4 + j], m[3, 4 + j] = fg[0], fg[1]
        for n in range(4):
            m[4 + n, 4 + j] = fh[n]
    rhs[6] = 1.0  # [w''] = 1
    return np.linalg.solve(m, rhs), lower, upper


def a_par_zero(h, gap):
    """mu * a_par as k -> 0: the Couette response to the sheet force less the Poiseuille
    backflow of equal flux (a pressure gradient along k blocks the net flux), at z = h."""
    return h * (gap - h) / gap - 3 * h * h * (gap - h) ** 2 / gap ** 3


def a_par_zero_at(h, z, gap):
    """a_par_zero at height z: Couette response less the flux-cancelling Poiseuille flow."""
    lo, hi = min(h, z), max(h, z)
    return lo * (gap - hi) / gap - 3 * h * (gap - h) * z * (gap - z) / gap ** 3


def a_par(k, h, gap):
    k = np.asarray(k, dtype=float)
    out = np.empty_like(k)
    flat = out.reshape(-1)
    for i, kv in enumerate(k.reshape(-1)):
        flat[i] = a_par_one(kv, h, gap) if kv > 0 else 0.0
    return out


def _radial(f, kmax, n=40000):
    """int_0^kmax f(k) dk by the composite Simpson rule (f smooth)."""
    k = np.linspace(0.0, kmax, 2 * n + 1)
    y = f(k)
    return (k[1] - k[0]) / 3 * (y[0] + y[-1] + 4 * y[1:-1:2].sum() + 2 * y[2:-1:2].sum())


def slit_self(h, gap):
    """mu * G_x of the slit alone at the force's own position (< 0)."""
    kmax = 40.0 / min(h, gap - h)

    def integrand(k):
        kp = np.maximum(k, 1e-300)
        # k (a_par + a_perp) -> 0 at k = 0; the free part 3 / (4 k) times k is 3/4
        return np.where(k > 0, kp * (a_par(kp, h, gap) + a_perp(kp, h, gap)), 0.0) - 0.75

    return _radial(integrand, kmax, n=4000) / (4 * math.pi)


def _lattice(lx, ly, window):
    """The reciprocal lattice vectors 0 < |k| <= 1.7 K of the box's window K (exp(-(k/K)^8)
    < 1e-30 beyond): (kx, ky, |k|), and |k|'s distinct values with the index of each k into
    them (a_par depends on |k| only: solved once per value)."""
    kmax = 1.7 * window
    dkx, dky = 2 * math.pi / lx, 2 * math.pi / ly
    nx, ny = int(kmax / dkx) + 1, int(kmax / dky) + 1
    kxg, kyg = np.meshgrid(dkx * np.arange(-nx, nx + 1), dky * np.arange(-ny, ny + 1),
                           indexing="ij")
    kk = np.hypot(kxg, kyg)
    keep = (kk <= kmax) & (kk > 0)
    kv = kk[keep]
    uniq, inv = np.unique(np.round(kv, 12), return_inverse=True)
    return kxg[keep], kyg[keep], kv, uniq, inv


def default_window(lx, ly):
    """K for the Poisson sums: converged to 1e-7 for Table IV (K = 8 .. 24)."""
    return 100.0 / min(lx, ly)


def image_sum(h, gap, lx, ly, window):
    """mu * sum over the images n != 0 of the slit's G_x(n) (k = 0 mean mode included)."""
    kmax = 1.7 * window
    kx, _, kv, uniq, inv = _lattice(lx, ly, window)
    cos2 = (kx / kv) ** 2
    ap = a_par(uniq, h, gap)[inv]
    at = a_perp(kv, h, gap)
    w = np.exp(-(kv / window) ** 8)
    lattice = (np.sum((cos2 * ap + (1 - cos2) * at) * w) + h * (gap - h) / gap) / (lx * ly)

    def integrand(k):
        kp = np.maximum(k, 1e-300)
        return np.where(k > 0, kp * (a_par(kp, h, gap) + a_perp(kp, h, gap)), 0.0) * np.exp(
            -(k / window) ** 8)

    integral = _radial(integrand, kmax, n=3000) / (4 * math.pi)
    return lattice - integral


def cross_sum(h, z, gap, lx, ly, dx, dy, window):
    """mu * sum over the lattice n of the slit's G_x(n + (dx, dy)) at height z of a force at
    h: another body's array of images (k = 0 mean mode included), by Poisson's formula with
    the window exp(-(k/K)^8) (needed at z = h only; beyond, the terms fall as exp(-k |z - h|))."""
    kx, ky, kv, uniq, inv = _lattice(lx, ly, window)
    cos2 = (kx / kv) ** 2
    if z == h:
        ap = a_par(uniq, h, gap)[inv]
    else:
        ap = np.array([a_par_at(k, h, z, gap) for k in uniq])[inv]
    at = a_perp_at(kv, h, z, gap)
    phase = np.cos(kx * dx + ky * dy)
    w = np.exp(-(kv / window) ** 8)
    k0 = float(a_perp_at(np.array([0.0]), h, z, gap)[0])
    return (np.sum((cos2 * ap + (1 - cos2) * at) * phase * w) + k0) / (lx * ly)


def direct(h, z, gap, dx, dy, nk=3000, nth=256):
    """mu * the slit's G_x at lateral offset (dx, dy) and height z of a force at h, z != h:
    the inverse transform in polar wave vectors (the check of a_par_at and a_perp_at)."""
    kmax = 45.0 / abs(z - h)
    k = np.linspace(0.0, kmax, 2 * nk + 1)[1:]
    th = 2 * math.pi * np.arange(nth) / nth
    ap = np.array([a_par_at(kv, h, z, gap) for kv in k])
    at = a_perp_at(k, h, z, gap)
    c2 = np.cos(th) ** 2
    phase = np.cos(np.outer(k, dx * np.cos(th) + dy * np.sin(th)))
    inner = ((ap[:, None] * c2 + at[:, None] * (1 - c2)) * phase).mean(axis=1) * k
    y = np.concatenate([[0.0], inner])  # k u_x(k) -> 0 at k = 0
    dk = kmax / (2 * nk)
    return dk / 3 * (y[0] + y[-1] + 4 * y[1:-1:2].sum() + 2 * y[2:-1:2].sum()) / (2 * math.pi)


def partner_delta(h, z, gap, lx, ly, dx, dy):
    """mu G_x at a body (height h) from a second body's array (offset (dx, dy), height z),
    both of the same drag: what the second body adds to delta."""
    return cross_sum(z, h, gap, lx, ly, dx, dy, default_window(lx, ly))


def periodic_slit(h, gap, lx, ly, window=None):
    """(mu G_x slit alone, mu image sum): the force's own flow, both in 1 / mu units."""
    if window is None:
        window = default_window(lx, ly)
    return slit_self(h, gap), image_sum(h, gap, lx, ly, window)


def eq_term(eq, h, gap):
    """mu * G_x that Eq. 14 (one wall, Lorentz) or Eq. 15 (Faxen, h = H/4) holds."""
    if eq == 14:
        return -9.0 / 16.0 / (6 * math.pi * h)
    if eq == 15:
        return -0.6526 / (6 * math.pi * h)
    raise ValueError(eq)


def selftest():
    ok = True

    def check(name, got, want, tol):
        nonlocal ok
        good = abs(got - want) <= tol * max(1.0, abs(want))
        ok &= good
        print(f"{'ok  ' if good else 'FAIL'} {name}: {got:.6g} (expected {want:.6g}, tol {tol:g})")

    # free-space limits
    k = 30.0
    check("a_par far from walls * 4k", a_par_one(k, 4.0, 8.0) * 4 * k, 1.0, 1e-9)
    check("a_perp far from walls * 2k", float(a_perp(np.array([k]), 4.0, 8.0)[0]) * 2 * k, 1.0, 1e-9)
    check("a_perp(0) = h (H - h) / H", float(a_perp(np.array([0.0]), 2.0, 8.0)[0]), 1.5, 1e-12)
    # the 8 x 8 solve near the walls against the same solve just below the switch to free
    check("a_par continuous at the free switch", a_par_one(35.9 / 2.0, 2.0, 8.0) * 4 * 35.9 / 2,
          1.0, 1e-12)
    check("a_par(k H = 1e-2) against its k -> 0 limit", a_par_one(1e-2 / 8, 2.0, 8.0),
          a_par_zero(2.0, 8.0), 1e-4)
    # one wall: Lorentz 9/16
    h = 1.0
    check("one wall (H = 60 h): -6 pi mu h G", -6 * math.pi * h * slit_self(h, 60.0), 0.5625 + 0.0, 2e-2)
    # Faxen, two walls
    check("quarter plane: -6 pi mu h G", -6 * math.pi * 2.0 * slit_self(2.0, 8.0), 0.6526, 2e-3)
    check("midplane: -6 pi mu h G", -6 * math.pi * 4.0 * slit_self(4.0, 8.0), 1.004, 2e-3)
    # the image sum: independent of the window, and the k = 0 term for a large box
    s1 = image_sum(2.0, 8.0, 15.0, 6.0, 8.0)
    s2 = image_sum(2.0, 8.0, 15.0, 6.0, 16.0)
    check("image sum, window 8 against 16", s1, s2, 1e-6)
    # A large square box: the sum is the k = 0 mode less the cell's share of the lattice
    # sum near k = 0, where u_x(k) tends to cos^2 a_par(0+) + sin^2 a_perp(0), averaged 1/2
    # each over a square cell: A sum -> (a_perp(0) - a_par(0+)) / 2.
    big = (1.5 - a_par_zero(2.0, 8.0)) / 2
    for side in (60.0, 120.0):
        check(f"image sum * A, square box {side:g}", image_sum(2.0, 8.0, side, side, 2.0) * side ** 2,
              big, 1e-4)
    # Another body's array (a force at h, the flow at z): reciprocal in (h, z), continuous
    # at z = h, the k -> 0 limit, and the free Stokeslet far from both walls (less the
    # walls' smooth midplane field, the slit's own regular part there).
    check("a_par(h -> z) = a_par(z -> h)", a_par_at(0.7, 2.0, 6.0, 8.0), a_par_at(0.7, 6.0, 2.0, 8.0),
          1e-12)
    check("a_par at z = h + 1e-7", a_par_at(0.7, 2.0, 2.0 + 1e-7, 8.0), a_par_one(0.7, 2.0, 8.0), 1e-6)
    check("a_par(k H = 1.6e-3) at z != h against its k -> 0 limit", a_par_at(2e-4, 2.0, 6.0, 8.0),
          a_par_zero_at(2.0, 6.0, 8.0), 1e-6)
    walls = slit_self(100.0, 200.0)
    for (dx, dy, dz), free in (((0.0, 0.0, 4.0), 1 / (32 * math.pi)),
                               ((3.0, 0.0, 4.0), 1.36 / (40 * math.pi)),
                               ((0.0, 3.0, 4.0), 1 / (40 * math.pi)),
                               ((0.0, 0.0, 0.5), 1 / (4 * math.pi))):
        check(f"free Stokeslet at (x, y, dz) = ({dx:g}, {dy:g}, {dz:g}), H = 200: 8 pi mu r u_x",
              (direct(100.0, 100.0 + dz, 200.0, dx, dy) - walls) / free, 1.0, 1e-4)
    c1 = cross_sum(2.0, 2.0, 8.0, 15.0, 6.0, 7.5, 3.0, 8.0)
    c2 = cross_sum(2.0, 2.0, 8.0, 15.0, 6.0, 7.5, 3.0, 16.0)
    check("another array at the same height, window 8 against 16", c1, c2, 1e-6)
    # A large square box: the array's sum is the slit's G at the offset plus the same
    # k = 0 share as for the images.
    near = direct(2.0, 6.0, 8.0, 3.0, 0.0)
    share = (float(a_perp_at(np.array([0.0]), 2.0, 6.0, 8.0)[0]) - a_par_zero_at(2.0, 6.0, 8.0)) / 2
    check("(array sum - G(offset)) * A, square box 120, z = 6 from h = 2",
          (cross_sum(2.0, 6.0, 8.0, 120.0, 120.0, 3.0, 0.0, 8.0) - near) * 120.0 ** 2, share, 5e-3)
    return ok


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--selftest", action="store_true")
    p.add_argument("--box", default="15 6 8", help="Lx Ly H")
    p.add_argument("--height", type=float, default=1.5, help="h above the lower wall")
    p.add_argument("--eq", type=int, default=14, choices=[14, 15])
    p.add_argument("--radius", type=float, default=0.2147, help="R_SE (fluid 7)")
    p.add_argument("--window", type=float, default=None)
    p.add_argument("--partner", default=None,
                   help="'dx dy z': a second body of the same drag at this offset and height")
    a = p.parse_args()
    if a.selftest:
        sys.exit(0 if selftest() else 1)
    lx, ly, gap = (float(v) for v in a.box.split())
    self_part, images = periodic_slit(a.height, gap, lx, ly, a.window)
    eq = eq_term(a.eq, a.height, gap)
    k0 = a.height * (gap - a.height) / gap / (lx * ly)
    partner = 0.0
    if a.partner:
        dx, dy, z = (float(v) for v in a.partner.split())
        partner = partner_delta(a.height, z, gap, lx, ly, dx, dy)
    d = self_part + images + partner - eq
    # F / (mu U_inf) = 6 pi R_SE (Cs / 6): the factor on Cs at Cs / 6 = 1
    factor = 1.0 / (1.0 - 6 * math.pi * a.radius * d)
    print(f"box {lx:g} x {ly:g} x {gap:g}, h = {a.height:g}; mu G_x at the force:")
    print(f"  slit alone           {self_part:+.6f}  (Eq. {a.eq}'s term {eq:+.6f})")
    print(f"  images               {images:+.6f}  (the k = 0 mean flow alone {k0:+.6f})")
    if a.partner:
        print(f"  the partner's array  {partner:+.6f}  (at offset and height {a.partner})")
    print(f"  delta (all - Eq. {a.eq})  {d:+.6f}:  U_inf = U_inf(Eq. {a.eq}) - F delta / mu")
    print(f"  Cs with the images and both walls = {factor:.5f} x Cs(Eq. {a.eq}) "
          f"(R_SE = {a.radius:g}, Cs / 6 near 1)")

if __name__ == "__main__":
    main()
