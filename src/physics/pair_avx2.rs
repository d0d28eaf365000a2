//! AVX2 kernels of the pair loops, four list entries (or pairs, or candidates) per
//! instruction: the force pass's stage A, velocity terms and fixed-point conversion, the
//! neighbour-list build's distance tests, and the Lowe-Andersen list build (its two passes
//! in one) and per-step select. They stand in for [`super::pair_simd`]'s AVX-512F kernels
//! on hosts without AVX-512 and follow the same rule: the scalar code's subtractions,
//! products and sums in the same order, then compares, so the output is the same bits
//! whichever runs.
//!
//! AVX2 has no compress instruction: kept lanes move to the front by one lane permutation
//! from a table indexed by the keep mask ([`compact::PERMUTE`] for eight 32-bit lanes,
//! [`compact::PERMUTE_PD`] for four 64-bit ones), and whole registers are stored.

use super::pair_simd::{self, Entries, Geometry, Out, SLACK};
#[cfg(target_arch = "x86_64")]
use crate::compact::{self, store_kept_pairs, store_kept_pd};
#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// The set lanes of the eight u32 at `src` (by the 8-bit `mask`) stored from `dst` on,
/// eight slots written.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn store_kept_u32(dst: *mut u32, src: *const u32, mask: u32) {
    let v = _mm256_loadu_si256(src.cast());
    let perm = _mm256_loadu_si256(compact::PERMUTE[mask as usize].as_ptr().cast());
    _mm256_storeu_si256(dst.cast(), _mm256_permutevar8x32_epi32(v, perm));
}

/// x, y and z of the particles at the four indices at `idx` of an array of `[f64; 3]`:
/// four 4-wide loads (x, y, z and the next particle's x) and a transpose, or gathers when
/// one index is `last`, the array's last (no x[n][0] after it).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn columns(base: *const f64, idx: *const u32, last: __m128i) -> [__m256d; 3] {
    let at = _mm_loadu_si128(idx.cast());
    if _mm_movemask_epi8(_mm_cmpeq_epi32(at, last)) != 0 {
        let at3 = _mm_add_epi32(_mm_slli_epi32::<1>(at), at);
        return [0usize, 1, 2].map(|c| _mm256_i32gather_pd::<8>(base.add(c), at3));
    }
    let row = |q: usize| _mm256_loadu_pd(base.add(3 * *idx.add(q) as usize));
    let (r0, r1, r2, r3) = (row(0), row(1), row(2), row(3));
    // [x0 x1 | z0 z1], [y0 y1 | . .], and the same for particles 2 and 3.
    let (t0, t1) = (_mm256_unpacklo_pd(r0, r1), _mm256_unpackhi_pd(r0, r1));
    let (t2, t3) = (_mm256_unpacklo_pd(r2, r3), _mm256_unpackhi_pd(r2, r3));
    [
        _mm256_permute2f128_pd::<0x20>(t0, t2),
        _mm256_permute2f128_pd::<0x20>(t1, t3),
        _mm256_permute2f128_pd::<0x31>(t0, t2),
    ]
}

/// x, y and z of the particles at the four indices at `idx` of an array of `[f64; 3]`, by
/// twelve scalar loads: for stage A's j side 6 % faster than [`columns`]' four rows and a
/// transpose on the AVX2 host measured (AMD Zen 3, paired runs of the DPD bench), and no
/// faster for the velocity terms.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn columns_scalar(base: *const f64, idx: *const u32) -> [__m256d; 3] {
    let p = [0usize, 1, 2, 3].map(|q| base.add(3 * *idx.add(q) as usize));
    [0usize, 1, 2].map(|c| _mm256_setr_pd(*p[0].add(c), *p[1].add(c), *p[2].add(c), *p[3].add(c)))
}

/// x of the four row owners at `idx` when every one is the first or the last of them (four
/// list entries span at most two rows, the usual case): two broadcasts and a blend.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn owners(base: *const f64, idx: *const u32) -> Option<[__m256d; 3]> {
    let (a, b) = (*idx, *idx.add(3));
    let at = _mm_loadu_si128(idx.cast());
    let on_a = _mm_cmpeq_epi32(at, _mm_set1_epi32(a as i32));
    let on_b = _mm_cmpeq_epi32(at, _mm_set1_epi32(b as i32));
    if _mm_movemask_ps(_mm_castsi128_ps(_mm_or_si128(on_a, on_b))) != 0xf {
        return None;
    }
    let pick_a = _mm256_castsi256_pd(_mm256_cvtepi32_epi64(on_a));
    let (pa, pb) = (base.add(3 * a as usize), base.add(3 * b as usize));
    Some([0usize, 1, 2].map(|c| {
        _mm256_blendv_pd(
            _mm256_set1_pd(*pb.add(c)),
            _mm256_set1_pd(*pa.add(c)),
            pick_a,
        )
    }))
}

