//! The one pair loop: cell list over the extended grid (owned columns plus one ghost column
//! each side), half-shell stencil, owner-computes (a pair with a ghost is computed on both
//! ranks, each keeping its own half), forces summed in 64-bit fixed point.
//!
//! Fixed point makes the sum independent of the order pairs arrive in, which is what lets
//! trajectories be identical on any rank count (rank-invariance.md, point 3). The force on
//! particle i from j is `trunc(F_ij * 2^32)` and j gets exactly the negative.

use super::pair::{PairArgs, PairForce};
use crate::domain::{Decomposition, SimBox};
use crate::particles::Particles;

/// Fixed-point scale: 2^32 (resolution 2.3e-10 force units).
pub const FORCE_SCALE: f64 = 4294967296.0;
/// Largest |F| component one pair may contribute (2^20); more is reported as an instability,
/// and it keeps any realistic neighbour sum far from i64 overflow.
pub const FORCE_LIMIT: f64 = 1048576.0;

/// Half-shell of the 26 neighbour cells: the 13 with (dx, dy, dz) lexicographically positive.
const HALF_SHELL: [(i32, i32, i32); 13] = [
    (0, 0, 1),
    (0, 1, -1),
    (0, 1, 0),
    (0, 1, 1),
    (1, -1, -1),
    (1, -1, 0),
    (1, -1, 1),
    (1, 0, -1),
    (1, 0, 0),
    (1, 0, 1),
    (1, 1, -1),
    (1, 1, 0),
    (1, 1, 1),
];

/// Index ranges of each cell of the extended grid.
#[derive(Default)]
pub struct CellList {
    begin: Vec<u32>,
    end: Vec<u32>,
    ncx_ext: usize,
    ncy: usize,
    ncz: usize,
    /// The left (right) ghosts came across the periodic boundary in x (wrapped coordinates).
    pub ghost_left_wraps: bool,
    pub ghost_right_wraps: bool,
}

impl CellList {
    /// `owned_cells[i]` is the cell of owned particle i (owned particles sorted by it); ghost
    /// runs (already in cell order, as their owner sorted them) are binned into columns 0 and
    /// ncx + 1.
    #[inline(never)]
    pub fn build(
        &mut self,
        dec: &Decomposition,
        p: &Particles,
        owned_cells: &[u32],
        ghosts_left: (usize, usize),
        ghosts_right: (usize, usize),
    ) {
        let n = dec.n_ext_cells();
        self.ncx_ext = dec.ncx + 2;
        self.ncy = dec.ncy;
        self.ncz = dec.ncz;
        self.ghost_left_wraps = dec.rank == 0;
        self.ghost_right_wraps = dec.rank + 1 == dec.nranks;
        self.begin.clear();
        self.begin.resize(n, 0);
        self.end.clear();
        self.end.resize(n, 0);
        let mut mark = |c: usize, i: usize| {
            if self.end[c] == 0 {
                self.begin[c] = i as u32;
            }
            debug_assert!(self.end[c] == 0 || self.end[c] as usize == i, "run not in cell order");
            self.end[c] = i as u32 + 1;
        };
        for (i, &c) in owned_cells[..p.n_local].iter().enumerate() {
            mark(c as usize, i);
        }
        for i in ghosts_left.0..ghosts_left.1 {
            mark(dec.cell_index(0, &p.x[i]), i);
        }
        for i in ghosts_right.0..ghosts_right.1 {
            mark(dec.cell_index(dec.ncx + 1, &p.x[i]), i);
        }
    }

    #[inline(always)]
    fn range(&self, c: usize) -> (usize, usize) {
        (self.begin[c] as usize, self.end[c] as usize)
    }

    /// First and one-past-last owned index of extended column `cx` (owned are cell-sorted).
    pub fn column_range(&self, cx: usize) -> (usize, usize) {
        let per = self.ncy * self.ncz;
        let mut lo = usize::MAX;
        let mut hi = 0;
        for c in cx * per..(cx + 1) * per {
            let (b, e) = self.range(c);
            if e > b {
                lo = lo.min(b);
                hi = hi.max(e);
            }
        }
        if lo == usize::MAX {
            (0, 0)
        } else {
            (lo, hi)
        }
    }
}

/// Species-pair tables for the loop.
pub struct PairTables {
    n_species: usize,
    a_ij: Vec<f64>,
    /// Frozen-frozen pairs change no trajectory; they are skipped (and so do not enter drag).
    skip: Vec<bool>,
}

impl PairTables {
    pub fn new(a: &[f64], frozen: &[bool]) -> Self {
        let n = a.len();
        let mut a_ij = vec![0.0; n * n];
        let mut skip = vec![false; n * n];
        for i in 0..n {
            for j in 0..n {
                a_ij[i * n + j] = (a[i] * a[j]).sqrt();
                skip[i * n + j] = frozen[i] && frozen[j];
            }
        }
        PairTables { n_species: n, a_ij, skip }
    }
}

/// A pair force out of the fixed-point range.
#[derive(Clone, Copy, Debug)]
pub struct Overflow {
    pub id_a: u32,
    pub id_b: u32,
    pub value: f64,
}

/// Reusable candidate buffer for the pair loop.
#[derive(Default)]
pub struct PairScratch {
    cand: Vec<u32>,
}

