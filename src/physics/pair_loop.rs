//! The one pair loop: cell list over the extended grid (owned columns plus one ghost column
//! each side), half-shell stencil, owner-computes (a pair with a ghost is computed on both
//! ranks, each keeping its own half), forces summed in 64-bit fixed point.
//!
//! Fixed point makes the sum independent of the order pairs arrive in, which is what lets
//! trajectories be identical on any rank count (rank-invariance.md, point 3). The force on
//! particle i from j is `round(F_ij * 2^32)` and j gets exactly the negative.

use super::pair::{PairBatch, PairForce};
use super::pair_avx2;
use super::pair_simd::{self, Entries, Geometry, SLACK};
use crate::compact;
use crate::domain::{Decomposition, SimBox};
use crate::particles::Particles;

/// Fixed-point scale: 2^32 (resolution 2.3e-10 force units).
pub const FORCE_SCALE: f64 = 4294967296.0;
/// Largest |F| component one pair may contribute (2^18); more is reported as an instability.
/// It keeps F * 2^32 below 2^51, the range of the conversion below, and any realistic
/// neighbour sum far from i64 overflow.
pub const FORCE_LIMIT: f64 = 262144.0;

/// 1.5 * 2^52: adding it to |x| < 2^51 leaves round(x) in the low mantissa bits.
const ROUND_MAGIC: f64 = 6755399441055744.0;

/// round(x * 2^32) as i64 for |x| < FORCE_LIMIT, without the saturating cast's checks.
#[inline(always)]
fn to_fixed(x: f64) -> i64 {
    ((x * FORCE_SCALE + ROUND_MAGIC).to_bits() as i64) - (ROUND_MAGIC.to_bits() as i64)
}

/// Which kernels the pair loops run: the host's best vector unit ([`crate::cpu::vector`]).
/// Every set gives the scalar code's bits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernels {
    Scalar,
    Avx2,
    Avx512,
}

impl Kernels {
    pub fn detect() -> Self {
        let v = crate::cpu::vector();
        if v.avx512 {
            Kernels::Avx512
        } else if v.avx2 {
            Kernels::Avx2
        } else {
            Kernels::Scalar
        }
    }
}

/// [`fixed_pair_force`] on `kernels` of the longest prefix of whole groups of pairs (eight on
/// AVX-512F, four on AVX2) that are all in range; returns the prefix length (0 for scalar),
/// the caller does the rest.
#[inline(always)]
pub fn fixed_forces_with(kernels: Kernels, s: &[f64], d: [&[f64]; 3], q: [&mut [i64]; 3]) -> usize {
    #[cfg(target_arch = "x86_64")]
    match kernels {
        // SAFETY: the unit was detected.
        Kernels::Avx512 => unsafe {
            pair_simd::fixed_forces(s, d, q, FORCE_SCALE, ROUND_MAGIC, FORCE_LIMIT)
        },
        Kernels::Avx2 => unsafe {
            pair_avx2::fixed_forces(s, d, q, FORCE_SCALE, ROUND_MAGIC, FORCE_LIMIT)
        },
        Kernels::Scalar => 0,
    }
    #[cfg(not(target_arch = "x86_64"))]
    0
}

/// The fixed-point force of one pair, `round(s d 2^32)` per component, or the largest
/// component (NaN if not finite) when it is beyond [`FORCE_LIMIT`].
#[inline(always)]
pub fn fixed_pair_force(s: f64, d: [f64; 3]) -> Result<[i64; 3], f64> {
    let f = [s * d[0], s * d[1], s * d[2]];
    if f[0].abs() < FORCE_LIMIT && f[1].abs() < FORCE_LIMIT && f[2].abs() < FORCE_LIMIT {
        return Ok([to_fixed(f[0]), to_fixed(f[1]), to_fixed(f[2])]);
    }
    Err(if f.iter().any(|v| !v.is_finite()) {
        f64::NAN
    } else {
        f.iter().fold(0.0f64, |a, v| a.max(v.abs()))
    })
}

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
            debug_assert!(
                self.end[c] == 0 || self.end[c] as usize == i,
                "run not in cell order"
            );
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
}

/// Species-pair tables for the loop.
pub struct PairTables {
    n_species: usize,
    a_ij: Vec<f64>,
    /// Frozen-frozen pairs change no trajectory; they are skipped (and so do not enter drag).
    skip: Vec<bool>,
    /// Per species: any partner skipped.
    skip_any: Vec<bool>,
    /// Per species: skipped by every species that skips any partner (a free particle is
    /// not; a frozen one is, by every frozen species).
    skipped_by_all: Vec<bool>,
}

