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
}

impl CellList {
    /// `owned_cells[i]` is the cell of owned particle i (owned particles sorted by it); ghost
    /// runs (already in cell order, as their owner sorted them) are binned into columns 0 and
    /// ncx + 1.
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

/// Adds every pair force within `rc` on owned particles into `acc` (fixed point, length
/// `n_local`). Returns the first out-of-range pair, if any (that pair is not added).
pub fn accumulate<F: PairForce>(
    force: &F,
    cells: &CellList,
    bx: &SimBox,
    rc: f64,
    tables: &PairTables,
    p: &Particles,
    acc: &mut [[i64; 3]],
) -> Option<Overflow> {
    let rc2 = rc * rc;
    let (ncx_ext, ncy, ncz) = (cells.ncx_ext, cells.ncy, cells.ncz);
    let mut overflow = None;
    let ns = tables.n_species;
    let x = &p.x[..];
    let vt = &p.vt[..];
    let id = &p.id[..];
    let sp = &p.species[..];
    for cx in 0..ncx_ext {
        let a_owned = cx >= 1 && cx + 1 < ncx_ext;
        for cy in 0..ncy {
            for cz in 0..ncz {
                let ca = (cx * ncy + cy) * ncz + cz;
                let (a0, a1) = cells.range(ca);
                if a0 == a1 {
                    continue;
                }
                // The cell with itself, then the half shell.
                for s in 0..=HALF_SHELL.len() {
                    let (cb, b_owned) = if s == 0 {
                        if !a_owned {
                            continue;
                        }
                        (ca, true)
                    } else {
                        let (dx, dy, dz) = HALF_SHELL[s - 1];
                        let bx_ = cx as i32 + dx;
                        if bx_ as usize >= ncx_ext {
                            continue;
                        }
                        let b_owned = bx_ >= 1 && (bx_ as usize) + 1 < ncx_ext;
                        if !a_owned && !b_owned {
                            continue;
                        }
                        let by = (cy as i32 + dy).rem_euclid(ncy as i32) as usize;
                        let bz = (cz as i32 + dz).rem_euclid(ncz as i32) as usize;
                        (((bx_ as usize) * ncy + by) * ncz + bz, b_owned)
                    };
                    let (b0, b1) = cells.range(cb);
                    for i in a0..a1 {
                        let xi = x[i];
                        let vi = vt[i];
                        let idi = id[i];
                        let row = sp[i] as usize * ns;
                        let j0 = if s == 0 { i + 1 } else { b0 };
                        let mut fi = [0i64; 3];
                        for j in j0..b1 {
                            let d = bx.min_image(&xi, &x[j]);
                            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                            if r2 >= rc2 {
                                continue;
                            }
                            let k = row + sp[j] as usize;
                            if tables.skip[k] {
                                continue;
                            }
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
                            if b_owned {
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
    }
    overflow
}
