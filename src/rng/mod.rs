//! Counter-based, pair-keyed random numbers for DPD.
//!
//! Every random number is a pure function of (seed, step, purpose, pair), so
//! the noise on a pair is identical whichever rank computes it and in whatever
//! order: this is what makes runs bit-for-bit reproducible on any rank count.
//!
//! Generator: Philox4x32-10, J. K. Salmon, M. A. Moraes, R. O. Dror,
//! D. E. Shaw, "Parallel random numbers: as easy as 1, 2, 3", SC11 (2011),
//! doi:10.1145/2063384.2063405. Written from the paper's description.
//! The batch calls run it on the vector unit ([`simd`]), with the same bits.

mod gauss;
mod simd;

pub use gauss::{box_muller, box_muller_batch};

const PHILOX_M0: u32 = 0xD251_1F53;
const PHILOX_M1: u32 = 0xCD9E_8D57;
/// Weyl key increments: golden ratio and sqrt(3)-1, as 32-bit fractions.
const PHILOX_W0: u32 = 0x9E37_79B9;
const PHILOX_W1: u32 = 0xBB67_AE85;

/// 2^-32 and 2^-31 as exact f64 constants.
const TWO_POW_M32: f64 = 1.0 / 4_294_967_296.0;
const TWO_POW_M31: f64 = 1.0 / 2_147_483_648.0;
const SQRT_3: f64 = 1.732_050_807_568_877_2;
const TWO_PI: f64 = 2.0 * std::f64::consts::PI;

#[inline(always)]
fn mulhilo(a: u32, b: u32) -> (u32, u32) {
    let p = (a as u64) * (b as u64);
    ((p >> 32) as u32, p as u32)
}

#[inline(always)]
fn philox_round(x: [u32; 4], k: [u32; 2]) -> [u32; 4] {
    let (hi0, lo0) = mulhilo(PHILOX_M0, x[0]);
    let (hi1, lo1) = mulhilo(PHILOX_M1, x[2]);
    [hi1 ^ x[1] ^ k[0], lo1, hi0 ^ x[3] ^ k[1], lo0]
}

/// Philox4x32-10: the paper's default round count, a safety margin over the 7
/// rounds that already pass BigCrush.
///
/// Round: (x0,x1,x2,x3) -> (hi(M1*x2)^x1^k0, lo(M1*x2), hi(M0*x0)^x3^k1, lo(M0*x0));
/// key bumped by (W0,W1) between rounds. Checked against Random123 `kat_vectors`.
#[inline(always)]
pub fn philox4x32_10(ctr: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut x = ctr;
    let mut k = key;
    // Fixed trip count: LLVM unrolls this fully, leaving 20 multiplies and no branches.
    for _ in 0..9 {
        x = philox_round(x, k);
        k = [k[0].wrapping_add(PHILOX_W0), k[1].wrapping_add(PHILOX_W1)];
    }
    philox_round(x, k)
}

/// u32 -> (0,1): (x + 1/2) 2^-32. Never 0 or 1; exact in f64.
#[inline]
pub fn u32_to_unit_open(x: u32) -> f64 {
    (x as f64 + 0.5) * TWO_POW_M32
}

/// u32 -> (0,1]: (x + 1) 2^-32. Safe argument for ln().
#[inline]
pub fn u32_to_unit_open_closed(x: u32) -> f64 {
    (x as f64 + 1.0) * TWO_POW_M32
}

/// u32 -> [0,1): x 2^-32.
#[inline]
pub fn u32_to_unit_closed_open(x: u32) -> f64 {
    x as f64 * TWO_POW_M32
}

/// u32 -> (-1,1): (x + 1/2) 2^-31 - 1. Symmetric about 0, so the mean over all
/// 2^32 inputs is exactly 0.
#[inline]
pub fn u32_to_symmetric(x: u32) -> f64 {
    (x as f64 + 0.5) * TWO_POW_M31 - 1.0
}