impl PairTables {
    /// The one a_ij when there is one species and it interacts with itself (no lookups).
    pub fn uniform(&self) -> Option<f64> {
        (self.n_species == 1 && !self.skip[0]).then(|| self.a_ij[0])
    }

    /// a_ij of two species.
    #[inline(always)]
    pub fn a(&self, si: u16, sj: u16) -> f64 {
        self.a_ij[si as usize * self.n_species + sj as usize]
    }

    /// Whether the pair of species `si` and `sj` is skipped.
    #[inline(always)]
    pub fn skips(&self, si: u16, sj: u16) -> bool {
        self.skip[si as usize * self.n_species + sj as usize]
    }

    /// Whether species `s` skips any partner (a frozen species, when another is frozen).
    #[inline(always)]
    pub fn skips_any(&self, s: u16) -> bool {
        self.skip_any[s as usize]
    }

    /// Whether every species that skips any partner skips species `s`.
    #[inline(always)]
    pub fn skipped_by_all(&self, s: u16) -> bool {
        self.skipped_by_all[s as usize]
    }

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
        let skip_any: Vec<bool> = (0..n)
            .map(|i| skip[i * n..(i + 1) * n].contains(&true))
            .collect();
        let skipped_by_all = (0..n)
            .map(|j| skip_any[j] && (0..n).all(|i| !skip_any[i] || skip[i * n + j]))
            .collect();
        PairTables {
            n_species: n,
            a_ij,
            skip,
            skip_any,
            skipped_by_all,
        }
    }
}

/// A pair force out of the fixed-point range.
#[derive(Clone, Copy, Debug)]
pub struct Overflow {
    pub id_a: u32,
    pub id_b: u32,
    pub value: f64,
}

/// Pairs gathered before a force batch runs.
const BATCH: usize = 1024;

/// One batch of pairs within rc, structure of arrays.
struct Batch {
    bi: [u32; BATCH + SLACK],
    bj: [u32; BATCH + SLACK],
    dx: [f64; BATCH + SLACK],
    dy: [f64; BATCH + SLACK],
    dz: [f64; BATCH + SLACK],
    r2: [f64; BATCH + SLACK],
    dd: [f64; BATCH],
    a: [f64; BATCH],
    lo: [u32; BATCH],
    hi: [u32; BATCH],
    out: [f64; BATCH],
    noise: [f64; BATCH],
    q: [[i64; BATCH]; 3],
}

/// Reusable buffers of the pair loop (no allocation once warmed up).
#[derive(Default)]
pub struct PairScratch {
    // Members of the current cell and its half shell, shifted into the cell's frame.
    nx: Vec<f64>,
    ny: Vec<f64>,
    nz: Vec<f64>,
    nj: Vec<u32>,
    r2: Vec<f64>,
    hits: Vec<u32>,
    /// Where each row of the current cell ends in the list (vector build).
    row_end: Vec<u32>,
    batch: Option<Box<Batch>>,
}

impl Batch {
    /// The arrays stage A fills.
    fn out_a(&mut self) -> pair_simd::Out<'_> {
        pair_simd::Out {
            i: &mut self.bi,
            j: &mut self.bj,
            dx: &mut self.dx,
            dy: &mut self.dy,
            dz: &mut self.dz,
            r2: &mut self.r2,
        }
    }
}

impl PairScratch {
    fn batch(&mut self) -> Box<Batch> {
        self.batch.take().unwrap_or_else(|| {
            Box::new(Batch {
                bi: [0; BATCH + SLACK],
                bj: [0; BATCH + SLACK],
                dx: [0.0; BATCH + SLACK],
                dy: [0.0; BATCH + SLACK],
                dz: [0.0; BATCH + SLACK],
                r2: [0.0; BATCH + SLACK],
                dd: [0.0; BATCH],
                a: [0.0; BATCH],
                lo: [0; BATCH],
                hi: [0; BATCH],
                out: [0.0; BATCH],
                noise: [0.0; BATCH],
                q: [[0; BATCH]; 3],
            })
        })
    }
}

/// Half neighbour list (Verlet list): the pairs (`i[k]`, `j[k]`) within rc + skin at the
/// last build, each unordered pair once, one particle's partners after another. Valid until
/// some particle has moved skin/2.
#[derive(Default)]
pub struct NeighborList {
    /// Skin of the last build.
    pub skin: f64,
    /// Partners, then [`SLACK`] entries of padding.
    j: Vec<u32>,
    /// The particle each entry of `j` belongs to, padded the same way.
    i: Vec<u32>,
}

