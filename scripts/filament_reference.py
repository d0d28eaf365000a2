#!/usr/bin/env python3
"""Deterministic reference for the sedimenting elastic filament of Pan, Fedosov, Karniadakis
and Caswell, PRE 78, 046706 (2008), Sec. V (Figs. 8 and 9): a bead-spring filament of
N_f = 31 beads driven by the same force on every bead through a quiescent Stokes fluid, with
Rotne-Prager-Yamakawa (RPY) hydrodynamic interactions and no thermal noise.

Model (the paper's Table IX; Eqs. 5, 6, 20-23):
  bonds    U_FENE = -(k_s/2) r_max^2 ln(1 - r^2/r_max^2), k_s = 400, r_max = 1 (Eq. 5)
           U_LJ   = 4 eps [(sigma/r)^12 - (sigma/r)^6 + 1/4], r < 2^(1/6) sigma, eps = 4,
                    sigma = 0.45 (Eq. 5, purely repulsive)
           U_DPD  = (a/2) r_c (1 - r/r_c)^2, r < r_c = 1 (force a (1 - r/r_c)): the DPD
                    conservative repulsion the beads, being DPD particles, also feel from
                    their bonded neighbours (--dpd-a, default 25; 0 switches it off).
                    --dpd-nonbonded also applies it to all non-bonded pairs (default off).
  bending  U_b = k_b (1 + cos theta), k_b = 100, theta the angle at bead i between
           r_{i-1} - r_i and r_{i+1} - r_i (straight chain theta = pi: minimum) (Eq. 6)
  driving  the same force f on every bead along e = -z ("down"), from the bending number
           B = L^3 F / k_r, L = Delta_l (N_f - 1), k_r = 2 Delta_l k_b (N_f - 2)/(N_f - 1),
           F = N_f f / L the force per unit length, so that
           f = 2 B (N_f - 2) k_b / (N_f (N_f - 1)^3 Delta_l)      (Eq. 22), Delta_l = 0.4519.
           (Eq. 22 is what is implemented; it needs F = N_f f / L, the force per length.
           The continuum bending rigidity of U_b is kappa = k_b Delta_l, so k_r is close to
           2 kappa and B_kappa = L^3 F / kappa is close to 2 B.)
  dynamics overdamped, no noise: dr/dt = M(r) F_total(r) (the deterministic part of
           Ermak & McCammon, J. Chem. Phys. 69, 1352 (1978)), M the 3N x 3N RPY mobility of
           beads of radius a (--radius, default 0.2113) in a fluid of viscosity mu (--mu,
           default 54.5): fluid 5 of the paper at kBT = 1.
  RPY      M_ii = I / (6 pi mu a);
           r >= 2a: M_ij = [(1 + 2a^2/(3r^2)) I + (1 - 2a^2/r^2) rr/r^2] / (8 pi mu r)
                    (Rotne & Prager, J. Chem. Phys. 50, 4831 (1969));
           r <  2a: M_ij = [(1 - 9r/(32a)) I + (3r/(32a)) rr/r^2] / (6 pi mu a)
                    (Yamakawa, J. Chem. Phys. 53, 436 (1970); the equal-radius case of
                    Wajnryb, Mizerski, Zuk & Szymczak, J. Fluid Mech. 731, R3 (2013)).
           Both are continuous at r = 2a and M is positive definite for every configuration.

Integration: linearly implicit (semi-implicit) Euler with the mobility frozen over the step,
  (I + dt M_n H_n) dr = dt M_n F_n,  r_{n+1} = r_n + dr,
H_n the exact (analytic) Hessian of the internal energy at r_n (Hairer & Wanner, Solving
ODEs II, Sec. IV.7, linearly implicit / Rosenbrock-type methods). It is A-stable for the stiff
bond and bending modes (explicit Euler would need dt < 2 / lambda_max(M H), printed at start:
0.042 for the defaults, against dt_max = 0.6 .. 23 used here), and its fixed points are exactly the steady states: dr = U uniform
(translation) gives H U = 0 and hence M F = U / dt, a rigid translation. The step is adapted
by step doubling (one step dt against two of dt/2, the latter kept; Hairer, Norsett & Wanner,
Solving ODEs I, Sec. II.4): the local error of the shape (the difference with its mean
translation removed, max over beads) is kept below --step-tol x Delta_l. The step is also
capped at dt_max = --dt-max-factor x min(tau_b, tau_sed), so that the step resolves the
slowest physical time scales and cannot damp a growing (unstable) mode away:
  tau_b   = zeta_perp L^4 / (kappa 4.730^4), zeta_perp = gamma_stiff / L, kappa = k_b l_eq:
            relaxation time of the first free-free bending mode;
  tau_sed = L / v0, v0 = N_f f / gamma_stiff: time to sediment one filament length.
Steady criterion: the velocity v = M F of every bead minus the best rigid-body motion
(translation of the centre of mass + rotation, least squares) is below --tol x |V_com| for all
beads, and the rotation rate x L/2 is below --tol x |V_com|, at 3 accepted steps in a row. A
run that has not met it by t_max = --tmax-factor x tau_b (default 200) is reported "not steady".
(The slowest relaxation seen, at B ~ 100, has a time of about 4 tau_b: 1e-6 takes ~50 tau_b.)

Observables at the end: v_mean = V_com . e; gamma = f N_f / v_mean; gamma_stiff = friction of
the straight filament (bond length l_eq, the zero-force equilibrium) held rigid and translating
along e perpendicular to its axis: solve M F = V e, gamma_stiff = sum_i F_i . e / V (the
resistance problem). Bending amplitude: with p_i = r_i . e (position along the force) and the
leading point p_lead = max_i p_i, A_end1 = p_lead - p_1 and A_end2 = p_lead - p_N, reported as
A/L, L = Delta_l (N_f - 1).

Shape rule (classify()): with A = max(A_end1, A_end2),
  "straight" if A/L < 0.05;
  "W"        if p along the contour has two local maxima (two leading points, so the middle
             trails them: "the shape has two minima") whose dip between them is deeper than
             2 % of A;
  otherwise, with the leading bead as the vertex and, on each arm, the point q half-way along
  the contour between the vertex and the end, h_z = (p_lead - p_q) / (p_lead - p_end) (depth
  ratio) and h_x = |q - vertex|_perp / |end - vertex|_perp (lateral ratio, perp = normal to e):
  straight arms give h_z = h_x = 1/2, a parabola h_z = 1/4, a horseshoe (parallel arms) h_x -> 1;
  "V"        if h_z >= 0.4 and h_x <= 0.65 on both arms (straight arms, a sharp vertex);
  "U"        otherwise (rounded bottom: parabola-like or horseshoe).

Usage:
  filament_reference.py --selftest
  filament_reference.py --b "10 20 50 100 200 500 1000 2000 4000 10000" --csv out.csv \
      [--shapes shapes.csv] [--plot fig.png]
numpy only (matplotlib only for --plot). Run with target/py-venv/bin/python.
"""
import argparse
import math
import os
import sys
import time

# 93 x 93 matrices: threaded BLAS only adds overhead (and contends with other jobs)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
import numpy as np  # noqa: E402

