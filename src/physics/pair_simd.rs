//! AVX-512F kernels of the pair loops, eight list entries (or pairs, or candidates) per
//! instruction: the force pass's stage A, velocity terms and fixed-point conversion, the
//! neighbour-list build's distance tests, and the Lowe-Andersen pair search. Each is bit
//! for bit the scalar code it stands in for (in `pair_loop` and `lowe_andersen`): the same
//! subtractions, products and sums in the same order, then compares, so the output is the
//! same whichever runs. The unit tests there and the `DPD_PAR_SCALAR` integration tests
//! check it.
//!
//! Arrays the kernels read carry [`SLACK`] entries of padding, and masks act on results
//! only: a masked load whose masked-off lanes reach past the data ran 4x slower here.

use crate::domain::SimBox;
use crate::physics::lowe_andersen::{shift_code, NEGATE_SHIFT};
#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// True when the kernels may run ([`crate::cpu::vector`]).
pub fn available() -> bool {
    crate::cpu::vector().avx512
}

/// The neighbour list as pairs: entry k is (`i[k]`, `j[k]`), rows one after another. Both
/// arrays reach [`SLACK`] beyond the last entry with valid particle indices (0): whole
/// groups of 8 are loaded, and their positions read.
pub struct Entries<'a> {
    pub i: &'a [u32],
    pub j: &'a [u32],
}

/// The batch arrays stage A fills: pair (i, j), d = x_i - x_j and |d|^2. Each is
/// [`SLACK`] longer than the batch capacity.
pub struct Out<'a> {
    pub i: &'a mut [u32],
    pub j: &'a mut [u32],
    pub dx: &'a mut [f64],
    pub dy: &'a mut [f64],
    pub dz: &'a mut [f64],
    pub r2: &'a mut [f64],
}

/// Slots the arrays need beyond their contents: the vector code loads and stores whole
/// groups of 8.
pub const SLACK: usize = 8;

/// Cut-off and box for stage A: separations by [`SimBox::min_image`]'s rule.
pub struct Geometry {
    pub rc2: f64,
    pub bx: SimBox,
}

/// Stage A over list entries `k..end` while the batch has room for a group of 8 more:
/// appends the pairs with |d|^2 < rc2, in list order. Returns the next entry and the new
/// fill.
///
/// # Safety
/// The CPU must have AVX-512F; every list index must be below `x.len()` < 2^31 / 3; the
/// `out` arrays must be at least `cap` long.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,popcnt")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn fill(
    e: &Entries,
    x: &[[f64; 3]],
    g: &Geometry,
    mut k: usize,
    end: usize,
    mut m: usize,
    cap: usize,
    out: &mut Out,
) -> (usize, usize) {
    let len = out.i.len().min(out.j.len()).min(out.dx.len());
    let len = len.min(out.dy.len()).min(out.dz.len()).min(out.r2.len());
    assert!(len >= cap && e.i.len() >= end + SLACK && e.j.len() >= end + SLACK);
    let base = x.as_ptr() as *const f64;
    let rc2 = _mm512_set1_pd(g.rc2);
    let half = g.bx.half().map(|h| _mm512_set1_pd(h));
    let neg_half = g.bx.half().map(|h| _mm512_set1_pd(-h));
    let length = g.bx.length.map(|l| _mm512_set1_pd(l));
    let last = _mm256_set1_epi32(x.len() as i32 - 1);
    while k < end && m + 8 <= cap {
        let left = end - k;
        let lanes = if left >= 8 { 0xff } else { (1u8 << left) - 1 };
        // Whole loads (masked ones that reach past the data run several times slower
        // here), then index 0 in the lanes past the end, which the mask drops.
        let load = |a: &[u32]| {
            _mm512_castsi512_si256(_mm512_maskz_mov_epi32(
                lanes as __mmask16,
                _mm512_castsi256_si512(_mm256_loadu_si256(a.as_ptr().add(k) as *const __m256i)),
            ))
        };
        let (iv, jv) = (load(e.i), load(e.j));
        let (ip, jp) = (e.i.as_ptr().add(k), e.j.as_ptr().add(k));
        let (xi, xj) = match owners(base, iv, e.i[k], e.i[k + 7]) {
            Some(xi) => (xi, one_column(base, jp, last)),
            None => (one_column(base, ip, last), one_column(base, jp, last)),
        };
        let d = [0usize, 1, 2].map(|c| {
            let d = _mm512_sub_pd(xi[c], xj[c]);
            let up = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(d, half[c]);
            let down = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(d, neg_half[c]);
            _mm512_add_pd(
                _mm512_sub_pd(d, _mm512_maskz_mov_pd(up, length[c])),
                _mm512_maskz_mov_pd(down, length[c]),
            )
        });
        let r2 = _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(d[0], d[0]), _mm512_mul_pd(d[1], d[1])),
            _mm512_mul_pd(d[2], d[2]),
        );
        let hit = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(lanes, r2, rc2);
        // Compressed in registers, stored whole (m + 8 <= cap).
        let put32 = |o: &mut [u32], v: __m256i| {
            let c = _mm512_maskz_compress_epi32(hit as __mmask16, _mm512_castsi256_si512(v));
            _mm256_storeu_si256(
                o.as_mut_ptr().add(m) as *mut __m256i,
                _mm512_castsi512_si256(c),
            );
        };
        put32(out.i, iv);
        put32(out.j, jv);
        let put = |o: &mut [f64], v: __m512d| {
            _mm512_storeu_pd(o.as_mut_ptr().add(m), _mm512_maskz_compress_pd(hit, v))
        };
        put(out.dx, d[0]);
        put(out.dy, d[1]);
        put(out.dz, d[2]);
        put(out.r2, r2);
        m += hit.count_ones() as usize;
        k += 8;
    }
    (k.min(end), m)
}

