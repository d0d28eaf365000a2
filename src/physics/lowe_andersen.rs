//! Lowe-Andersen thermostat (C. P. Lowe, Europhys. Lett. 47, 145 (1999)), sequential and in a
//! global order that no decomposition changes.
//!
//! For every pair within rc, with probability Gamma dt: mu = m_i m_j / (m_i + m_j),
//! u = (v_i - v_j) . e_ij, u' ~ N(0, kBT / mu), dp = mu (u' - u) e_ij, v_i += dp / m_i,
//! v_j -= dp / m_j. Each exchange reads the velocities the previous one left, so the order
//! is part of the result. The order used here (`../shared/design/rank-invariance.md`):
//! - a global grid of `n` cells per axis (even, >= 4, each >= rc), fixed by box and rc;
//! - a pair's home block is the 2x2x2 block whose corner is the componentwise (periodic)
//!   minimum of the two cells; blocks are coloured by the parity of their corner;
//! - colours run one after another (x-parity slowest); blocks of one colour share no cell,
//!   so they commute and may run on any rank in any order;
//! - inside a block, the 14 cell pairs run in a fixed order, and inside a cell pair the
//!   particles run in global id order.
//!
//! This module is pure physics: it sweeps a [`LaWork`] set that the engine filled with the
//! copies (owned and ghost) of the cell columns a rank is responsible for.

use crate::domain::SimBox;
use crate::rng::{u32_to_unit_closed_open, u32_to_unit_open_closed, PairRng, Purpose};

/// The global Lowe-Andersen cell grid.
#[derive(Clone, Debug)]
pub struct LaGrid {
    pub n: [usize; 3],
    pub w: [f64; 3],
    inv_w: [f64; 3],
}

impl LaGrid {
    /// The largest even cell count with cells at least `rc` wide, per axis; an axis that
    /// allows fewer than 4 is an error (the block colouring needs two blocks per axis).
    pub fn new(bx: &SimBox, rc: f64) -> Result<Self, (usize, f64)> {
        let mut n = [0; 3];
        for k in 0..3 {
            let most = (bx.length[k] / rc).floor() as usize;
            n[k] = most - most % 2;
            if n[k] < 4 {
                return Err((k, bx.length[k]));
            }
        }
        let w = [
            bx.length[0] / n[0] as f64,
            bx.length[1] / n[1] as f64,
            bx.length[2] / n[2] as f64,
        ];
        Ok(LaGrid {
            n,
            w,
            inv_w: [1.0 / w[0], 1.0 / w[1], 1.0 / w[2]],
        })
    }

    /// Global cell index along axis `k` of a wrapped coordinate.
    #[inline(always)]
    pub fn cell(&self, k: usize, x: f64) -> usize {
        ((x * self.inv_w[k]) as usize).min(self.n[k] - 1)
    }
}

/// Cell pairs of a block, as indices 4 ox + 2 oy + oz of corner offsets (a, b): per axis
/// the pair is (0,0), (0,1) or (1,0), never (1,1) (that pair's home block is another one).
/// Of each mirrored couple, the one whose first differing axis is (0,1) is kept: 1 self
/// pair + 13, in a fixed order.
const BLOCK_PAIRS: [(usize, usize); 14] = block_pairs();

const fn block_pairs() -> [(usize, usize); 14] {
    const CHOICES: [(usize, usize); 3] = [(0, 0), (0, 1), (1, 0)];
    let mut out = [(0, 0); 14];
    let mut m = 0;
    let mut code = 0;
    while code < 27 {
        let c = [
            CHOICES[code / 9],
            CHOICES[(code / 3) % 3],
            CHOICES[code % 3],
        ];
        // Keep the self pair and every pair whose first differing axis is (0, 1).
        let mut keep = true;
        let mut k = 0;
        while k < 3 {
            if c[k].0 != c[k].1 {
                keep = c[k].0 == 0;
                break;
            }
            k += 1;
        }
        if keep {
            out[m] = (
                4 * c[0].0 + 2 * c[1].0 + c[2].0,
                4 * c[0].1 + 2 * c[1].1 + c[2].1,
            );
            m += 1;
        }
        code += 1;
    }
    out
}

