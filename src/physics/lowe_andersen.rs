//! Lowe-Andersen thermostat (C. P. Lowe, Europhys. Lett. 47, 145 (1999)), sequential and in a
//! global order that no decomposition changes.
//!
//! For every pair within rc, with probability Gamma dt: mu = m_i m_j / (m_i + m_j),
//! u = (v_i - v_j) . e_ij, u' ~ N(0, kBT / mu), dp = mu (u' - u) e_ij, v_i += dp / m_i,
//! v_j -= dp / m_j. Each exchange reads the velocities the previous one left, so the order
//! is part of the result. The order used here (`../shared/design/rank-invariance.md`, with
//! a Verlet list):
//! - a global grid of `n` cells per axis (even, >= 4, each >= rc + skin), fixed by the box,
//!   rc and the skin;
//! - at every rebuild (its steps are the same on any rank count) each particle is put in
//!   the cell of its position then, and every pair within rc + skin is recorded; between
//!   rebuilds particles move less than skin/2, so every pair within rc is on the record;
//! - a pair's home block is the 2x2x2 block whose corner is the componentwise (periodic)
//!   minimum of the two cells; blocks are coloured by the parity of their corner;
//! - colours run one after another (x-parity slowest); blocks of one colour share no cell,
//!   hence no particle, so they commute and may run on any rank in any order;
//! - inside a block, the 14 cell pairs run in a fixed order, and inside a cell pair the
//!   particles run in global id order;
//! - each step sweeps the recorded pairs that are within rc now, in the recorded order.
//!
//! Separations are the minimum image of raw (wrapped) positions, d + s with s in {+0, +-L}
//! ([`min_image_axis`]), so every rank computes the same bits for a pair.
//!
//! A frozen partner (Sec. III B's fixed particle) relaxes the free particle's u by
//! alpha = mu / m_free per exchange, with the noise that keeps the Maxwell distribution:
//! alpha = m_frozen / (m_free + m_frozen) with the species mass (the default; 1/2 for equal
//! masses), 1 for an infinite mass.
//!
//! This module is pure physics: it records the pairs (also for the conservative forces) and
//! sweeps them in a [`LaWork`] set that the engine filled with the copies (owned and ghost)
//! of the cell columns a rank is responsible for.

use super::pair::{PairBatch, PairForce};
use super::pair_avx2;
use super::pair_loop::{fixed_forces_with, fixed_pair_force, Kernels, Overflow, PairTables};
use super::pair_simd::{self, SLACK};
use crate::domain::SimBox;
use crate::particles::counting_order;
use crate::rng::{box_muller_batch, PairRng, Purpose};

/// The global Lowe-Andersen cell grid.
#[derive(Clone, Debug)]
pub struct LaGrid {
    pub n: [usize; 3],
    pub w: [f64; 3],
    inv_w: [f64; 3],
}