/// x, y and z of the particles at the 8 indices `at` of an array of `[f64; 3]`, by
/// gathers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn gather(base: *const f64, at: __m256i) -> [__m512d; 3] {
    let at = _mm256_add_epi32(_mm256_slli_epi32::<1>(at), at);
    [0usize, 1, 2].map(|c| _mm512_i32gather_pd::<8>(at, base.add(c)))
}

/// [`gather`] by eight 4-wide loads (x, y, z and the next particle's x) and a transpose,
/// several times faster than gathers here. The 8 indices are read from memory at `idx`
/// (scalar loads; taking them out of a vector register cost two shuffle-port operations
/// each). No index may be the array's last.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn columns(base: *const f64, idx: *const u32) -> [__m512d; 3] {
    let row = |q: usize| _mm256_loadu_pd(base.add(3 * *idx.add(q) as usize));
    let pair = |a: usize, b: usize| _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(row(a)), row(b));
    // t_q = [x y z . | x y z .] of particles q and q + 4.
    let (t0, t1, t2, t3) = (pair(0, 4), pair(1, 5), pair(2, 6), pair(3, 7));
    // [x0 x1 z0 z1 x4 x5 z4 z5], [y0 y1 . . y4 y5 . .], and the same for 2, 3, 6, 7.
    let (u0, u1) = (_mm512_unpacklo_pd(t0, t1), _mm512_unpackhi_pd(t0, t1));
    let (u2, u3) = (_mm512_unpacklo_pd(t2, t3), _mm512_unpackhi_pd(t2, t3));
    let even = _mm512_set_epi64(13, 12, 5, 4, 9, 8, 1, 0);
    let odd = _mm512_set_epi64(15, 14, 7, 6, 11, 10, 3, 2);
    [
        _mm512_permutex2var_pd(u0, even, u2),
        _mm512_permutex2var_pd(u1, even, u3),
        _mm512_permutex2var_pd(u0, odd, u2),
    ]
}

/// x of the row owners `iv` when every lane holds `a` or `b` (a group of 8 list entries
/// spans at most two rows, the usual case): two broadcasts and a blend, cheaper than a
/// transpose. `a` and `b` must be valid indices.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn owners(base: *const f64, iv: __m256i, a: u32, b: u32) -> Option<[__m512d; 3]> {
    let is = |o: u32| {
        _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(
            iv,
            _mm256_set1_epi32(o as i32),
        ))) as u8
    };
    let (on_a, on_b) = (is(a), is(b));
    if on_a | on_b != 0xff {
        return None;
    }
    let (pa, pb) = (base.add(3 * a as usize), base.add(3 * b as usize));
    Some([0usize, 1, 2].map(|c| {
        _mm512_mask_blend_pd(on_a, _mm512_set1_pd(*pb.add(c)), _mm512_set1_pd(*pa.add(c)))
    }))
}