DELTA_L_PAPER = 0.4519  # the paper's bond length, used in Eq. 22 and in L
E_FORCE = np.array([0.0, 0.0, -1.0])  # direction of the driving force ("down")
erfc = np.vectorize(math.erfc, otypes=[float])


def force_per_bead(B, n=31, k_b=100.0):
    """Eq. 22: f = 2 B (N_f - 2) k_b / (N_f (N_f - 1)^3 Delta_l), Delta_l = 0.4519."""
    return 2.0 * B * (n - 2) * k_b / (n * (n - 1) ** 3 * DELTA_L_PAPER)


class PeriodicRPY:
    """RPY mobility of beads in a periodic box (Lx, Ly, Lz) with the k = 0 mode left out:
    the mean fluid velocity is zero, as in the DPD box where every solvent particle carries
    -f N_f / N_s (Eq. 22), and the bead velocities are those against the solvent.
    The far form of the RPY tensor is (1/8 pi mu)(I lap - grad grad) Psi(r) with
    Psi = r + (2a^2/3)/r (lap r = 2/r). It is split as in Hasimoto's Ewald sum of the
    Stokeslet (J. Fluid Mech. 5, 317 (1959)): the Fourier part carries
    S(k) = (1 + k^2/4xi^2) e^{-k^2/4xi^2}, the real-space part 1 - S. With
    c = 2 xi / sqrt(pi), E = e^{-xi^2 r^2} and h = erfc(xi r)/r - (c/2) E (the real-space
    part of 1/r under 1 - S), the real-space Psi_R = psi + (2a^2/3) h has
      psi' = erfc(xi r),  psi'' = -c E,
      h'  = -erfc(xi r)/r^2 - c E/r + c xi^2 r E,
      h'' = 2 erfc(xi r)/r^3 + c E (2/r^2 + 3 xi^2 - 2 xi^4 r^2),
    and, for a radial Psi, (I lap - grad grad) Psi = (I - rr)(Psi'' + Psi'/r) + rr 2 Psi'/r.
    In units of 1 / (6 pi mu a):
      M_ij = sum_n M_R(r_ij + n L) [n = 0 left out for i = j]
             + sum_{k != 0} (I - kk)(a - a^3 k^2/3) S(k) 6 pi cos(k . r_ij) / (k^2 V)
             + delta_ij (1 - 3 xi a / sqrt(pi) + 10 xi^3 a^3 / (3 sqrt(pi))),
    M_R = (3a/4)[(I - rr)(Psi_R'' + Psi_R'/r) + rr 2 Psi_R'/r]; the last term is the free
    self mobility less the Fourier part's own value at r = 0. Images closer than 2a add
    Yamakawa's tensor minus the far form. Checked in --selftest: the sum does not depend on
    xi; one sphere in a cube gives Hasimoto's 1 - 2.837297 a/L + (4 pi/3)(a/L)^3; a large box
    gives the free mobility plus O(a/L). xi = 3.5 / min(L) leaves the real-space terms
    beyond the 27 nearest images and the k beyond k^2 = 120 xi^2 below 1e-12."""

    def __init__(self, box, a, mu, xi=None):
        self.box = np.asarray(box, dtype=float)
        self.a, self.mu = a, mu
        self.xi = 3.5 / self.box.min() if xi is None else xi
        xi = self.xi
        k_max = math.sqrt(120.0) * xi
        nmax = [int(math.ceil(k_max * l / (2 * math.pi))) for l in self.box]
        grid = np.stack(np.meshgrid(*[np.arange(-m, m + 1) for m in nmax], indexing="ij"),
                        -1).reshape(-1, 3)
        # one of each +-k pair (cos is even): the first non-zero component positive
        first = np.where(grid[:, 0] != 0, grid[:, 0], np.where(grid[:, 1] != 0, grid[:, 1],
                                                               grid[:, 2]))
        grid = grid[first > 0]
        k = 2 * math.pi * grid / self.box
        k2 = np.einsum("ki,ki->k", k, k)
        keep = k2 <= k_max ** 2
        k, k2 = k[keep], k2[keep]
        s = k2 / (4 * xi * xi)
        w = 2.0 * (a - a ** 3 * k2 / 3) * (1 + s) * 6 * math.pi * np.exp(-s) / (
            k2 * self.box.prod())  # 2: the pair +-k
        khat = k / np.sqrt(k2)[:, None]
        self.k = k
        kt = w[:, None, None] * (np.eye(3) - khat[:, :, None] * khat[:, None, :])
        # one tensor row per cos and per sin term of matrix()
        self.kt9 = np.concatenate([kt, kt]).reshape(-1, 9)
        root_pi = math.sqrt(math.pi)
        self.m0 = 1 - 3 * xi * a / root_pi + 10 * xi ** 3 * a ** 3 / (3 * root_pi)
        self.shifts = np.stack(np.meshgrid(*[np.arange(-1, 2)] * 3, indexing="ij"),
                               -1).reshape(-1, 3) * self.box

    def _real(self, d):
        """M_R summed over the 27 nearest images (with the overlap correction), d (P, 3)
        minimum-image displacements; the image at r = 0 (the bead itself) is left out."""
        a, xi = self.a, self.xi
        out = np.zeros((len(d), 3, 3))
        c0 = 2 * xi / math.sqrt(math.pi)
        for sh in self.shifts:
            y = d + sh
            r = np.linalg.norm(y, axis=1)
            ok = r > 1e-12
            rs = np.where(ok, r, 1.0)
            yh = y / rs[:, None]
            rr = yh[:, :, None] * yh[:, None, :]
            ce = c0 * np.exp(-xi * xi * rs * rs)
            c = erfc(xi * rs)
            h1 = -c / rs ** 2 - ce / rs + ce * xi * xi * rs
            h2 = 2 * c / rs ** 3 + ce * (2 / rs ** 2 + 3 * xi * xi - 2 * xi ** 4 * rs * rs)
            p1 = c + (2 * a * a / 3) * h1
            p2 = -ce + (2 * a * a / 3) * h2
            perp = 0.75 * a * (p2 + p1 / rs)
            para = 0.75 * a * 2 * p1 / rs
            # r < 2a: Yamakawa minus the far form (both in units of 1 / (6 pi mu a))
            near = ok & (r < 2 * a)
            far_i = 0.75 * a / rs + 0.5 * a ** 3 / rs ** 3
            far_r = 0.75 * a / rs - 1.5 * a ** 3 / rs ** 3
            yam_i = 1 - 9 * rs / (32 * a)
            yam_r = 3 * rs / (32 * a)
            di = np.where(near, yam_i - far_i, 0.0)
            dr = np.where(near, yam_r - far_r, 0.0)
            # perp (I - rr) + para rr + di I + dr rr
            ci = np.where(ok, perp + di, 0.0)
            cr = np.where(ok, para - perp + dr, 0.0)
            out += ci[:, None, None] * np.eye(3) + cr[:, None, None] * rr
        return out

    def matrix(self, x):
        """The 3N x 3N mobility of beads at x (N, 3)."""
        n = len(x)
        iu, ju = np.triu_indices(n)
        d = x[iu] - x[ju]
        d -= self.box * np.round(d / self.box)
        m4 = np.zeros((n, n, 3, 3))
        m4[iu, ju] = self._real(d)
        m4[ju, iu] = m4[iu, ju].transpose(0, 2, 1)
        m4[np.arange(n), np.arange(n)] += self.m0 * np.eye(3)
        # cos(k.(x_i - x_j)) = cos(k.x_i) cos(k.x_j) + sin(k.x_i) sin(k.x_j)
        phase = x @ self.k.T
        trig = np.concatenate([np.cos(phase), np.sin(phase)], 1)
        recip = np.stack([(trig * self.kt9[:, c]) @ trig.T for c in range(9)], -1)
        m4 += recip.reshape(n, n, 3, 3)
        return m4.transpose(0, 2, 1, 3).reshape(3 * n, 3 * n) / (6 * math.pi * self.mu * self.a)