/// Stage A over list entries `k..end` while the batch has room for a group of 8 more:
/// appends the pairs with |d|^2 < rc2, in list order; [`super::pair_simd::fill`] on AVX2.
/// Returns the next entry and the new fill.
///
/// # Safety
/// The CPU must have AVX2; every list index must be below `x.len()` < 2^31 / 3; the `out`
/// arrays must be at least `cap` long.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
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
    let rc2 = _mm256_set1_pd(g.rc2);
    let half = g.bx.half().map(|h| _mm256_set1_pd(h));
    let neg_half = g.bx.half().map(|h| _mm256_set1_pd(-h));
    let length = g.bx.length.map(|l| _mm256_set1_pd(l));
    let last = _mm_set1_epi32(x.len() as i32 - 1);
    while k < end && m + 8 <= cap {
        let left = end - k;
        let lanes: u32 = if left >= 8 { 0xff } else { (1 << left) - 1 };
        let (ip, jp) = (e.i.as_ptr().add(k), e.j.as_ptr().add(k));
        let (start, mut kept) = (m, 0u32);
        for h in 0..2 {
            let (ih, jh) = (ip.add(4 * h), jp.add(4 * h));
            let xi = match owners(base, ih) {
                Some(xi) => xi,
                None => columns(base, ih, last),
            };
            let xj = columns_scalar(base, jh);
            // min_image: (d - [d > L/2] L) + [d < -L/2] L.
            let d = [0usize, 1, 2].map(|c| {
                let d = _mm256_sub_pd(xi[c], xj[c]);
                let up = _mm256_cmp_pd::<_CMP_GT_OQ>(d, half[c]);
                let down = _mm256_cmp_pd::<_CMP_LT_OQ>(d, neg_half[c]);
                _mm256_add_pd(
                    _mm256_sub_pd(d, _mm256_and_pd(up, length[c])),
                    _mm256_and_pd(down, length[c]),
                )
            });
            let r2 = _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(d[0], d[0]), _mm256_mul_pd(d[1], d[1])),
                _mm256_mul_pd(d[2], d[2]),
            );
            let hit = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(r2, rc2)) as u32
                & (lanes >> (4 * h))
                & 0xf;
            for (o, v) in [&mut *out.dx, &mut *out.dy, &mut *out.dz, &mut *out.r2]
                .into_iter()
                .zip([d[0], d[1], d[2], r2])
            {
                store_kept_pd(o.as_mut_ptr().add(m), v, hit);
            }
            m += hit.count_ones() as usize;
            kept |= hit << (4 * h);
        }
        store_kept_u32(out.i.as_mut_ptr().add(start), ip, kept);
        store_kept_u32(out.j.as_mut_ptr().add(start), jp, kept);
        k += 8;
    }
    (k.min(end), m)
}

/// The velocity terms of batched pairs, [`super::pair_simd::velocity_terms`] on AVX2:
/// `dd = d . (v~_i - v~_j)` and the ids ordered (`lo`, `hi`), for the longest prefix of whole
/// groups of eight; returns its length (the caller does the rest).
///
/// # Safety
/// The CPU must have AVX2; every `bi`/`bj` must be below `vt.len()` and `id.len()`, and
/// those below 2^31 / 3.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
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
    let n = pair_simd::whole_groups(&lens, d, 8);
    let base = vt.as_ptr() as *const f64;
    let last = _mm_set1_epi32(vt.len() as i32 - 1);
    let ids = id.as_ptr() as *const i32;
    let mut k = 0;
    while k < n {
        for h in [0, 4] {
            let (ip, jp) = (bi.as_ptr().add(k + h), bj.as_ptr().add(k + h));
            let (vi, vj) = (columns(base, ip, last), columns(base, jp, last));
            let dv = [0usize, 1, 2].map(|c| _mm256_sub_pd(vi[c], vj[c]));
            let dc = [0usize, 1, 2].map(|c| _mm256_loadu_pd(d[c].as_ptr().add(k + h)));
            let s = _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(dc[0], dv[0]), _mm256_mul_pd(dc[1], dv[1])),
                _mm256_mul_pd(dc[2], dv[2]),
            );
            _mm256_storeu_pd(dd.as_mut_ptr().add(k + h), s);
        }
        // Scalar loads: faster than gathers on the AVX2 hosts measured (AMD Zen 3).
        let at = |b: &[u32], q: usize| *ids.add(*b.get_unchecked(k + q) as usize);
        let idi = _mm256_setr_epi32(
            at(bi, 0),
            at(bi, 1),
            at(bi, 2),
            at(bi, 3),
            at(bi, 4),
            at(bi, 5),
            at(bi, 6),
            at(bi, 7),
        );
        let idj = _mm256_setr_epi32(
            at(bj, 0),
            at(bj, 1),
            at(bj, 2),
            at(bj, 3),
            at(bj, 4),
            at(bj, 5),
            at(bj, 6),
            at(bj, 7),
        );
        _mm256_storeu_si256(lo.as_mut_ptr().add(k).cast(), _mm256_min_epu32(idi, idj));
        _mm256_storeu_si256(hi.as_mut_ptr().add(k).cast(), _mm256_max_epu32(idi, idj));
        k += 8;
    }
    n
}

