//! Box-Muller N(0, 1) numbers from two Philox words with our own ln and cos: plain IEEE
//! operations in a fixed order (no fused multiply-add), so the scalar and the 8-lane code
//! give the same bits, and no platform libm (whose results differ between versions and CPU
//! paths) enters a trajectory.
//!
//! g = sqrt(-2 ln u0) cos(2 pi u1), u0 = (w0 + 1) 2^-32 in (0, 1], u1 = w1 2^-32 in [0, 1).

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

use super::{u32_to_unit_closed_open, u32_to_unit_open_closed};

/// ln 2 split so that e * LN2_HI is exact for |e| < 2^11 (its low bits are zero).
const LN2_HI: f64 = 0.693_145_751_953_125;
const LN2_LO: f64 = 1.428_606_820_309_417_3e-6;
const SQRT_2: f64 = std::f64::consts::SQRT_2;
/// 1 / (2k + 1), k = 0..=10: ln m = 2 s sum_k s^2k / (2k + 1), s = (m - 1)/(m + 1).
const ATANH: [f64; 11] = [
    1.0,
    1.0 / 3.0,
    1.0 / 5.0,
    1.0 / 7.0,
    1.0 / 9.0,
    1.0 / 11.0,
    1.0 / 13.0,
    1.0 / 15.0,
    1.0 / 17.0,
    1.0 / 19.0,
    1.0 / 21.0,
];
/// (-1)^k / (2k)!, k = 0..=9 (cos), and (-1)^k / (2k + 1)!, k = 0..=9 (sin).
const COS: [f64; 10] = [
    1.0,
    -1.0 / 2.0,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40_320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 20_922_789_888_000.0,
    -1.0 / 6_402_373_705_728_000.0,
];
const SIN: [f64; 10] = [
    1.0,
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5_040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 1_307_674_368_000.0,
    1.0 / 355_687_428_096_000.0,
    -1.0 / 121_645_100_408_832_000.0,
];

/// ln u for a normal u in (0, 1]: u = m 2^e with m in [sqrt(1/2), sqrt(2)],
/// ln u = e ln 2 + 2 atanh((m - 1)/(m + 1)); |s| < 0.172, so the series to s^21 leaves
/// a relative error below 1e-18.
#[inline]
pub fn ln_unit(u: f64) -> f64 {
    let bits = u.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as f64 - 1023.0;
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if m > SQRT_2 {
        m *= 0.5;
        e += 1.0;
    }
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let mut p = ATANH[10];
    for c in ATANH[..10].iter().rev() {
        p = p * s2 + c;
    }
    e * LN2_HI + (e * LN2_LO + (2.0 * s) * p)
}

/// cos(2 pi u) for u in [0, 1): v = u - round(u), w = 4 v = q + r with q = round(w) the
/// quarter turn and |r| <= 1/2 (all exact), then cos or sin of t = r pi/2 (|t| <= pi/4)
/// by their series to t^18 and t^19 (error below 1e-19).
#[inline]
pub fn cos_turn(u: f64) -> f64 {
    let w = 4.0 * (u - u.round_ties_even());
    let q = w.round_ties_even();
    let t = (w - q) * std::f64::consts::FRAC_PI_2;
    let t2 = t * t;
    let (mut c, mut s) = (COS[9], SIN[9]);
    for k in (0..9).rev() {
        c = c * t2 + COS[k];
        s = s * t2 + SIN[k];
    }
    let s = t * s;
    // cos(t + q pi/2), q in -2..=2.
    if q == 0.0 {
        c
    } else if q == 1.0 || q == -3.0 {
        -s
    } else if q == 2.0 || q == -2.0 {
        -c
    } else {
        s
    }
}

/// N(0, 1) from words `w0`, `w1` (Box-Muller, first output).
#[inline]
pub fn box_muller(w0: u32, w1: u32) -> f64 {
    let r = (-2.0 * ln_unit(u32_to_unit_open_closed(w0))).sqrt();
    r * cos_turn(u32_to_unit_closed_open(w1))
}