class Model:
    """Table IX parameters and the energies, forces and Hessians of the filament."""

    def __init__(self, n=31, k_s=400.0, r_max=1.0, eps=4.0, sigma=0.45, dpd_a=25.0,
                 dpd_rc=1.0, k_b=100.0, mu=54.5, radius=0.2113, dpd_nonbonded=False, box=None):
        self.n, self.k_s, self.r_max, self.eps, self.sigma = n, k_s, r_max, eps, sigma
        self.box = None if box is None else tuple(float(b) for b in box)
        self._periodic = {}
        self.dpd_a, self.dpd_rc, self.k_b, self.mu, self.a = dpd_a, dpd_rc, k_b, mu, radius
        self.r_lj = 2.0 ** (1.0 / 6.0) * sigma
        self.bonds = np.array([[i, i + 1] for i in range(n - 1)], dtype=int).reshape(-1, 2)
        self.trip = np.array([[i - 1, i, i + 1] for i in range(1, n - 1)], dtype=int).reshape(-1, 3)
        nb = [[i, j] for i in range(n) for j in range(i + 2, n)] if dpd_nonbonded else []
        self.nonbonded = np.array(nb, dtype=int).reshape(-1, 2)
        self.l_eq = self.equilibrium_bond()
        self.L = DELTA_L_PAPER * (n - 1)

    # ---- bonds: U(r), U'(r), U''(r) ---------------------------------------------------
    def bond_u(self, r, terms=("fene", "lj", "dpd")):
        """U, dU/dr, d2U/dr2 of the bond (sum of the selected terms), r an array.
        FENE (Eq. 5): U = -(k/2) R^2 ln(1 - x), x = r^2/R^2; U' = k r / (1 - x);
          U'' = k (1 + x) / (1 - x)^2. Infinite (nan) for r >= R.
        LJ (Eq. 5), r < 2^(1/6) sigma, s6 = (sigma/r)^6: U = 4 eps (s6^2 - s6 + 1/4);
          U' = -(24 eps / r)(2 s6^2 - s6); U'' = (24 eps / r^2)(26 s6^2 - 7 s6).
        DPD conservative, r < r_c: U = (a r_c / 2)(1 - r/r_c)^2; U' = -a (1 - r/r_c); U'' = a/r_c.
        """
        r = np.asarray(r, dtype=float)
        u = np.zeros_like(r)
        du = np.zeros_like(r)
        d2u = np.zeros_like(r)
        if "fene" in terms:
            x = (r / self.r_max) ** 2
            with np.errstate(invalid="ignore", divide="ignore"):
                ok = x < 1.0
                one_x = np.where(ok, 1.0 - x, np.nan)
                u += -0.5 * self.k_s * self.r_max ** 2 * np.log(one_x)
                du += self.k_s * r / one_x
                d2u += self.k_s * (1.0 + x) / one_x ** 2
        if "lj" in terms:
            m = r < self.r_lj
            s6 = np.where(m, (self.sigma / r) ** 6, 0.0)
            u += np.where(m, 4.0 * self.eps * (s6 * s6 - s6 + 0.25), 0.0)
            du += np.where(m, -24.0 * self.eps / r * (2.0 * s6 * s6 - s6), 0.0)
            d2u += np.where(m, 24.0 * self.eps / r ** 2 * (26.0 * s6 * s6 - 7.0 * s6), 0.0)
        if "dpd" in terms and self.dpd_a != 0.0:
            u, du, d2u = self._add_dpd(r, u, du, d2u)
        return u, du, d2u

    def _add_dpd(self, r, u, du, d2u):
        m = r < self.dpd_rc
        w = np.where(m, 1.0 - r / self.dpd_rc, 0.0)
        u = u + 0.5 * self.dpd_a * self.dpd_rc * w * w
        du = du - self.dpd_a * w
        d2u = d2u + np.where(m, self.dpd_a / self.dpd_rc, 0.0)
        return u, du, d2u

    def nonbonded_u(self, r):
        """Non-bonded pairs (only with --dpd-nonbonded): the DPD repulsion alone."""
        z = np.zeros_like(r)
        return self._add_dpd(r, z, z.copy(), z.copy())

    def equilibrium_bond(self):
        """Zero-force bond length: dU/dr = 0 by bisection. U is convex on (0, r_max)
        (every U'' > 0: the LJ one is 24 eps/r^2 (26 s6^2 - 7 s6) >= 72 eps/r^2 > 0 inside
        its range), so the root is unique."""
        lo, hi = 0.5 * self.sigma, 0.999 * self.r_max
        assert self.bond_u(np.array(lo))[1] < 0 < self.bond_u(np.array(hi))[1]
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if self.bond_u(np.array(mid))[1] < 0:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    # ---- pair terms (bonds, optional non-bonded) -------------------------------------
    def _pairs(self, x, pairs, ufun, hess):
        """Energy, forces F_i = -U'(r) d/r (F_j = -F_i, d = r_i - r_j) and, if hess, the
        blocks K = U'' dd/r^2 + (U'/r)(I - dd/r^2) (H_ii = H_jj = K, H_ij = H_ji = -K)."""
        n = len(x)
        forces = np.zeros_like(x)
        if len(pairs) == 0:
            return 0.0, forces, (np.zeros((n, n, 3, 3)) if hess else None)
        i, j = pairs[:, 0], pairs[:, 1]
        d = x[i] - x[j]
        r = np.linalg.norm(d, axis=1)
        u, du, d2u = ufun(r)
        fi = -(du / r)[:, None] * d
        np.add.at(forces, i, fi)
        np.add.at(forces, j, -fi)
        h4 = None
        if hess:
            nd = d / r[:, None]
            nn = nd[:, :, None] * nd[:, None, :]
            k = d2u[:, None, None] * nn + (du / r)[:, None, None] * (np.eye(3) - nn)
            h4 = np.zeros((n, n, 3, 3))
            np.add.at(h4, (i, i), k)
            np.add.at(h4, (j, j), k)
            np.add.at(h4, (i, j), -k)
            np.add.at(h4, (j, i), -k)
        return float(np.sum(u)), forces, h4

    # ---- bending --------------------------------------------------------------------
    def _bend(self, x, hess):
        """U = k_b (1 + c), c = a.b/(|a||b|), a = r_{i-1} - r_i, b = r_{i+1} - r_i (Eq. 6).
        dc/da = b/(AB) - c a/A^2, dc/db = a/(AB) - c b/B^2, F_{i-1} = -k_b dc/da,
        F_{i+1} = -k_b dc/db, F_i = k_b (dc/da + dc/db).
        d2c/da2  = -(a b^T + b a^T)/(A^3 B) + 3c a a^T/A^4 - c I/A^2 (and a <-> b),
        d2c/dadb = I/(AB) - b b^T/(A B^3) - a a^T/(A^3 B) + c a b^T/(A^2 B^2);
        mapped to (r_{i-1}, r_i, r_{i+1}) with a = r_{i-1} - r_i, b = r_{i+1} - r_i."""
        n = len(x)
        t = self.trip
        forces = np.zeros_like(x)
        if len(t) == 0:
            return 0.0, forces, (np.zeros((n, n, 3, 3)) if hess else None)
        a = x[t[:, 0]] - x[t[:, 1]]
        b = x[t[:, 2]] - x[t[:, 1]]
        A = np.linalg.norm(a, axis=1)
        B = np.linalg.norm(b, axis=1)
        c = np.einsum("ti,ti->t", a, b) / (A * B)
        ga = b / (A * B)[:, None] - (c / A ** 2)[:, None] * a
        gb = a / (A * B)[:, None] - (c / B ** 2)[:, None] * b
        kb = self.k_b
        np.add.at(forces, t[:, 0], -kb * ga)
        np.add.at(forces, t[:, 2], -kb * gb)
        np.add.at(forces, t[:, 1], kb * (ga + gb))
        energy = float(np.sum(kb * (1.0 + c)))
        h4 = None
        if hess:
            I3 = np.eye(3)
            o = lambda p, q: p[:, :, None] * q[:, None, :]  # noqa: E731 (outer products)
            A_, B_, c_ = A[:, None, None], B[:, None, None], c[:, None, None]
            haa = (-(o(a, b) + o(b, a)) / (A_ ** 3 * B_) + 3 * c_ * o(a, a) / A_ ** 4
                   - c_ * I3 / A_ ** 2)
            hbb = (-(o(a, b) + o(b, a)) / (B_ ** 3 * A_) + 3 * c_ * o(b, b) / B_ ** 4
                   - c_ * I3 / B_ ** 2)
            hab = (I3 / (A_ * B_) - o(b, b) / (A_ * B_ ** 3) - o(a, a) / (A_ ** 3 * B_)
                   + c_ * o(a, b) / (A_ ** 2 * B_ ** 2))
            hpq = np.stack([np.stack([haa, hab], 1),
                            np.stack([np.transpose(hab, (0, 2, 1)), hbb], 1)], 1)  # t,p,q,3,3
            T = np.array([[1.0, -1.0, 0.0], [0.0, -1.0, 1.0]])  # (a, b) from (r_{i-1}, r_i, r_{i+1})
            loc = kb * np.einsum("pa,qb,tpqij->tabij", T, T, hpq)  # t, 3 beads, 3 beads, 3, 3
            h4 = np.zeros((n, n, 3, 3))
            rows = np.broadcast_to(t[:, :, None], (len(t), 3, 3))
            cols = np.broadcast_to(t[:, None, :], (len(t), 3, 3))
            np.add.at(h4, (rows, cols), loc)
        return energy, forces, h4

    # ---- totals ---------------------------------------------------------------------
    def internal(self, x, hess=True):
        """Internal energy, forces (N, 3) and Hessian (3N, 3N) (or None)."""
        e1, f1, h1 = self._pairs(x, self.bonds, self.bond_u, hess)
        e2, f2, h2 = self._bend(x, hess)
        e3, f3, h3 = self._pairs(x, self.nonbonded, self.nonbonded_u, hess)
        h = None
        if hess:
            n = len(x)
            h = (h1 + h2 + h3).transpose(0, 2, 1, 3).reshape(3 * n, 3 * n)
        return e1 + e2 + e3, f1 + f2 + f3, h

    def mobility(self, x, a=None):
        """The 3N x 3N RPY mobility (formulas in the module doc); in the periodic box when
        the model has one (PeriodicRPY)."""
        a = self.a if a is None else a
        mu = self.mu
        if self.box is not None:
            if a not in self._periodic:
                self._periodic[a] = PeriodicRPY(self.box, a, mu)
            return self._periodic[a].matrix(x)
        n = len(x)
        d = x[:, None, :] - x[None, :, :]
        r = np.linalg.norm(d, axis=2)
        np.fill_diagonal(r, 1.0)
        nd = d / r[:, :, None]
        far = r >= 2.0 * a
        with np.errstate(divide="ignore"):
            c1 = np.where(far, (1.0 + 2.0 * a * a / (3.0 * r * r)) / (8.0 * math.pi * mu * r),
                          (1.0 - 9.0 * r / (32.0 * a)) / (6.0 * math.pi * mu * a))
            c2 = np.where(far, (1.0 - 2.0 * a * a / (r * r)) / (8.0 * math.pi * mu * r),
                          (3.0 * r / (32.0 * a)) / (6.0 * math.pi * mu * a))
        np.fill_diagonal(c1, 1.0 / (6.0 * math.pi * mu * a))
        np.fill_diagonal(c2, 0.0)
        m4 = c1[:, :, None, None] * np.eye(3) + c2[:, :, None, None] * (
            nd[:, :, :, None] * nd[:, :, None, :])
        return m4.transpose(0, 2, 1, 3).reshape(3 * n, 3 * n)

    def straight(self, bond=None):
        """Straight chain along x, centred at the origin."""
        bond = self.l_eq if bond is None else bond
        x = np.zeros((self.n, 3))
        x[:, 0] = (np.arange(self.n) - 0.5 * (self.n - 1)) * bond
        return x

    def force_per_bead(self, B):
        return force_per_bead(B, self.n, self.k_b)


