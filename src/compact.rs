//! Stream compaction for the neighbour-list build: keep the indices whose squared distance
//! is below a bound, in order. With AVX2 eight candidates take one compare pair, one mask and
//! one lane permutation from a table of the 256 masks; elsewhere a branch-free scalar loop.
//! Both keep the same indices in the same order, so the list (and with it every later bit)
//! does not depend on which runs.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// Slots `out` needs beyond `r2.len()`: the vector path stores whole groups of 8.
pub const SLACK: usize = 8;

/// Writes `idx[k]` for every k with `r2[k] < bound` to the front of `out` (at least
/// `r2.len() + SLACK` long), in order; returns how many.
#[inline]
pub fn below(r2: &[f64], idx: &[u32], bound: f64, out: &mut [u32]) -> usize {
    let n = r2.len().min(idx.len());
    assert!(out.len() >= n + SLACK);
    let (mut k, mut m) = (0, 0);
    #[cfg(target_arch = "x86_64")]
    if crate::cpu::vector().avx2 {
        // SAFETY: AVX2 was detected; the kernel reads r2/idx below n and writes out below
        // m + 8 <= n + SLACK.
        (k, m) = unsafe { below_avx2(&r2[..n], &idx[..n], bound, out) };
    }
    while k < n {
        out[m] = idx[k];
        m += (r2[k] < bound) as usize;
        k += 1;
    }
    m
}

/// For each 8-bit mask, the lane order that moves the set lanes to the front.
pub(crate) const PERMUTE: [[u32; 8]; 256] = {
    let mut t = [[0u32; 8]; 256];
    let mut mask = 0;
    while mask < 256 {
        let (mut lane, mut at) = (0, 0);
        while lane < 8 {
            if mask & (1 << lane) != 0 {
                t[mask][at] = lane as u32;
                at += 1;
            }
            lane += 1;
        }
        mask += 1;
    }
    t
};

/// For each 4-bit mask, the order of eight 32-bit lanes that moves the set 64-bit lanes to
/// the front (lane q of the mask is 32-bit lanes 2q and 2q + 1).
pub(crate) const PERMUTE_PD: [[u32; 8]; 16] = {
    let mut t = [[0u32; 8]; 16];
    let mut mask = 0;
    while mask < 16 {
        let (mut lane, mut at) = (0, 0);
        while lane < 4 {
            if mask & (1 << lane) != 0 {
                t[mask][2 * at] = 2 * lane as u32;
                t[mask][2 * at + 1] = 2 * lane as u32 + 1;
                at += 1;
            }
            lane += 1;
        }
        mask += 1;
    }
    t
};

/// The set lanes of `v` (by the 4-bit `mask`) stored from `dst` on, four slots written.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) unsafe fn store_kept_pd(dst: *mut f64, v: __m256d, mask: u32) {
    let perm = _mm256_loadu_si256(PERMUTE_PD[mask as usize].as_ptr().cast());
    let kept = _mm256_permutevar8x32_ps(_mm256_castpd_ps(v), perm);
    _mm256_storeu_pd(dst, _mm256_castps_pd(kept));
}

/// The set lanes (by the 4-bit `mask`) of four u32 pairs stored from `dst` on, four slots
/// written: pair q is [lo, hi] from the low halves of 64-bit lane q of `lo` (whose high
/// half must be zero) and of `hi`, lo at the lower address.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) unsafe fn store_kept_pairs(dst: *mut [u32; 2], lo: __m256i, hi: __m256i, mask: u32) {
    let pair = _mm256_or_si256(lo, _mm256_slli_epi64::<32>(hi));
    store_kept_pd(dst.cast(), _mm256_castsi256_pd(pair), mask);
}

/// Whole groups of 8; returns (candidates done, kept).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn below_avx2(r2: &[f64], idx: &[u32], bound: f64, out: &mut [u32]) -> (usize, usize) {
    let b = _mm256_set1_pd(bound);
    let (mut k, mut m) = (0, 0);
    while k + 8 <= r2.len() {
        let lo = _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_loadu_pd(r2.as_ptr().add(k)), b);
        let hi = _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_loadu_pd(r2.as_ptr().add(k + 4)), b);
        let mask = (_mm256_movemask_pd(lo) | (_mm256_movemask_pd(hi) << 4)) as usize;
        let v = _mm256_loadu_si256(idx.as_ptr().add(k).cast());
        let perm = _mm256_loadu_si256(PERMUTE[mask].as_ptr().cast());
        _mm256_storeu_si256(
            out.as_mut_ptr().add(m).cast(),
            _mm256_permutevar8x32_epi32(v, perm),
        );
        m += mask.count_ones() as usize;
        k += 8;
    }
    (k, m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_same_indices_in_order_as_a_filter() {
        let what = if crate::cpu::vector().avx2 {
            "AVX2 against a scalar filter"
        } else {
            "skipped: no AVX2 (the scalar loop against a scalar filter)"
        };
        crate::cpu::report_test_path("compact::keeps_the_same_indices_in_order", what);
        for n in [0, 1, 7, 8, 9, 64, 1001] {
            let r2: Vec<f64> = (0..n).map(|k| ((k * 7919) % 101) as f64 / 50.0).collect();
            let idx: Vec<u32> = (0..n as u32).map(|k| k * 3 + 1).collect();
            let want: Vec<u32> = (0..n).filter(|&k| r2[k] < 1.0).map(|k| idx[k]).collect();
            let mut out = vec![0; n + SLACK];
            let m = below(&r2, &idx, 1.0, &mut out);
            assert_eq!(&out[..m], &want[..], "n = {n}");
        }
        // NaN distances are never kept, on either path.
        let mut out = vec![0; 8 + SLACK];
        assert_eq!(below(&[f64::NAN; 8], &[1; 8], 1.0, &mut out), 0);
    }

    #[test]
    fn f64_lane_table_moves_kept_lanes_to_the_front() {
        for mask in 0..16usize {
            let kept: Vec<u32> = (0..4).filter(|q| mask & (1 << q) != 0).collect();
            for (at, &q) in kept.iter().enumerate() {
                assert_eq!(PERMUTE_PD[mask][2 * at], 2 * q);
                assert_eq!(PERMUTE_PD[mask][2 * at + 1], 2 * q + 1);
            }
        }
    }
}
