//! Philox4x32-10 for many counters at once, with AVX-512F (8 lanes) or AVX2 (4 lanes), bit
//! for bit the scalar [`super::philox4x32_10`] (integer arithmetic only, so there is nothing
//! to round differently).
//!
//! Each 64-bit lane holds one counter word in its low half. The even-lane 32x32 -> 64
//! multiply (`vpmuludq`) then gives both halves of a Philox product at once: lo is the low
//! half of the lane, hi the lane shifted right by 32. The high halves of the other words
//! carry garbage that no later step reads.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

use super::{PHILOX_M0, PHILOX_M1, PHILOX_W0, PHILOX_W1};

/// The vector unit a batch may use ([`crate::cpu::vector`], a cached load).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    Scalar,
    Avx2,
    Avx512,
}

pub fn detect() -> Level {
    let v = crate::cpu::vector();
    if v.avx512 {
        Level::Avx512
    } else if v.avx2 {
        Level::Avx2
    } else {
        Level::Scalar
    }
}

/// The ten round keys: key + r (W0, W1), r = 0..9.
fn round_keys(key: [u32; 2]) -> [[u32; 2]; 10] {
    let mut k = [key; 10];
    for r in 1..10 {
        k[r] = [
            k[r - 1][0].wrapping_add(PHILOX_W0),
            k[r - 1][1].wrapping_add(PHILOX_W1),
        ];
    }
    k
}

/// Runs Philox on counters (lo[k], hi[k], c2, c3) for the longest prefix the vector unit
/// covers in whole lanes, calling `emit(k, words)` for each; returns the prefix length (the
/// caller does the rest with the scalar generator).
#[inline(always)]
pub fn philox_prefix<F: FnMut(usize, [u32; 4])>(
    level: Level,
    key: [u32; 2],
    c2: u32,
    c3: u32,
    lo: &[u32],
    hi: &[u32],
    emit: F,
) -> usize {
    let n = lo.len().min(hi.len());
    let keys = round_keys(key);
    match level {
        // SAFETY: the level was detected at run time, so the CPU has these features.
        #[cfg(target_arch = "x86_64")]
        Level::Avx512 => unsafe { run512(&keys, c2, c3, &lo[..n], &hi[..n], emit) },
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 => unsafe { run256(&keys, c2, c3, &lo[..n], &hi[..n], emit) },
        _ => 0,
    }
}