def gamma_stiff(model, x, direction=E_FORCE, a=None):
    """Friction of configuration x held rigid, translating with unit velocity V along
    `direction`: solve M F = V (all beads), gamma = sum_i F_i . V / |V|^2 (resistance problem)."""
    n = len(x)
    v = np.tile(direction / np.linalg.norm(direction), n)
    forces = np.linalg.solve(model.mobility(x, a), v)
    return float(forces @ v)


def rigid_fit(x, v):
    """Least-squares rigid motion of velocities v (N, 3) at x: V_c = mean v, and omega
    solving I omega = sum_i d_i x (v_i - V_c), I = sum_i (|d_i|^2 1 - d_i d_i^T), d = x - x_c.
    Returns V_c, omega, the residual (deformation) velocities."""
    xc = x.mean(axis=0)
    vc = v.mean(axis=0)
    d = x - xc
    w = v - vc
    inertia = np.sum(np.einsum("ij,ij->i", d, d)) * np.eye(3) - d.T @ d
    torque = np.cross(d, w).sum(axis=0)
    omega = np.linalg.lstsq(inertia, torque, rcond=None)[0]
    return vc, omega, w - np.cross(omega, d)


def amplitudes(x, L):
    """A_end1/L, A_end2/L: p = x . e, A_end = max(p) - p_end."""
    p = x @ E_FORCE
    return (p.max() - p[0]) / L, (p.max() - p[-1]) / L


