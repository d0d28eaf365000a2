//! A fixed particle in a periodic array (Pan et al., PRE 78, 046706 (2008), Sec. III B):
//! from the mean drag F and streaming velocity U (Eq. 11), with the fluid's viscosity mu and
//! Stokes-Einstein radius R_SE,
//! - U_inf = U + 1.7601 F / (6 pi mu L) (Hasimoto, Eq. 10, simple cubic array of spacing L);
//! - R_S = F / (6 pi mu U_inf) (Eq. 7b);
//! - Cs = F / (pi mu R_SE U_inf) (6 for a no-slip Stokes sphere of radius R_SE);
//! - Re = 2 U_inf rho R_SE / mu (Eq. 12).
//!
//! F is either the measured mean drag or, by default, the total body force on the free
//! particles: in a steady state the two agree exactly on average (momentum balance), and the
//! latter carries no noise, where the measured drag on one particle is dominated by the
//! conservative-force fluctuations. Errors: linear propagation of the standard errors of F,
//! U, mu and R_SE, taken as independent (their covariance is not estimated).

use crate::stats::Estimate;
use std::f64::consts::PI;

/// Hasimoto's coefficient for a simple cubic array (Eq. 10).
pub const HASIMOTO: f64 = 1.7601;

/// The fluid a fixed particle sits in.
#[derive(Clone, Copy, Debug)]
pub struct StokesReference {
    pub mu: (f64, f64),
    pub r_se: (f64, f64),
    /// Mass density n m.
    pub rho: f64,
    /// Array spacing (box length along the flow).
    pub length: f64,
    /// F from the momentum balance (total body force), instead of the measured drag.
    pub force: Option<f64>,
}

/// (u_inf, R_S, Cs, Re) from the inputs (F, U, mu, R_SE).
fn derived(x: [f64; 4], rho: f64, l: f64) -> [f64; 4] {
    let [f, u, mu, r_se] = x;
    let u_inf = u + HASIMOTO * f / (6.0 * PI * mu * l);
    [
        u_inf,
        f / (6.0 * PI * mu * u_inf),
        f / (PI * mu * r_se * u_inf),
        2.0 * u_inf * rho * r_se / mu,
    ]
}

/// The four derived headline numbers, named as in `/results`.
pub fn single_particle(
    measured: &Estimate,
    u: &Estimate,
    r: &StokesReference,
) -> [(&'static str, Estimate); 4] {
    let f = match r.force {
        Some(f) => Estimate {
            mean: f,
            stderr: 0.0,
            n_eff: u.n_eff,
        },
        None => *measured,
    };
    let x = [f.mean, u.mean, r.mu.0, r.r_se.0];
    let sig = [f.stderr, u.stderr, r.mu.1, r.r_se.1];
    let y = derived(x, r.rho, r.length);
    let mut var = [0.0; 4];
    for k in 0..4 {
        if sig[k] == 0.0 {
            continue;
        }
        // Central difference over +-sigma: the linear propagation term of input k.
        let (mut up, mut down) = (x, x);
        up[k] += sig[k];
        down[k] -= sig[k];
        let (a, b) = (derived(up, r.rho, r.length), derived(down, r.rho, r.length));
        for m in 0..4 {
            var[m] += (0.5 * (a[m] - b[m])).powi(2);
        }
    }
    let n_eff = f.n_eff.min(u.n_eff);
    let names = ["u_inf", "stokes_radius", "cs", "reynolds"];
    let mut out = [("", Estimate::default()); 4];
    for m in 0..4 {
        out[m] = (
            names[m],
            Estimate {
                mean: y[m],
                stderr: var[m].sqrt(),
                n_eff,
            },
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stokes_sphere_gives_cs_six() {
        // F = 6 pi mu R U_inf with R = R_SE: Cs = 6 and R_S = R_SE whatever mu, U.
        let (mu, r_se, l, u_inf) = (20.96, 0.213, 10.0, 0.01);
        let f = 6.0 * PI * mu * r_se * u_inf;
        let u = u_inf - HASIMOTO * f / (6.0 * PI * mu * l);
        let est = |m: f64, e: f64| Estimate {
            mean: m,
            stderr: e,
            n_eff: 100.0,
        };
        let r = StokesReference {
            mu: (mu, 0.0),
            r_se: (r_se, 0.0),
            rho: 3.0,
            length: l,
            force: None,
        };
        let out = single_particle(&est(f, 0.01 * f), &est(u, 0.0), &r);
        assert!((out[0].1.mean - u_inf).abs() < 1e-12);
        assert!((out[1].1.mean - r_se).abs() < 1e-12);
        assert!((out[2].1.mean - 6.0).abs() < 1e-10);
        assert!((out[3].1.mean - 2.0 * u_inf * 3.0 * r_se / mu).abs() < 1e-15);
        // A 1 % error in F alone moves Cs by about 1 % (less: U_inf grows with F too).
        let rel = out[2].1.stderr / 6.0;
        assert!(rel > 0.005 && rel < 0.0101, "{rel}");
    }
}