impl LaGrid {
    /// The largest even cell count with cells at least `width` (rc + skin) wide, per axis;
    /// an axis that allows fewer than 4 is an error (the colouring needs two blocks an axis).
    /// Widths are L/n and their inverses 1/(L/n), the same expressions as the slabs' columns
    /// ([`crate::domain::Decomposition::with_columns`]), so both put a particle in the same
    /// column.
    pub fn new(bx: &SimBox, width: f64) -> Result<Self, (usize, f64)> {
        let mut n = [0; 3];
        for k in 0..3 {
            let most = (bx.length[k] / width).floor() as usize;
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

    /// The skin of a Lowe-Andersen scene: `wanted`, shrunk so that every side holds four
    /// cells of rc + skin. It decides the rebuild steps and so the sweep order, hence it
    /// depends on the scene alone, never on the rank count. A side shorter than 4 rc is an
    /// error (its index and length).
    pub fn skin(bx: &SimBox, rc: f64, wanted: f64) -> Result<f64, (usize, f64)> {
        let mut room = f64::INFINITY;
        for k in 0..3 {
            let r = bx.length[k] / 4.0 - rc;
            if r < 0.0 {
                return Err((k, bx.length[k]));
            }
            room = room.min(r);
        }
        Ok(wanted.min(0.999 * room).max(0.0))
    }

    /// The skin grown into the narrowest cell (reach rc + skin just below its width), at
    /// most `cap`. The cells are that wide anyway, and fewer rebuilds paid for the longer
    /// list up to about 1.5x the default skin: +2.5 % with 0.43 against 0.3 on the 20^3
    /// bench, while 0.67 against 0.3 (or 0.45) was 4 % slower in a 10^3 box.
    pub fn filling_skin(&self, rc: f64, cap: f64) -> f64 {
        let w = self.w[0].min(self.w[1]).min(self.w[2]);
        (0.999 * (w - rc)).min(cap).max(0.0)
    }

    /// Global cell index along axis `k` of a wrapped coordinate.
    #[inline(always)]
    pub fn cell(&self, k: usize, x: f64) -> usize {
        ((x * self.inv_w[k]) as usize).min(self.n[k] - 1)
    }
}

/// Minimum image of one coordinate difference `d` on a side `l` (`half` = l/2): d + s, s
/// the one shift in {+0, +L, -L} that brings d into [-L/2, L/2]. The vector select and
/// list build do the same operations.
#[inline(always)]
pub fn min_image_axis(d: f64, l: f64, half: f64) -> f64 {
    if d > half {
        d + (-l)
    } else if d < -half {
        d + l
    } else {
        d + 0.0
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
/// the global grid, all y and z cells, entries sorted by (cell at the rebuild, id).
#[derive(Default)]
pub struct LaWork {
    pub c0: usize,
    pub ncols: usize,
    /// The global grid's column count, and its cells along y and z.
    pub nx: usize,
    pub ny: usize,
    pub nz: usize,
    /// First entry of every cell, plus the end.
    pub start: Vec<u32>,
    pub v: Vec<[f64; 3]>,
    /// Ids, with [`SLACK`] of padding (the vector passes load whole groups).
    pub id: Vec<u32>,
    pub species: Vec<u16>,
    /// 1/m, 0 for frozen particles (exchanges never move them); padded like `id`.
    pub inv_m: Vec<f64>,
    /// 1/m of a frozen particle as an exchange partner: 0 (an infinite mass), or its species
    /// mass (it then pulls on its neighbours like a free particle of that mass); the same as
    /// `inv_m` for free particles.
    pub inv_m_mu: Vec<f64>,
    /// Body of a frozen entry (for the drag), `u16::MAX` otherwise.
    pub body: Vec<u16>,
    /// Where the entry came from (particle index in the engine's arrays).
    pub src: Vec<u32>,
    // Counting-sort scratch.
    cell_of: Vec<u32>,
    order: Vec<u32>,
    cursor: Vec<u32>,
    /// The pairs within rc + skin at the rebuild, in sweep order (lower id first), and where
    /// each colour starts.
    pub list: Vec<[u32; 2]>,
    pub list_colour_start: [usize; 9],
    /// This step's pairs within rc, in sweep order, and where each colour starts.
    pub pairs: Vec<[u32; 2]>,
    pub colour_start: [usize; 9],
    /// The accepted pairs of this step, in sweep order, the Philox words 0 and 1 of each,
    /// and its Gaussian number.
    accepted: Vec<u32>,
    accepted_words: Vec<[u32; 2]>,
    gauss: Vec<f64>,
    // One chunk of the draw: ids.
    id_lo: Vec<u32>,
    id_hi: Vec<u32>,
    /// Fixed-point pair forces per entry.
    pub acc: Vec<[i64; 3]>,
    /// Positions, one array per axis, each with [`SLACK`] of padding.
    xs: [Vec<f64>; 3],
    /// Some entry has 1/m = 0.
    any_frozen: bool,
    /// Kernels to run instead of the host's best (tests compare each with scalar).
    kernels_override: Option<Kernels>,
    /// One block's candidates (entry, entry), cell pair by cell pair; only a prefix is
    /// valid.
    cand_i: Vec<u32>,
    cand_j: Vec<u32>,
    force_batch: ForceBatch,
}

/// Scratch of [`LaWork::select_forces`]: one batch for the evaluator.
#[derive(Default)]
struct ForceBatch {
    /// Separations, one array an axis, and the fixed-point forces of the vector prefix.
    d: [Vec<f64>; 3],
    q: [Vec<i64>; 3],
    r2: Vec<f64>,
    /// Zero: the conservative force reads no velocities.
    dd: Vec<f64>,
    a: Vec<f64>,
    lo: Vec<u32>,
    hi: Vec<u32>,
    out: Vec<f64>,
    noise: Vec<f64>,
}

/// The pairs of `chunk` within rc (0 < r^2 < rc2), appended to `pairs`; their
/// d and r^2 go to `f.d`, `f.r2` from slot 0 (the chunk is at most the batch).
#[allow(clippy::too_many_arguments)]
fn select_chunk(
    chunk: &[[u32; 2]],
    xs: &[Vec<f64>; 3],
    l: [f64; 3],
    rc2: f64,
    kernels: Kernels,
    pairs: &mut Vec<[u32; 2]>,
    f: &mut ForceBatch,
) {
    let from = pairs.len();
    let [dx, dy, dz] = &mut f.d;
    let done = match kernels {
        // SAFETY: the unit was detected; list entries index `xs` (padded) and are
        // below 2^31; the batch arrays hold a chunk plus SLACK.
        #[cfg(target_arch = "x86_64")]
        Kernels::Avx512 => unsafe {
            let xs = [&xs[0][..], &xs[1][..], &xs[2][..]];
            let d = [&mut dx[..], &mut dy[..], &mut dz[..]];
            pair_simd::la_select(chunk, xs, l, rc2, pairs, d, &mut f.r2[..])
        },
        #[cfg(target_arch = "x86_64")]
        Kernels::Avx2 => unsafe {
            let xs = [&xs[0][..], &xs[1][..], &xs[2][..]];
            let d = [&mut dx[..], &mut dy[..], &mut dz[..]];
            pair_avx2::la_select(chunk, xs, l, rc2, pairs, d, &mut f.r2[..])
        },
        _ => 0,
    };
    let h = l.map(|v| 0.5 * v);
    let [x, y, z] = xs;
    for &[lo, hi] in &chunk[done..] {
        let (i, j) = (lo as usize, hi as usize);
        let d0 = min_image_axis(x[i] - x[j], l[0], h[0]);
        let d1 = min_image_axis(y[i] - y[j], l[1], h[1]);
        let d2 = min_image_axis(z[i] - z[j], l[2], h[2]);
        let r2 = d0 * d0 + d1 * d1 + d2 * d2;
        if r2 < rc2 && r2 > 0.0 {
            let o = pairs.len() - from;
            (dx[o], dy[o], dz[o], f.r2[o]) = (d0, d1, d2, r2);
            pairs.push([lo, hi]);
        }
    }
}

/// Fixed-point pair forces of `pairs` (at most a batch), whose d and r^2 are in `f.d` and
/// `f.r2`, added to `acc`; the first overflow is kept.
#[allow(clippy::too_many_arguments)]
fn chunk_forces<F: PairForce>(
    force: &F,
    tables: &PairTables,
    pairs: &[[u32; 2]],
    kernels: Kernels,
    id: &[u32],
    species: &[u16],
    f: &mut ForceBatch,
    acc: &mut [[i64; 3]],
    overflow: &mut Option<Overflow>,
) {
    let n = pairs.len();
    if n == 0 {
        return;
    }
    let [dx, dy, dz] = &f.d;
    let (dx, dy, dz, r2) = (&dx[..n], &dy[..n], &dz[..n], &f.r2[..n]);
    let (a, id_lo, id_hi) = (&mut f.a[..n], &mut f.lo[..n], &mut f.hi[..n]);
    match tables.uniform() {
        Some(a0) => a.fill(a0),
        None => {
            for (a, &[lo, hi]) in a.iter_mut().zip(pairs) {
                *a = tables.a(species[lo as usize], species[hi as usize]);
            }
        }
    }
    if F::NEEDS_VELOCITY {
        // Only a thermostat's noise is keyed on the ids.
        for (k, &[lo, hi]) in pairs.iter().enumerate() {
            (id_lo[k], id_hi[k]) = (id[lo as usize], id[hi as usize]);
        }
    }
    let batch = PairBatch {
        r2,
        dr_dv: &f.dd[..n],
        a_ij: a,
        id_lo,
        id_hi,
    };
    force.f_over_r_batch(&batch, &mut f.noise[..n], &mut f.out[..n]);
    let [qx, qy, qz] = &mut f.q;
    let exact = fixed_forces_with(
        kernels,
        &f.out[..n],
        [dx, dy, dz],
        [&mut qx[..n], &mut qy[..n], &mut qz[..n]],
    );
    for (k, &[lo, hi]) in pairs.iter().enumerate() {
        let (lo, hi) = (lo as usize, hi as usize);
        let q = if k < exact {
            [qx[k], qy[k], qz[k]]
        } else {
            match fixed_pair_force(f.out[k], [dx[k], dy[k], dz[k]]) {
                Ok(q) => q,
                Err(value) => {
                    overflow.get_or_insert(Overflow {
                        id_a: id[lo],
                        id_b: id[hi],
                        value,
                    });
                    continue;
                }
            }
        };
        for c in 0..3 {
            acc[lo][c] += q[c];
            acc[hi][c] -= q[c];
        }
    }
}

/// One copy offered to [`LaWork::fill`].
pub struct LaCopy {
    pub src: u32,
    pub id: u32,
    pub col: usize,
    pub cell_y: usize,
    pub cell_z: usize,
}

impl LaWork {
    /// Number of entries (copies).
    pub fn entries(&self) -> usize {
        self.src.len()
    }

    /// The kernel set of the list build and the select: the vector ones index with i32.
    fn kernels(&self) -> Kernels {
        if self.entries() >= 1 << 31 {
            return Kernels::Scalar;
        }
        self.kernels_override.unwrap_or_else(Kernels::detect)
    }

    /// At a rebuild: sorts the offered copies by (cell, id) and gathers their state.
    /// `get(src)` returns (x, species, 1/m or 0, 1/m of the reduced mass, body); later
    /// positions come from [`LaWork::load_x`], velocities from [`LaWork::load_v`].
    pub fn fill(
        &mut self,
        c0: usize,
        ncols: usize,
        [nx, ny, nz]: [usize; 3],
        copies: &[LaCopy],
        get: impl Fn(u32) -> ([f64; 3], u16, f64, f64, u16),
    ) {
        self.c0 = c0;
        self.ncols = ncols;
        self.nx = nx;
        self.ny = ny;
        self.nz = nz;
        let ncell = ncols * ny * nz;
        self.cell_of.clear();
        self.cell_of.extend(
            copies
                .iter()
                .map(|c| ((c.col * ny + c.cell_y) * nz + c.cell_z) as u32),
        );
        counting_order(
            &self.cell_of,
            ncell,
            &mut self.start,
            &mut self.cursor,
            &mut self.order,
        );
        // Id order inside each cell (cells hold a handful: insertion sort).
        for c in 0..ncell {
            let (a, b) = (self.start[c] as usize, self.start[c + 1] as usize);
            for i in a + 1..b {
                let mut j = i;
                while j > a
                    && copies[self.order[j - 1] as usize].id > copies[self.order[j] as usize].id
                {
                    self.order.swap(j - 1, j);
                    j -= 1;
                }
            }
        }
        // Sized once, then written by index (pushes to nine arrays cost a third more).
        let n = self.order.len();
        self.id.resize(n + SLACK, 0);
        self.species.resize(n, 0);
        self.inv_m.resize(n + SLACK, 0.0);
        self.inv_m_mu.resize(n, 0.0);
        self.body.resize(n, 0);
        self.src.resize(n, 0);
        for v in self.xs.iter_mut() {
            v.resize(n + SLACK, 0.0);
        }
        let mut any_frozen = false;
        for (e, &k) in self.order.iter().enumerate() {
            let c = &copies[k as usize];
            let (x, species, im, im_mu, body) = get(c.src);
            for (a, xs) in self.xs.iter_mut().enumerate() {
                xs[e] = x[a];
            }
            self.id[e] = c.id;
            self.species[e] = species;
            self.inv_m[e] = im;
            any_frozen |= im == 0.0;
            self.inv_m_mu[e] = im_mu;
            self.body[e] = body;
            self.src[e] = c.src;
        }
        self.any_frozen = any_frozen;
        // The padding the vector passes may load.
        for xs in self.xs.iter_mut() {
            xs[n..].fill(0.0);
        }
        self.id[n..].fill(0);
        self.inv_m[n..].fill(0.0);
    }

    /// Velocities of every entry from its source.
    pub fn load_v(&mut self, v: impl Fn(u32) -> [f64; 3]) {
        self.v.resize(self.src.len(), [0.0; 3]);
        self.reload_v(0..self.src.len(), v);
    }

    /// Positions of every entry from its source: raw (wrapped) coordinates, as each step
    /// moved them since the rebuild.
    pub fn load_x(&mut self, x: impl Fn(u32) -> [f64; 3]) {
        let [xs, ys, zs] = &mut self.xs;
        for (e, &s) in self.src.iter().enumerate() {
            let p = x(s);
            (xs[e], ys[e], zs[e]) = (p[0], p[1], p[2]);
        }
    }

    /// At a rebuild: records every pair within `reach` = rc + skin (but frozen-frozen ones)
    /// of the blocks whose corner column is swept here, in the global order: colour by
    /// colour (x-parity slowest), block by block, the 14 cell pairs of a block in
    /// `BLOCK_PAIRS` order, particles in id order. `list_colour_start[c]` is the first pair
    /// of colour c. Entries must be `fill`ed.
    pub fn build_list(&mut self, bx: &SimBox, reach: f64) {
        let reach2 = reach * reach;
        self.list.clear();
        let (ny, nz) = (self.ny, self.nz);
        for colour in 0..8 {
            self.list_colour_start[colour] = self.list.len();
            let (px, py, pz) = (colour >> 2, (colour >> 1) & 1, colour & 1);
            let mut jx = (px + 2 - self.c0 % 2) % 2;
            while jx + 1 < self.ncols {
                for ky in (py..ny).step_by(2) {
                    for kz in (pz..nz).step_by(2) {
                        self.block_list(bx, reach2, [jx, ky, kz]);
                    }
                }
                jx += 2;
            }
        }
        self.list_colour_start[8] = self.list.len();
    }

    fn block_list(&mut self, bx: &SimBox, reach2: f64, corner: [usize; 3]) {
        let (ny, nz) = (self.ny, self.nz);
        // The block's 8 cells (index 4 ox + 2 oy + oz) as entry ranges; y and z wrap.
        let mut cells = [(0usize, 0usize); 8];
        for (o, c) in cells.iter_mut().enumerate() {
            let (ox, oy, oz) = (o >> 2, (o >> 1) & 1, o & 1);
            let y = (corner[1] + oy) % ny;
            let z = (corner[2] + oz) % nz;
            let k = ((corner[0] + ox) * ny + y) * nz + z;
            *c = (self.start[k] as usize, self.start[k + 1] as usize);
        }
        let l = bx.length;
        // Only a block on a periodic face (frame column nx is grid column 0) has pairs that
        // need a minimum-image shift.
        let wraps =
            corner[1] + 1 == ny || corner[2] + 1 == nz || self.c0 + corner[0] + 1 >= self.nx;
        let kernels = self.kernels();
        #[cfg(target_arch = "x86_64")]
        if kernels == Kernels::Avx2 {
            // SAFETY: the unit was detected; xs, id and inv_m are padded; entries are below
            // 2^31 (`kernels`).
            unsafe {
                let xs = [&self.xs[0][..], &self.xs[1][..], &self.xs[2][..]];
                let (id, inv_m) = (&self.id[..], &self.inv_m[..]);
                let frozen = self.any_frozen;
                pair_avx2::la_block_list(
                    xs,
                    id,
                    inv_m,
                    frozen,
                    &cells,
                    &BLOCK_PAIRS,
                    l,
                    reach2,
                    wraps,
                    &mut self.list,
                );
            }
            return;
        }
        // AVX-512F and scalar in two passes. Pass 1 over the block's cell pairs, in
        // `BLOCK_PAIRS` order: the candidates within reach. Pass 2 records them.
        let room: usize = BLOCK_PAIRS
            .iter()
            .map(|&(a, b)| (cells[a].1 - cells[a].0) * (cells[b].1 - cells[b].0))
            .sum::<usize>()
            + 16;
        if self.cand_i.len() < room {
            self.cand_i.resize(room.next_power_of_two(), 0);
            self.cand_j.resize(room.next_power_of_two(), 0);
        }
        let m = if kernels == Kernels::Avx512 {
            // SAFETY: the unit was detected; xs is padded; the candidate arrays hold every
            // combination plus 16.
            #[cfg(target_arch = "x86_64")]
            unsafe {
                let xs = [&self.xs[0][..], &self.xs[1][..], &self.xs[2][..]];
                pair_simd::la_block_candidates(
                    xs,
                    &cells,
                    &BLOCK_PAIRS,
                    l,
                    reach2,
                    wraps,
                    &mut self.cand_i,
                    &mut self.cand_j,
                )
            }
            #[cfg(not(target_arch = "x86_64"))]
            0
        } else {
            // Branch-free (the reach test is a coin flip for the branch predictor): every
            // candidate is written and the count advances only for those within reach.
            let h = l.map(|v| 0.5 * v);
            let [xs, ys, zs] = &self.xs;
            let mut m = 0;
            for &(a, b) in &BLOCK_PAIRS {
                let (a0, a1) = cells[a];
                let (b0, b1) = cells[b];
                for i in a0..a1 {
                    let xi = [xs[i], ys[i], zs[i]];
                    let j0 = if a == b { i + 1 } else { b0 };
                    for j in j0..b1 {
                        let d0 = min_image_axis(xi[0] - xs[j], l[0], h[0]);
                        let d1 = min_image_axis(xi[1] - ys[j], l[1], h[1]);
                        let d2 = min_image_axis(xi[2] - zs[j], l[2], h[2]);
                        let r2 = d0 * d0 + d1 * d1 + d2 * d2;
                        self.cand_i[m] = i as u32;
                        self.cand_j[m] = j as u32;
                        m += (r2 < reach2) as usize;
                    }
                }
            }
            m
        };
        // Pass 2: canonical orientation (lower id first), frozen-frozen pairs dropped.
        let (id, inv_m) = (&self.id[..], &self.inv_m[..]);
        let (ci, cj) = (&self.cand_i[..m], &self.cand_j[..m]);
        let done = if kernels == Kernels::Avx512 {
            // SAFETY: the unit was detected; candidates index the entries (below 2^31).
            #[cfg(target_arch = "x86_64")]
            unsafe {
                pair_simd::la_orient(ci, cj, id, inv_m, self.any_frozen, &mut self.list)
            }
            #[cfg(not(target_arch = "x86_64"))]
            0
        } else {
            0
        };
        for (&i, &j) in ci[done..].iter().zip(&cj[done..]) {
            let (i, j) = (i as usize, j as usize);
            let (lo, hi) = if id[i] > id[j] { (j, i) } else { (i, j) };
            if inv_m[lo] + inv_m[hi] != 0.0 {
                self.list.push([lo as u32, hi as u32]);
            }
        }
    }

    /// Every step, after [`LaWork::load_x`]: the listed pairs within rc now (r > 0), in the
    /// listed order, into `pairs`, `shifts` and `colour_start`, and their pair forces in
    /// fixed point into `acc` (one row per entry). Every pair within rc has one home block,
    /// swept on one rank, so each is computed once; ghost rows go back to their owners
    /// (reverse communication). A chunk of the list at a time, so the selected separations
    /// go to the force evaluator while they are in L1.
    pub fn select_forces<F: PairForce>(
        &mut self,
        bx: &SimBox,
        rc: f64,
        force: &F,
        tables: &PairTables,
    ) -> Option<Overflow> {
        const CHUNK: usize = 256;
        let rc2 = rc * rc;
        let l = bx.length;
        self.pairs.clear();
        self.acc.clear();
        self.acc.resize(self.entries(), [0; 3]);
        let kernels = self.kernels();
        let f = &mut self.force_batch;
        for v in [&mut f.r2, &mut f.dd, &mut f.a, &mut f.out, &mut f.noise] {
            v.resize(CHUNK + SLACK, 0.0);
        }
        for v in f.d.iter_mut() {
            v.resize(CHUNK + SLACK, 0.0);
        }
        for v in f.q.iter_mut() {
            v.resize(CHUNK, 0);
        }
        f.lo.resize(CHUNK, 0);
        f.hi.resize(CHUNK, 0);
        let mut overflow = None;
        for colour in 0..8 {
            self.colour_start[colour] = self.pairs.len();
            let range = self.list_colour_start[colour]..self.list_colour_start[colour + 1];
            for chunk in self.list[range].chunks(CHUNK) {
                let from = self.pairs.len();
                select_chunk(
                    chunk,
                    &self.xs,
                    l,
                    rc2,
                    kernels,
                    &mut self.pairs,
                    &mut self.force_batch,
                );
                chunk_forces(
                    force,
                    tables,
                    &self.pairs[from..],
                    kernels,
                    &self.id,
                    &self.species,
                    &mut self.force_batch,
                    &mut self.acc,
                    &mut overflow,
                );
            }
        }
        self.colour_start[8] = self.pairs.len();
        overflow
    }

    /// (d, r^2) of this step's pair `k`: d = (x_lo - x_hi) + s, s its minimum-image shift,
    /// the very operations of [`LaWork::select_forces`], so the bits it tested. Computed
    /// again for the accepted pairs (Gamma dt of them) rather than kept for all.
    #[inline(always)]
    pub fn separation(&self, k: usize, bx: &SimBox) -> [f64; 4] {
        let [lo, hi] = self.pairs[k].map(|e| e as usize);
        let (l, h) = (bx.length, bx.half());
        let d = [0usize, 1, 2].map(|a| min_image_axis(self.xs[a][lo] - self.xs[a][hi], l[a], h[a]));
        [d[0], d[1], d[2], d[0] * d[0] + d[1] * d[1] + d[2] * d[2]]
    }

    /// The entries of local column `j` (entries are sorted by cell, cells column-major).
    #[inline]
    pub fn column_entries(&self, j: usize) -> std::ops::Range<usize> {
        let per = self.ny * self.nz;
        self.start[j * per] as usize..self.start[(j + 1) * per] as usize
    }

    /// Velocities of the entries in `range` from their source (see [`LaWork::load_v`]).
    pub fn reload_v(&mut self, range: std::ops::Range<usize>, v: impl Fn(u32) -> [f64; 3]) {
        for e in range {
            self.v[e] = v(self.src[e]);
        }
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
    /// sqrt(kBT / mu) of two unit masses, sqrt(2 kBT), as the general formula rounds it.
    unit_speed: f64,
    rng: PairRng,
}

impl LoweAndersen {
    /// `prob` = Gamma dt, in (0, 1].
    pub fn new(prob: f64, kt: f64, seed: u64) -> Self {
        LoweAndersen {
            threshold: (prob * 4_294_967_296.0).round() as u64,
            kt,
            unit_speed: (kt * (1.0f64 + 1.0)).sqrt(),
            rng: PairRng::new(seed),
        }
    }

    /// Philox words of every recorded pair: acceptance (word 2) and Gaussian (words 0, 1)
    /// depend on the pair and the step only, so they are drawn once for both phases. Drawn a
    /// chunk at a time (it stays in L1), keeping the accepted pairs alone (Gamma dt of them)
    /// with their Gaussian numbers.
    pub fn draw(&self, w: &mut LaWork, step: u64) {
        const CHUNK: usize = 1024;
        for v in [&mut w.id_lo, &mut w.id_hi] {
            v.resize(CHUNK, 0);
        }
        w.accepted.clear();
        w.accepted_words.clear();
        for (c, pairs) in w.pairs.chunks(CHUNK).enumerate() {
            let n = pairs.len();
            let (id_lo, id_hi, id) = (&mut w.id_lo[..n], &mut w.id_hi[..n], &w.id);
            for (k, &[lo, hi]) in pairs.iter().enumerate() {
                id_lo[k] = id[lo as usize];
                id_hi[k] = id[hi as usize];
            }
            self.rng.accept_batch(
                step,
                Purpose::LoweAccept,
                id_lo,
                id_hi,
                self.threshold,
                (c * CHUNK) as u32,
                &mut w.accepted,
                &mut w.accepted_words,
            );
        }
        // Box-Muller from words 0 and 1 (word 2 was the acceptance draw), here rather than
        // in the sweep, whose exchanges wait on each other.
        w.gauss.resize(w.accepted.len(), 0.0);
        box_muller_batch(&w.accepted_words, &mut w.gauss);
    }

    /// The exchanges of the four colours of x-parity `px`, in the recorded order (after
    /// [`LaWork::select_forces`] and [`LoweAndersen::draw`]). Adds the momentum given to each
    /// frozen body to `impulse`. Returns the number of exchanges.
    pub fn sweep(&self, w: &mut LaWork, bx: &SimBox, px: usize, impulse: &mut [[f64; 3]]) -> u64 {
        let (from, to) = (
            w.colour_start[4 * px] as u32,
            w.colour_start[4 * px + 4] as u32,
        );
        let a = w.accepted.partition_point(|&k| k < from);
        let b = w.accepted.partition_point(|&k| k < to);
        for q in a..b {
            let (k, g) = (w.accepted[q] as usize, w.gauss[q]);
            let (lo, hi) = (w.pairs[k][0] as usize, w.pairs[k][1] as usize);
            self.exchange(w, lo, hi, w.separation(k, bx), g, impulse);
        }
        (b - a) as u64
    }

    /// One accepted exchange; `sep` = (d, r^2) from the lower-id entry `lo` to `hi`, `g` its
    /// N(0, 1) number.
    #[inline(always)]
    fn exchange(
        &self,
        w: &mut LaWork,
        lo: usize,
        hi: usize,
        sep: [f64; 4],
        g: f64,
        impulse: &mut [[f64; 3]],
    ) {
        let (im_lo, im_hi) = (w.inv_m[lo], w.inv_m[hi]);
        let inv_r = 1.0 / sep[3].sqrt();
        let e = [sep[0] * inv_r, sep[1] * inv_r, sep[2] * inv_r];
        let (vl, vh) = (w.v[lo], w.v[hi]);
        let u = (vl[0] - vh[0]) * e[0] + (vl[1] - vh[1]) * e[1] + (vl[2] - vh[2]) * e[2];
        if im_lo == 1.0 && im_hi == 1.0 {
            // Unit masses, the usual case: 1/mu = 2, so dividing by it (halving) and
            // multiplying by 1/m = 1 are exact, and this gives the general branch's bits with
            // a shorter chain from one exchange to the next that shares a particle.
            let dp = (self.unit_speed * g - u) * 0.5;
            for k in 0..3 {
                let q = dp * e[k];
                w.v[lo][k] += q;
                w.v[hi][k] -= q;
            }
            return;
        }
        let dp = if im_lo != 0.0 && im_hi != 0.0 {
            // Free pair: dp = mu (u' - u), u' = sqrt(kBT / mu) g.
            let inv_mu = im_lo + im_hi;
            ((self.kt * inv_mu).sqrt() * g - u) / inv_mu
        } else {
            // Frozen partner: the free particle's u relaxes by alpha = mu / m_free as in a
            // free pair of these masses (alpha = 1 for an infinite mass), with the noise that
            // keeps its Maxwell distribution: u' = (1 - alpha) u + sqrt(1 - (1 - alpha)^2)
            // sqrt(kBT / m_free) g.
            let (im_free, im_frozen) = if im_lo != 0.0 {
                (im_lo, w.inv_m_mu[hi])
            } else {
                (im_hi, w.inv_m_mu[lo])
            };
            let keep = 1.0 - im_free / (im_free + im_frozen);
            let u_new = keep * u + ((1.0 - keep * keep) * self.kt * im_free).sqrt() * g;
            // Oriented lo -> hi like a free pair: v_lo - v_hi changes by u_new - u.
            (u_new - u) / im_free
        };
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

    use crate::rng::test_lcg as lcg;

    /// The skin follows from the box, rc and `run.skin` alone: shrunk until four cells fit,
    /// grown into the cells up to 1.5x.
    #[test]
    fn skin_and_grid_follow_from_the_scene() {
        let b20 = SimBox::new([20.0; 3]);
        assert_eq!(LaGrid::skin(&b20, 1.0, 0.3), Ok(0.3));
        let g = LaGrid::new(&b20, 1.3).unwrap();
        assert_eq!(g.n, [14; 3]);
        let s = g.filling_skin(1.0, 0.45);
        assert!((s - 0.999 * (20.0 / 14.0 - 1.0)).abs() < 1e-15 && 1.0 + s < g.w[0]);
        let b10 = SimBox::new([10.0; 3]);
        let g = LaGrid::new(&b10, 1.3).unwrap();
        assert_eq!((g.n, g.filling_skin(1.0, 0.45)), ([6; 3], 0.45));
        let small = SimBox::new([5.0, 6.0, 7.0]);
        let s = LaGrid::skin(&small, 1.0, 0.3).unwrap();
        assert!((s - 0.999 * 0.25).abs() < 1e-15);
        assert_eq!(LaGrid::new(&small, 1.0 + s).unwrap().n, [4; 3]);
        assert_eq!(
            LaGrid::skin(&SimBox::new([6.0, 3.9, 6.0]), 1.0, 0.3),
            Err((1, 3.9))
        );
    }

    #[test]
    fn min_image_adds_one_shift() {
        for (d, s) in [
            (3.5f64, -4.0),
            (-3.5, 4.0),
            (1.25, 0.0),
            (-0.0, 0.0),
            (2.0, 0.0),
            (-2.0, 0.0),
        ] {
            let m = min_image_axis(d, 4.0, 2.0);
            assert_eq!(m.to_bits(), (d + s).to_bits(), "{d}");
            assert!(m.abs() <= 2.0);
        }
        // -0 + 0 is +0: the vector kernels add a zero shift too.
        assert_eq!(min_image_axis(-0.0, 4.0, 2.0).to_bits(), 0.0f64.to_bits());
    }

    /// Random moves of at most `step` per axis from `x`, wrapped into the box.
    fn moved(x: &[[f64; 3]], bx: &SimBox, step: f64, seed: u64) -> Vec<[f64; 3]> {
        let mut rnd = lcg(seed);
        x.iter()
            .map(|p| {
                let mut q = p.map(|c| c + step * (2.0 * rnd() - 1.0));
                bx.wrap(&mut q, &mut [0; 3]);
                q
            })
            .collect()
    }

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

    /// A small periodic box swept on one "rank": every pair within rc found once with the
    /// minimum image's bits, forces summing to zero exactly, momentum exact to round-off.
    #[test]
    fn vector_pair_search_and_forces_equal_scalar_with_frozen_entries() {
        let v =
            crate::cpu::vector_test("lowe_andersen::vector_pair_search_and_forces_equal_scalar");
        let mut sets = vec![Kernels::Scalar];
        if v.avx512 {
            sets.push(Kernels::Avx512);
        }
        if v.avx2 {
            sets.push(Kernels::Avx2);
        }
        let bx = SimBox::new([6.0, 6.0, 7.0]);
        let g = LaGrid::new(&bx, 1.3).unwrap();
        let mut rnd = lcg(99);
        let n = 700;
        let x: Vec<[f64; 3]> = (0..n)
            .map(|_| [6.0 * rnd(), 6.0 * rnd(), 7.0 * rnd()])
            .collect();
        let now = moved(&x, &bx, 0.08, 5);
        // Ids not in entry order, so pairs get swapped; every third particle frozen.
        let copies: Vec<LaCopy> = x
            .iter()
            .enumerate()
            .map(|(i, p)| LaCopy {
                src: i as u32,
                id: ((i * 7919) % n) as u32,
                col: g.cell(0, p[0]),
                cell_y: g.cell(1, p[1]),
                cell_z: g.cell(2, p[2]),
            })
            .collect();
        let mut found = Vec::new();
        for &set in &sets {
            let mut w = LaWork {
                kernels_override: Some(set),
                ..Default::default()
            };
            w.fill(0, 4, g.n, &copies, |s| {
                let im = if s % 3 == 0 { 0.0 } else { 1.0 };
                (x[s as usize], 0, im, im, u16::MAX)
            });
            w.build_list(&bx, 1.3);
            w.load_x(|s| now[s as usize]);
            let force = crate::physics::pair::Conservative { inv_rc: 1.0 };
            let tables = PairTables::new(&[25.0], &[false]);
            assert!(w.select_forces(&bx, 1.0, &force, &tables).is_none());
            found.push((
                w.list.clone(),
                w.pairs.clone(),
                w.colour_start,
                w.acc.clone(),
            ));
        }
        assert!(found[0].1.len() > 300);
        for (set, got) in sets.iter().zip(&found).skip(1) {
            assert!(
                *got == found[0],
                "{set:?} and scalar list build, select or forces differ"
            );
        }
    }

    #[test]
    fn exchanges_conserve_momentum() {
        let bx = SimBox::new([6.0, 6.0, 7.0]);
        let g = LaGrid::new(&bx, 1.3).unwrap();
        assert_eq!(g.n, [4, 4, 4]);
        let mut rnd = lcg(12345);
        let n = 700;
        let x: Vec<[f64; 3]> = (0..n)
            .map(|_| [6.0 * rnd(), 6.0 * rnd(), 7.0 * rnd()])
            .collect();
        let v: Vec<[f64; 3]> = (0..n).map(|_| [rnd() - 0.5, rnd(), rnd()]).collect();
        // Copies: the owned ones in columns 0..4 plus images of column 0 as column 4.
        let mut copies = Vec::new();
        for (i, p) in x.iter().enumerate() {
            let (cx, cy, cz) = (g.cell(0, p[0]), g.cell(1, p[1]), g.cell(2, p[2]));
            copies.push(LaCopy {
                src: i as u32,
                id: i as u32,
                col: cx,
                cell_y: cy,
                cell_z: cz,
            });
            if cx == 0 {
                copies.push(LaCopy {
                    src: (n + i) as u32,
                    id: i as u32,
                    col: 4,
                    cell_y: cy,
                    cell_z: cz,
                });
            }
        }
        let mut w = LaWork::default();
        w.fill(0, 5, g.n, &copies, |s| {
            (x[s as usize % n], 0, 1.0, 1.0, u16::MAX)
        });
        w.build_list(&bx, 1.3);
        // Moved by less than half the skin since the build.
        let x = moved(&x, &bx, 0.08, 6);
        w.load_x(|s| x[s as usize % n]);
        let force = crate::physics::pair::Conservative { inv_rc: 1.0 };
        let tables = PairTables::new(&[25.0], &[false]);
        assert!(w.select_forces(&bx, 1.0, &force, &tables).is_none());
        // Every pair within rc is found exactly once, with the minimum image's bits.
        let mut within = std::collections::BTreeMap::new();
        for i in 0..n {
            for j in i + 1..n {
                let d = bx.min_image(&x[i], &x[j]);
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                if r2 < 1.0 {
                    within.insert((i as u32, j as u32), [d[0], d[1], d[2], r2]);
                }
            }
        }
        assert_eq!(w.pairs.len(), within.len());
        for (k, &[lo, hi]) in w.pairs.iter().enumerate() {
            let key = (w.id[lo as usize], w.id[hi as usize]);
            let want = within[&key];
            let got = w.separation(k, &bx);
            for c in 0..4 {
                assert_eq!(got[c].to_bits(), want[c].to_bits(), "pair {key:?}");
            }
        }
        // Fixed-point forces: zero in total (Newton's third law holds exactly).
        for c in 0..3 {
            let sum: i64 = w.acc.iter().map(|q| q[c]).sum();
            assert_eq!(sum, 0, "force component {c}");
        }
        assert!(w.acc.iter().filter(|q| q[0] != 0).count() > n / 2);

        let la = LoweAndersen::new(1.0, 1.0, 7);
        la.draw(&mut w, 3);
        let mut vel = v.clone();
        let mut total = 0;
        for px in 0..2 {
            w.load_v(|s| vel[s as usize % n]);
            total += la.sweep(&mut w, &bx, px, &mut []);
            for j in 0..w.ncols {
                if w.column_in_phase(j, px) {
                    for k in w.column_entries(j) {
                        vel[w.src[k] as usize % n] = w.v[k];
                    }
                }
            }
        }
        // Gamma dt = 1 accepts every pair.
        assert_eq!(total as usize, within.len());
        for c in 0..3 {
            let before: f64 = v.iter().map(|q| q[c]).sum();
            let after: f64 = vel.iter().map(|q| q[c]).sum();
            assert!((before - after).abs() < 1e-12, "p_{c}: {before} vs {after}");
        }
        let changed = v.iter().zip(&vel).filter(|(a, b)| a != b).count();
        assert!(changed > n / 2, "{changed} velocities changed");
    }

    /// A free particle next to a frozen one, exchanged every step: its velocity component
    /// along the pair keeps the Maxwell variance kBT/m in both frozen-partner modes, and
    /// relaxes by alpha = 1 (infinite mass) or 1/2 (equal species mass) per exchange.
    #[test]
    fn frozen_partner_exchange_keeps_the_maxwell_distribution() {
        let bx = SimBox::new([4.0, 4.0, 4.0]);
        for (frozen_inv_m, alpha) in [(0.0, 1.0), (1.0, 0.5)] {
            let mut w = LaWork::default();
            let pos = [[0.5, 0.5, 0.5], [1.1, 0.5, 0.5]];
            let copies: Vec<LaCopy> = (0..2)
                .map(|i| LaCopy {
                    src: i,
                    id: i,
                    col: 0,
                    cell_y: 0,
                    cell_z: 0,
                })
                .collect();
            w.fill(0, 4, [4, 4, 4], &copies, |s| {
                let frozen = s == 1;
                let im = if frozen { 0.0 } else { 1.0 };
                let im_mu = if frozen { frozen_inv_m } else { 1.0 };
                (
                    pos[s as usize],
                    0,
                    im,
                    im_mu,
                    if frozen { 0 } else { u16::MAX },
                )
            });
            w.build_list(&bx, 1.0);
            let force = crate::physics::pair::Conservative { inv_rc: 1.0 };
            let tables = PairTables::new(&[25.0], &[false]);
            assert!(w.select_forces(&bx, 1.0, &force, &tables).is_none());
            assert_eq!(w.pairs.len(), 1);
            let la = LoweAndersen::new(1.0, 1.0, 11);
            let mut v = [2.0, 0.3, 0.0];
            let (mut s1, mut s2, mut lag) = (0.0, 0.0, 0.0);
            let n = 200_000;
            let mut impulse = [[0.0; 3]];
            for step in 0..n {
                w.load_v(|s| if s == 0 { v } else { [0.0; 3] });
                la.draw(&mut w, step);
                let before = v[0];
                la.sweep(&mut w, &bx, 0, &mut impulse);
                v = w.v[0];
                s1 += v[0];
                s2 += v[0] * v[0];
                lag += v[0] * before;
            }
            let (mean, var) = (s1 / n as f64, s2 / n as f64 - (s1 / n as f64).powi(2));
            assert!(mean.abs() < 0.01, "mean {mean}");
            assert!((var - 1.0).abs() < 0.02, "variance {var} (alpha {alpha})");
            // One-step correlation 1 - alpha; the perpendicular components never change.
            let corr = lag / n as f64 / var;
            assert!((corr - (1.0 - alpha)).abs() < 0.01, "correlation {corr}");
            assert_eq!(&v[1..], &[0.3, 0.0]);
        }
    }

    /// The unit-mass branch of an exchange gives the general formula's bits,
    /// dp = (sqrt(kBT (1/m_lo + 1/m_hi)) g - u) / (1/m_lo + 1/m_hi), v_lo += dp e / m_lo,
    /// v_hi -= dp e / m_hi, over many random pairs and temperatures.
    #[test]
    fn unit_mass_exchange_has_the_general_bits() {
        let mut rnd = lcg(99);
        for _ in 0..2000 {
            let kt = 0.05 + 3.0 * rnd();
            let la = LoweAndersen::new(0.5, kt, 1);
            let mut w = LaWork {
                inv_m: vec![1.0, 1.0],
                inv_m_mu: vec![1.0, 1.0],
                body: vec![u16::MAX, u16::MAX],
                ..Default::default()
            };
            let v0 = [0, 1].map(|_| [rnd() - 0.5, 2.0 * rnd() - 1.0, rnd()]);
            w.v = v0.to_vec();
            let d = [rnd() - 0.5, rnd() - 0.5, rnd() - 0.5];
            let sep = [d[0], d[1], d[2], d[0] * d[0] + d[1] * d[1] + d[2] * d[2]];
            let g = 4.0 * rnd() - 2.0;
            la.exchange(&mut w, 0, 1, sep, g, &mut []);
            let (im_lo, im_hi): (f64, f64) = (std::hint::black_box(1.0), std::hint::black_box(1.0));
            let inv_r = 1.0 / sep[3].sqrt();
            let e = [sep[0] * inv_r, sep[1] * inv_r, sep[2] * inv_r];
            let (a, b) = (v0[0], v0[1]);
            let u = (a[0] - b[0]) * e[0] + (a[1] - b[1]) * e[1] + (a[2] - b[2]) * e[2];
            let inv_mu = im_lo + im_hi;
            let dp = ((kt * inv_mu).sqrt() * g - u) / inv_mu;
            for k in 0..3 {
                let q = dp * e[k];
                assert_eq!(w.v[0][k].to_bits(), (v0[0][k] + q * im_lo).to_bits());
                assert_eq!(w.v[1][k].to_bits(), (v0[1][k] - q * im_hi).to_bits());
            }
        }
    }
}
