//! Per-pair force evaluators. Each is a tiny struct with one `#[inline]` method, used by the
//! one generic pair loop in [`super::pair_loop`]. A pair is always evaluated in canonical
//! orientation: `lo` is the particle with the lower global id, `dr = x_lo - x_hi`
//! (minimum image), `dv = v~_lo - v~_hi`, so every rank computes the same bits.

use crate::rng::{PairRng, Purpose};

/// A batch of pairs within rc, in structure-of-arrays form. `dr_dv` = (x_lo - x_hi).(v~_lo -
/// v~_hi), which is unchanged under lo <-> hi, so it needs no orientation.
pub struct PairBatch<'a> {
    pub r2: &'a [f64],
    pub dr_dv: &'a [f64],
    /// a_ij = sqrt(a_i a_j) (Eq. 2), looked up by the loop.
    pub a_ij: &'a [f64],
    pub id_lo: &'a [u32],
    pub id_hi: &'a [u32],
}

/// A pairwise central force. Returns `F/r`, so that the force on i is `F/r * (x_i - x_j)`.
pub trait PairForce {
    /// Ghosts must carry v~ (forwarded every step) when this is true.
    const NEEDS_VELOCITY: bool;
    fn f_over_r(&self, r2: f64, dr_dv: f64, a_ij: f64, id_lo: u32, id_hi: u32) -> f64;
    /// The same for a batch, bit for bit; `noise` is scratch as long as `out`.
    fn f_over_r_batch(&self, b: &PairBatch, _noise: &mut [f64], out: &mut [f64]) {
        for k in 0..out.len() {
            out[k] = self.f_over_r(b.r2[k], b.dr_dv[k], b.a_ij[k], b.id_lo[k], b.id_hi[k]);
        }
    }
}

/// Envelope w_R(r) = (1 - r/rc)^k (Eq. 4) as a function of w = 1 - r/rc.
pub trait Envelope {
    fn w_r(&self, w: f64) -> f64;
}

/// k = 1: original DPD.
pub struct Linear;
impl Envelope for Linear {
    #[inline(always)]
    fn w_r(&self, w: f64) -> f64 {
        w
    }
}

/// k = 1/4 with two square roots instead of `powf`.
pub struct QuarterPower;
impl Envelope for QuarterPower {
    #[inline(always)]
    fn w_r(&self, w: f64) -> f64 {
        w.sqrt().sqrt()
    }
}

/// Any other k.
pub struct Power(pub f64);
impl Envelope for Power {
    #[inline(always)]
    fn w_r(&self, w: f64) -> f64 {
        w.powf(self.0)
    }
}

/// Conservative force only, F^C = a_ij (1 - r/rc) e_ij (Eq. 2).
pub struct Conservative {
    pub inv_rc: f64,
}

impl PairForce for Conservative {
    const NEEDS_VELOCITY: bool = false;
    #[inline(always)]
    fn f_over_r(&self, r2: f64, _dr_dv: f64, a_ij: f64, _lo: u32, _hi: u32) -> f64 {
        let r = r2.sqrt();
        a_ij * (1.0 - r * self.inv_rc) / r
    }

    fn f_over_r_batch(&self, b: &PairBatch, _noise: &mut [f64], out: &mut [f64]) {
        let n = out.len().min(b.r2.len()).min(b.a_ij.len());
        let (r2, a, out) = (&b.r2[..n], &b.a_ij[..n], &mut out[..n]);
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::vector().avx512 {
            // SAFETY: AVX-512F was detected.
            unsafe { self.batch_avx512(r2, a, out) };
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::vector().avx2 {
            // SAFETY: AVX2 was detected.
            unsafe { self.batch_avx2(r2, a, out) };
            return;
        }
        self.batch_loop(r2, a, out)
    }
}

impl Conservative {
    #[inline(always)]
    fn batch_loop(&self, r2: &[f64], a: &[f64], out: &mut [f64]) {
        for k in 0..out.len().min(r2.len()).min(a.len()) {
            out[k] = self.f_over_r(r2[k], 0.0, a[k], 0, 0);
        }
    }

    /// The batch loop compiled for AVX-512F, which the compiler vectorises eight wide: the
    /// same operations in the same order, so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn batch_avx512(&self, r2: &[f64], a: &[f64], out: &mut [f64]) {
        self.batch_loop(r2, a, out)
    }

    /// The same loop compiled for AVX2 (four wide).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn batch_avx2(&self, r2: &[f64], a: &[f64], out: &mut [f64]) {
        self.batch_loop(r2, a, out)
    }
}