/// [`super::pair_simd::fixed_forces`] on AVX2: `q = round(s d 2^32)` per component for the
/// longest prefix of whole groups of four whose components are all below `limit` in
/// magnitude; returns its length.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub unsafe fn fixed_forces(
    s: &[f64],
    d: [&[f64]; 3],
    q: [&mut [i64]; 3],
    scale: f64,
    magic: f64,
    limit: f64,
) -> usize {
    let n = s.len().min(d[0].len()).min(d[1].len()).min(d[2].len());
    let n = n.min(q[0].len()).min(q[1].len()).min(q[2].len()) / 4 * 4;
    let (scale, magic_f) = (_mm256_set1_pd(scale), _mm256_set1_pd(magic));
    let magic_i = _mm256_set1_epi64x(magic.to_bits() as i64);
    let limit = _mm256_set1_pd(limit);
    let sign = _mm256_set1_pd(-0.0);
    let mut k = 0;
    while k < n {
        let sv = _mm256_loadu_pd(s.as_ptr().add(k));
        let f = [0usize, 1, 2].map(|c| _mm256_mul_pd(sv, _mm256_loadu_pd(d[c].as_ptr().add(k))));
        // |f| < limit on every lane (false for NaN).
        let ok = f.iter().fold(0xf, |m, &v| {
            let below = _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_andnot_pd(sign, v), limit);
            m & _mm256_movemask_pd(below)
        });
        if ok != 0xf {
            break;
        }
        for c in 0..3 {
            let t = _mm256_add_pd(_mm256_mul_pd(f[c], scale), magic_f);
            _mm256_storeu_si256(
                q[c].as_mut_ptr().add(k).cast(),
                _mm256_sub_epi64(_mm256_castpd_si256(t), magic_i),
            );
        }
        k += 4;
    }
    k
}

/// One cell of the neighbour-list build, [`super::pair_simd::cell_rows`] on AVX2 (the same
/// buffers, padding and result).
///
/// # Safety
/// The CPU must have AVX2; the four buffers must have the same length, at least na.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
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
    pair_simd::check_cell_rows([nx, ny, nz], nj, len, na, row_end.len());
    // Whole groups of 8 are stored: room for every candidate plus one group.
    out.reserve(na * len + 16);
    let dst = out.as_mut_ptr();
    let mut w = out.len();
    let bound = _mm256_set1_pd(bound);
    for ia in 0..na {
        let (xi, yi, zi) = (
            _mm256_set1_pd(nx[ia]),
            _mm256_set1_pd(ny[ia]),
            _mm256_set1_pd(nz[ia]),
        );
        let mut k = if own_pairs { ia + 1 } else { na };
        while k < len {
            let left = len - k;
            let lanes: u32 = if left >= 8 { 0xff } else { (1 << left) - 1 };
            let mut hit = 0;
            for h in [0, 4] {
                let load = |b: &[f64]| _mm256_loadu_pd(b.as_ptr().add(k + h));
                let (dx, dy, dz) = (
                    _mm256_sub_pd(xi, load(nx)),
                    _mm256_sub_pd(yi, load(ny)),
                    _mm256_sub_pd(zi, load(nz)),
                );
                let r2 = _mm256_add_pd(
                    _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
                    _mm256_mul_pd(dz, dz),
                );
                hit |= (_mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(r2, bound)) as u32) << h;
            }
            hit &= lanes;
            store_kept_u32(dst.add(w), nj.as_ptr().add(k), hit);
            w += hit.count_ones() as usize;
            k += 8;
        }
        row_end[ia] = w as u32;
    }
    // SAFETY: slots below w were written above (capacity reserved), each a u32.
    out.set_len(w);
}