/// Counter words 2 and 3: step mod 2^32, and (step >> 32 & 0xFFFF) << 16 | purpose.
#[inline(always)]
fn counter_tail(step: u64, purpose: Purpose) -> (u32, u32) {
    let step_hi = ((step >> 32) as u32) & 0xFFFF;
    (step as u32, (step_hi << 16) | purpose as u32)
}

/// Independent random streams; part of the counter, so streams never overlap.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Purpose {
    DpdNoise = 1,
    LoweAccept = 2,
    LoweGauss = 3,
    Init = 4,
}

/// Pair-keyed generator: key = seed, counter = (min(a,b), max(a,b), step, purpose).
#[derive(Clone, Copy, Debug)]
pub struct PairRng {
    key: [u32; 2],
}

impl PairRng {
    /// key = [low 32 bits, high 32 bits] of `seed`.
    pub fn new(seed: u64) -> Self {
        PairRng {
            key: [seed as u32, (seed >> 32) as u32],
        }
    }

    /// Raw Philox output for (step, purpose, {a,b}).
    ///
    /// Counter = [min(a,b), max(a,b), step mod 2^32, (step>>32 & 0xFFFF) << 16 | purpose].
    /// Sorting (a,b) makes the draw symmetric so both particles of a pair see the
    /// same number (Newton's third law). Steps are unique up to 2^48.
    #[inline]
    pub fn bits(&self, step: u64, purpose: Purpose, a: u32, b: u32) -> [u32; 4] {
        let (c2, c3) = counter_tail(step, purpose);
        let ctr = [a.min(b), a.max(b), c2, c3];
        philox4x32_10(ctr, self.key)
    }

    /// sqrt(3) U(-1,1) from word 0: mean 0, variance 1 (cheaper than a Gaussian;
    /// the usual DPD choice, Groot & Warren, J. Chem. Phys. 107, 4423 (1997)).
    #[inline]
    pub fn uniform_unit_variance(&self, step: u64, purpose: Purpose, a: u32, b: u32) -> f64 {
        let w = self.bits(step, purpose, a, b);
        SQRT_3 * u32_to_symmetric(w[0])
    }

    /// `uniform_unit_variance` for many pairs at once (`lo[k] <= hi[k]` already sorted), on
    /// the vector unit where the CPU has one. Same bits as the scalar call.
    pub fn uniform_unit_variance_batch(
        &self,
        step: u64,
        purpose: Purpose,
        lo: &[u32],
        hi: &[u32],
        out: &mut [f64],
    ) {
        let (c2, c3) = counter_tail(step, purpose);
        let n = out.len().min(lo.len()).min(hi.len());
        let (lo, hi, out) = (&lo[..n], &hi[..n], &mut out[..n]);
        let done = simd::symmetric_prefix(simd::detect(), self.key, [c2, c3], lo, hi, SQRT_3, out);
        for k in done..n {
            let w = philox4x32_10([lo[k], hi[k], c2, c3], self.key);
            out[k] = SQRT_3 * u32_to_symmetric(w[0]);
        }
    }

