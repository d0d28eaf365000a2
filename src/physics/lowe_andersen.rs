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

/// Cell pairs of a block, as corner offsets (a, b) in {0,1}^3: per axis the pair is (0,0),
/// (0,1) or (1,0), never (1,1) (that pair's home block is another one). Of each mirrored
/// couple, the one whose first differing axis is (0,1) is kept: 1 self pair + 13.
const BLOCK_PAIRS: [([usize; 3], [usize; 3]); 14] = block_pairs();

const fn block_pairs() -> [([usize; 3], [usize; 3]); 14] {
    const CHOICES: [(usize, usize); 3] = [(0, 0), (0, 1), (1, 0)];
    let mut out = [([0; 3], [0; 3]); 14];
    let mut m = 0;
    let mut cx = 0;
    while cx < 3 {
        let mut cy = 0;
        while cy < 3 {
            let mut cz = 0;
            while cz < 3 {
                let c = [CHOICES[cx], CHOICES[cy], CHOICES[cz]];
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
                    out[m] = ([c[0].0, c[1].0, c[2].0], [c[0].1, c[1].1, c[2].1]);
                    m += 1;
                }
                cz += 1;
            }
            cy += 1;
        }
        cx += 1;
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
    // Counting-sort scratch.
    cell_of: Vec<u32>,
    order: Vec<u32>,
    cursor: Vec<u32>,
}

/// One copy offered to [`LaWork::fill`].
pub struct LaCopy {
    pub src: u32,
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

    #[inline]
    fn block(
        &self,
        w: &mut LaWork,
        bx: &SimBox,
        step: u64,
        corner: [usize; 3],
        impulse: &mut [[f64; 3]],
    ) -> u64 {
        let (ny, nz) = (w.ny, w.nz);
        let cell = |o: [usize; 3]| {
            let y = (corner[1] + o[1]) % ny;
            let z = (corner[2] + o[2]) % nz;
            ((corner[0] + o[0]) * ny + y) * nz + z
        };
        let mut n = 0;
        for (a, b) in BLOCK_PAIRS {
            let (ca, cb) = (cell(a), cell(b));
            let (a0, a1) = (w.start[ca] as usize, w.start[ca + 1] as usize);
            let (b0, b1) = (w.start[cb] as usize, w.start[cb + 1] as usize);
            for i in a0..a1 {
                let j0 = if ca == cb { i + 1 } else { b0 };
                for j in j0..b1 {
                    n += self.pair(w, bx, step, i, j, impulse) as u64;
                }
            }
        }
        n
    }

    /// One candidate pair, computed in the canonical orientation (lower id first) so every
    /// rank gets the same bits.
    #[inline(always)]
    fn pair(
        &self,
        w: &mut LaWork,
        bx: &SimBox,
        step: u64,
        i: usize,
        j: usize,
        impulse: &mut [[f64; 3]],
    ) -> bool {
        let (lo, hi) = if w.id[i] < w.id[j] { (i, j) } else { (j, i) };
        let d = bx.min_image(&w.x[lo], &w.x[hi]);
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let (im_lo, im_hi) = (w.inv_m[lo], w.inv_m[hi]);
        if r2 >= self.rc2 || im_lo + im_hi == 0.0 {
            return false;
        }
        let bits = self.rng.bits(step, Purpose::LoweAccept, w.id[lo], w.id[hi]);
        if bits[2] as u64 >= self.threshold {
            return false;
        }
        // Box-Muller from words 0 and 1 (word 2 was the acceptance draw).
        let g = (-2.0 * u32_to_unit_open_closed(bits[0]).ln()).sqrt()
            * (std::f64::consts::TAU * u32_to_unit_closed_open(bits[1])).cos();
        let inv_r = 1.0 / r2.sqrt();
        let e = [d[0] * inv_r, d[1] * inv_r, d[2] * inv_r];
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
        true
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
            for k in 0..3 {
                assert!(a[k] + b[k] <= 1, "{a:?} {b:?}");
            }
            let key = if a <= b { (a, b) } else { (b, a) };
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
                col: cx,
                cell_y: cy,
                cell_z: cz,
            });
            if cx == 0 {
                copies.push(LaCopy {
                    src: (n + i) as u32,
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