def classify(x, L):
    """The shape rule of the module doc. Returns (shape, h_z, h_x) (h on the worse arm)."""
    p = x @ E_FORCE
    n = len(p)
    a1, a2 = (p.max() - p[0]), (p.max() - p[-1])
    amax = max(a1, a2)
    if amax / L < 0.05:
        return "straight", float("nan"), float("nan")
    peaks = [i for i in range(1, n - 1) if p[i] >= p[i - 1] and p[i] > p[i + 1]]
    if len(peaks) >= 2:
        i0, i1 = peaks[0], peaks[-1]
        dip = min(p[i0], p[i1]) - p[i0:i1 + 1].min()
        if dip > 0.02 * amax:
            return "W", float("nan"), float("nan")
    iv = int(np.argmax(p))
    perp = lambda y: y - np.outer(y @ E_FORCE, E_FORCE)  # noqa: E731
    xp = perp(x)
    hz, hx = [], []
    for end in (0, n - 1):
        if end == iv:
            hz.append(0.0)
            hx.append(1.0)
            continue
        s = 0.5 * (iv + end)  # half-way along the contour (bead index)
        k0 = int(math.floor(s))
        w = s - k0
        k1 = min(k0 + 1, n - 1)
        q = (1 - w) * x[k0] + w * x[k1]
        qp = (1 - w) * xp[k0] + w * xp[k1]
        hz.append((p[iv] - q @ E_FORCE) / (p[iv] - p[end]))
        hx.append(np.linalg.norm(qp - xp[iv]) / max(np.linalg.norm(xp[end] - xp[iv]), 1e-300))
    shape = "V" if min(hz) >= 0.4 and max(hx) <= 0.65 else "U"
    return shape, float(min(hz)), float(max(hx))


def explicit_dt_limit(model, x):
    """2 / lambda_max(M H): the explicit Euler stability limit (eigenvalues of M H are those
    of the symmetric C^T H C, M = C C^T)."""
    _, _, h = model.internal(x)
    c = np.linalg.cholesky(model.mobility(x))
    lam = np.linalg.eigvalsh(c.T @ h @ c)
    return 2.0 / lam.max()


def relax(model, B, tol=1e-6, step_tol=1e-4, dt_max_factor=0.1, tmax_factor=200.0,
          perturb=0.0, asym=0.0, verbose=False):
    """Integrate from the straight chain to a steady shape (see the module doc)."""
    wall0 = time.time()
    n, L = model.n, model.L
    f = model.force_per_bead(B)
    x = model.straight()
    s = x[:, 0] / (x[-1, 0] - x[0, 0])  # -1/2 .. 1/2
    # optional tiny perturbations along the force: symmetric cos(2 pi s), antisymmetric sin(2 pi s)
    x[:, 2] += L * (perturb * np.cos(2 * math.pi * s) + asym * np.sin(2 * math.pi * s))
    fext = np.tile(f * E_FORCE, (n, 1))
    gst = gamma_stiff(model, model.straight())
    v0 = f * n / gst
    kappa = model.k_b * model.l_eq
    tau_b = (gst / L) * L ** 4 / (kappa * 4.730 ** 4)
    tau_sed = L / v0
    tau = min(tau_b, tau_sed)
    dt_max = dt_max_factor * tau
    t_max = tmax_factor * tau_b
    err_tol = step_tol * model.l_eq
    eye = np.eye(3 * n)

    def build(y):
        _, fi, h = model.internal(y)
        m = model.mobility(y)
        return m, h, (fi + fext).ravel()

    def valid(y):
        if not np.all(np.isfinite(y)):
            return False
        rb = np.linalg.norm(y[1:] - y[:-1], axis=1)
        return bool(rb.max() < 0.995 * model.r_max)

    m, h, ftot = build(x)
    t, dt = 0.0, 1e-3 * tau
    steps = rejects = hold = 0
    history = []
    status = "not steady"
    res = rot = float("nan")
    while True:
        v = (m @ ftot).reshape(n, 3)
        vc, omega, wdef = rigid_fit(x, v)
        vabs = np.linalg.norm(vc)
        res = np.linalg.norm(wdef, axis=1).max() / vabs
        rot = np.linalg.norm(omega) * 0.5 * L / vabs
        if not history or history[-1][0] != t:  # every accepted step (a few hundred)
            history.append((t, *amplitudes(x, L), res, float(vc @ E_FORCE)))
        if res < tol and rot < tol:
            hold += 1
            if hold >= 3:
                status = "yes"
                break
        else:
            hold = 0
        if t >= t_max:
            break
        if dt < 1e-12 * tau:
            status = "failed"
            break
        mh = m @ h
        rhs = m @ ftot
        ok = True
        try:
            d_full = np.linalg.solve(eye + dt * mh, dt * rhs).reshape(n, 3)
            d_a = np.linalg.solve(eye + 0.5 * dt * mh, 0.5 * dt * rhs).reshape(n, 3)
            xm = x + d_a
            ok = valid(xm)
            if ok:
                mm, hm, fm = build(xm)
                d_b = np.linalg.solve(eye + 0.5 * dt * (mm @ hm), 0.5 * dt * (mm @ fm))
                x2 = xm + d_b.reshape(n, 3)
                ok = valid(x2) and valid(x + d_full)
        except np.linalg.LinAlgError:
            ok = False
        if ok:
            e = (x + d_full) - x2
            e -= e.mean(axis=0)
            err = np.linalg.norm(e, axis=1).max()
            ok = err <= err_tol
            fac = 0.9 * math.sqrt(err_tol / max(err, 1e-300))
        else:
            fac = 0.25
        if ok:
            x, t = x2, t + dt
            steps += 1
            m, h, ftot = build(x)
        else:
            rejects += 1
        dt = min(dt * min(2.0, max(0.2, fac)), dt_max)
        if verbose and steps % 500 == 0 and ok:
            print(f"  B={B:g} t={t:.4g} dt={dt:.3g} res={res:.2e} rot={rot:.2e} "
                  f"A/L={max(amplitudes(x, L)):.4f}", file=sys.stderr)
    v = (m @ ftot).reshape(n, 3)
    vc = v.mean(axis=0)
    v_mean = float(vc @ E_FORCE)
    a1, a2 = amplitudes(x, L)
    shape, hz, hx = classify(x, L)
    bond_max = float(np.linalg.norm(x[1:] - x[:-1], axis=1).max())
    dist = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    far_pairs = np.abs(np.subtract.outer(np.arange(n), np.arange(n))) >= 3
    nb_min = float(dist[far_pairs].min())
    hist = np.array(history)
    late = hist[hist[:, 0] >= 0.8 * t] if len(hist) else hist
    return dict(B=B, f=f, A1=a1, A2=a2, gamma=f * n / v_mean, gamma_stiff=gst,
                ratio=(f * n / v_mean) / gst, v_mean=v_mean, shape=shape, hz=hz, hx=hx,
                bond_max=bond_max, nb_min=nb_min,
                steady=status, t=t, steps=steps, rejects=rejects, res=res, rot=rot,
                tau_b=tau_b, tau_sed=tau_sed, dt_max=dt_max, dt_last=dt,
                late_A_range=(float(late[:, 1:3].min()), float(late[:, 1:3].max()))
                if len(late) else (float("nan"),) * 2,
                x=x - x.mean(axis=0), wall=time.time() - wall0,
                history=hist)


