//! Initial state. Every particle's position and velocity come from its own PCG stream keyed on
//! (seed, global id), so the initial state does not depend on the rank count.

use crate::domain::SimBox;
use rand::Rng;
use rand_pcg::Pcg64;

#[derive(Clone, Debug)]
pub struct InitialParticle {
    pub id: u32,
    pub species: u16,
    pub body: u16,
    pub x: [f64; 3],
    pub v: [f64; 3],
}

/// A particle placed by the scene.
pub struct PlacedSpec {
    pub species: u16,
    pub body: u16,
    pub x: [f64; 3],
}

fn stream(seed: u64, id: u32) -> Pcg64 {
    // Pcg64::new takes (state, stream); distinct odd streams per id give independent sequences.
    Pcg64::new(0xcafef00dd15ea5e5u128 ^ ((seed as u128) << 64), id as u128)
}

/// Box-Muller standard normal from two uniforms in (0, 1].
fn normal(rng: &mut Pcg64) -> f64 {
    let u1: f64 = 1.0 - rng.gen::<f64>();
    let u2: f64 = rng.gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Placed particles get ids 0..n_placed, the fluid (species 0) the ids after them, uniform in
/// the box. Velocities are Maxwell-Boltzmann at kT with the free particles' total momentum
/// removed (summed in id order, so it is the same number on every rank).
pub fn initial_state(
    placed: &[PlacedSpec],
    n_fluid: usize,
    bx: &SimBox,
    kt: f64,
    mass: &[f64],
    frozen: &[bool],
    seed: u64,
) -> Vec<InitialParticle> {
    let mut out = Vec::with_capacity(placed.len() + n_fluid);
    for (i, p) in placed.iter().enumerate() {
        out.push(InitialParticle {
            id: i as u32,
            species: p.species,
            body: p.body,
            x: p.x,
            v: [0.0; 3],
        });
    }
    for k in 0..n_fluid {
        let id = (placed.len() + k) as u32;
        let mut rng = stream(seed, id);
        let x = [
            rng.gen::<f64>() * bx.length[0],
            rng.gen::<f64>() * bx.length[1],
            rng.gen::<f64>() * bx.length[2],
        ];
        out.push(InitialParticle {
            id,
            species: 0,
            body: crate::particles::NO_BODY,
            x,
            v: [0.0; 3],
        });
    }
    let mut p_tot = [0.0; 3];
    let mut m_tot = 0.0;
    for p in out.iter_mut() {
        let s = p.species as usize;
        if frozen[s] {
            continue;
        }
        let mut rng = stream(seed ^ 0x5e_ed0f_7e10_c17e, p.id);
        let sd = (kt / mass[s]).sqrt();
        p.v = [
            sd * normal(&mut rng),
            sd * normal(&mut rng),
            sd * normal(&mut rng),
        ];
        for k in 0..3 {
            p_tot[k] += mass[s] * p.v[k];
        }
        m_tot += mass[s];
    }
    if m_tot > 0.0 {
        let u = [p_tot[0] / m_tot, p_tot[1] / m_tot, p_tot[2] / m_tot];
        for p in out.iter_mut().filter(|p| !frozen[p.species as usize]) {
            for k in 0..3 {
                p.v[k] -= u[k];
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maxwell_boltzmann_without_drift() {
        let bx = SimBox::new([10.0; 3]);
        let s = initial_state(&[], 30000, &bx, 1.0, &[1.0], &[false], 7);
        let mut p = [0.0; 3];
        let mut ke = 0.0;
        for q in &s {
            for k in 0..3 {
                p[k] += q.v[k];
                ke += q.v[k] * q.v[k];
                assert!(q.x[k] >= 0.0 && q.x[k] < 10.0);
            }
        }
        assert!(p.iter().all(|c| c.abs() < 1e-9));
        let t = ke / (3.0 * 30000.0);
        assert!((t - 1.0).abs() < 0.02, "T = {t}");
        let again = initial_state(&[], 30000, &bx, 1.0, &[1.0], &[false], 7);
        assert_eq!(s[123].x, again[123].x);
    }
}
