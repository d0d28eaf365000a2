//! Per-pair force evaluators. Each is a tiny struct with one `#[inline]` method, used by the
//! one generic pair loop in [`super::pair_loop`]. A pair is always evaluated in canonical
//! orientation: `lo` is the particle with the lower global id, `dr = x_lo - x_hi`
//! (minimum image), `dv = v~_lo - v~_hi`, so every rank computes the same bits.

use crate::rng::{PairRng, Purpose};

/// What the pair loop hands an evaluator.
pub struct PairArgs<'a> {
    pub r2: f64,
    pub dr: &'a [f64; 3],
    pub dv: &'a [f64; 3],
    /// a_ij = sqrt(a_i a_j) (Eq. 2), looked up by the loop.
    pub a_ij: f64,
    pub id_lo: u32,
    pub id_hi: u32,
}

/// A pairwise central force. Returns `F/r`, so that the force on `lo` is `F/r * dr`.
pub trait PairForce {
    /// Ghosts must carry v~ (forwarded every step) when this is true.
    const NEEDS_VELOCITY: bool;
    fn f_over_r(&self, p: &PairArgs) -> f64;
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
    fn f_over_r(&self, p: &PairArgs) -> f64 {
        let r = p.r2.sqrt();
        p.a_ij * (1.0 - r * self.inv_rc) / r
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

impl<E: Envelope> PairForce for Dpd<E> {
    const NEEDS_VELOCITY: bool = true;
    #[inline(always)]
    fn f_over_r(&self, p: &PairArgs) -> f64 {
        let r = p.r2.sqrt();
        let inv_r = 1.0 / r;
        let w = 1.0 - r * self.inv_rc;
        let wr = self.envelope.w_r(w);
        let e_dv = (p.dr[0] * p.dv[0] + p.dr[1] * p.dv[1] + p.dr[2] * p.dv[2]) * inv_r;
        let xi = if self.gaussian {
            self.rng.gaussian(self.step, Purpose::DpdNoise, p.id_lo, p.id_hi)
        } else {
            self.rng.uniform_unit_variance(self.step, Purpose::DpdNoise, p.id_lo, p.id_hi)
        };
        (p.a_ij * w + wr * (self.sigma_dt * xi - self.gamma * wr * e_dv)) * inv_r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args<'a>(dr: &'a [f64; 3], dv: &'a [f64; 3]) -> PairArgs<'a> {
        PairArgs { r2: dr.iter().map(|x| x * x).sum(), dr, dv, a_ij: 25.0, id_lo: 3, id_hi: 9 }
    }

    #[test]
    fn conservative_force_is_minus_gradient_of_potential() {
        // U(r) = a rc/2 (1 - r/rc)^2, F = -dU/dr = a (1 - r/rc).
        let c = Conservative { inv_rc: 1.0 };
        let u = |r: f64| 25.0 * 0.5 * (1.0 - r).powi(2);
        for &r in &[0.1, 0.37, 0.5, 0.81, 0.99] {
            let dr = [r, 0.0, 0.0];
            let f = c.f_over_r(&args(&dr, &[0.0; 3])) * r;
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
        let d = Dpd { inv_rc: 1.0, gamma: 4.5, sigma_dt: 0.0, envelope: Linear, rng: PairRng::new(1), step: 0, gaussian: false };
        let dr = [0.5, 0.0, 0.0];
        let at_rest = d.f_over_r(&args(&dr, &[0.0; 3]));
        // lo moving away from hi along +e: the dissipative force pulls it back.
        let leaving = d.f_over_r(&args(&dr, &[1.0, 0.0, 0.0]));
        assert!(leaving < at_rest);
        assert!((at_rest - (at_rest - leaving) - leaving).abs() < 1e-12);
        assert!(((at_rest - leaving) * 0.5 - 4.5 * 0.25).abs() < 1e-12);
    }
}