/// Four lanes of [`crate::physics::lowe_andersen::min_image_axis`]: d + s with s = -L above
/// L/2, +L below -L/2, +0 else.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn min_image_axis(d: __m256d, l: f64) -> __m256d {
    let half = _mm256_set1_pd(0.5 * l);
    let above = _mm256_cmp_pd::<_CMP_GT_OQ>(d, half);
    let below = _mm256_cmp_pd::<_CMP_LT_OQ>(d, _mm256_set1_pd(-(0.5 * l)));
    let s = _mm256_or_pd(
        _mm256_and_pd(above, _mm256_set1_pd(-l)),
        _mm256_and_pd(below, _mm256_set1_pd(l)),
    );
    _mm256_add_pd(d, s)
}

/// [`super::pair_simd::la_select`] on AVX2, four pairs at a time: per pair [lo, hi] the
/// minimum-image d and r^2; those with 0 < r^2 < rc2 appended to `pairs`, their d and r^2
/// written to `d` and `r2` from slot 0. Returns the prefix of `list` done (a multiple of 4).
///
/// # Safety
/// The CPU must have AVX2; list entries index `xs` and are below 2^31; `d` and `r2` hold
/// the prefix plus [`SLACK`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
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
    let n = list.len() / 4 * 4;
    assert!(d.iter().all(|a| a.len() >= n + SLACK) && r2.len() >= n + SLACK);
    pairs.reserve(n + SLACK);
    let (mut w, start) = (pairs.len(), pairs.len());
    let rc2v = _mm256_set1_pd(rc2);
    let zero = _mm256_setzero_pd();
    let [dx, dy, dz] = d;
    let mut k = 0;
    while k < n {
        let pv = _mm256_loadu_si256(list.as_ptr().add(k).cast());
        let p = list.as_ptr().add(k);
        let (lo, hi) = (
            [0, 1, 2, 3].map(|q| (*p.add(q))[0]),
            [0, 1, 2, 3].map(|q| (*p.add(q))[1]),
        );
        let dv = [0usize, 1, 2].map(|a| {
            // Scalar loads: faster than gathers, and than rows of [x, y, z] and a
            // transpose, on the AVX2 host measured (AMD Zen 3).
            let x = xs[a].as_ptr();
            let four = |e: [u32; 4]| {
                let at = |q: usize| *x.add(e[q] as usize);
                _mm256_setr_pd(at(0), at(1), at(2), at(3))
            };
            min_image_axis(_mm256_sub_pd(four(lo), four(hi)), length[a])
        });
        // (dx^2 + dy^2) + dz^2, the scalar order.
        let r = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(dv[0], dv[0]), _mm256_mul_pd(dv[1], dv[1])),
            _mm256_mul_pd(dv[2], dv[2]),
        );
        let keep = _mm256_movemask_pd(_mm256_and_pd(
            _mm256_cmp_pd::<_CMP_LT_OQ>(r, rc2v),
            _mm256_cmp_pd::<_CMP_GT_OQ>(r, zero),
        )) as u32;
        store_kept_pd(
            pairs.as_mut_ptr().add(w).cast(),
            _mm256_castsi256_pd(pv),
            keep,
        );
        let o = w - start;
        for (out, v) in [&mut *dx, &mut *dy, &mut *dz, &mut *r2]
            .into_iter()
            .zip([dv[0], dv[1], dv[2], r])
        {
            store_kept_pd(out.as_mut_ptr().add(o), v, keep);
        }
        w += keep.count_ones() as usize;
        k += 4;
    }
    // SAFETY: every slot below w was written above, within the reserved capacity.
    pairs.set_len(w);
    n
}