    /// The pairs whose word 2 is below `threshold` (the Lowe-Andersen acceptance: Gamma dt
    /// 2^32), `lo[k] <= hi[k]` already sorted: appends `base + k` to `accepted` and words 0
    /// and 1 to `words`, in the order of k: [`PairRng::bits`] and a filter, in one pass on
    /// AVX2.
    #[allow(clippy::too_many_arguments)]
    pub fn accept_batch(
        &self,
        step: u64,
        purpose: Purpose,
        lo: &[u32],
        hi: &[u32],
        threshold: u64,
        base: u32,
        accepted: &mut Vec<u32>,
        words: &mut Vec<[u32; 2]>,
    ) {
        let (c2, c3) = counter_tail(step, purpose);
        let n = lo.len().min(hi.len());
        let (lo, hi) = (&lo[..n], &hi[..n]);
        let level = simd::detect();
        let tail = [c2, c3];
        let done = simd::accept_prefix(
            level, self.key, tail, lo, hi, threshold, base, accepted, words,
        );
        // Branch-free: every pair is written at the end, which moves on only when accepted.
        // At Gamma dt = 0.375 a branch here mispredicted about every third pair.
        let mut m = accepted.len();
        accepted.resize(m + n - done, 0);
        words.resize(m + n - done, [0; 2]);
        let mut put = |k: usize, w: [u32; 4]| {
            accepted[m] = base + k as u32;
            words[m] = [w[0], w[1]];
            m += ((w[2] as u64) < threshold) as usize;
        };
        let (lo, hi) = (&lo[done..], &hi[done..]);
        let more = simd::philox_prefix(level, self.key, c2, c3, lo, hi, |k, w| put(done + k, w));
        for k in more..lo.len() {
            put(done + k, philox4x32_10([lo[k], hi[k], c2, c3], self.key));
        }
        accepted.truncate(m);
        words.truncate(m);
    }

    /// Both Box-Muller outputs from words 0,1:
    /// r = sqrt(-2 ln u1), u1 in (0,1]; (r cos 2 pi u2, r sin 2 pi u2).
    #[inline]
    pub fn gaussian_pair(&self, step: u64, purpose: Purpose, a: u32, b: u32) -> (f64, f64) {
        let w = self.bits(step, purpose, a, b);
        let u1 = u32_to_unit_open_closed(w[0]);
        let u2 = u32_to_unit_closed_open(w[1]);
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (TWO_PI * u2).sin_cos();
        (r * c, r * s)
    }

    /// N(0,1): first Box-Muller output (words 0,1), by [`box_muller`] (no libm, so the same
    /// bits on every machine; `gaussian_pair`'s first output to round-off).
    #[inline]
    pub fn gaussian(&self, step: u64, purpose: Purpose, a: u32, b: u32) -> f64 {
        let w = self.bits(step, purpose, a, b);
        box_muller(w[0], w[1])
    }

    /// U[0,1) from word 2 (32-bit resolution), independent of the words used by
    /// `gaussian`, so one call can feed both an acceptance test and a Gaussian.
    #[inline]
    pub fn uniform01(&self, step: u64, purpose: Purpose, a: u32, b: u32) -> f64 {
        let w = self.bits(step, purpose, a, b);
        u32_to_unit_closed_open(w[2])
    }
}

