//! AVX-512F kernels of the pair loops, eight list entries (or pairs, or candidates) per
//! instruction: the force pass's stage A, velocity terms and fixed-point conversion, the
//! neighbour-list build's distance tests, and the Lowe-Andersen list build (both passes)
//! and per-step select. Each is bit for bit the scalar code it stands in for (in
//! `pair_loop` and `lowe_andersen`): the same subtractions, products and sums in the same
//! order, then compares, so the output is the same whichever runs. The unit tests there and
//! the `DPD_PAR_SCALAR` integration tests check it.
//!
//! Arrays the kernels read carry [`SLACK`] entries of padding, and masks act on results
//! only: a masked load whose masked-off lanes reach past the data ran 4x slower here.

use crate::domain::SimBox;
#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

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

/// The shortest of `lens` and the lengths of `d`, rounded down to whole groups.
pub(super) fn whole_groups(lens: &[usize], d: [&[f64]; 3], group: usize) -> usize {
    let n = lens
        .iter()
        .chain(&d.map(|c| c.len()))
        .min()
        .copied()
        .unwrap_or(0);
    n / group * group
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
    let lens = [bi.len(), bj.len(), dd.len(), lo.len(), hi.len()];
    let n = whole_groups(&lens, d, 8);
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
    check_cell_rows([nx, ny, nz], nj, len, na, row_end.len());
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

/// The buffer lengths [`cell_rows`] (and its AVX2 twin) rely on.
pub(super) fn check_cell_rows(n: [&[f64]; 3], nj: &[u32], len: usize, na: usize, rows: usize) {
    let padded = len + SLACK;
    assert!(n.iter().all(|b| b.len() >= padded) && nj.len() >= padded);
    assert!(na <= len && rows >= na);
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

/// [`crate::physics::lowe_andersen::min_image_axis`] for 8 lanes.
#[cfg(target_arch = "x86_64")]
struct MinImage {
    l: [__m512d; 3],
    neg_l: [__m512d; 3],
    half: [__m512d; 3],
    neg_half: [__m512d; 3],
}

#[cfg(target_arch = "x86_64")]
impl MinImage {
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn new(length: [f64; 3]) -> Self {
        MinImage {
            l: length.map(|l| _mm512_set1_pd(l)),
            neg_l: length.map(|l| _mm512_set1_pd(-l)),
            half: length.map(|l| _mm512_set1_pd(0.5 * l)),
            neg_half: length.map(|l| _mm512_set1_pd(-(0.5 * l))),
        }
    }

    /// d + s along axis `k`.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn apply(&self, k: usize, d: __m512d) -> __m512d {
        let above = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(d, self.half[k]);
        let below = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(d, self.neg_half[k]);
        let s = _mm512_mask_mov_pd(
            _mm512_mask_mov_pd(_mm512_setzero_pd(), above, self.neg_l[k]),
            below,
            self.l[k],
        );
        _mm512_add_pd(d, s)
    }
}

/// The Lowe-Andersen step's select ([`crate::physics::lowe_andersen::LaWork::select_forces`])
/// on the longest prefix of `list` that is a multiple of 8: per pair [lo, hi], d = x_lo -
/// x_hi per axis plus its minimum-image shift (`min_image_axis`: -L above L/2, +L below
/// -L/2, +0 else), r^2; the pairs with 0 < r^2 < rc2 are appended to `pairs`, and their d
/// and r^2 written to `d` and `r2` from slot 0. Returns the prefix length.
///
/// # Safety
/// The CPU must have AVX-512F; list entries index `xs` (padded) and are below 2^31; `d`
/// and `r2` hold the prefix plus [`SLACK`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,popcnt")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn la_select(
    list: &[[u32; 2]],
    xs: [&[f64]; 3],
    length: [f64; 3],
    rc2: f64,
    pairs: &mut Vec<[u32; 2]>,
    d: [&mut [f64]; 3],
    r2: &mut [f64],
) -> usize {
    let n = list.len() / 8 * 8;
    assert!(d.iter().all(|a| a.len() >= n + SLACK) && r2.len() >= n + SLACK);
    // Whole groups are stored; only the kept count advances.
    pairs.reserve(n + SLACK);
    let (mut w, start) = (pairs.len(), pairs.len());
    let zero = _mm512_setzero_pd();
    let mi = MinImage::new(length);
    let rc2v = _mm512_set1_pd(rc2);
    let [dx, dy, dz] = d;
    let mut k = 0;
    while k < n {
        // Eight [lo, hi] pairs: lo in the low half of each 64-bit lane.
        let pv = _mm512_loadu_si512(list.as_ptr().add(k) as *const __m512i);
        let lo = _mm512_cvtepi64_epi32(pv);
        let hi = _mm512_cvtepi64_epi32(_mm512_srli_epi64::<32>(pv));
        let dv = [0usize, 1, 2].map(|a| {
            let raw = _mm512_sub_pd(
                _mm512_i32gather_pd::<8>(lo, xs[a].as_ptr()),
                _mm512_i32gather_pd::<8>(hi, xs[a].as_ptr()),
            );
            mi.apply(a, raw)
        });
        // (dx^2 + dy^2) + dz^2, the scalar order.
        let r = _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(dv[0], dv[0]), _mm512_mul_pd(dv[1], dv[1])),
            _mm512_mul_pd(dv[2], dv[2]),
        );
        let keep =
            _mm512_cmp_pd_mask::<_CMP_LT_OQ>(r, rc2v) & _mm512_cmp_pd_mask::<_CMP_GT_OQ>(r, zero);
        _mm512_storeu_si512(
            pairs.as_mut_ptr().add(w) as *mut __m512i,
            _mm512_maskz_compress_epi64(keep, pv),
        );
        let o = w - start;
        for (out, v) in [&mut *dx, &mut *dy, &mut *dz, &mut *r2]
            .into_iter()
            .zip([dv[0], dv[1], dv[2], r])
        {
            _mm512_storeu_pd(out.as_mut_ptr().add(o), _mm512_maskz_compress_pd(keep, v));
        }
        w += keep.count_ones() as usize;
        k += 8;
    }
    // SAFETY: every slot below w was written above, within the reserved capacity.
    pairs.set_len(w);
    n
}