impl NeighborList {
    /// Number of entries (pairs within rc + skin at the build).
    pub fn entries(&self) -> usize {
        self.j.len().saturating_sub(SLACK)
    }

    /// Builds the list from the cell list (cells at least `r_list` wide), without the pairs
    /// `tables` skips (frozen with frozen), so the force pass need not look for them.
    ///
    /// Per cell, the members of the cell and its half shell are copied into one contiguous
    /// buffer, shifted across periodic boundaries, and each particle of the cell is tested
    /// against it without branches. Shifted coordinates can differ from the minimum image
    /// in the last bit, so the test is slightly loose; the force pass applies the exact rc.
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        &mut self,
        cells: &CellList,
        bx: &SimBox,
        rc: f64,
        skin: f64,
        p: &Particles,
        tables: &PairTables,
        sc: &mut PairScratch,
    ) {
        let r_list = rc + skin;
        self.skin = skin;
        self.j.clear();
        self.i.clear();
        let loose = (r_list * (1.0 + 1e-9)).powi(2);
        let kernels = Kernels::detect();
        let simd = kernels != Kernels::Scalar;
        let (ncx_ext, ncy, ncz) = (cells.ncx_ext, cells.ncy, cells.ncz);
        let x = &p.x[..];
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
                    sc.nx.clear();
                    sc.ny.clear();
                    sc.nz.clear();
                    sc.nj.clear();
                    let push_cell =
                        |sc: &mut PairScratch, (b0, b1): (usize, usize), s: [f64; 3]| {
                            let xs = &x[b0..b1];
                            sc.nx.extend(xs.iter().map(|p| p[0] + s[0]));
                            sc.ny.extend(xs.iter().map(|p| p[1] + s[1]));
                            sc.nz.extend(xs.iter().map(|p| p[2] + s[2]));
                            sc.nj.extend(b0 as u32..b1 as u32);
                        };
                    // Cells next to each other in memory with one shift (the same column,
                    // z running -1..1) are copied as one range: the same buffer, a third
                    // of the calls.
                    let mut run = ((a0, a1), [0.0; 3]);
                    for &(dx, dy, dz) in HALF_SHELL.iter() {
                        if !a_owned && dx == 0 {
                            continue;
                        }
                        let bcx = cx + dx as usize;
                        let (by, bz) = (cy as i32 + dy, cz as i32 + dz);
                        let sx = if (cx == 0 && cells.ghost_left_wraps)
                            || (bcx == ncx_ext - 1 && cells.ghost_right_wraps)
                        {
                            bx.length[0]
                        } else {
                            0.0
                        };
                        let sy = periodic_shift(by, ncy, bx.length[1]);
                        let sz = periodic_shift(bz, ncz, bx.length[2]);
                        let (by, bz) = (wrap_cell(by, ncy), wrap_cell(bz, ncz));
                        let (b0, b1) = cells.range((bcx * ncy + by) * ncz + bz);
                        if b0 == run.0 .1 && [sx, sy, sz] == run.1 {
                            run.0 .1 = b1;
                        } else {
                            push_cell(sc, run.0, run.1);
                            run = ((b0, b1), [sx, sy, sz]);
                        }
                    }
                    push_cell(sc, run.0, run.1);
                    let na = a1 - a0;
                    if p.species[a0..a1].iter().all(|&s| tables.skips_any(s)) {
                        // Deep in a wall: rows would find only partners every row skips.
                        drop_skipped_candidates(sc, na, &p.species, tables);
                    }
                    if simd {
                        let len = sc.nj.len();
                        sc.nx.extend([0.0; SLACK]);
                        sc.ny.extend([0.0; SLACK]);
                        sc.nz.extend([0.0; SLACK]);
                        sc.nj.extend([0; SLACK]);
                        sc.row_end.resize(na, 0);
                        let rows = if kernels == Kernels::Avx512 {
                            pair_simd::cell_rows
                        } else {
                            pair_avx2::cell_rows
                        };
                        let cell_start = self.j.len();
                        // SAFETY: the unit was detected; the buffers have one length.
                        #[cfg(target_arch = "x86_64")]
                        unsafe {
                            rows(
                                &sc.nx,
                                &sc.ny,
                                &sc.nz,
                                &sc.nj,
                                len,
                                na,
                                a_owned,
                                loose,
                                &mut self.j,
                                &mut sc.row_end[..na],
                            )
                        };
                        let sp = &p.species[a0..a1];
                        if sp.iter().any(|&s| tables.skips_any(s)) {
                            drop_skipped_rows(
                                &mut self.j,
                                cell_start,
                                &mut sc.row_end[..na],
                                sp,
                                &p.species,
                                tables,
                            );
                        }
                        for (ia, &end) in sc.row_end[..na].iter().enumerate() {
                            self.i.resize(end as usize, (a0 + ia) as u32);
                        }
                        continue;
                    }
                    let len = sc.nj.len();
                    if sc.r2.len() < len {
                        sc.r2.resize(len, 0.0);
                        sc.hits.resize(len + compact::SLACK, 0);
                    }
                    for ia in 0..na {
                        let i = a0 + ia;
                        let k0 = if a_owned { ia + 1 } else { na };
                        let xi = x[i];
                        let (nx, ny, nz, nj) = (
                            &sc.nx[k0..len],
                            &sc.ny[k0..len],
                            &sc.nz[k0..len],
                            &sc.nj[k0..len],
                        );
                        // Distances first (a loop the compiler vectorises), then compaction.
                        let r2 = &mut sc.r2[..len - k0];
                        for k in 0..r2.len() {
                            let (ddx, ddy, ddz) = (xi[0] - nx[k], xi[1] - ny[k], xi[2] - nz[k]);
                            r2[k] = ddx * ddx + ddy * ddy + ddz * ddz;
                        }
                        // Compacted into scratch, so the list only grows by the hits.
                        let m = compact::below(r2, nj, loose, &mut sc.hits);
                        let si = p.species[i];
                        if tables.skips_any(si) {
                            let sp = &p.species;
                            let kept = sc.hits[..m]
                                .iter()
                                .filter(|&&j| !tables.skips(si, sp[j as usize]));
                            self.j.extend(kept);
                        } else {
                            self.j.extend_from_slice(&sc.hits[..m]);
                        }
                        self.i.resize(self.j.len(), i as u32);
                    }
                }
            }
        }
        // Padding, so the force pass may load whole groups of 8 past the last entry.
        self.i.extend([0; SLACK]);
        self.j.extend([0; SLACK]);
    }

    /// The listed pairs (i, j) as particle indices.
    pub fn pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        let n = self.entries();
        self.i[..n]
            .iter()
            .zip(&self.j[..n])
            .map(|(&i, &j)| (i as usize, j as usize))
    }
}