/// [`box_muller`] of `words` into `out`, eight at a time where the CPU has AVX-512F, four
/// where it has AVX2, the rest one at a time.
pub fn box_muller_batch(words: &[[u32; 2]], out: &mut [f64]) {
    let n = words.len().min(out.len());
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if crate::cpu::vector().avx512 {
        // SAFETY: AVX-512F was detected; whole groups of 8 within both slices.
        unsafe { done = box_muller512(&words[..n], &mut out[..n]) };
    } else if crate::cpu::vector().avx2 {
        // SAFETY: AVX2 was detected; whole groups of 4 within both slices.
        unsafe { done = box_muller256(&words[..n], &mut out[..n]) };
    }
    for (w, g) in words[done..n].iter().zip(&mut out[done..n]) {
        *g = box_muller(w[0], w[1]);
    }
}

/// The longest prefix of whole groups of 8; returns its length.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn box_muller512(words: &[[u32; 2]], out: &mut [f64]) -> usize {
    let n = words.len().min(out.len()) / 8 * 8;
    let two_m32 = _mm512_set1_pd(super::TWO_POW_M32);
    let one = _mm512_set1_pd(1.0);
    let set = _mm512_set1_pd;
    let mut k = 0;
    while k < n {
        // Eight [w0, w1]: w0 in the low half of each 64-bit lane.
        let wv = _mm512_loadu_si512(words.as_ptr().add(k) as *const __m512i);
        let w0 = _mm512_cvtepu32_pd(_mm512_cvtepi64_epi32(wv));
        let w1 = _mm512_cvtepu32_pd(_mm512_cvtepi64_epi32(_mm512_srli_epi64::<32>(wv)));
        let u0 = _mm512_mul_pd(_mm512_add_pd(w0, one), two_m32);
        let u1 = _mm512_mul_pd(w1, two_m32);

        // ln u0, as ln_unit.
        let bits = _mm512_castpd_si512(u0);
        let ex = _mm512_and_si512(_mm512_srli_epi64::<52>(bits), _mm512_set1_epi64(0x7ff));
        let e = _mm512_sub_pd(_mm512_cvtepi32_pd(_mm512_cvtepi64_epi32(ex)), set(1023.0));
        let m = _mm512_castsi512_pd(_mm512_or_si512(
            _mm512_and_si512(bits, _mm512_set1_epi64(0x000f_ffff_ffff_ffff)),
            _mm512_set1_epi64(0x3ff0_0000_0000_0000),
        ));
        let big = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(m, set(SQRT_2));
        let m = _mm512_mask_mul_pd(m, big, m, set(0.5));
        let e = _mm512_mask_add_pd(e, big, e, one);
        let s = _mm512_div_pd(_mm512_sub_pd(m, one), _mm512_add_pd(m, one));
        let s2 = _mm512_mul_pd(s, s);
        let mut p = set(ATANH[10]);
        for c in ATANH[..10].iter().rev() {
            p = _mm512_add_pd(_mm512_mul_pd(p, s2), set(*c));
        }
        let ln = _mm512_add_pd(
            _mm512_mul_pd(e, set(LN2_HI)),
            _mm512_add_pd(
                _mm512_mul_pd(e, set(LN2_LO)),
                _mm512_mul_pd(_mm512_mul_pd(set(2.0), s), p),
            ),
        );
        let r = _mm512_sqrt_pd(_mm512_mul_pd(set(-2.0), ln));

        // cos(2 pi u1), as cos_turn.
        const NEAREST: i32 = _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC;
        let w = _mm512_mul_pd(
            set(4.0),
            _mm512_sub_pd(u1, _mm512_roundscale_pd::<NEAREST>(u1)),
        );
        let q = _mm512_roundscale_pd::<NEAREST>(w);
        let t = _mm512_mul_pd(_mm512_sub_pd(w, q), set(std::f64::consts::FRAC_PI_2));
        let t2 = _mm512_mul_pd(t, t);
        let (mut c, mut sn) = (set(COS[9]), set(SIN[9]));
        for j in (0..9).rev() {
            c = _mm512_add_pd(_mm512_mul_pd(c, t2), set(COS[j]));
            sn = _mm512_add_pd(_mm512_mul_pd(sn, t2), set(SIN[j]));
        }
        let sn = _mm512_mul_pd(t, sn);
        let is = |v: f64| _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(q, set(v));
        // Negation flips the sign bit, as the scalar `-x` does (0 - x would give +0 for +0).
        let neg = |x: __m512d| {
            _mm512_castsi512_pd(_mm512_xor_si512(
                _mm512_castpd_si512(x),
                _mm512_set1_epi64(i64::MIN),
            ))
        };
        // q = 0: c; 1: -s; +-2: -c; -1: s (q = -3 and 3 cannot occur).
        let mut cs = sn;
        cs = _mm512_mask_mov_pd(cs, is(0.0), c);
        cs = _mm512_mask_mov_pd(cs, is(1.0), neg(sn));
        cs = _mm512_mask_mov_pd(cs, is(2.0) | is(-2.0), neg(c));
        _mm512_storeu_pd(out.as_mut_ptr().add(k), _mm512_mul_pd(r, cs));
        k += 8;
    }
    n
}