/// The copies one rank sweeps: cell columns `c0..=c1` (frame columns, `c1 - c0 >= 2`) of
/// the global grid, all y and z cells, entries sorted by (cell, id).
#[derive(Default)]
pub struct LaWork {
    pub c0: usize,
    pub ncols: usize,
    pub ny: usize,
    pub nz: usize,
    /// First entry of every cell, plus the end.
    pub start: Vec<u32>,
    pub x: Vec<[f64; 3]>,
    pub v: Vec<[f64; 3]>,
    pub id: Vec<u32>,
    /// 1/m, 0 for frozen particles (they act as infinite masses).
    pub inv_m: Vec<f64>,
    /// Body of a frozen entry (for the drag), `u16::MAX` otherwise.
    pub body: Vec<u16>,
    /// Where the entry came from (particle index in the engine's arrays).
    pub src: Vec<u32>,
    /// Local column (0..ncols) of each entry.
    pub col: Vec<u16>,
    /// Per local column: the periodic x shift its copies carry (0 or a multiple of Lx).
    pub col_shift: Vec<f64>,
    // Counting-sort scratch.
    cell_of: Vec<u32>,
    order: Vec<u32>,
    cursor: Vec<u32>,
    // One block's pairs within rc, in sweep order: entries, separation (lower id first),
    // and the Philox words.
    near: Vec<(u32, u32)>,
    sep: Vec<[f64; 4]>,
    id_lo: Vec<u32>,
    id_hi: Vec<u32>,
    bits: Vec<[u32; 4]>,
}

/// One copy offered to [`LaWork::fill`].
pub struct LaCopy {
    pub src: u32,
    /// Periodic shift of this copy along x (a multiple of Lx).
    pub x_shift: f64,
    pub col: usize,
    pub cell_y: usize,
    pub cell_z: usize,
}

impl LaWork {
    /// Sorts the offered copies by (cell, id) and gathers their state. `get(src)` returns
    /// (x, v, id, 1/m or 0, body).
    pub fn fill(
        &mut self,
        c0: usize,
        ncols: usize,
        ny: usize,
        nz: usize,
        copies: &[LaCopy],
        get: impl Fn(u32) -> ([f64; 3], [f64; 3], u32, f64, u16),
    ) {
        self.c0 = c0;
        self.ncols = ncols;
        self.ny = ny;
        self.nz = nz;
        let ncell = ncols * ny * nz;
        self.cell_of.clear();
        self.cell_of.extend(
            copies
                .iter()
                .map(|c| ((c.col * ny + c.cell_y) * nz + c.cell_z) as u32),
        );
        self.cursor.clear();
        self.cursor.resize(ncell + 1, 0);
        for &c in &self.cell_of {
            self.cursor[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            self.cursor[c + 1] += self.cursor[c];
        }
        self.start.clear();
        self.start.extend_from_slice(&self.cursor);
        self.order.clear();
        self.order.resize(copies.len(), 0);
        for (k, &c) in self.cell_of.iter().enumerate() {
            let slot = &mut self.cursor[c as usize];
            self.order[*slot as usize] = k as u32;
            *slot += 1;
        }
        self.x.clear();
        self.v.clear();
        self.id.clear();
        self.inv_m.clear();
        self.body.clear();
        self.src.clear();
        self.col.clear();
        self.col_shift.clear();
        self.col_shift.resize(ncols, 0.0);
        for &k in &self.order {
            let c = &copies[k as usize];
            let (x, v, id, im, body) = get(c.src);
            self.x.push(x);
            self.v.push(v);
            self.id.push(id);
            self.inv_m.push(im);
            self.body.push(body);
            self.src.push(c.src);
            self.col.push(c.col as u16);
            self.col_shift[c.col] = c.x_shift;
        }
        // Id order inside each cell (cells hold a handful: insertion sort).
        for c in 0..ncell {
            let (a, b) = (self.start[c] as usize, self.start[c + 1] as usize);
            for i in a + 1..b {
                let mut j = i;
                while j > a && self.id[j - 1] > self.id[j] {
                    self.swap(j - 1, j);
                    j -= 1;
                }
            }
        }
    }

    fn swap(&mut self, a: usize, b: usize) {
        self.x.swap(a, b);
        self.v.swap(a, b);
        self.id.swap(a, b);
        self.inv_m.swap(a, b);
        self.body.swap(a, b);
        self.src.swap(a, b);
        self.col.swap(a, b);
    }

    /// True when phase `px` (x-parity of the block corners) changes entries of local column
    /// `j`: interior columns always, the edges only when a corner of that parity is here.
    #[inline]
    pub fn column_in_phase(&self, j: usize, px: usize) -> bool {
        if j == 0 {
            self.c0 % 2 == px
        } else if j == self.ncols - 1 {
            (self.c0 + j - 1) % 2 == px
        } else {
            true
        }
    }
}

/// The thermostat's constants.
pub struct LoweAndersen {
    /// Acceptance threshold on a 32-bit word: Gamma dt 2^32.
    threshold: u64,
    kt: f64,
    rc2: f64,
    rng: PairRng,
}

impl LoweAndersen {
    /// `prob` = Gamma dt, in (0, 1].
    pub fn new(prob: f64, kt: f64, rc: f64, seed: u64) -> Self {
        LoweAndersen {
            threshold: (prob * 4_294_967_296.0).round() as u64,
            kt,
            rc2: rc * rc,
            rng: PairRng::new(seed),
        }
    }