/// Adds every pair force within `rc` on owned particles into `acc` (fixed point, length
/// `n_local`). Returns the first out-of-range pair, if any (that pair is not added).
///
/// Two phases per particle: a branch-free pass over the stencil collects the partners
/// within rc (the cut-off test is unpredictable, so it must not be a branch), then the
/// force pass runs over that short list.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
pub fn accumulate<F: PairForce>(
    force: &F,
    cells: &CellList,
    bx: &SimBox,
    rc: f64,
    tables: &PairTables,
    p: &Particles,
    acc: &mut [[i64; 3]],
    scratch: &mut PairScratch,
) -> Option<Overflow> {
    let rc2 = rc * rc;
    let (ncx_ext, ncy, ncz) = (cells.ncx_ext, cells.ncy, cells.ncz);
    let n_local = p.n_local;
    let mut overflow = None;
    let ns = tables.n_species;
    let x = &p.x[..];
    let vt = &p.vt[..];
    let id = &p.id[..];
    let sp = &p.species[..];
    let cand = &mut scratch.cand;
    // Ranges of the half shell, and whether a pair across it may need the minimum image.
    let mut ranges = [(0usize, 0usize, false); 13];
    let wraps_x_left = cells.ghost_left_wraps;
    let wraps_x_right = cells.ghost_right_wraps;
    for cx in 0..ncx_ext - 1 {
        // Column ncx + 1 (right ghosts) has no owned cell in its half shell.
        let a_owned = cx >= 1;
        for cy in 0..ncy {
            for cz in 0..ncz {
                let ca = (cx * ncy + cy) * ncz + cz;
                let (a0, a1) = cells.range(ca);
                if a0 == a1 {
                    continue;
                }
                let mut nr = 0;
                for &(dx, dy, dz) in HALF_SHELL.iter() {
                    if !a_owned && dx == 0 {
                        continue;
                    }
                    let bx_ = cx + dx as usize;
                    let (by, bz) = (cy as i32 + dy, cz as i32 + dz);
                    // Plain differences equal the minimum image bit for bit unless a
                    // periodic boundary lies between the two cells.
                    let wrap = by < 0
                        || by >= ncy as i32
                        || bz < 0
                        || bz >= ncz as i32
                        || (cx == 0 && wraps_x_left)
                        || (bx_ == ncx_ext - 1 && wraps_x_right)
                        || ncy < 5
                        || ncz < 5;
                    let by = by.rem_euclid(ncy as i32) as usize;
                    let bz = bz.rem_euclid(ncz as i32) as usize;
                    let r = cells.range((bx_ * ncy + by) * ncz + bz);
                    if r.1 > r.0 {
                        ranges[nr] = (r.0, r.1, wrap);
                        nr += 1;
                    }
                }
                let self_wrap = ncy < 5 || ncz < 5 || (cx == 0 && wraps_x_left);
                for i in a0..a1 {
                    let xi = x[i];
                    // Phase 1: partners within rc, collected without a branch.
                    let own = if a_owned { (i + 1, a1, self_wrap) } else { (0, 0, false) };
                    let total: usize = (own.1 - own.0) + ranges[..nr].iter().map(|r| r.1 - r.0).sum::<usize>();
                    cand.clear();
                    cand.resize(total, 0);
                    let mut n = 0;
                    for &(b0, b1, wrap) in std::iter::once(&own).chain(ranges[..nr].iter()) {
                        if wrap {
                            for j in b0..b1 {
                                let d = bx.min_image(&xi, &x[j]);
                                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                                cand[n] = j as u32;
                                n += (r2 < rc2) as usize;
                            }
                        } else {
                            for j in b0..b1 {
                                let xj = &x[j];
                                let d = [xi[0] - xj[0], xi[1] - xj[1], xi[2] - xj[2]];
                                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                                cand[n] = j as u32;
                                n += (r2 < rc2) as usize;
                            }
                        }
                    }
                    cand.truncate(n);
                    // Phase 2: forces.
                    let vi = vt[i];
                    let idi = id[i];
                    let row = sp[i] as usize * ns;
                    let mut fi = [0i64; 3];
                    for &j in cand.iter() {
                        let j = j as usize;
                        let k = row + sp[j] as usize;
                        if tables.skip[k] {
                            continue;
                        }
                        let d = bx.min_image(&xi, &x[j]);
                        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                        let vj = vt[j];
                        let dv = [vi[0] - vj[0], vi[1] - vj[1], vi[2] - vj[2]];
                        let idj = id[j];
                        // The value depends only on the unordered pair: d.dv, r2 and the
                        // noise (keyed on min/max id) are unchanged under i <-> j.
                        let args = PairArgs {
                            r2,
                            dr: &d,
                            dv: &dv,
                            a_ij: tables.a_ij[k],
                            id_lo: idi.min(idj),
                            id_hi: idi.max(idj),
                        };
                        let s_ = force.f_over_r(&args);
                        let f = [s_ * d[0], s_ * d[1], s_ * d[2]];
                        if !(f[0].abs() < FORCE_LIMIT && f[1].abs() < FORCE_LIMIT && f[2].abs() < FORCE_LIMIT) {
                            let worst = if f.iter().any(|v| !v.is_finite()) {
                                f64::NAN
                            } else {
                                f.iter().fold(0.0f64, |m, v| m.max(v.abs()))
                            };
                            overflow.get_or_insert(Overflow { id_a: idi, id_b: idj, value: worst });
                            continue;
                        }
                        let q = [
                            (f[0] * FORCE_SCALE) as i64,
                            (f[1] * FORCE_SCALE) as i64,
                            (f[2] * FORCE_SCALE) as i64,
                        ];
                        fi[0] += q[0];
                        fi[1] += q[1];
                        fi[2] += q[2];
                        if j < n_local {
                            let aj = &mut acc[j];
                            aj[0] -= q[0];
                            aj[1] -= q[1];
                            aj[2] -= q[2];
                        }
                    }
                    if a_owned {
                        let ai = &mut acc[i];
                        ai[0] += fi[0];
                        ai[1] += fi[1];
                        ai[2] += fi[2];
                    }
                }
            }
        }
    }
    overflow
}