/// Drops from a cell's candidate buffer, after its own `na` members, the candidates that
/// every skipping species skips (the cell holds only such species, so no row of it would
/// keep them). The others keep their order, so the rows come out as before.
fn drop_skipped_candidates(sc: &mut PairScratch, na: usize, species: &[u16], tables: &PairTables) {
    let mut kept = na;
    for k in na..sc.nj.len() {
        let j = sc.nj[k];
        (sc.nx[kept], sc.ny[kept], sc.nz[kept], sc.nj[kept]) = (sc.nx[k], sc.ny[k], sc.nz[k], j);
        kept += !tables.skipped_by_all(species[j as usize]) as usize;
    }
    sc.nx.truncate(kept);
    sc.ny.truncate(kept);
    sc.nz.truncate(kept);
    sc.nj.truncate(kept);
}

/// Drops from one cell's rows (`j[start..]`, row ia ending at `row_end[ia]`, its particle of
/// species `own[ia]`) the pairs `tables` skips (frozen with frozen), which add nothing:
/// walls' frozen layers hold many. Only rows of a species that skips a partner are read
/// pair by pair, the others move as blocks; every row keeps its order and stays contiguous.
fn drop_skipped_rows(
    j: &mut Vec<u32>,
    start: usize,
    row_end: &mut [u32],
    own: &[u16],
    species: &[u16],
    tables: &PairTables,
) {
    let (mut read, mut kept) = (start, start);
    for (end, &si) in row_end.iter_mut().zip(own) {
        let e = *end as usize;
        if tables.skips_any(si) {
            for k in read..e {
                let jk = j[k];
                j[kept] = jk;
                kept += !tables.skips(si, species[jk as usize]) as usize;
            }
        } else {
            j.copy_within(read..e, kept);
            kept += e - read;
        }
        read = e;
        *end = kept as u32;
    }
    j.truncate(kept);
}