/// One vector kernel per instruction set: `$lanes` counters per vector, the load widening
/// `$lanes` u32 to u64, and the lane-wise multiply, shift, xor, broadcast and store. `$rounds`
/// is the ten rounds on one vector of counters and `$counters` loads one, for kernels that
/// keep the words in registers.
macro_rules! philox_kernel {
    ($name:ident, $rounds:ident, $counters:ident, $vec:ty, $feature:literal, $lanes:literal,
     $load:expr, $mul:ident, $srli:ident, $xor:ident, $set1:ident, $store:ident) => {
        /// Counters (lo[k..], hi[k..], c2, c3) of one vector, a word in each lane's low half.
        ///
        /// # Safety
        /// The CPU must have the feature, and `k + $lanes` must be within both slices.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        #[inline]
        unsafe fn $counters(lo: &[u32], hi: &[u32], k: usize, [c2, c3]: [u32; 2]) -> [$vec; 4] {
            [
                $load(lo.as_ptr().add(k)),
                $load(hi.as_ptr().add(k)),
                $set1(c2 as i64),
                $set1(c3 as i64),
            ]
        }

        /// The ten rounds on counters (x0, x1, c2, c3), lanes of 64 bits with each word in
        /// the low half.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        #[inline]
        unsafe fn $rounds(keys: &[[u32; 2]; 10], mut x: [$vec; 4]) -> [$vec; 4] {
            let (m0, m1) = ($set1(PHILOX_M0 as i64), $set1(PHILOX_M1 as i64));
            for &[k0, k1] in keys {
                let p0 = $mul(m0, x[0]);
                let p1 = $mul(m1, x[2]);
                x = [
                    $xor($xor($srli::<32>(p1), x[1]), $set1(k0 as i64)),
                    p1,
                    $xor($xor($srli::<32>(p0), x[3]), $set1(k1 as i64)),
                    p0,
                ];
            }
            x
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        unsafe fn $name<F: FnMut(usize, [u32; 4])>(
            keys: &[[u32; 2]; 10],
            c2: u32,
            c3: u32,
            lo: &[u32],
            hi: &[u32],
            mut emit: F,
        ) -> usize {
            const L: usize = $lanes;
            let mut k = 0;
            while k + L <= lo.len() {
                // SAFETY: k + L <= len, so both loads of L words stay inside the slices.
                let x = $rounds(keys, $counters(lo, hi, k, [c2, c3]));
                let mut w = [[0u64; L]; 4];
                for (q, x) in x.into_iter().enumerate() {
                    $store(w[q].as_mut_ptr().cast(), x);
                }
                for l in 0..L {
                    let lane = [w[0][l], w[1][l], w[2][l], w[3][l]];
                    emit(k + l, lane.map(|v| v as u32));
                }
                k += L;
            }
            k
        }
    };
}

philox_kernel!(
    run512,
    rounds512,
    counters512,
    __m512i,
    "avx512f",
    8,
    |p: *const u32| _mm512_cvtepu32_epi64(_mm256_loadu_si256(p.cast())),
    _mm512_mul_epu32,
    _mm512_srli_epi64,
    _mm512_xor_si512,
    _mm512_set1_epi64,
    _mm512_storeu_si512
);
philox_kernel!(
    run256,
    rounds256,
    counters256,
    __m256i,
    "avx2",
    4,
    |p: *const u32| _mm256_cvtepu32_epi64(_mm_loadu_si128(p.cast())),
    _mm256_mul_epu32,
    _mm256_srli_epi64,
    _mm256_xor_si256,
    _mm256_set1_epi64x,
    _mm256_storeu_si256
);

/// The Lowe-Andersen acceptance on the longest prefix of whole groups of 8 the vector unit
/// covers (AVX2 only, else 0): Philox on counters (lo[k], hi[k], c2, c3); where word 2 is
/// below `threshold`, `base + k` is appended to `accepted` and words 0 and 1 to `words`, in
/// the order of k. Returns the prefix length. The words never leave the registers but for
/// the accepted pairs (Gamma dt of them), and two groups of 4 go through the rounds at once,
/// so one's multiplies fill the other's latency.
#[allow(clippy::too_many_arguments)]
pub fn accept_prefix(
    level: Level,
    key: [u32; 2],
    tail: [u32; 2],
    lo: &[u32],
    hi: &[u32],
    threshold: u64,
    base: u32,
    accepted: &mut Vec<u32>,
    words: &mut Vec<[u32; 2]>,
) -> usize {
    let n = lo.len().min(hi.len());
    assert!(base as usize + n <= u32::MAX as usize);
    match level {
        // SAFETY: the level was detected at run time, so the CPU has AVX2.
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 => unsafe {
            let counters = (&lo[..n], &hi[..n], tail);
            accept256(&round_keys(key), counters, threshold, base, accepted, words)
        },
        _ => 0,
    }
}

/// [`rounds256`] on two vectors of counters, interleaved.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn rounds256x2(keys: &[[u32; 2]; 10], mut x: [[__m256i; 4]; 2]) -> [[__m256i; 4]; 2] {
    let (m0, m1) = (
        _mm256_set1_epi64x(PHILOX_M0 as i64),
        _mm256_set1_epi64x(PHILOX_M1 as i64),
    );
    for &[k0, k1] in keys {
        let (k0, k1) = (_mm256_set1_epi64x(k0 as i64), _mm256_set1_epi64x(k1 as i64));
        for x in x.iter_mut() {
            let p0 = _mm256_mul_epu32(m0, x[0]);
            let p1 = _mm256_mul_epu32(m1, x[2]);
            *x = [
                _mm256_xor_si256(_mm256_xor_si256(_mm256_srli_epi64::<32>(p1), x[1]), k0),
                p1,
                _mm256_xor_si256(_mm256_xor_si256(_mm256_srli_epi64::<32>(p0), x[3]), k1),
                p0,
            ];
        }
    }
    x
}