# ---- self tests ------------------------------------------------------------------------
def selftest(args):
    model = make_model(args)
    fails = []

    def check(name, ok, detail):
        print(f"[{'ok' if ok else 'FAIL'}] {name}: {detail}")
        if not ok:
            fails.append(name)

    rng = np.random.default_rng(12345)
    # (1) RPY symmetric positive definite
    for label, x in (("straight chain", model.straight()),
                     ("random compact (31 beads in a unit cube, many r < 2a)",
                      rng.uniform(0.0, 1.0, (model.n, 3)))):
        m = model.mobility(x)
        asym = np.abs(m - m.T).max() / np.abs(m).max()
        lmin = np.linalg.eigvalsh(0.5 * (m + m.T)).min() * 6 * math.pi * model.mu * model.a
        check(f"(1) RPY SPD, {label}", asym < 1e-14 and lmin > 0,
              f"max|M-M^T|/max|M| = {asym:.1e}, min eig x 6 pi mu a = {lmin:.3e}")
    # RPY continuity at r = 2a and r -> 0 (a sanity check of the two branches)
    a = model.a
    m_in = model.mobility(np.array([[0, 0, 0], [2 * a * (1 - 1e-12), 0, 0]]))[0:3, 3:6]
    m_out = model.mobility(np.array([[0, 0, 0], [2 * a * (1 + 1e-12), 0, 0]]))[0:3, 3:6]
    m_0 = model.mobility(np.array([[0, 0, 0], [1e-12, 0, 0]]))
    jump = np.abs(m_in - m_out).max() * 6 * math.pi * model.mu * a
    zero = np.abs(m_0[0:3, 3:6] - m_0[0:3, 0:3]).max() * 6 * math.pi * model.mu * a
    check("(1b) RPY continuous at r = 2a, -> self mobility at r -> 0", jump < 1e-9 and zero < 1e-9,
          f"jump {jump:.1e}, |M_12 - M_11| at r = 1e-12: {zero:.1e} (x 6 pi mu a)")

    # (2) forces against central differences of the energies
    bl = np.array([0.43, 0.47, 0.50, 0.52, 0.55, 0.60, 0.445, 0.458, 0.49, 0.41])
    nt = 11
    x = np.zeros((nt, 3))
    direction = np.array([1.0, 0.0, 0.0])
    for k in range(1, nt):
        direction = direction + rng.normal(0.0, 0.5, 3)
        direction /= np.linalg.norm(direction)
        x[k] = x[k - 1] + bl[k - 1] * direction
    small = Model(n=nt, dpd_a=model.dpd_a, k_b=model.k_b, mu=model.mu, radius=model.a,
                  dpd_nonbonded=True)
    terms = {
        "FENE bond": lambda y: small._pairs(y, small.bonds, lambda r: small.bond_u(r, ("fene",)),
                                            True),
        "LJ bond": lambda y: small._pairs(y, small.bonds, lambda r: small.bond_u(r, ("lj",)),
                                          True),
        "DPD bond": lambda y: small._pairs(y, small.bonds, lambda r: small.bond_u(r, ("dpd",)),
                                           True),
        "FENE+LJ+DPD bond": lambda y: small._pairs(y, small.bonds, small.bond_u, True),
        "bending": lambda y: small._bend(y, True),
        "DPD non-bonded": lambda y: small._pairs(y, small.nonbonded, small.nonbonded_u, True),
    }
    hstep = 1e-6
    for name, fun in terms.items():
        _, forces, h4 = fun(x)
        fd = np.zeros_like(x)
        hfd = np.zeros((nt, 3, nt, 3))
        for i in range(nt):
            for c in range(3):
                xp, xm = x.copy(), x.copy()
                xp[i, c] += hstep
                xm[i, c] -= hstep
                ep, fp, _ = fun(xp)
                em, fm, _ = fun(xm)
                fd[i, c] = -(ep - em) / (2 * hstep)
                hfd[:, :, i, c] = -(fp - fm) / (2 * hstep)
        scale = np.abs(forces).max()
        err = np.abs(fd - forces).max() / scale
        h = h4.transpose(0, 2, 1, 3)
        herr = np.abs(hfd - h).max() / np.abs(h).max()
        check(f"(2) {name} force vs -dU/dx (central difference)", err < 1e-6 and scale > 0,
              f"rel. error {err:.1e} (max |F| = {scale:.3g})")
        check(f"(2b) {name} Hessian vs -dF/dx (central difference)", herr < 1e-6,
              f"rel. error {herr:.1e}")
        # (3) Newton's third law: forces sum to zero (and so does the torque)
        fsum = np.abs(forces.sum(axis=0)).max() / scale
        tsum = np.abs(np.cross(x, forces).sum(axis=0)).max() / scale
        check(f"(3) {name}: sum F = 0, sum r x F = 0", fsum < 1e-12 and tsum < 1e-12,
              f"|sum F|/max|F| = {fsum:.1e}, |sum r x F|/max|F| = {tsum:.1e}")

    # (4) B = 1: nearly rigid
    r = relax(model, 1.0, tol=args.tol, step_tol=args.step_tol,
              dt_max_factor=args.dt_max_factor, tmax_factor=args.tmax_factor)
    amax = max(r["A1"], r["A2"])
    check("(4) B = 1: gamma within 1 % of gamma_stiff, A/L < 0.01, steady",
          abs(r["ratio"] - 1) < 0.01 and amax < 0.01 and r["steady"] == "yes",
          f"gamma/gamma_stiff = {r['ratio']:.6f}, A/L = {amax:.2e}, steady = {r['steady']} "
          f"(t = {r['t']:.4g}, {r['steps']} steps, {r['wall']:.1f} s)")

    # (4b) window means: a chain of the reference's own friction samples the window itself;
    # one of half that friction moves twice as fast: it samples the reference over twice the
    # times (the friction is about constant at B = 1).
    t_half = 0.5 * r["t"]
    g_own = window_means(r, 0.0, t_half)[1]
    own = matched_window(r, 0.0, t_half, g_own)[0]
    fast = matched_window(r, 0.0, 0.5 * t_half, 0.5 * g_own)
    check("(4b) --window: the time scale is 1 at the reference's own friction, 2 at half of it",
          abs(own - 1) < 1e-9 and abs(fast[0] - 2) < 0.01
          and abs(fast[0] - fast[2] / (0.5 * g_own)) < 1e-9,
          f"scale {own:.12f} and {fast[0]:.6f}")

    # (5) two beads, a -> 0 at fixed distance: gamma_stiff -> 2 x 6 pi mu a
    two = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    devs = []
    for a in (1e-2, 1e-3, 1e-4, 1e-5):
        g = gamma_stiff(model, two, a=a)
        devs.append(g / (12 * math.pi * model.mu * a) - 1)
    # gamma = 2 / (M_11 + M_12,perp) = 12 pi mu a / (1 + (3a/4d)(1 + 2a^2/(3d^2))), d = 1
    exact = 1 / (1 + 0.75e-5 * (1 + 2e-10 / 3)) - 1
    mono = all(abs(devs[k + 1]) < abs(devs[k]) for k in range(len(devs) - 1))
    check("(5) 2 beads at distance 1, a -> 0: gamma_stiff / (2 x 6 pi mu a) -> 1",
          mono and abs(devs[-1]) < 1e-4 and abs(devs[-1] - exact) < 1e-12,
          "deviation " + ", ".join(f"{d:.2e}" for d in devs) + " for a = 1e-2 .. 1e-5 "
          f"(-3a/4 + ... expected: {exact:.2e} at 1e-5)")

    # (6)-(9) the periodic mobility (PeriodicRPY)
    box = (20.0, 10.0, 10.0)
    xr = np.cumsum(rng.normal(0.0, 0.3, (12, 3)), axis=0) + 5.0  # a coil, many r < 2a
    ref = PeriodicRPY(box, 0.476, model.mu).matrix(xr)
    dev = max(np.abs(PeriodicRPY(box, 0.476, model.mu, xi=xi).matrix(xr) - ref).max()
              for xi in (0.5, 0.8)) / np.abs(ref).max()
    check("(6) periodic RPY independent of the Ewald split xi (0.35, 0.5, 0.8)", dev < 1e-10,
          f"max relative difference {dev:.1e}")
    devs = []
    for al in (0.01, 0.05, 0.1):
        m = PeriodicRPY((1.0, 1.0, 1.0), al, 1.0).matrix(np.zeros((1, 3)))[0, 0]
        devs.append(m * 6 * math.pi * al - (1 - 2.837297 * al + 4 * math.pi / 3 * al ** 3))
    check("(7) one sphere in a cube: 6 pi mu a M = 1 - 2.837297 a/L + (4 pi/3)(a/L)^3 (Hasimoto)",
          max(abs(d) for d in devs) < 1e-6,
          "differences " + ", ".join(f"{d:.1e}" for d in devs) + " at a/L = 0.01, 0.05, 0.1")
    xs = model.straight()
    free = model.mobility(xs) * 6 * math.pi * model.mu * model.a
    scaled = [np.abs(PeriodicRPY((big,) * 3, model.a, model.mu).matrix(xs)
                     * 6 * math.pi * model.mu * model.a - free).max() * big for big in (100.0, 200.0)]
    check("(8) large box -> free RPY, the difference falling as 1/L",
          abs(scaled[0] - scaled[1]) < 1e-3 * scaled[1],
          f"L x max|M_periodic - M_free| x 6 pi mu a = {scaled[0]:.6f} (L = 100), "
          f"{scaled[1]:.6f} (L = 200)")
    per = PeriodicRPY(box, 0.476, model.mu)
    lmin = min(np.linalg.eigvalsh(per.matrix(y)).min() for y in (model.straight(), xr))
    j_in = per.matrix(np.array([[1.0, 1, 1], [1 + 0.952 * (1 - 1e-12), 1, 1]]))[0:3, 3:6]
    j_out = per.matrix(np.array([[1.0, 1, 1], [1 + 0.952 * (1 + 1e-12), 1, 1]]))[0:3, 3:6]
    jump = np.abs(j_in - j_out).max() * 6 * math.pi * model.mu * 0.476
    check("(9) periodic RPY positive definite (straight chain, coil), continuous at r = 2a",
          lmin > 0 and jump < 1e-9,
          f"min eig x 6 pi mu a = {lmin * 6 * math.pi * model.mu * 0.476:.3e}, jump {jump:.1e}")
    print("selftest:", "FAILED " + ", ".join(fails) if fails else "all passed")
    return 1 if fails else 0