/// [`columns`] of the particles at the 8 indices at `idx`, or [`gather`] when one is `last`,
/// the array's last (no x[n][0] after it for a 4-wide load).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn one_column(base: *const f64, idx: *const u32, last: __m256i) -> [__m512d; 3] {
    let at = _mm256_loadu_si256(idx as *const __m256i);
    if _mm256_movemask_epi8(_mm256_cmpeq_epi32(at, last)) == 0 {
        columns(base, idx)
    } else {
        gather(base, at)
    }
}

/// The velocity terms of batched pairs: `dd = d . (v~_i - v~_j)` and the ids ordered
/// (`lo`, `hi`), for the longest prefix of whole groups of eight; returns its length (the
/// caller does the rest).
///
/// # Safety
/// The CPU must have AVX-512F; every `bi`/`bj` must be below `vt.len()` and `id.len()`, and
/// those below 2^31 / 3.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,popcnt")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn velocity_terms(
    bi: &[u32],
    bj: &[u32],
    d: [&[f64]; 3],
    vt: &[[f64; 3]],
    id: &[u32],
    dd: &mut [f64],
    lo: &mut [u32],
    hi: &mut [u32],
) -> usize {
    let n = bi
        .len()
        .min(bj.len())
        .min(dd.len())
        .min(lo.len())
        .min(hi.len());
    let n = n.min(d[0].len()).min(d[1].len()).min(d[2].len()) / 8 * 8;
    let base = vt.as_ptr() as *const f64;
    let last = _mm256_set1_epi32(vt.len() as i32 - 1);
    let ids = id.as_ptr() as *const i32;
    let mut k = 0;
    while k < n {
        let iv = _mm256_loadu_si256(bi.as_ptr().add(k) as *const __m256i);
        let jv = _mm256_loadu_si256(bj.as_ptr().add(k) as *const __m256i);
        let (ip, jp) = (bi.as_ptr().add(k), bj.as_ptr().add(k));
        let (vi, vj) = (one_column(base, ip, last), one_column(base, jp, last));
        let dv = [0usize, 1, 2].map(|c| _mm512_sub_pd(vi[c], vj[c]));
        let dc = [0usize, 1, 2].map(|c| _mm512_loadu_pd(d[c].as_ptr().add(k)));
        let s = _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(dc[0], dv[0]), _mm512_mul_pd(dc[1], dv[1])),
            _mm512_mul_pd(dc[2], dv[2]),
        );
        _mm512_storeu_pd(dd.as_mut_ptr().add(k), s);
        let idi = _mm256_i32gather_epi32::<4>(ids, iv);
        let idj = _mm256_i32gather_epi32::<4>(ids, jv);
        _mm256_storeu_si256(
            lo.as_mut_ptr().add(k) as *mut __m256i,
            _mm256_min_epu32(idi, idj),
        );
        _mm256_storeu_si256(
            hi.as_mut_ptr().add(k) as *mut __m256i,
            _mm256_max_epu32(idi, idj),
        );
        k += 8;
    }
    n
}