/// Uniform numbers in [0, 1) for test data (a 64-bit LCG, not the physics generator).
#[cfg(test)]
pub(crate) fn test_lcg(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random123 tests/kat_vectors, "philox4x32 10" lines (columns: CTR[4] KEY[2]
    /// EXPECTED[4]); https://github.com/DEShawResearch/random123 (read from a copy
    /// of that file; agrees with several independent reimplementations).
    const KAT: [([u32; 4], [u32; 2], [u32; 4]); 3] = [
        (
            [0x00000000, 0x00000000, 0x00000000, 0x00000000],
            [0x00000000, 0x00000000],
            [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8],
        ),
        (
            [0xffffffff, 0xffffffff, 0xffffffff, 0xffffffff],
            [0xffffffff, 0xffffffff],
            [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd],
        ),
        (
            [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
            [0xa4093822, 0x299f31d0],
            [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1],
        ),
    ];

    const N: usize = 1 << 20;
    /// 5 sigma for a sample mean of unit-variance quantities.
    fn five_sigma(n: usize) -> f64 {
        5.0 / (n as f64).sqrt()
    }

    /// Spread pair indices over the u32 range so tests are not confined to small ids.
    fn pair(i: usize) -> (u32, u32) {
        let a = (i as u32).wrapping_mul(2_654_435_761);
        let b = a.wrapping_add(1 + (i as u32 % 97));
        (a, b)
    }

    /// Pearson correlation; under independence ~ N(0, 1/n).
    fn corr(x: &[f64], y: &[f64]) -> f64 {
        let n = x.len() as f64;
        let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
        let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
        for (a, b) in x.iter().zip(y) {
            let (da, db) = (a - mx, b - my);
            sxy += da * db;
            sxx += da * da;
            syy += db * db;
        }
        sxy / (sxx * syy).sqrt()
    }

    fn moments(x: &[f64]) -> (f64, f64, f64) {
        let n = x.len() as f64;
        let m = x.iter().sum::<f64>() / n;
        let m2 = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n;
        let m4 = x.iter().map(|v| (v - m).powi(4)).sum::<f64>() / n;
        (m, m2, m4)
    }

    #[test]
    fn philox_known_answers() {
        for (ctr, key, want) in KAT {
            assert_eq!(
                philox4x32_10(ctr, key),
                want,
                "ctr {ctr:08x?} key {key:08x?}"
            );
        }
    }

    #[test]
    fn unit_maps_stay_in_range() {
        for x in [0u32, 1, 0x7fff_ffff, 0x8000_0000, u32::MAX - 1, u32::MAX] {
            let o = u32_to_unit_open(x);
            assert!(o > 0.0 && o < 1.0);
            let oc = u32_to_unit_open_closed(x);
            assert!(oc > 0.0 && oc <= 1.0);
            let co = u32_to_unit_closed_open(x);
            assert!((0.0..1.0).contains(&co));
            let s = u32_to_symmetric(x);
            assert!(s > -1.0 && s < 1.0);
        }
        assert_eq!(u32_to_symmetric(0), -u32_to_symmetric(u32::MAX));
        assert_eq!(u32_to_unit_open_closed(u32::MAX), 1.0);
    }

    #[test]
    fn counter_layout() {
        let rng = PairRng::new(0xa409_3822_299f_31d0);
        let step = 0x0000_1234_5678_9abc_u64;
        let got = rng.bits(step, Purpose::LoweGauss, 9, 4);
        let want = philox4x32_10(
            [4, 9, 0x5678_9abc, (0x1234 << 16) | 3],
            [0x299f_31d0, 0xa409_3822],
        );
        assert_eq!(got, want);
    }

    #[test]
    fn exact_pair_symmetry() {
        let rng = PairRng::new(12345);
        for i in 0..100_000usize {
            let (a, b) = pair(i);
            let step = i as u64 * 7919;
            for p in [
                Purpose::DpdNoise,
                Purpose::LoweAccept,
                Purpose::LoweGauss,
                Purpose::Init,
            ] {
                assert_eq!(rng.bits(step, p, a, b), rng.bits(step, p, b, a));
            }
            assert_eq!(
                rng.gaussian(step, Purpose::DpdNoise, a, b).to_bits(),
                rng.gaussian(step, Purpose::DpdNoise, b, a).to_bits()
            );
        }
    }

    #[test]
    fn uniform_unit_variance_moments() {
        let rng = PairRng::new(1);
        let x: Vec<f64> = (0..N)
            .map(|i| {
                let (a, b) = pair(i);
                rng.uniform_unit_variance(17, Purpose::DpdNoise, a, b)
            })
            .collect();
        let (m, v, m4) = moments(&x);
        assert!(m.abs() < five_sigma(N), "mean {m}");
        // Var(x^2) = E x^4 - 1 = 9/5 - 1 for sqrt(3) U(-1,1).
        assert!((v - 1.0).abs() < 5.0 * (0.8 / N as f64).sqrt(), "var {v}");
        let lim = x.iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
        assert!(lim < SQRT_3);
        // E x^4 = 9/5; Var(x^4) = 81/9 - 81/25 = 5.76.
        assert!((m4 - 1.8).abs() < 5.0 * (5.76 / N as f64).sqrt(), "m4 {m4}");
    }

    #[test]
    fn gaussian_moments() {
        let rng = PairRng::new(2);
        let mut x = Vec::with_capacity(2 * N);
        for i in 0..N {
            let (a, b) = pair(i);
            let (g0, g1) = rng.gaussian_pair(3, Purpose::LoweGauss, a, b);
            x.push(g0);
            x.push(g1);
        }
        let n = x.len();
        let (m, v, m4) = moments(&x);
        assert!(m.abs() < five_sigma(n), "mean {m}");
        // Var(x^2) = 2 and Var(x^4) = 105 - 9 = 96 for N(0,1).
        assert!((v - 1.0).abs() < 5.0 * (2.0 / n as f64).sqrt(), "var {v}");
        assert!((m4 - 3.0).abs() < 5.0 * (96.0 / n as f64).sqrt(), "m4 {m4}");
        // Tail: P(|g| > 3) = 0.0026998; binomial 5 sigma.
        let p = 0.002_699_796;
        let tail = x.iter().filter(|g| g.abs() > 3.0).count() as f64 / n as f64;
        assert!(
            (tail - p).abs() < 5.0 * (p * (1.0 - p) / n as f64).sqrt(),
            "tail {tail}"
        );
        let (g0, g1): (Vec<f64>, Vec<f64>) = x.chunks(2).map(|c| (c[0], c[1])).unzip();
        let c = corr(&g0, &g1);
        assert!(c.abs() < five_sigma(N), "Box-Muller pair corr {c}");
    }

    #[test]
    fn uniform01_histogram() {
        // Chi^2 with 63 dof: mean 63, sd sqrt(126); fail beyond 5 sd.
        let rng = PairRng::new(3);
        let mut bins = [0u32; 64];
        for i in 0..N {
            let (a, b) = pair(i);
            let u = rng.uniform01(99, Purpose::LoweAccept, a, b);
            assert!((0.0..1.0).contains(&u));
            bins[(u * 64.0) as usize] += 1;
        }
        let e = N as f64 / 64.0;
        let chi2: f64 = bins.iter().map(|&o| (o as f64 - e).powi(2) / e).sum();
        assert!((chi2 - 63.0).abs() < 5.0 * 126f64.sqrt(), "chi2 {chi2}");
    }

    fn stream(rng: &PairRng, f: impl Fn(usize) -> (u64, Purpose, u32, u32)) -> Vec<f64> {
        (0..N)
            .map(|i| {
                let (s, p, a, b) = f(i);
                rng.gaussian(s, p, a, b)
            })
            .collect()
    }

    #[test]
    fn consecutive_steps_uncorrelated() {
        let rng = PairRng::new(4);
        // Same pair over consecutive steps, many pairs; also across the 2^32 step boundary.
        let x = stream(&rng, |i| {
            let (a, b) = pair(i);
            (1000, Purpose::DpdNoise, a, b)
        });
        let y = stream(&rng, |i| {
            let (a, b) = pair(i);
            (1001, Purpose::DpdNoise, a, b)
        });
        let z = stream(&rng, |i| {
            let (a, b) = pair(i);
            (1000 + (1 << 32), Purpose::DpdNoise, a, b)
        });
        for (name, c) in [("step+1", corr(&x, &y)), ("step+2^32", corr(&x, &z))] {
            assert!(c.abs() < five_sigma(N), "{name} corr {c}");
        }
        // One pair, a long time series: lag-1 autocorrelation.
        let t: Vec<f64> = (0..N as u64)
            .map(|s| rng.gaussian(s, Purpose::DpdNoise, 5, 6))
            .collect();
        let c = corr(&t[..N - 1], &t[1..]);
        assert!(c.abs() < five_sigma(N - 1), "lag-1 autocorr {c}");
    }

    #[test]
    fn neighbouring_pairs_uncorrelated() {
        let rng = PairRng::new(5);
        let x = stream(&rng, |i| {
            (42, Purpose::DpdNoise, 3 * i as u32, 3 * i as u32 + 1)
        });
        let y = stream(&rng, |i| {
            (42, Purpose::DpdNoise, 3 * i as u32, 3 * i as u32 + 2)
        });
        let z = stream(&rng, |i| {
            (42, Purpose::DpdNoise, 3 * i as u32 + 1, 3 * i as u32 + 2)
        });
        for (name, c) in [
            ("(a,b)/(a,b+1)", corr(&x, &y)),
            ("(a,b)/(a+1,b+1)", corr(&x, &z)),
        ] {
            assert!(c.abs() < five_sigma(N), "{name} corr {c}");
        }
    }

    #[test]
    fn purposes_and_seeds_uncorrelated() {
        let rng = PairRng::new(6);
        let ps = [
            Purpose::DpdNoise,
            Purpose::LoweAccept,
            Purpose::LoweGauss,
            Purpose::Init,
        ];
        let s: Vec<Vec<f64>> = ps
            .iter()
            .map(|&p| {
                stream(&rng, |i| {
                    let (a, b) = pair(i);
                    (7, p, a, b)
                })
            })
            .collect();
        for i in 0..ps.len() {
            for j in i + 1..ps.len() {
                let c = corr(&s[i], &s[j]);
                assert!(c.abs() < five_sigma(N), "{:?}/{:?} corr {c}", ps[i], ps[j]);
            }
        }
        let other = PairRng::new(7);
        let t = stream(&other, |i| {
            let (a, b) = pair(i);
            (7, Purpose::DpdNoise, a, b)
        });
        let c = corr(&s[0], &t);
        assert!(c.abs() < five_sigma(N), "seed 6/7 corr {c}");
        // uniform01 (word 2) vs gaussian (words 0,1) from the same call.
        let u: Vec<f64> = (0..N)
            .map(|i| {
                let (a, b) = pair(i);
                rng.uniform01(7, Purpose::DpdNoise, a, b) - 0.5
            })
            .collect();
        let c = corr(&s[0], &u);
        assert!(c.abs() < five_sigma(N), "uniform01/gaussian corr {c}");
    }

    #[test]
    fn correlation_check_has_power() {
        // Negative control: the 5-sigma threshold must catch a weak real correlation.
        let rng = PairRng::new(8);
        let x = stream(&rng, |i| {
            let (a, b) = pair(i);
            (1, Purpose::Init, a, b)
        });
        let y = stream(&rng, |i| {
            let (a, b) = pair(i);
            (2, Purpose::Init, a, b)
        });
        let mixed: Vec<f64> = x.iter().zip(&y).map(|(a, b)| 0.02 * a + b).collect();
        assert!(corr(&x, &mixed) > five_sigma(N));
    }

    #[test]
    #[ignore]
    fn throughput() {
        let rng = PairRng::new(9);
        let n = 50_000_000u32;
        let t = std::time::Instant::now();
        let mut acc = 0.0;
        for i in 0..n {
            acc += rng.uniform_unit_variance(1, Purpose::DpdNoise, i, i ^ 0x55);
        }
        let dt = t.elapsed().as_secs_f64();
        println!(
            "{:.2} ns/call ({:.1} M/s), checksum {acc}",
            dt * 1e9 / n as f64,
            n as f64 / dt / 1e6
        );
    }

    #[test]
    fn batch_matches_scalar() {
        let g = PairRng::new(0xdead_beef_1234);
        let lo: Vec<u32> = (0..1000).map(|k| k * 7).collect();
        let hi: Vec<u32> = (0..1000).map(|k| k * 7 + 1 + k % 13).collect();
        let mut out = vec![0.0; 1000];
        g.uniform_unit_variance_batch(123_456_789_012, Purpose::DpdNoise, &lo, &hi, &mut out);
        for k in 0..1000 {
            let s = g.uniform_unit_variance(123_456_789_012, Purpose::DpdNoise, hi[k], lo[k]);
            assert_eq!(out[k].to_bits(), s.to_bits());
        }
    }
}