/// Adds every pair force within `rc` on owned particles into `acc` (fixed point, length
/// `n_local`), walking the neighbour list. Returns the first out-of-range pair, if any (that
/// pair is not added).
///
/// Stage A fills a batch (structure of arrays) from the list entries in order with the
/// pairs within rc and their separations (minimum image, exact cut-off). Per batch, then:
/// the species terms when there is more than one species, the velocity terms and ids, the
/// evaluator on the whole batch (so the generator is vectorised), and the fixed-point
/// sums. Stage A and the velocity terms run on AVX-512F when the CPU has it, with the same
/// bits as the scalar code.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
pub fn accumulate<F: PairForce>(
    force: &F,
    list: &NeighborList,
    bx: &SimBox,
    rc: f64,
    tables: &PairTables,
    p: &Particles,
    acc: &mut [[i64; 3]],
    sc: &mut PairScratch,
) -> Option<Overflow> {
    let mut bt = sc.batch();
    let g = Geometry {
        rc2: rc * rc,
        bx: *bx,
    };
    let e = Entries {
        i: &list.i,
        j: &list.j,
    };
    let end = list.entries();
    let kernels = if p.n_total() < (1 << 29) {
        Kernels::detect()
    } else {
        Kernels::Scalar
    };
    let mut overflow = None;
    let (mut k, mut m) = (0, 0);
    loop {
        (k, m) = fill_with(kernels, &e, &p.x, &g, k, end, m, BATCH, &mut bt.out_a());
        if k == end {
            break;
        }
        flush(force, &mut bt, m, tables, kernels, p, acc, &mut overflow);
        m = 0;
    }
    flush(force, &mut bt, m, tables, kernels, p, acc, &mut overflow);
    sc.batch = Some(bt);
    overflow
}

/// A neighbour cell index `raw` (-1..=n) wrapped into 0..n: a compare, not `rem_euclid`,
/// whose integer division was a fifth of the list build's loop.
#[inline(always)]
fn wrap_cell(raw: i32, n: usize) -> usize {
    let n = n as i32;
    (if raw < 0 {
        raw + n
    } else if raw >= n {
        raw - n
    } else {
        raw
    }) as usize
}

/// Shift that carries a neighbour cell index `raw` (possibly -1 or n) across the periodic
/// boundary of a side of length `l` with `n` cells.
#[inline(always)]
fn periodic_shift(raw: i32, n: usize, l: f64) -> f64 {
    if raw < 0 {
        -l
    } else if raw >= n as i32 {
        l
    } else {
        0.0
    }
}

/// Stage A on `kernels`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn fill_with(
    kernels: Kernels,
    e: &Entries,
    x: &[[f64; 3]],
    g: &Geometry,
    k: usize,
    end: usize,
    m: usize,
    cap: usize,
    out: &mut pair_simd::Out,
) -> (usize, usize) {
    // SAFETY: the unit was detected; list indices are below x.len() < 2^29 (the caller).
    #[cfg(target_arch = "x86_64")]
    match kernels {
        Kernels::Avx512 => unsafe { pair_simd::fill(e, x, g, k, end, m, cap, out) },
        Kernels::Avx2 => unsafe { pair_avx2::fill(e, x, g, k, end, m, cap, out) },
        Kernels::Scalar => fill(e, x, g, k, end, m, cap, out),
    }
    #[cfg(not(target_arch = "x86_64"))]
    fill(e, x, g, k, end, m, cap, out)
}

/// Stage A, scalar: [`pair_simd::fill`] with the same result (branch-free; a slot is
/// rewritten by the next entry unless this one is kept).
#[allow(clippy::too_many_arguments)]
fn fill(
    e: &Entries,
    x: &[[f64; 3]],
    g: &Geometry,
    mut k: usize,
    end: usize,
    mut m: usize,
    cap: usize,
    out: &mut pair_simd::Out,
) -> (usize, usize) {
    while k < end && m < cap {
        let (i, j) = (e.i[k], e.j[k]);
        let d = g.bx.min_image(&x[i as usize], &x[j as usize]);
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        out.i[m] = i;
        out.j[m] = j;
        out.dx[m] = d[0];
        out.dy[m] = d[1];
        out.dz[m] = d[2];
        out.r2[m] = r2;
        m += (r2 < g.rc2) as usize;
        k += 1;
    }
    (k, m)
}