/// One cell of the neighbour-list build. The buffer (`nx`, `ny`, `nz`, `nj`) holds the
/// cell's own `na` members first, then those of its half shell, shifted into its frame,
/// `len` in all, followed by [`SLACK`] entries of padding (whole groups of 8 are loaded).
/// For each own member ia, appends to `out` the buffer indices `nj[k]` with |x_ia -
/// x_k|^2 < bound, k from ia + 1 (or from na when `own_pairs` is false), in order, and
/// sets `row_end[ia]` to the new length of `out`. The scalar build gives the same list.
///
/// # Safety
/// The CPU must have AVX-512F; the four buffers must have the same length, at least na.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,popcnt")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn cell_rows(
    nx: &[f64],
    ny: &[f64],
    nz: &[f64],
    nj: &[u32],
    len: usize,
    na: usize,
    own_pairs: bool,
    bound: f64,
    out: &mut Vec<u32>,
    row_end: &mut [u32],
) {
    let padded = len + SLACK;
    assert!(nx.len() >= padded && ny.len() >= padded && nz.len() >= padded);
    assert!(nj.len() >= padded && na <= len);
    assert!(row_end.len() >= na);
    // Whole groups of 16 are stored: room for every candidate plus one group.
    out.reserve(na * len + 16);
    let dst = out.as_mut_ptr();
    let mut w = out.len();
    let bound = _mm512_set1_pd(bound);
    for ia in 0..na {
        let (xi, yi, zi) = (
            _mm512_set1_pd(nx[ia]),
            _mm512_set1_pd(ny[ia]),
            _mm512_set1_pd(nz[ia]),
        );
        let mut k = if own_pairs { ia + 1 } else { na };
        while k < len {
            let left = len - k;
            let lanes: u8 = if left >= 8 { 0xff } else { (1u8 << left) - 1 };
            let load = |b: &[f64]| _mm512_loadu_pd(b.as_ptr().add(k));
            let (dx, dy, dz) = (
                _mm512_sub_pd(xi, load(nx)),
                _mm512_sub_pd(yi, load(ny)),
                _mm512_sub_pd(zi, load(nz)),
            );
            let r2 = _mm512_add_pd(
                _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
                _mm512_mul_pd(dz, dz),
            );
            let hit = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(lanes, r2, bound);
            let j =
                _mm512_castsi256_si512(_mm256_loadu_si256(nj.as_ptr().add(k) as *const __m256i));
            let j = _mm512_maskz_compress_epi32(hit as __mmask16, j);
            _mm256_storeu_si256(dst.add(w) as *mut __m256i, _mm512_castsi512_si256(j));
            w += hit.count_ones() as usize;
            k += 8;
        }
        row_end[ia] = w as u32;
    }
    // SAFETY: slots below w were written above (capacity reserved), each a u32.
    out.set_len(w);
}

/// Fixed-point pair forces `q = round(s d 2^32)` per component
/// ([`super::pair_loop::fixed_pair_force`]), for the longest prefix of whole groups of
/// eight whose components are all below `limit` in magnitude; returns its length (the
/// caller does the rest, and reports what is out of range).
///
/// # Safety
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,popcnt")]
pub unsafe fn fixed_forces(
    s: &[f64],
    d: [&[f64]; 3],
    q: [&mut [i64]; 3],
    scale: f64,
    magic: f64,
    limit: f64,
) -> usize {
    let n = s.len().min(d[0].len()).min(d[1].len()).min(d[2].len());
    let n = n.min(q[0].len()).min(q[1].len()).min(q[2].len()) / 8 * 8;
    let (scale, magic_f) = (_mm512_set1_pd(scale), _mm512_set1_pd(magic));
    let magic_i = _mm512_set1_epi64(magic.to_bits() as i64);
    let limit = _mm512_set1_pd(limit);
    let mut k = 0;
    while k < n {
        let sv = _mm512_loadu_pd(s.as_ptr().add(k));
        let f = [0usize, 1, 2].map(|c| _mm512_mul_pd(sv, _mm512_loadu_pd(d[c].as_ptr().add(k))));
        let ok = f.iter().fold(0xffu8, |m, &v| {
            m & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(_mm512_abs_pd(v), limit)
        });
        if ok != 0xff {
            break;
        }
        for c in 0..3 {
            let t = _mm512_add_pd(_mm512_mul_pd(f[c], scale), magic_f);
            _mm512_storeu_si512(
                q[c].as_mut_ptr().add(k) as *mut __m512i,
                _mm512_sub_epi64(_mm512_castpd_si512(t), magic_i),
            );
        }
        k += 8;
    }
    k
}