# ---- command line ----------------------------------------------------------------------
def make_model(args):
    box = [float(b) for b in args.box.split()] if args.box else None
    return Model(dpd_a=args.dpd_a, mu=args.mu, radius=args.radius,
                 dpd_nonbonded=args.dpd_nonbonded, box=box)


def plot(path, rows):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(14, 4))
    bs = [r["B"] for r in rows]
    ax[0].semilogx(bs, [r["A1"] for r in rows], "o-", label="end 1")
    ax[0].semilogx(bs, [r["A2"] for r in rows], "x--", label="end 2")
    ax[0].set(xlabel="B", ylabel="A / L", title="bending amplitude (Fig. 8)")
    ax[0].legend()
    ax[1].semilogx(bs, [r["ratio"] for r in rows], "o-")
    ax[1].set(xlabel="B", ylabel="gamma / gamma_stiff", title="friction (Fig. 9)")
    for r in rows:
        ax[2].plot(r["x"][:, 0], r["x"][:, 2], ".-", label=f"B={r['B']:g} {r['shape']}")
    ax[2].set(xlabel="x", ylabel="z (force along -z)", title="steady shapes")
    ax[2].set_aspect("equal")
    ax[2].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def window_means(r, t0, t1):
    """(ends' mean A/L, gamma) over reference times [t0, t1] of run `r`'s approach
    from the straight start (linear between accepted steps; the steady values beyond)."""
    h = np.array(r["history"])
    t, a, v = h[:, 0], 0.5 * (h[:, 1] + h[:, 2]), h[:, 4]
    grid = np.linspace(t0, t1, 4001)
    # gamma = N_f f / <v>, as the DPD runs define it.
    gamma = r["f"] * len(r["x"]) / np.interp(grid, t, v).mean()
    return float(np.interp(grid, t, a).mean()), float(gamma)


def matched_window(r, t0, t1, match):
    """(scale, A/L, gamma): the window means of run `r` over the window that a chain of
    friction `match` samples as [t0, t1] (`match` <= 0: [t0, t1] itself). The same shapes at
    a friction scaled by s follow in times scaled by s, so the reference's window is
    [t0, t1] x scale with scale = gamma_ref(window) / match, a fixed point found by
    iteration."""
    scale = 1.0
    if match > 0:
        for _ in range(50):
            scale = window_means(r, t0 * scale, t1 * scale)[1] / match
    return (scale, *window_means(r, t0 * scale, t1 * scale))