/// Species terms of the batch: a_ij from the table (the list holds no pair it skips).
fn species_terms(tables: &PairTables, sp: &[u16], bt: &mut Batch, m: usize) {
    let ns = tables.n_species;
    let pairs = bt.bi[..m].iter().zip(&bt.bj[..m]);
    for (a, (&i, &j)) in bt.a[..m].iter_mut().zip(pairs) {
        let t = sp[i as usize] as usize * ns + sp[j as usize] as usize;
        debug_assert!(!tables.skip[t], "a skipped pair in the list");
        *a = tables.a_ij[t];
    }
}

/// Velocity terms of the batch entries from `k0` on: `dd = d . (v~_i - v~_j)` (symmetric
/// under i <-> j, like r2 and the noise key) and the ids ordered.
#[inline(always)]
fn velocity_terms(bt: &mut Batch, k0: usize, m: usize, p: &Particles) {
    let (vt, id) = (&p.vt[..], &p.id[..]);
    for k in k0..m {
        let (vi, vj) = (&vt[bt.bi[k] as usize], &vt[bt.bj[k] as usize]);
        bt.dd[k] =
            bt.dx[k] * (vi[0] - vj[0]) + bt.dy[k] * (vi[1] - vj[1]) + bt.dz[k] * (vi[2] - vj[2]);
        let (a, b) = (id[bt.bi[k] as usize], id[bt.bj[k] as usize]);
        bt.lo[k] = a.min(b);
        bt.hi[k] = a.max(b);
    }
}

/// [`velocity_terms`] of the longest prefix of the batch the vector `kernels` take (none
/// for scalar); returns its length.
#[inline(always)]
fn velocity_terms_with(kernels: Kernels, bt: &mut Batch, m: usize, p: &Particles) -> usize {
    let velocity = match kernels {
        Kernels::Scalar => return 0,
        Kernels::Avx512 => pair_simd::velocity_terms,
        Kernels::Avx2 => pair_avx2::velocity_terms,
    };
    // SAFETY: the unit was detected; batch indices are below n_total < 2^29.
    #[cfg(target_arch = "x86_64")]
    unsafe {
        velocity(
            &bt.bi[..m],
            &bt.bj[..m],
            [&bt.dx[..m], &bt.dy[..m], &bt.dz[..m]],
            &p.vt,
            &p.id,
            &mut bt.dd[..m],
            &mut bt.lo[..m],
            &mut bt.hi[..m],
        )
    }
    #[cfg(not(target_arch = "x86_64"))]
    0
}

/// Force evaluation and fixed-point accumulation of `m` batched pairs.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn flush<F: PairForce>(
    force: &F,
    bt: &mut Batch,
    m: usize,
    tables: &PairTables,
    kernels: Kernels,
    p: &Particles,
    acc: &mut [[i64; 3]],
    overflow: &mut Option<Overflow>,
) {
    let m = m.min(BATCH);
    if let Some(a) = tables.uniform() {
        bt.a[..m].fill(a);
    } else {
        species_terms(tables, &p.species, bt, m);
    }
    let done = velocity_terms_with(kernels, bt, m, p);
    velocity_terms(bt, done, m, p);
    let batch = PairBatch {
        r2: &bt.r2[..m],
        dr_dv: &bt.dd[..m],
        a_ij: &bt.a[..m],
        id_lo: &bt.lo[..m],
        id_hi: &bt.hi[..m],
    };
    force.f_over_r_batch(&batch, &mut bt.noise[..m], &mut bt.out[..m]);
    let [qx, qy, qz] = &mut bt.q;
    let exact = fixed_forces_with(
        kernels,
        &bt.out[..m],
        [&bt.dx[..m], &bt.dy[..m], &bt.dz[..m]],
        [&mut qx[..m], &mut qy[..m], &mut qz[..m]],
    );
    let n_local = p.n_local;
    // Batches run row by row, so i's share is summed in registers until i changes (integer
    // sums: the order does not matter).
    let (mut cur, mut si) = (usize::MAX, [0i64; 3]);
    for k in 0..m {
        let (i, j) = (bt.bi[k] as usize, bt.bj[k] as usize);
        let q = if k < exact {
            [bt.q[0][k], bt.q[1][k], bt.q[2][k]]
        } else {
            match fixed_pair_force(bt.out[k], [bt.dx[k], bt.dy[k], bt.dz[k]]) {
                Ok(q) => q,
                Err(worst) => {
                    overflow.get_or_insert(Overflow {
                        id_a: p.id[i],
                        id_b: p.id[j],
                        value: worst,
                    });
                    continue;
                }
            }
        };
        if i != cur {
            if cur < n_local {
                add_fixed(&mut acc[cur], si);
            }
            (cur, si) = (i, [0; 3]);
        }
        si = [si[0] + q[0], si[1] + q[1], si[2] + q[2]];
        if j < n_local {
            let a = &mut acc[j];
            a[0] -= q[0];
            a[1] -= q[1];
            a[2] -= q[2];
        }
    }
    if cur < n_local {
        add_fixed(&mut acc[cur], si);
    }
}