/// Philox words of counters k..k + 8 as two groups of 4 (lanes of 64 bits, each word in the
/// low half), through the rounds at once.
///
/// # Safety
/// The CPU must have AVX2, and `k + 8` must be within both slices.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn eight256(
    keys: &[[u32; 2]; 10],
    (lo, hi, tail): (&[u32], &[u32], [u32; 2]),
    k: usize,
) -> [[__m256i; 4]; 2] {
    let groups = [
        counters256(lo, hi, k, tail),
        counters256(lo, hi, k + 4, tail),
    ];
    rounds256x2(keys, groups)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
unsafe fn accept256(
    keys: &[[u32; 2]; 10],
    (lo, hi, tail): (&[u32], &[u32], [u32; 2]),
    threshold: u64,
    base: u32,
    accepted: &mut Vec<u32>,
    words: &mut Vec<[u32; 2]>,
) -> usize {
    use crate::compact::{store_kept_pairs, PERMUTE};
    let n = lo.len().min(hi.len()) / 8 * 8;
    let mut m = accepted.len();
    assert_eq!(m, words.len());
    accepted.reserve(n + 8);
    words.reserve(n + 8);
    // Word 2 < 2^32, so a threshold above it accepts all, as 2^32 does.
    let limit = _mm256_set1_epi64x(threshold.min(1 << 32) as i64);
    let low = _mm256_set1_epi64x(0xffff_ffff);
    let iota = _mm256_setr_epi32(0, 1, 2, 3, 0, 0, 0, 0);
    let mut k = 0;
    while k < n {
        // SAFETY: k + 8 <= n, within both slices.
        let x = eight256(keys, (lo, hi, tail), k);
        for (g, x) in x.into_iter().enumerate() {
            let w2 = _mm256_and_si256(x[2], low);
            let hit = _mm256_cmpgt_epi64(limit, w2);
            let keep = _mm256_movemask_pd(_mm256_castsi256_pd(hit)) as u32;
            let at = _mm256_add_epi32(_mm256_set1_epi32((base as usize + k + 4 * g) as i32), iota);
            let perm = _mm256_loadu_si256(PERMUTE[keep as usize].as_ptr().cast());
            _mm256_storeu_si256(
                accepted.as_mut_ptr().add(m).cast(),
                _mm256_permutevar8x32_epi32(at, perm),
            );
            let w0 = _mm256_and_si256(x[0], low);
            store_kept_pairs(words.as_mut_ptr().add(m), w0, x[1], keep);
            m += keep.count_ones() as usize;
        }
        k += 8;
    }
    // SAFETY: every slot below m was written above, within the reserved capacity.
    accepted.set_len(m);
    words.set_len(m);
    n
}

/// Word 0 of Philox on counters (lo[k], hi[k], c2, c3), mapped to
/// `scale * ((w0 + 0.5) 2^-31 - 1)` ([`super::u32_to_symmetric`], then the scale) and written
/// to `out`, for the longest prefix the vector unit covers; returns its length. The mapping
/// runs in the vector registers too, with the scalar operations in their order, so the bits
/// are the scalar ones; on AVX2 two groups of 4 go through the rounds at once.
pub fn symmetric_prefix(
    level: Level,
    key: [u32; 2],
    [c2, c3]: [u32; 2],
    lo: &[u32],
    hi: &[u32],
    scale: f64,
    out: &mut [f64],
) -> usize {
    let n = lo.len().min(hi.len()).min(out.len());
    match level {
        // SAFETY: the level was detected at run time, so the CPU has AVX-512F.
        #[cfg(target_arch = "x86_64")]
        Level::Avx512 => unsafe {
            let counters = (&lo[..n], &hi[..n], [c2, c3]);
            symmetric512(&round_keys(key), counters, scale, &mut out[..n])
        },
        // SAFETY: the level was detected at run time, so the CPU has AVX2.
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 => unsafe {
            let counters = (&lo[..n], &hi[..n], [c2, c3]);
            symmetric256(&round_keys(key), counters, scale, &mut out[..n])
        },
        _ => philox_prefix(level, key, c2, c3, &lo[..n], &hi[..n], |k, w| {
            out[k] = scale * super::u32_to_symmetric(w[0]);
        }),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn symmetric512(
    keys: &[[u32; 2]; 10],
    (lo, hi, [c2, c3]): (&[u32], &[u32], [u32; 2]),
    scale: f64,
    out: &mut [f64],
) -> usize {
    let (half, step, one) = (
        _mm512_set1_pd(0.5),
        _mm512_set1_pd(super::TWO_POW_M31),
        _mm512_set1_pd(1.0),
    );
    let scale = _mm512_set1_pd(scale);
    let mut k = 0;
    while k + 8 <= out.len() {
        // SAFETY: k + 8 <= len of all three slices.
        let x = rounds512(keys, counters512(lo, hi, k, [c2, c3]));
        let w0 = _mm512_cvtepu32_pd(_mm512_cvtepi64_epi32(x[0]));
        let u = _mm512_sub_pd(_mm512_mul_pd(_mm512_add_pd(w0, half), step), one);
        _mm512_storeu_pd(out.as_mut_ptr().add(k), _mm512_mul_pd(scale, u));
        k += 8;
    }
    k
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn symmetric256(
    keys: &[[u32; 2]; 10],
    (lo, hi, tail): (&[u32], &[u32], [u32; 2]),
    scale: f64,
    out: &mut [f64],
) -> usize {
    let (half, step, one) = (
        _mm256_set1_pd(0.5),
        _mm256_set1_pd(super::TWO_POW_M31),
        _mm256_set1_pd(1.0),
    );
    let scale = _mm256_set1_pd(scale);
    // Word 0 of each 64-bit lane to four i32, then to f64 exactly: offset by 2^31 for the
    // signed conversion, which AVX2 has, and back.
    let evens = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
    let (flip, offset) = (_mm_set1_epi32(i32::MIN), _mm256_set1_pd(2_147_483_648.0));
    let n = out.len().min(lo.len()).min(hi.len()) / 8 * 8;
    let mut k = 0;
    while k < n {
        // SAFETY: k + 8 <= n, within all three slices.
        let x = eight256(keys, (lo, hi, tail), k);
        for (g, x) in x.into_iter().enumerate() {
            let w0 = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(x[0], evens));
            let w0 = _mm256_add_pd(_mm256_cvtepi32_pd(_mm_xor_si128(w0, flip)), offset);
            let u = _mm256_sub_pd(_mm256_mul_pd(_mm256_add_pd(w0, half), step), one);
            _mm256_storeu_pd(out.as_mut_ptr().add(k + 4 * g), _mm256_mul_pd(scale, u));
        }
        k += 8;
    }
    k
}

#[cfg(test)]
mod tests {
    use super::super::philox4x32_10;
    use super::*;

    /// The acceptance kernel keeps the pairs a filter of the scalar words keeps, with their
    /// words 0 and 1, in order, at thresholds from none to all accepted.
    #[test]
    fn acceptance_keeps_what_a_filter_of_the_words_keeps() {
        let key = [0x1234_5678, 0x9abc_def0];
        let n = 1003;
        let lo: Vec<u32> = (0..n as u32).map(|k| k.wrapping_mul(40_503)).collect();
        let hi: Vec<u32> = lo.iter().map(|&a| a.rotate_left(7) ^ 0x5555).collect();
        let tail = [77, 0x0001_0002];
        let v = crate::cpu::vector();
        let what = if v.avx2 {
            concat!(
                "AVX2 against a filter of the scalar words (no AVX-512F kernel: ",
                "that host runs the 8-lane Philox and the filter)"
            )
            .to_string()
        } else {
            format!("skipped: no AVX2 (best here {})", crate::cpu::host_best())
        };
        crate::cpu::report_test_path("rng::simd::acceptance_keeps_what_a_filter_keeps", &what);
        let rng = super::super::PairRng::new(u64::from(key[0]) | u64::from(key[1]) << 32);
        for threshold in [0, 429_496_730, 1 << 31, 1 << 32, (1 << 32) + 5] {
            let base = 5000;
            let want: Vec<(u32, [u32; 2])> = (0..n)
                .map(|k| (k, philox4x32_10([lo[k], hi[k], tail[0], tail[1]], key)))
                .filter(|(_, w)| (w[2] as u64) < threshold)
                .map(|(k, w)| (base + k as u32, [w[0], w[1]]))
                .collect();
            if v.avx2 {
                let (mut acc, mut words) = (vec![1, 2], vec![[3, 4], [5, 6]]);
                let done = accept_prefix(
                    Level::Avx2,
                    key,
                    tail,
                    &lo,
                    &hi,
                    threshold,
                    base,
                    &mut acc,
                    &mut words,
                );
                assert_eq!(done, n / 8 * 8);
                let got: Vec<(u32, [u32; 2])> = acc.into_iter().zip(words).collect();
                let upto = want.partition_point(|&(k, _)| ((k - base) as usize) < done);
                assert_eq!(&got[..2], &[(1, [3, 4]), (2, [5, 6])]);
                assert_eq!(&got[2..], &want[..upto], "threshold {threshold}");
            }
            // The whole batch on the host's best path (the counters' words 2 and 3 are the
            // step's and the purpose's: step 77, purpose 2 at step >> 32 = 1).
            let (mut acc, mut words) = (Vec::new(), Vec::new());
            let step = 77 | 1 << 32;
            let purpose = super::super::Purpose::LoweAccept;
            rng.accept_batch(
                step, purpose, &lo, &hi, threshold, base, &mut acc, &mut words,
            );
            let got: Vec<(u32, [u32; 2])> = acc.into_iter().zip(words).collect();
            assert_eq!(got, want, "threshold {threshold}");
            if threshold == 0 {
                assert!(got.is_empty());
            } else if threshold >= 1 << 32 {
                assert_eq!(got.len(), n);
            }
        }
    }

    /// Every level the CPU has gives the scalar words, for counters spread over the u32
    /// range and a length that leaves a scalar tail.
    #[test]
    fn vector_levels_match_scalar() {
        let key = [0x299f_31d0, 0xa409_3822];
        let n = 1003;
        let lo: Vec<u32> = (0..n as u32)
            .map(|k| k.wrapping_mul(2_654_435_761))
            .collect();
        let hi: Vec<u32> = lo.iter().map(|&a| a ^ 0xdead_beef).collect();
        let v = crate::cpu::vector();
        let mut levels = vec![Level::Scalar];
        if v.avx2 {
            levels.push(Level::Avx2);
        }
        if v.avx512 {
            levels.push(Level::Avx512);
        }
        let mut what = format!("{levels:?} against scalar");
        if !v.avx512 {
            what += &format!(
                " (AVX-512F: skipped, best here {})",
                crate::cpu::host_best()
            );
        }
        crate::cpu::report_test_path("rng::simd::vector_levels_match_scalar", &what);
        for &level in &levels {
            let mut seen = 0;
            let done = philox_prefix(level, key, 0x5678_9abc, 0xffff_0003, &lo, &hi, |k, w| {
                assert_eq!(
                    w,
                    philox4x32_10([lo[k], hi[k], 0x5678_9abc, 0xffff_0003], key),
                    "{level:?}, k = {k}"
                );
                assert_eq!(k, seen);
                seen += 1;
            });
            assert_eq!(done, seen);
            if level != Level::Scalar {
                assert!(done > n - 8, "{level:?} covered only {done} of {n}");
            }
            // The uniform deviates of the DPD noise, mapped in the vector registers on
            // AVX-512F.
            let mut out = vec![f64::NAN; n];
            let done = symmetric_prefix(level, key, [7, 9], &lo, &hi, 1.5, &mut out);
            for k in 0..done {
                let w = philox4x32_10([lo[k], hi[k], 7, 9], key);
                let want = 1.5 * super::super::u32_to_symmetric(w[0]);
                assert_eq!(out[k].to_bits(), want.to_bits(), "{level:?}, k = {k}");
            }
            if level != Level::Scalar {
                assert!(done > n - 8, "{level:?} mapped only {done} of {n}");
            }
        }
    }
}