/// Full DPD pair force, Eqs. 1-4: F = [a_ij w - gamma w_R^2 (e.dv) + sigma w_R xi / sqrt(dt)] e,
/// with w = 1 - r/rc, sigma^2 = 2 gamma kBT (Eq. 3b) and xi = xi_ji of unit variance, drawn
/// from the pair-keyed generator at (seed, step, DpdNoise, id_lo, id_hi).
pub struct Dpd<E: Envelope> {
    pub inv_rc: f64,
    pub gamma: f64,
    /// sigma / sqrt(dt).
    pub sigma_dt: f64,
    pub envelope: E,
    pub rng: PairRng,
    pub step: u64,
    pub gaussian: bool,
}

impl<E: Envelope> Dpd<E> {
    pub fn new(
        envelope: E,
        inv_rc: f64,
        gamma: f64,
        sigma_dt: f64,
        rng: PairRng,
        gaussian: bool,
    ) -> Self {
        Dpd {
            inv_rc,
            gamma,
            sigma_dt,
            envelope,
            rng,
            step: 0,
            gaussian,
        }
    }

    /// The formula, shared by the scalar and the batch path so both give the same bits.
    #[inline(always)]
    fn core(&self, r2: f64, dr_dv: f64, a_ij: f64, xi: f64) -> f64 {
        let r = r2.sqrt();
        let inv_r = 1.0 / r;
        let w = 1.0 - r * self.inv_rc;
        let wr = self.envelope.w_r(w);
        let e_dv = dr_dv * inv_r;
        (a_ij * w + wr * (self.sigma_dt * xi - self.gamma * wr * e_dv)) * inv_r
    }

    /// The batch's formula loop, inlined into each of the unit-specific copies below.
    #[inline(always)]
    fn core_loop(&self, r2: &[f64], dd: &[f64], a: &[f64], xi: &[f64], out: &mut [f64]) {
        let n = out
            .len()
            .min(r2.len())
            .min(dd.len())
            .min(a.len())
            .min(xi.len());
        for k in 0..n {
            out[k] = self.core(r2[k], dd[k], a[k], xi[k]);
        }
    }

    /// [`Self::core_loop`] compiled for AVX-512F (vectorised eight wide by the compiler;
    /// same operations, same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn core_avx512(&self, r2: &[f64], dd: &[f64], a: &[f64], xi: &[f64], out: &mut [f64]) {
        self.core_loop(r2, dd, a, xi, out)
    }

    /// [`Self::core_loop`] compiled for AVX2 (four wide).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn core_avx2(&self, r2: &[f64], dd: &[f64], a: &[f64], xi: &[f64], out: &mut [f64]) {
        self.core_loop(r2, dd, a, xi, out)
    }

    #[inline(always)]
    fn noise(&self, lo: u32, hi: u32) -> f64 {
        if self.gaussian {
            self.rng.gaussian(self.step, Purpose::DpdNoise, lo, hi)
        } else {
            self.rng
                .uniform_unit_variance(self.step, Purpose::DpdNoise, lo, hi)
        }
    }
}

impl<E: Envelope> PairForce for Dpd<E> {
    const NEEDS_VELOCITY: bool = true;
    #[inline(always)]
    fn f_over_r(&self, r2: f64, dr_dv: f64, a_ij: f64, lo: u32, hi: u32) -> f64 {
        self.core(r2, dr_dv, a_ij, self.noise(lo, hi))
    }