def window_report(r, model, t0, t1, match):
    """`matched_window` as a line, with the shielding gamma / (N_f 6 pi mu a): 1 for
    free-draining beads, lower the more the beads shield each other."""
    scale, a, g = matched_window(r, t0, t1, match)
    shield = g / (len(r["x"]) * 6 * math.pi * model.mu * model.a)
    return (f"B = {r['B']:g}, window [{t0:g}, {t1:g}]"
            + (f" at friction {match:g} (reference times x {scale:.4f})" if match > 0 else "")
            + f": A/L ends' mean {a:.4f}, gamma {g:.6g}, gamma / gamma_stiff "
              f"{g / r['gamma_stiff']:.4f}, shielding gamma / (N_f 6 pi mu a) {shield:.4f}")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    default_b = " ".join(f"{b:.3g}" for b in np.logspace(1, 4, 13))
    p.add_argument("--b", default=default_b, help=f"bending numbers (default '{default_b}')")
    p.add_argument("--csv", help="write the sweep table here")
    p.add_argument("--shapes", help="write the final bead coordinates here (B, bead, x, y, z)")
    p.add_argument("--plot", help="PNG of A/L, gamma/gamma_stiff and shapes (needs matplotlib)")
    p.add_argument("--history", help="write the approach from the straight start here (B, t, "
                   "A_end1_over_L, A_end2_over_L, gamma_over_gamma_stiff): what a run that "
                   "starts straight averages over its sampling window")
    p.add_argument("--selftest", action="store_true")
    p.add_argument("--dpd-a", type=float, default=25.0,
                   help="DPD repulsion a (1 - r) between bonded neighbours (default 25, 0: off)")
    p.add_argument("--dpd-nonbonded", action="store_true",
                   help="also apply the DPD repulsion to non-bonded pairs (default off)")
    p.add_argument("--mu", type=float, default=54.5, help="viscosity (default 54.5, fluid 5)")
    p.add_argument("--radius", type=float, default=0.2113,
                   help="hydrodynamic bead radius a (default 0.2113)")
    p.add_argument("--box", default="",
                   help="periodic box 'L_chain L_across L_force' (lengths along the straight "
                        "chain, across it and along the force; the filament scene's 10 x 20 "
                        "x 10 box, chain along y, force along x: '20 10 10'); default: "
                        "no box, the isolated chain")
    p.add_argument("--tol", type=float, default=1e-6,
                   help="steady: deformation and rotation velocities < tol |V_com| (1e-6)")
    p.add_argument("--step-tol", type=float, default=1e-4,
                   help="local error per step / Delta_l (default 1e-4)")
    p.add_argument("--dt-max-factor", type=float, default=0.1,
                   help="dt_max = this x min(tau_b, tau_sed) (default 0.1)")
    p.add_argument("--tmax-factor", type=float, default=200.0,
                   help="give up after this x tau_b (default 200)")
    p.add_argument("--perturb", type=float, default=0.0,
                   help="initial symmetric perturbation z += PERTURB L cos(2 pi s) (default 0)")
    p.add_argument("--asym", type=float, default=0.0,
                   help="initial antisymmetric perturbation z += ASYM L sin(2 pi s) (default 0)")
    p.add_argument("--window", default="",
                   help="'T0 T1': also print the means over [T0, T1] of the approach from the "
                        "straight start (what a run sampling that window measures)")
    p.add_argument("--match-friction", type=float, default=0.0,
                   help="with --window: first rescale the reference's time so that its mean "
                        "friction over the window is this (a DPD run's measured gamma)")
    p.add_argument("-v", "--verbose", action="store_true")
    args = p.parse_args(argv)
    if args.selftest:
        return selftest(args)

    model = make_model(args)
    bs = [float(b) for b in args.b.split()]
    x0 = model.straight()
    gst = gamma_stiff(model, x0)
    dte = explicit_dt_limit(model, x0)
    print(f"N_f = {model.n}, k_s = {model.k_s}, r_max = {model.r_max}, eps = {model.eps}, "
          f"sigma = {model.sigma}, DPD a = {model.dpd_a}"
          f"{' (also non-bonded)' if args.dpd_nonbonded else ' (bonded neighbours)'}, "
          f"k_b = {model.k_b}, mu = {model.mu}, a = {model.a}, "
          + (f"periodic box {' x '.join(f'{b:g}' for b in model.box)} (chain, across, force)"
             if model.box else "no box (isolated chain)"))
    print(f"equilibrium bond length (F(r) = 0): {model.l_eq:.6f} "
          f"(paper Delta_l = {DELTA_L_PAPER}); L = Delta_l (N_f - 1) = {model.L:.4f}")
    print(f"gamma_stiff (straight, bond {model.l_eq:.4f}) = {gst:.6g} "
          f"= {gst / (6 * math.pi * model.mu * model.a):.4f} x 6 pi mu a "
          f"(free draining: {model.n})")
    print(f"explicit Euler stability limit 2/lambda_max(M H) = {dte:.3g}; "
          f"semi-implicit steps up to dt_max = {args.dt_max_factor} min(tau_b, tau_sed)")
    hdr = (f"{'B':>8} {'f':>9} {'A1/L':>8} {'A2/L':>8} {'g/g_st':>8} {'v_mean':>9} "
           f"{'shape':>8} {'h_z':>5} {'h_x':>5} {'steady':>10} {'t':>9} {'tau_b':>7} "
           f"{'tau_sed':>8} {'dt_max':>7} {'steps':>6} {'wall_s':>6} {'bond_max':>8} {'d_nb_min':>8}")
    print("(A1/L, A2/L: A_end/L; g/g_st: gamma/gamma_stiff; h_z, h_x: the shape rule's arm ratios; "
          "t: time to steady; bond_max: longest bond; d_nb_min: closest beads >= 3 apart along "
          "the chain, which have no excluded volume unless --dpd-nonbonded)")
    print(hdr)
    rows = []
    for b in bs:
        r = relax(model, b, tol=args.tol, step_tol=args.step_tol,
                  dt_max_factor=args.dt_max_factor, tmax_factor=args.tmax_factor,
                  perturb=args.perturb, asym=args.asym, verbose=args.verbose)
        rows.append(r)
        extra = ""
        if r["steady"] != "yes":
            extra = (f"  (res {r['res']:.1e}, rot {r['rot']:.1e}; A/L over the last 20 %: "
                     f"{r['late_A_range'][0]:.4f} .. {r['late_A_range'][1]:.4f})")
        print(f"{b:8.4g} {r['f']:9.4g} {r['A1']:8.4f} {r['A2']:8.4f} {r['ratio']:8.4f} "
              f"{r['v_mean']:9.4g} {r['shape']:>8} {r['hz']:5.2f} {r['hx']:5.2f} "
              f"{r['steady']:>10} {r['t']:9.4g} {r['tau_b']:7.4g} {r['tau_sed']:8.4g} "
              f"{r['dt_max']:7.3g} {r['steps']:6d} {r['wall']:6.1f} {r['bond_max']:8.4f} "
              f"{r['nb_min']:8.4f}{extra}", flush=True)
    if args.window:
        t0, t1 = (float(v) for v in args.window.split())
        for r in rows:
            print(window_report(r, model, t0, t1, args.match_friction))
    if args.csv:
        with open(args.csv, "w") as fh:
            fh.write("B,f,A_end1_over_L,A_end2_over_L,gamma_over_gamma_stiff,v_mean,shape,"
                     "steady,time_units,wall_s\n")
            for r in rows:
                fh.write(f"{r['B']:.6g},{r['f']:.8g},{r['A1']:.8g},{r['A2']:.8g},"
                         f"{r['ratio']:.8g},{r['v_mean']:.8g},{r['shape']},{r['steady']},"
                         f"{r['t']:.6g},{r['wall']:.3f}\n")
    if args.history:
        with open(args.history, "w") as fh:
            fh.write("B,t,A_end1_over_L,A_end2_over_L,gamma_over_gamma_stiff\n")
            for r in rows:
                for t, a1, a2, _, v in r["history"]:
                    fh.write(f"{r['B']:.6g},{t:.6g},{a1:.6g},{a2:.6g},"
                             f"{r['f'] * len(r['x']) / v / r['gamma_stiff']:.6g}\n")
    if args.shapes:
        with open(args.shapes, "w") as fh:
            fh.write("B,bead,x,y,z\n")
            for r in rows:
                for i, (px, py, pz) in enumerate(r["x"]):
                    fh.write(f"{r['B']:.6g},{i},{px:.10g},{py:.10g},{pz:.10g}\n")
    if args.plot:
        plot(args.plot, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