/// Separations of recorded Lowe-Andersen pairs, eight at a time: per axis
/// d = (x_lo - x_hi) + s with s = `values[a][(code >> 2a) & 3]`, and r^2 = (dx^2 + dy^2) +
/// dz^2, the operations of the scalar `separation` in its order. Whole groups of 8 only;
/// returns how many.
///
/// # Safety
/// The CPU must have AVX-512F; every index in `pairs` must be below each `xs[a].len()`,
/// and those below 2^31.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub unsafe fn la_separations(
    pairs: &[[u32; 2]],
    codes: &[u8],
    xs: [&[f64]; 3],
    values: &[[f64; 4]; 3],
    d: [&mut [f64]; 3],
    r2: &mut [f64],
) -> usize {
    let n = pairs.len().min(codes.len()).min(r2.len());
    let n = n.min(d[0].len()).min(d[1].len()).min(d[2].len()) / 8 * 8;
    let table = values.map(|v| _mm512_setr_pd(v[0], v[1], v[2], v[3], 0.0, 0.0, 0.0, 0.0));
    let three = _mm512_set1_epi64(3);
    let [dx, dy, dz] = d;
    let mut k = 0;
    while k < n {
        // Eight [lo, hi] pairs: lo in the low half of each 64-bit lane.
        let pv = _mm512_loadu_si512(pairs.as_ptr().add(k) as *const __m512i);
        let lo = _mm512_cvtepi64_epi32(pv);
        let hi = _mm512_cvtepi64_epi32(_mm512_srli_epi64::<32>(pv));
        let code = _mm512_cvtepu8_epi64(_mm_loadl_epi64(codes.as_ptr().add(k) as *const __m128i));
        let dv = [0usize, 1, 2].map(|a| {
            let xl = _mm512_i32gather_pd::<8>(lo, xs[a].as_ptr());
            let xh = _mm512_i32gather_pd::<8>(hi, xs[a].as_ptr());
            let at = _mm512_and_si512(
                _mm512_srlv_epi64(code, _mm512_set1_epi64(2 * a as i64)),
                three,
            );
            _mm512_add_pd(_mm512_sub_pd(xl, xh), _mm512_permutexvar_pd(at, table[a]))
        });
        _mm512_storeu_pd(dx.as_mut_ptr().add(k), dv[0]);
        _mm512_storeu_pd(dy.as_mut_ptr().add(k), dv[1]);
        _mm512_storeu_pd(dz.as_mut_ptr().add(k), dv[2]);
        let r = _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(dv[0], dv[0]), _mm512_mul_pd(dv[1], dv[1])),
            _mm512_mul_pd(dv[2], dv[2]),
        );
        _mm512_storeu_pd(r2.as_mut_ptr().add(k), r);
        k += 8;
    }
    n
}

/// The combinations (i, j) of a cell pair, i-major, as lane numbers within each cell:
/// `cross_*[na][nb]` for two cells, `self_*[n]` for i < j inside one. Each row has 8
/// spare entries, so a group of 8 may be loaded from any start below the count.
struct Combos {
    cross_i: [[[u8; 72]; 9]; 9],
    cross_j: [[[u8; 72]; 9]; 9],
    self_i: [[u8; 72]; 9],
    self_j: [[u8; 72]; 9],
}

const COMBOS: Combos = {
    let mut t = Combos {
        cross_i: [[[0; 72]; 9]; 9],
        cross_j: [[[0; 72]; 9]; 9],
        self_i: [[0; 72]; 9],
        self_j: [[0; 72]; 9],
    };
    let mut na = 0;
    while na <= 8 {
        let mut nb = 0;
        while nb <= 8 {
            let mut q = 0;
            while q < na * nb {
                t.cross_i[na][nb][q] = (q / nb) as u8;
                t.cross_j[na][nb][q] = (q % nb) as u8;
                q += 1;
            }
            nb += 1;
        }
        let (mut i, mut q) = (0, 0);
        while i < na {
            let mut j = i + 1;
            while j < na {
                t.self_i[na][q] = i as u8;
                t.self_j[na][q] = j as u8;
                q += 1;
                j += 1;
            }
            i += 1;
        }
        na += 1;
    }
    t
};

/// The Lowe-Andersen thermostat's entries, each array with [`SLACK`] of padding.
pub struct LaEntries<'a> {
    pub xs: [&'a [f64]; 3],
    pub id: &'a [u32],
    pub inv_m: &'a [f64],
    /// Some entry is frozen (1/m = 0): only then can a pair be frozen-frozen.
    pub any_frozen: bool,
}

/// Scratch of [`block_pairs`]: one block's pairs within rc between the passes, as packed
/// entry indices (i | j << 32) and cell-pair numbers.
#[derive(Default)]
pub struct BlockHits {
    ij: Vec<u64>,
    pair: Vec<u64>,
}