/// Pass 1 of the Lowe-Andersen list build for one block
/// ([`crate::physics::lowe_andersen::LaWork::build_list`]): for each cell pair (a, b) of
/// `pairs` in turn, i in a ascending, the j in b (j > i when a == b) whose minimum-image
/// r^2 is below `reach2`, in ascending order, written as (i, j) to `cand_i`, `cand_j` from
/// slot 0; returns their count. The scalar loop's operations, eight j at a time.
///
/// Without `wraps` (no cell of the block on a periodic face) every shift is +0, which
/// changes no r^2 bit, so the shifts are skipped.
///
/// # Safety
/// The CPU must have AVX-512F; `xs` padded by [`SLACK`]; `cand_i` and `cand_j` hold every
/// combination plus 16.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,popcnt")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn la_block_candidates(
    xs: [&[f64]; 3],
    cells: &[(usize, usize); 8],
    pairs: &[(usize, usize); 14],
    length: [f64; 3],
    reach2: f64,
    wraps: bool,
    cand_i: &mut [u32],
    cand_j: &mut [u32],
) -> usize {
    if wraps {
        block_candidates::<true>(xs, cells, pairs, length, reach2, cand_i, cand_j)
    } else {
        block_candidates::<false>(xs, cells, pairs, length, reach2, cand_i, cand_j)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,popcnt")]
#[allow(clippy::too_many_arguments)]
unsafe fn block_candidates<const WRAP: bool>(
    xs: [&[f64]; 3],
    cells: &[(usize, usize); 8],
    pairs: &[(usize, usize); 14],
    length: [f64; 3],
    reach2: f64,
    cand_i: &mut [u32],
    cand_j: &mut [u32],
) -> usize {
    check_block(xs, cells, pairs, cand_i.len().min(cand_j.len()));
    let zero = _mm512_setzero_pd();
    let mi = MinImage::new(length);
    let reach = _mm512_set1_pd(reach2);
    let iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 0, 0, 0, 0, 0, 0, 0, 0);
    let mut m = 0;
    for &(a, b) in pairs {
        let (a0, a1) = cells[a];
        let (b0, b1) = cells[b];
        for i in a0..a1 {
            let xi = [0, 1, 2].map(|k| _mm512_set1_pd(xs[k][i]));
            let iv = _mm256_set1_epi32(i as i32);
            let mut j = if a == b { i + 1 } else { b0 };
            while j < b1 {
                let left = b1 - j;
                let valid: u8 = if left >= 8 { 0xff } else { (1u8 << left) - 1 };
                let mut r2 = zero;
                for k in 0..3 {
                    let mut d = _mm512_sub_pd(xi[k], _mm512_loadu_pd(xs[k].as_ptr().add(j)));
                    if WRAP {
                        d = mi.apply(k, d);
                    }
                    r2 = if k == 0 {
                        _mm512_mul_pd(d, d)
                    } else {
                        _mm512_add_pd(r2, _mm512_mul_pd(d, d))
                    };
                }
                let keep = valid & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(r2, reach);
                let jv = _mm512_add_epi32(_mm512_set1_epi32(j as i32), iota);
                _mm512_storeu_si512(
                    cand_j.as_mut_ptr().add(m) as *mut __m512i,
                    _mm512_maskz_compress_epi32(keep as u16, jv),
                );
                _mm256_storeu_si256(cand_i.as_mut_ptr().add(m) as *mut __m256i, iv);
                m += keep.count_ones() as usize;
                j += 8;
            }
        }
    }
    m
}

/// The lengths the block kernels (and their AVX2 twins) rely on: room for every
/// combination plus 16, and `xs` padded past the block's last entry.
pub(super) fn check_block(
    xs: [&[f64]; 3],
    cells: &[(usize, usize); 8],
    pairs: &[(usize, usize); 14],
    room: usize,
) {
    let need: usize = pairs
        .iter()
        .map(|&(a, b)| (cells[a].1 - cells[a].0) * (cells[b].1 - cells[b].0))
        .sum();
    let top = cells.iter().map(|c| c.1).max().unwrap_or(0);
    assert!(room >= need + 16);
    assert!(xs.iter().all(|a| a.len() >= top + SLACK));
}

/// Pass 2 of the Lowe-Andersen list build on the longest prefix of the candidates that is a
/// multiple of 8: each (i, j) as [lo, hi] with the lower id first, appended to `list` unless
/// both are frozen (1/m sums to 0; tested only when `any_frozen`). Returns the prefix length.
///
/// # Safety
/// The CPU must have AVX-512F; candidates index `id` and `inv_m`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,popcnt")]
pub unsafe fn la_orient(
    cand_i: &[u32],
    cand_j: &[u32],
    id: &[u32],
    inv_m: &[f64],
    any_frozen: bool,
    list: &mut Vec<[u32; 2]>,
) -> usize {
    let n = cand_i.len().min(cand_j.len()) / 8 * 8;
    let top = cand_i[..n]
        .iter()
        .chain(&cand_j[..n])
        .max()
        .map_or(0, |&m| m as usize);
    assert!(n == 0 || (id.len() > top && inv_m.len() > top));
    list.reserve(n + SLACK);
    let mut w = list.len();
    let zero = _mm512_setzero_pd();
    let mut k = 0;
    while k < n {
        let iv = _mm256_loadu_si256(cand_i.as_ptr().add(k) as *const __m256i);
        let jv = _mm256_loadu_si256(cand_j.as_ptr().add(k) as *const __m256i);
        let ids = |at: __m256i| {
            _mm512_cvtepu32_epi64(_mm256_i32gather_epi32::<4>(id.as_ptr() as *const i32, at))
        };
        let swap = _mm512_cmpgt_epu64_mask(ids(iv), ids(jv));
        let (i64v, j64v) = (_mm512_cvtepu32_epi64(iv), _mm512_cvtepu32_epi64(jv));
        let (lo, hi) = (
            _mm512_mask_blend_epi64(swap, i64v, j64v),
            _mm512_mask_blend_epi64(swap, j64v, i64v),
        );
        let keep = if any_frozen {
            let im = _mm512_add_pd(
                _mm512_i32gather_pd::<8>(iv, inv_m.as_ptr()),
                _mm512_i32gather_pd::<8>(jv, inv_m.as_ptr()),
            );
            _mm512_cmp_pd_mask::<_CMP_NEQ_UQ>(im, zero)
        } else {
            0xff
        };
        // [lo, hi] as two u32, lo at the lower address.
        _mm512_storeu_si512(
            list.as_mut_ptr().add(w) as *mut __m512i,
            _mm512_maskz_compress_epi64(keep, _mm512_or_si512(lo, _mm512_slli_epi64::<32>(hi))),
        );
        w += keep.count_ones() as usize;
        k += 8;
    }
    // SAFETY: every slot below w was written above, within the reserved capacity.
    list.set_len(w);
    n
}