    /// Sweeps the four colours of x-parity `px` over the blocks of `w` whose corner column
    /// is one of this rank's (`0..ncols-1` locally). Adds the momentum given to each frozen
    /// body to `impulse`. Returns the number of exchanges.
    pub fn sweep(
        &self,
        w: &mut LaWork,
        bx: &SimBox,
        step: u64,
        px: usize,
        impulse: &mut [[f64; 3]],
    ) -> u64 {
        let mut exchanges = 0;
        let (ny, nz) = (w.ny, w.nz);
        let first = (px + 2 - w.c0 % 2) % 2;
        for py in 0..2 {
            for pz in 0..2 {
                let mut jx = first;
                while jx + 1 < w.ncols {
                    for ky in (py..ny).step_by(2) {
                        for kz in (pz..nz).step_by(2) {
                            exchanges += self.block(w, bx, step, [jx, ky, kz], impulse);
                        }
                    }
                    jx += 2;
                }
            }
        }
        exchanges
    }

    /// One block in three passes: candidates by plain differences of frame coordinates
    /// (cheap, a little generous), then the exact minimum-image test and the Philox words,
    /// then the exchanges in order (only these read and write velocities).
    fn block(
        &self,
        w: &mut LaWork,
        bx: &SimBox,
        step: u64,
        corner: [usize; 3],
        impulse: &mut [[f64; 3]],
    ) -> u64 {
        let (ny, nz) = (w.ny, w.nz);
        // The +1 cell along y and z, wrapped, with the shift that makes it adjacent.
        let (y1, sy) = if corner[1] + 1 == ny {
            (0, bx.length[1])
        } else {
            (corner[1] + 1, 0.0)
        };
        let (z1, sz) = if corner[2] + 1 == nz {
            (0, bx.length[2])
        } else {
            (corner[2] + 1, 0.0)
        };
        // The block's 8 cells (index 4 ox + 2 oy + oz): entry range and frame shift (x per
        // column, y and z where the block wraps).
        let mut cells = [(0usize, 0usize, [0.0f64; 3]); 8];
        for (o, c) in cells.iter_mut().enumerate() {
            let (ox, oy, oz) = (o >> 2, (o >> 1) & 1, o & 1);
            let y = if oy == 0 { corner[1] } else { y1 };
            let z = if oz == 0 { corner[2] } else { z1 };
            let k = ((corner[0] + ox) * ny + y) * nz + z;
            let shift = [w.col_shift[corner[0] + ox], oy as f64 * sy, oz as f64 * sz];
            *c = (w.start[k] as usize, w.start[k + 1] as usize, shift);
        }
        w.near.clear();
        w.sep.clear();
        w.bits.clear();
        let (x, id, inv_m) = (&w.x[..], &w.id[..], &w.inv_m[..]);
        for &(a, b) in BLOCK_PAIRS.iter() {
            let (a0, a1, sa) = cells[a];
            let (b0, b1, sb) = cells[b];
            // (x_i - x_j) + (s_a - s_b) per axis is exactly what the minimum image gives
            // for a pair within rc (its shift is +-L or 0, added once), so the cut-off test
            // agrees to the bit with every other rank's.
            let rel = [sa[0] - sb[0], sa[1] - sb[1], sa[2] - sb[2]];
            for i in a0..a1 {
                let xi = x[i];
                let j0 = if a == b { i + 1 } else { b0 };
                for (j, xj) in (j0..b1).zip(&x[j0..b1]) {
                    let d0 = (xi[0] - xj[0]) + rel[0];
                    let d1 = (xi[1] - xj[1]) + rel[1];
                    let d2 = (xi[2] - xj[2]) + rel[2];
                    let r2 = d0 * d0 + d1 * d1 + d2 * d2;
                    if r2 < self.rc2 && r2 > 0.0 {
                        // Canonical orientation (lower id first), recomputed the same way.
                        let (lo, hi, r) = if id[i] < id[j] {
                            (i, j, rel)
                        } else {
                            (j, i, [-rel[0], -rel[1], -rel[2]])
                        };
                        if inv_m[lo] + inv_m[hi] != 0.0 {
                            let (xl, xh) = (x[lo], x[hi]);
                            w.near.push((lo as u32, hi as u32));
                            w.sep.push([
                                (xl[0] - xh[0]) + r[0],
                                (xl[1] - xh[1]) + r[1],
                                (xl[2] - xh[2]) + r[2],
                                r2,
                            ]);
                        }
                    }
                }
            }
        }
        let kept = w.near.len();
        w.id_lo.clear();
        w.id_hi.clear();
        for &(lo, hi) in &w.near {
            w.id_lo.push(w.id[lo as usize]);
            w.id_hi.push(w.id[hi as usize]);
        }
        w.bits.resize(kept, [0; 4]);
        self.rng
            .bits_batch(step, Purpose::LoweAccept, &w.id_lo, &w.id_hi, &mut w.bits);
        let mut n = 0;
        for k in 0..kept {
            let bits = w.bits[k];
            if bits[2] as u64 >= self.threshold {
                continue;
            }
            let (lo, hi) = (w.near[k].0 as usize, w.near[k].1 as usize);
            self.exchange(w, lo, hi, w.sep[k], bits, impulse);
            n += 1;
        }
        n
    }