    fn f_over_r_batch(&self, b: &PairBatch, noise: &mut [f64], out: &mut [f64]) {
        let n = out.len();
        let noise = &mut noise[..n];
        if self.gaussian {
            for k in 0..n {
                noise[k] = self.noise(b.id_lo[k], b.id_hi[k]);
            }
        } else {
            self.rng.uniform_unit_variance_batch(
                self.step,
                Purpose::DpdNoise,
                &b.id_lo[..n],
                &b.id_hi[..n],
                noise,
            );
        }
        let (r2, dd, a) = (&b.r2[..n], &b.dr_dv[..n], &b.a_ij[..n]);
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::vector().avx512 {
            // SAFETY: AVX-512F was detected.
            unsafe { self.core_avx512(r2, dd, a, noise, out) };
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::vector().avx2 {
            // SAFETY: AVX2 was detected.
            unsafe { self.core_avx2(r2, dd, a, noise, out) };
            return;
        }
        self.core_loop(r2, dd, a, noise, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval<F: PairForce>(f: &F, dr: &[f64; 3], dv: &[f64; 3]) -> f64 {
        let r2 = dr.iter().map(|x| x * x).sum();
        let dd = dr[0] * dv[0] + dr[1] * dv[1] + dr[2] * dv[2];
        f.f_over_r(r2, dd, 25.0, 3, 9)
    }

    #[test]
    fn conservative_force_is_minus_gradient_of_potential() {
        // U(r) = a rc/2 (1 - r/rc)^2, F = -dU/dr = a (1 - r/rc).
        let c = Conservative { inv_rc: 1.0 };
        let u = |r: f64| 25.0 * 0.5 * (1.0 - r).powi(2);
        for &r in &[0.1, 0.37, 0.5, 0.81, 0.99] {
            let dr = [r, 0.0, 0.0];
            let f = eval(&c, &dr, &[0.0; 3]) * r;
            let h = 1e-6;
            let fd = -(u(r + h) - u(r - h)) / (2.0 * h);
            assert!((f - fd).abs() < 1e-7, "r={r}: {f} vs {fd}");
        }
    }

    #[test]
    fn envelopes_match_pow() {
        for &w in &[0.01, 0.3, 0.77, 1.0] {
            assert!((QuarterPower.w_r(w) - w.powf(0.25)).abs() < 1e-15);
            assert_eq!(Linear.w_r(w), w);
        }
    }

    #[test]
    fn dissipative_part_opposes_approach() {
        let d = Dpd {
            inv_rc: 1.0,
            gamma: 4.5,
            sigma_dt: 0.0,
            envelope: Linear,
            rng: PairRng::new(1),
            step: 0,
            gaussian: false,
        };
        let dr = [0.5, 0.0, 0.0];
        let at_rest = eval(&d, &dr, &[0.0; 3]);
        // lo moving away from hi along +e: the dissipative force pulls it back.
        let leaving = eval(&d, &dr, &[1.0, 0.0, 0.0]);
        // At rest only the conservative part: a w / r = 25 (0.5) / 0.5.
        assert!((at_rest - 25.0).abs() < 1e-12, "{at_rest}");
        assert!(leaving < at_rest);
        assert!(((at_rest - leaving) * 0.5 - 4.5 * 0.25).abs() < 1e-12);
    }

    #[test]
    fn batch_equals_scalar_bit_for_bit() {
        let v = crate::cpu::vector();
        let what = if v.avx512 {
            "AVX-512F and AVX2 formula loops and Philox noise against scalar"
        } else if v.avx2 {
            "AVX2 formula loop and Philox noise against scalar (AVX-512F skipped: not here)"
        } else {
            "skipped: scalar only (the batch is the scalar loop)"
        };
        crate::cpu::report_test_path("pair::batch_equals_scalar_bit_for_bit", what);
        for gaussian in [false, true] {
            let d = Dpd {
                inv_rc: 1.0,
                gamma: 4.5,
                sigma_dt: 30.0,
                envelope: QuarterPower,
                rng: PairRng::new(5),
                step: 77,
                gaussian,
            };
            let n = 100;
            let r2: Vec<f64> = (0..n).map(|k| 0.01 + 0.0098 * k as f64).collect();
            let dd: Vec<f64> = (0..n).map(|k| (k as f64 - 50.0) * 0.013).collect();
            let a = vec![25.0; n];
            let lo: Vec<u32> = (0..n as u32).collect();
            let hi: Vec<u32> = (0..n as u32).map(|k| 1000 + 3 * k).collect();
            let b = PairBatch {
                r2: &r2,
                dr_dv: &dd,
                a_ij: &a,
                id_lo: &lo,
                id_hi: &hi,
            };
            let mut out = vec![0.0; n];
            let mut noise = vec![0.0; n];
            d.f_over_r_batch(&b, &mut noise, &mut out);
            for k in 0..n {
                assert_eq!(
                    out[k].to_bits(),
                    d.f_over_r(r2[k], dd[k], 25.0, lo[k], hi[k]).to_bits()
                );
            }
            // The AVX2 loop also where AVX-512F took the batch.
            #[cfg(target_arch = "x86_64")]
            if v.avx2 {
                let mut out2 = vec![0.0; n];
                // SAFETY: AVX2 was detected.
                unsafe { d.core_avx2(&r2, &dd, &a, &noise, &mut out2) };
                assert!(out
                    .iter()
                    .zip(&out2)
                    .all(|(a, b)| a.to_bits() == b.to_bits()));
            }
        }
    }
}