#[inline(always)]
fn add_fixed(a: &mut [i64; 3], q: [i64; 3]) {
    a[0] += q[0];
    a[1] += q[1];
    a[2] += q[2];
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_point_conversion_rounds_to_nearest() {
        for &x in &[
            0.0,
            1.0,
            -1.0,
            0.3,
            -0.3,
            123.456,
            -262143.999,
            1e-12,
            -7.5e-10,
            2.0f64.powi(-33),
        ] {
            let want = (x * FORCE_SCALE).round_ties_even() as i64;
            assert_eq!(to_fixed(x), want, "x = {x}");
        }
    }

    use crate::rng::test_lcg as lcg;

    /// The vector kernel sets this host can check against scalar, with the line naming them.
    fn vector_sets(test: &str) -> Vec<Kernels> {
        let v = crate::cpu::vector_test(test);
        let mut sets = Vec::new();
        if v.avx512 {
            sets.push(Kernels::Avx512);
        }
        if v.avx2 {
            sets.push(Kernels::Avx2);
        }
        sets
    }

    #[test]
    fn vector_stage_a_equals_scalar() {
        let sets = vector_sets("pair_loop::vector_stage_a_equals_scalar");
        let l = [6.0, 5.0, 7.0];
        let bx = SimBox::new(l);
        let mut r = lcg(3);
        let n = 400;
        let x: Vec<[f64; 3]> = (0..n)
            .map(|_| [r() * l[0], r() * l[1], r() * l[2]])
            .collect();
        // Random pairs, runs of one row owner (the broadcast path), the last particle
        // among them (it takes the gather path), and a count that is not a multiple of 8.
        let pick = |r: &mut dyn FnMut() -> f64| (r() * n as f64) as u32;
        let (mut i, mut j): (Vec<u32>, Vec<u32>) =
            (0..3001).map(|_| (pick(&mut r), pick(&mut r))).unzip();
        for k in 1000..2000 {
            i[k] = (k / 13) as u32;
        }
        (i[100], j[777], i[1500]) = (n as u32 - 1, n as u32 - 1, n as u32 - 1);
        i.extend([0; SLACK]);
        j.extend([0; SLACK]);
        let e = Entries { i: &i, j: &j };
        let g = Geometry { rc2: 2.0, bx };
        // Each runs to the end, emptying the batch whenever it returns.
        let run = |kernels: Kernels| {
            let mut bt = PairScratch::default().batch();
            let (mut k, mut got, mut rounds) = (0, Vec::new(), 0);
            while k < 3001 {
                let m;
                (k, m) = fill_with(kernels, &e, &x, &g, k, 3001, 0, 48, &mut bt.out_a());
                for q in 0..m {
                    let f = [bt.dx[q], bt.dy[q], bt.dz[q], bt.r2[q]].map(f64::to_bits);
                    got.push((bt.bi[q], bt.bj[q], f));
                }
                rounds += 1;
            }
            assert!(rounds > 3, "the batch filled {rounds} times");
            got
        };
        let scalar = run(Kernels::Scalar);
        assert!(scalar.len() > 100);
        for set in sets {
            assert!(run(set) == scalar, "{set:?} and scalar stage A differ");
        }
    }

    #[test]
    fn vector_velocity_terms_equal_scalar() {
        let sets = vector_sets("pair_loop::vector_velocity_terms_equal_scalar");
        let mut r = lcg(17);
        let n = 300;
        let mut p = Particles::with_capacity(n, 0);
        for k in 0..n {
            let vt = [r() - 0.5, r() - 0.5, r() - 0.5];
            let id = ((k * 7919) % 1000) as u32;
            p.push_local(id, 0, 0, [0.0; 3], [0.0; 3], vt, [0.0; 3], [0; 3], &[]);
        }
        let mut bt = PairScratch::default().batch();
        let m = 203;
        for k in 0..m {
            // The last particle in both columns (the gather path).
            bt.bi[k] = if k == 9 {
                n as u32 - 1
            } else {
                (r() * n as f64) as u32
            };
            bt.bj[k] = if k == 150 {
                n as u32 - 1
            } else {
                (r() * n as f64) as u32
            };
            bt.dx[k] = r() - 0.5;
            bt.dy[k] = r() - 0.5;
            bt.dz[k] = r() - 0.5;
        }
        velocity_terms(&mut bt, 0, m, &p);
        let want = (bt.dd, bt.lo, bt.hi);
        for set in sets {
            bt.dd = [0.0; BATCH];
            let done = velocity_terms_with(set, &mut bt, m, &p);
            assert_eq!(done, m / 8 * 8, "{set:?}");
            for k in 0..done {
                assert_eq!(bt.dd[k].to_bits(), want.0[k].to_bits(), "{set:?} dd {k}");
                assert_eq!(
                    (bt.lo[k], bt.hi[k]),
                    (want.1[k], want.2[k]),
                    "{set:?} ids {k}"
                );
            }
        }
    }

    #[test]
    fn vector_cell_rows_equal_a_scalar_filter() {
        let sets = vector_sets("pair_loop::vector_cell_rows_equal_a_scalar_filter");
        let mut r = lcg(5);
        let (na, len) = (11, 77);
        let mut buf: [Vec<f64>; 3] =
            [0, 1, 2].map(|_| (0..len).map(|_| 3.0 * r()).collect::<Vec<f64>>());
        let nj: Vec<u32> = (0..len as u32)
            .map(|k| 1000 + 3 * k)
            .chain([0; SLACK])
            .collect();
        for b in buf.iter_mut() {
            b.extend([0.0; SLACK]);
        }
        let bound = 1.69;
        for own_pairs in [true, false] {
            let mut want = Vec::new();
            let mut want_end = Vec::new();
            for ia in 0..na {
                for k in if own_pairs { ia + 1 } else { na }..len {
                    let d = [0, 1, 2].map(|c| buf[c][ia] - buf[c][k]);
                    if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < bound {
                        want.push(nj[k]);
                    }
                }
                want_end.push(want.len() as u32 + 5);
            }
            for &set in &sets {
                let rows = match set {
                    Kernels::Avx512 => pair_simd::cell_rows,
                    _ => pair_avx2::cell_rows,
                };
                let (mut out, mut row_end) = (vec![7, 7, 7, 7, 7], vec![0; na]);
                // SAFETY: the unit was detected; the buffers have one padded length.
                unsafe {
                    rows(
                        &buf[0],
                        &buf[1],
                        &buf[2],
                        &nj,
                        len,
                        na,
                        own_pairs,
                        bound,
                        &mut out,
                        &mut row_end,
                    )
                };
                assert_eq!(&out[5..], &want[..], "{set:?}, own pairs {own_pairs}");
                assert_eq!(row_end, want_end, "{set:?}, own pairs {own_pairs}");
            }
            assert!(want.len() > 50);
        }
    }

    #[test]
    fn vector_fixed_point_equals_scalar_and_stops_before_overflow() {
        let sets = vector_sets("pair_loop::vector_fixed_point_equals_scalar");
        let mut r = lcg(9);
        let m = 64;
        let mut s: Vec<f64> = (0..m).map(|_| (r() - 0.5) * 400.0).collect();
        let d: Vec<Vec<f64>> = (0..3)
            .map(|_| (0..m).map(|_| r() - 0.5).collect())
            .collect();
        let mut q = vec![vec![0i64; m]; 3];
        let run = |set: Kernels, s: &[f64], q: &mut Vec<Vec<i64>>| {
            let [qx, qy, qz] = &mut q[..] else {
                unreachable!()
            };
            fixed_forces_with(set, s, [&d[0], &d[1], &d[2]], [qx, qy, qz])
        };
        for set in sets {
            let group = if set == Kernels::Avx512 { 8 } else { 4 };
            assert_eq!(run(set, &s, &mut q), m);
            for k in 0..m {
                let want = fixed_pair_force(s[k], [d[0][k], d[1][k], d[2][k]]).unwrap();
                assert_eq!([q[0][k], q[1][k], q[2][k]], want);
            }
            // A pair out of range, or not finite, ends the vector prefix at its group.
            s[21] = 1e9;
            assert_eq!(run(set, &s, &mut q), 21 / group * group);
            s[21] = 1.0;
            s[50] = f64::NAN;
            assert_eq!(run(set, &s, &mut q), 50 / group * group);
            s[50] = 1.0;
        }
    }
}