/// The Lowe-Andersen list build of one block on AVX2 in one pass, four candidates at a
/// time: the pairs within reach ([`super::pair_simd::la_block_candidates`]' test), each as
/// [lo, hi] with the lower id first and frozen-frozen pairs dropped
/// ([`super::pair_simd::la_orient`]'s rule), appended to `list` in the two passes' order. A
/// row's id and 1/m are broadcast and its candidates' read four in a row, where the second
/// pass gathered both for every candidate.
///
/// # Safety
/// The CPU must have AVX2; `xs`, `id` and `inv_m` padded by [`SLACK`] past the block's
/// entries, which are below 2^31.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn la_block_list(
    xs: [&[f64]; 3],
    id: &[u32],
    inv_m: &[f64],
    any_frozen: bool,
    cells: &[(usize, usize); 8],
    pairs: &[(usize, usize); 14],
    length: [f64; 3],
    reach2: f64,
    wraps: bool,
    list: &mut Vec<[u32; 2]>,
) {
    let at = (xs, id, inv_m);
    match (wraps, any_frozen) {
        (true, true) => block_list::<true, true>(at, cells, pairs, length, reach2, list),
        (true, false) => block_list::<true, false>(at, cells, pairs, length, reach2, list),
        (false, true) => block_list::<false, true>(at, cells, pairs, length, reach2, list),
        (false, false) => block_list::<false, false>(at, cells, pairs, length, reach2, list),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
unsafe fn block_list<const WRAP: bool, const FROZEN: bool>(
    (xs, id, inv_m): ([&[f64]; 3], &[u32], &[f64]),
    cells: &[(usize, usize); 8],
    pairs: &[(usize, usize); 14],
    length: [f64; 3],
    reach2: f64,
    list: &mut Vec<[u32; 2]>,
) {
    let need: usize = pairs
        .iter()
        .map(|&(a, b)| (cells[a].1 - cells[a].0) * (cells[b].1 - cells[b].0))
        .sum();
    let top = cells.iter().map(|c| c.1).max().unwrap_or(0);
    assert!(xs.iter().all(|a| a.len() >= top + SLACK));
    assert!(id.len() >= top + SLACK && inv_m.len() >= top + SLACK && top < 1 << 31);
    list.reserve(need + SLACK);
    let mut w = list.len();
    let reach = _mm256_set1_pd(reach2);
    let zero = _mm256_setzero_pd();
    let iota = _mm256_setr_epi64x(0, 1, 2, 3);
    // Unsigned order by signed compares: both sides offset by 2^31.
    let flip = _mm_set1_epi32(i32::MIN);
    for &(a, b) in pairs {
        let (a0, a1) = cells[a];
        let (b0, b1) = cells[b];
        for i in a0..a1 {
            let xi = [0, 1, 2].map(|k| _mm256_set1_pd(xs[k][i]));
            let id_i = _mm_set1_epi32((id[i] ^ 1 << 31) as i32);
            let im_i = _mm256_set1_pd(inv_m[i]);
            let iv = _mm256_set1_epi64x(i as i64);
            let mut j = if a == b { i + 1 } else { b0 };
            while j < b1 {
                let left = b1 - j;
                let valid: u32 = if left >= 4 { 0xf } else { (1 << left) - 1 };
                let mut r2 = _mm256_setzero_pd();
                for k in 0..3 {
                    let mut d = _mm256_sub_pd(xi[k], _mm256_loadu_pd(xs[k].as_ptr().add(j)));
                    if WRAP {
                        d = min_image_axis(d, length[k]);
                    }
                    r2 = if k == 0 {
                        _mm256_mul_pd(d, d)
                    } else {
                        _mm256_add_pd(r2, _mm256_mul_pd(d, d))
                    };
                }
                let hit = _mm256_cmp_pd::<_CMP_LT_OQ>(r2, reach);
                let mut keep = _mm256_movemask_pd(hit) as u32 & valid;
                if FROZEN {
                    let im = _mm256_add_pd(im_i, _mm256_loadu_pd(inv_m.as_ptr().add(j)));
                    keep &= _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_NEQ_UQ>(im, zero)) as u32;
                }
                let idj = _mm_xor_si128(_mm_loadu_si128(id.as_ptr().add(j).cast()), flip);
                let swap = _mm256_castsi256_pd(_mm256_cvtepi32_epi64(_mm_cmpgt_epi32(id_i, idj)));
                let jv = _mm256_castsi256_pd(_mm256_add_epi64(_mm256_set1_epi64x(j as i64), iota));
                let ivd = _mm256_castsi256_pd(iv);
                let (lo, hi) = (
                    _mm256_castpd_si256(_mm256_blendv_pd(ivd, jv, swap)),
                    _mm256_castpd_si256(_mm256_blendv_pd(jv, ivd, swap)),
                );
                store_kept_pairs(list.as_mut_ptr().add(w), lo, hi, keep);
                w += keep.count_ones() as usize;
                j += 4;
            }
        }
    }
    // SAFETY: every slot below w was written above, within the reserved capacity.
    list.set_len(w);
}