/// [`box_muller512`] on AVX2, four at a time: the longest prefix of whole groups of 4;
/// returns its length.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn box_muller256(words: &[[u32; 2]], out: &mut [f64]) -> usize {
    let n = words.len().min(out.len()) / 4 * 4;
    let two_m32 = _mm256_set1_pd(super::TWO_POW_M32);
    let one = _mm256_set1_pd(1.0);
    let set = _mm256_set1_pd;
    let int = _mm256_set1_epi64x;
    // An integer below 2^52 in a 64-bit lane to f64, exactly: 2^52 + x as bits, minus 2^52.
    let two52 = set(4_503_599_627_370_496.0);
    let to_f64 = |x: __m256i| {
        _mm256_sub_pd(
            _mm256_castsi256_pd(_mm256_or_si256(x, _mm256_castpd_si256(two52))),
            two52,
        )
    };
    let mut k = 0;
    while k < n {
        // Four [w0, w1]: w0 in the low half of each 64-bit lane.
        let wv = _mm256_loadu_si256(words.as_ptr().add(k).cast());
        let w0 = to_f64(_mm256_and_si256(wv, int(0xffff_ffff)));
        let w1 = to_f64(_mm256_srli_epi64::<32>(wv));
        let u0 = _mm256_mul_pd(_mm256_add_pd(w0, one), two_m32);
        let u1 = _mm256_mul_pd(w1, two_m32);

        // ln u0, as ln_unit.
        let bits = _mm256_castpd_si256(u0);
        let ex = _mm256_and_si256(_mm256_srli_epi64::<52>(bits), int(0x7ff));
        let e = _mm256_sub_pd(to_f64(ex), set(1023.0));
        let m = _mm256_castsi256_pd(_mm256_or_si256(
            _mm256_and_si256(bits, int(0x000f_ffff_ffff_ffff)),
            int(0x3ff0_0000_0000_0000),
        ));
        let big = _mm256_cmp_pd::<_CMP_GT_OQ>(m, set(SQRT_2));
        let m = _mm256_blendv_pd(m, _mm256_mul_pd(m, set(0.5)), big);
        let e = _mm256_blendv_pd(e, _mm256_add_pd(e, one), big);
        let s = _mm256_div_pd(_mm256_sub_pd(m, one), _mm256_add_pd(m, one));
        let s2 = _mm256_mul_pd(s, s);
        let mut p = set(ATANH[10]);
        for c in ATANH[..10].iter().rev() {
            p = _mm256_add_pd(_mm256_mul_pd(p, s2), set(*c));
        }
        let ln = _mm256_add_pd(
            _mm256_mul_pd(e, set(LN2_HI)),
            _mm256_add_pd(
                _mm256_mul_pd(e, set(LN2_LO)),
                _mm256_mul_pd(_mm256_mul_pd(set(2.0), s), p),
            ),
        );
        let r = _mm256_sqrt_pd(_mm256_mul_pd(set(-2.0), ln));

        // cos(2 pi u1), as cos_turn.
        const NEAREST: i32 = _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC;
        let w = _mm256_mul_pd(set(4.0), _mm256_sub_pd(u1, _mm256_round_pd::<NEAREST>(u1)));
        let q = _mm256_round_pd::<NEAREST>(w);
        let t = _mm256_mul_pd(_mm256_sub_pd(w, q), set(std::f64::consts::FRAC_PI_2));
        let t2 = _mm256_mul_pd(t, t);
        let (mut c, mut sn) = (set(COS[9]), set(SIN[9]));
        for j in (0..9).rev() {
            c = _mm256_add_pd(_mm256_mul_pd(c, t2), set(COS[j]));
            sn = _mm256_add_pd(_mm256_mul_pd(sn, t2), set(SIN[j]));
        }
        let sn = _mm256_mul_pd(t, sn);
        let is = |v: f64| _mm256_cmp_pd::<_CMP_EQ_OQ>(q, set(v));
        // Negation flips the sign bit, as the scalar `-x` does.
        let neg = |x: __m256d| _mm256_xor_pd(x, set(-0.0));
        // q = 0: c; 1: -s; +-2: -c; -1: s (q = -3 and 3 cannot occur).
        let mut cs = sn;
        cs = _mm256_blendv_pd(cs, c, is(0.0));
        cs = _mm256_blendv_pd(cs, neg(sn), is(1.0));
        cs = _mm256_blendv_pd(cs, neg(c), _mm256_or_pd(is(2.0), is(-2.0)));
        _mm256_storeu_pd(out.as_mut_ptr().add(k), _mm256_mul_pd(r, cs));
        k += 4;
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::test_lcg as lcg;

    #[test]
    fn ln_and_cos_match_the_library_to_round_off() {
        let mut rnd = lcg(17);
        let mut worst = [0.0f64; 2];
        for k in 0..200_000u32 {
            let w = if k < 4 {
                [0, u32::MAX, 1 << 31, 12345][k as usize]
            } else {
                (rnd() * 4_294_967_296.0) as u32
            };
            let u0 = u32_to_unit_open_closed(w);
            let u1 = u32_to_unit_closed_open(w);
            let l = ln_unit(u0);
            worst[0] = worst[0].max((l - u0.ln()).abs() / u0.ln().abs().max(1e-300));
            let c = cos_turn(u1);
            worst[1] = worst[1].max((c - (std::f64::consts::TAU * u1).cos()).abs());
        }
        assert!(worst[0] < 4e-16, "ln relative error {}", worst[0]);
        // The reference's own argument 2 pi u rounds by up to 4.4e-16 near u = 1.
        assert!(worst[1] < 1e-15, "cos error {}", worst[1]);
        assert_eq!(ln_unit(1.0), 0.0);
        assert_eq!(cos_turn(0.0), 1.0);
        assert_eq!(cos_turn(0.5), -1.0);
    }

    #[test]
    fn vector_box_muller_is_the_scalar_one_bit_for_bit() {
        let mut rnd = lcg(23);
        let mut words: Vec<[u32; 2]> = (0..1003)
            .map(|_| {
                [
                    (rnd() * 4_294_967_296.0) as u32,
                    (rnd() * 4_294_967_296.0) as u32,
                ]
            })
            .collect();
        // Quarter-turn edges and the extremes of both words.
        for (k, w1) in [0u32, 1 << 30, 1 << 31, 3 << 30, u32::MAX, 1 << 29]
            .iter()
            .enumerate()
        {
            words[k] = [[0, u32::MAX, 1, 1 << 31, 7, u32::MAX - 1][k], *w1];
        }
        let mut g = vec![0.0; words.len()];
        box_muller_batch(&words, &mut g);
        // The batch took the host's best kernel; on an AVX-512F host the AVX2 one runs too.
        let v = crate::cpu::vector_test("rng::gauss::vector_box_muller_is_the_scalar_one");
        for (w, g) in words.iter().zip(&g) {
            assert_eq!(g.to_bits(), box_muller(w[0], w[1]).to_bits(), "{w:?}");
        }
        #[cfg(target_arch = "x86_64")]
        if v.avx2 {
            let mut g2 = vec![0.0; words.len()];
            // SAFETY: AVX2 was detected.
            let done = unsafe { box_muller256(&words, &mut g2) };
            assert_eq!(done, words.len() / 4 * 4);
            for (w, g) in words[..done].iter().zip(&g2) {
                assert_eq!(g.to_bits(), box_muller(w[0], w[1]).to_bits(), "AVX2 {w:?}");
            }
        }
        let mean = g.iter().sum::<f64>() / g.len() as f64;
        let var = g.iter().map(|x| x * x).sum::<f64>() / g.len() as f64;
        assert!(
            mean.abs() < 0.15 && (var - 1.0).abs() < 0.15,
            "{mean} {var}"
        );
    }
}
