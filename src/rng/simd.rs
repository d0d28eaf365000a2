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

/// Word 0 of Philox on counters (lo[k], hi[k], c2, c3), mapped to
/// `scale * ((w0 + 0.5) 2^-31 - 1)` ([`super::u32_to_symmetric`], then the scale) and written
/// to `out`, for the longest prefix the vector unit covers; returns its length. On AVX-512F
/// the mapping runs in the vector registers too, with the scalar operations in their order,
/// so the bits are the scalar ones.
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

#[cfg(test)]
mod tests {
    use super::super::philox4x32_10;
    use super::*;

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