    /// One accepted exchange; `sep` = (d, r^2) from the lower-id entry `lo` to `hi`.
    #[inline(always)]
    fn exchange(
        &self,
        w: &mut LaWork,
        lo: usize,
        hi: usize,
        sep: [f64; 4],
        bits: [u32; 4],
        impulse: &mut [[f64; 3]],
    ) {
        let (im_lo, im_hi) = (w.inv_m[lo], w.inv_m[hi]);
        // Box-Muller from words 0 and 1 (word 2 was the acceptance draw).
        let g = (-2.0 * u32_to_unit_open_closed(bits[0]).ln()).sqrt()
            * (std::f64::consts::TAU * u32_to_unit_closed_open(bits[1])).cos();
        let inv_r = 1.0 / sep[3].sqrt();
        let e = [sep[0] * inv_r, sep[1] * inv_r, sep[2] * inv_r];
        let (vl, vh) = (w.v[lo], w.v[hi]);
        let u = (vl[0] - vh[0]) * e[0] + (vl[1] - vh[1]) * e[1] + (vl[2] - vh[2]) * e[2];
        let inv_mu = im_lo + im_hi;
        // dp = mu (u' - u), u' = sqrt(kBT / mu) g.
        let dp = ((self.kt * inv_mu).sqrt() * g - u) / inv_mu;
        for k in 0..3 {
            let q = dp * e[k];
            w.v[lo][k] += q * im_lo;
            w.v[hi][k] -= q * im_hi;
        }
        // A frozen partner (1/m = 0) takes the momentum; it is the body's drag.
        for (k, sign) in [(lo, 1.0), (hi, -1.0)] {
            if w.inv_m[k] == 0.0 && (w.body[k] as usize) < impulse.len() {
                for c in 0..3 {
                    impulse[w.body[k] as usize][c] += sign * dp * e[c];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_pairs_cover_every_home_pair_once() {
        // Every ordered cell offset couple with a home corner of 0 appears exactly once,
        // up to swapping.
        let mut seen = std::collections::HashSet::new();
        for (a, b) in BLOCK_PAIRS {
            assert_eq!(a & b, 0, "{a:b} {b:b}: both on the +1 side of an axis");
            let key = (a.min(b), a.max(b));
            assert!(seen.insert(key), "{a:?} {b:?} twice");
        }
        assert_eq!(seen.len(), 14);
    }

    /// A small periodic box swept on one "rank": momentum is exact to round-off, and the
    /// relative velocity of every accepted pair is resampled.
    #[test]
    fn exchanges_conserve_momentum() {
        let bx = SimBox::new([4.0, 4.0, 5.0]);
        let g = LaGrid::new(&bx, 1.0).unwrap();
        assert_eq!(g.n, [4, 4, 4]);
        let mut state = 12345u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let n = 240;
        let x: Vec<[f64; 3]> = (0..n)
            .map(|_| [4.0 * rnd(), 4.0 * rnd(), 5.0 * rnd()])
            .collect();
        let v: Vec<[f64; 3]> = (0..n).map(|_| [rnd() - 0.5, rnd(), rnd()]).collect();
        // Copies: the owned ones in columns 0..4 plus images of column 0 as column 4.
        let mut copies = Vec::new();
        for (i, p) in x.iter().enumerate() {
            let (cx, cy, cz) = (g.cell(0, p[0]), g.cell(1, p[1]), g.cell(2, p[2]));
            copies.push(LaCopy {
                src: i as u32,
                x_shift: 0.0,
                col: cx,
                cell_y: cy,
                cell_z: cz,
            });
            if cx == 0 {
                copies.push(LaCopy {
                    src: (n + i) as u32,
                    x_shift: 4.0,
                    col: 4,
                    cell_y: cy,
                    cell_z: cz,
                });
            }
        }
        let la = LoweAndersen::new(1.0, 1.0, 1.0, 7);
        let mut vel = v.clone();
        let mut w = LaWork::default();
        let mut total = 0;
        for px in 0..2 {
            w.fill(0, 5, 4, 4, &copies, |s| {
                let i = s as usize % n;
                (x[i], vel[i], i as u32, 1.0, u16::MAX)
            });
            total += la.sweep(&mut w, &bx, 3, px, &mut []);
            for k in 0..w.id.len() {
                if w.column_in_phase(w.col[k] as usize, px) {
                    vel[w.src[k] as usize % n] = w.v[k];
                }
            }
        }
        assert!(total > 0);
        let before: f64 = v.iter().map(|q| q[0] + q[1] + q[2]).sum();
        let after: f64 = vel.iter().map(|q| q[0] + q[1] + q[2]).sum();
        assert!((before - after).abs() < 1e-12, "{before} vs {after}");
        // Every pair within rc was a candidate exactly once: Gamma dt = 1 accepts all, so
        // the exchange count equals the number of pairs within rc.
        let mut within = 0;
        for i in 0..n {
            for j in i + 1..n {
                let d = bx.min_image(&x[i], &x[j]);
                within += (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < 1.0) as u64;
            }
        }
        assert_eq!(total, within);
    }
}