/// Both Lowe-Andersen passes over one block of 2x2x2 cells of at most 8 entries each, in
/// the scalar code's order: for each cell pair (a, b) of `pairs`, the combinations (i in a,
/// j in b; j > i when a == b) with 0 < r^2 < rc2, d = (x_i - x_j) + (s_a - s_b); each is
/// appended in canonical orientation (lower id first) with the code of its shift +-(s_a -
/// s_b) in `values` ([`crate::physics::lowe_andersen::shift_code`]) unless both are frozen
/// (`inv_m` sums to 0).
///
/// Pass 1 tests the combinations (from a table, the cells in registers) and keeps the
/// indices of those within rc; pass 2 runs on those alone (about one in six), by gathers.
///
/// # Safety
/// The CPU must have AVX-512F; every cell at most 8 entries; `e`'s arrays padded; at most
/// 16 cell pairs.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,popcnt")]
pub unsafe fn block_pairs(
    e: &LaEntries,
    cells: &[(usize, usize, [f64; 3]); 8],
    pairs: &[(usize, usize)],
    rc2: f64,
    values: &[[f64; 4]; 3],
    hits: &mut BlockHits,
    out_pairs: &mut Vec<[u32; 2]>,
    out_shifts: &mut Vec<u8>,
) {
    assert!(cells.iter().all(|c| c.1 - c.0 <= 8) && pairs.len() <= 16);
    let top = cells.iter().map(|c| c.1).max().unwrap_or(0);
    assert!(e.xs.iter().all(|a| a.len() >= top + SLACK));
    assert!(e.id.len() >= top + SLACK && e.inv_m.len() >= top + SLACK);
    // At most 16 cell pairs of at most 8 x 8 combinations (whole groups are stored).
    let room = 16 * 64;
    if hits.ij.len() < room + SLACK {
        hits.ij.resize(room + SLACK, 0);
        hits.pair.resize(room + SLACK, 0);
    }
    // Per cell pair p: s_a - s_b, and the codes of it and of its negation (-1.0 * r, as
    // the scalar code writes it), 16 slots each.
    let mut rel = [[0.0f64; 16]; 3];
    let (mut code_pos, mut code_neg) = ([0i64; 16], [NEGATE_SHIFT as i64; 16]);
    // Blocks away from the periodic faces (four in five) shift no cell: every s_a - s_b is
    // then +0, coded 0 (its negation -0 codes as NEGATE_SHIFT), which the arrays already
    // hold. The codes were a fifth of this kernel's time.
    if !cells.iter().all(|c| c.2.iter().all(|s| s.to_bits() == 0)) {
        for (p, &(a, b)) in pairs.iter().enumerate() {
            for c in 0..3 {
                rel[c][p] = cells[a].2[c] - cells[b].2[c];
            }
            let code = shift_code([rel[0][p], rel[1][p], rel[2][p]], values);
            (code_pos[p], code_neg[p]) = (code as i64, (code ^ NEGATE_SHIFT) as i64);
        }
    }
    let (rc2, zero) = (_mm512_set1_pd(rc2), _mm512_setzero_pd());
    // Pass 1: the cut-off test.
    let mut h = 0;
    for (p, &(a, b)) in pairs.iter().enumerate() {
        let (a0, a1, _) = cells[a];
        let (b0, b1, _) = cells[b];
        let (na, nb) = (a1 - a0, b1 - b0);
        let r = [0usize, 1, 2].map(|c| _mm512_set1_pd(rel[c][p]));
        let (ti, tj, count) = if a == b {
            (
                &COMBOS.self_i[na],
                &COMBOS.self_j[na],
                na * na.saturating_sub(1) / 2,
            )
        } else {
            (&COMBOS.cross_i[na][nb], &COMBOS.cross_j[na][nb], na * nb)
        };
        let xa = [0usize, 1, 2].map(|c| _mm512_loadu_pd(e.xs[c].as_ptr().add(a0)));
        let xb = [0usize, 1, 2].map(|c| _mm512_loadu_pd(e.xs[c].as_ptr().add(b0)));
        let (base_a, base_b) = (_mm512_set1_epi64(a0 as i64), _mm512_set1_epi64(b0 as i64));
        let pv = _mm512_set1_epi64(p as i64);
        let mut q = 0;
        while q < count {
            let left = count - q;
            let lanes: u8 = if left >= 8 { 0xff } else { (1u8 << left) - 1 };
            let li = _mm512_cvtepu8_epi64(_mm_loadl_epi64(ti.as_ptr().add(q) as *const __m128i));
            let lj = _mm512_cvtepu8_epi64(_mm_loadl_epi64(tj.as_ptr().add(q) as *const __m128i));
            let d = [0usize, 1, 2].map(|c| {
                let xi = _mm512_permutexvar_pd(li, xa[c]);
                let xj = _mm512_permutexvar_pd(lj, xb[c]);
                _mm512_add_pd(_mm512_sub_pd(xi, xj), r[c])
            });
            let r2 = _mm512_add_pd(
                _mm512_add_pd(_mm512_mul_pd(d[0], d[0]), _mm512_mul_pd(d[1], d[1])),
                _mm512_mul_pd(d[2], d[2]),
            );
            let hit = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(lanes, r2, rc2)
                & _mm512_cmp_pd_mask::<_CMP_GT_OQ>(r2, zero);
            let packed = _mm512_or_si512(
                _mm512_add_epi64(li, base_a),
                _mm512_slli_epi64::<32>(_mm512_add_epi64(lj, base_b)),
            );
            _mm512_storeu_si512(
                hits.ij.as_mut_ptr().add(h) as *mut __m512i,
                _mm512_maskz_compress_epi64(hit, packed),
            );
            _mm512_storeu_si512(hits.pair.as_mut_ptr().add(h) as *mut __m512i, pv);
            h += hit.count_ones() as usize;
            q += 8;
        }
    }
    // Pass 2: orientation by id, frozen pairs out, the shift's code.
    out_pairs.reserve(h + SLACK);
    out_shifts.reserve(h + SLACK);
    let mut w = out_pairs.len();
    assert_eq!(w, out_shifts.len());
    let load16 = |t: &[i64; 16]| {
        (
            _mm512_loadu_si512(t.as_ptr() as *const __m512i),
            _mm512_loadu_si512(t.as_ptr().add(8) as *const __m512i),
        )
    };
    let (pos, neg) = (load16(&code_pos), load16(&code_neg));
    let low = _mm512_set1_epi64(0xffff_ffff);
    let mut g = 0;
    while g < h {
        let left = h - g;
        let lanes: u8 = if left >= 8 { 0xff } else { (1u8 << left) - 1 };
        let packed = _mm512_loadu_si512(hits.ij.as_ptr().add(g) as *const __m512i);
        let pv = _mm512_loadu_si512(hits.pair.as_ptr().add(g) as *const __m512i);
        let (iv, jv) = (
            _mm512_and_si512(packed, low),
            _mm512_srli_epi64::<32>(packed),
        );
        let ids = |at: __m512i| {
            _mm512_cvtepu32_epi64(_mm512_mask_i64gather_epi32::<4>(
                _mm256_setzero_si256(),
                lanes,
                at,
                e.id.as_ptr() as *const i32,
            ))
        };
        let swap = _mm512_cmpgt_epu64_mask(ids(iv), ids(jv));
        let keep = if e.any_frozen {
            let inv_m =
                |at: __m512i| _mm512_mask_i64gather_pd::<8>(zero, lanes, at, e.inv_m.as_ptr());
            let (imi, imj) = (inv_m(iv), inv_m(jv));
            let im = _mm512_add_pd(
                _mm512_mask_blend_pd(swap, imi, imj),
                _mm512_mask_blend_pd(swap, imj, imi),
            );
            lanes & _mm512_cmp_pd_mask::<_CMP_NEQ_UQ>(im, zero)
        } else {
            lanes
        };
        let (lo, hi) = (
            _mm512_mask_blend_epi64(swap, iv, jv),
            _mm512_mask_blend_epi64(swap, jv, iv),
        );
        // [lo, hi] as two u32, lo at the lower address.
        let out = _mm512_or_si512(lo, _mm512_slli_epi64::<32>(hi));
        _mm512_storeu_si512(
            out_pairs.as_mut_ptr().add(w) as *mut __m512i,
            _mm512_maskz_compress_epi64(keep, out),
        );
        let code = _mm512_mask_blend_epi64(
            swap,
            _mm512_permutex2var_epi64(pos.0, pv, pos.1),
            _mm512_permutex2var_epi64(neg.0, pv, neg.1),
        );
        // All 8 stored (the capacity has SLACK); only the kept count.
        _mm_storel_epi64(
            out_shifts.as_mut_ptr().add(w) as *mut __m128i,
            _mm512_cvtepi64_epi8(_mm512_maskz_compress_epi64(keep, code)),
        );
        w += keep.count_ones() as usize;
        g += 8;
    }
    // SAFETY: every slot below w was written above, within the reserved capacity.
    out_pairs.set_len(w);
    out_shifts.set_len(w);
}
