//! Modified velocity-Verlet of Groot and Warren (J. Chem. Phys. 107, 4423 (1997), Eq. 16):
//! 1. r(t+dt) = r(t) + dt v(t) + dt^2/2 f(t)/m
//! 2. v~ = v(t) + lambda dt f(t)/m
//! 3. f(t+dt) = f(r(t+dt), v~)
//! 4. v(t+dt) = v(t) + dt/2 (f(t) + f(t+dt))/m
//!
//! Step 4 is split into two half kicks (one in `first_half`, one in `second_half`); the
//! rounding differs from the one-line form but is the same on every rank.

use crate::particles::Particles;

/// Advances owned particles; frozen species move rigidly with their velocity (zero for a
/// fixed body).
pub trait Integrator {
    /// Steps 1, 2 and the first half kick.
    fn first_half(&self, p: &mut Particles, inv_mass: &[f64], frozen: &[bool]);
    /// The second half kick with the new forces.
    fn second_half(&self, p: &mut Particles, inv_mass: &[f64], frozen: &[bool]);
}

pub struct ModifiedVerlet {
    pub dt: f64,
    pub lambda: f64,
}

/// The inverse mass when every species has the same one and none is frozen (the fluid
/// scenes): the kicks then run over x, y and z of all particles as one flat array, which
/// vectorises. The arithmetic of each element is the general loop's, so are the bits.
fn uniform(inv_mass: &[f64], frozen: &[bool]) -> Option<f64> {
    let im = *inv_mass.first()?;
    (frozen.iter().all(|&f| !f) && inv_mass.iter().all(|&m| m == im)).then_some(im)
}

impl Integrator for ModifiedVerlet {
    fn first_half(&self, p: &mut Particles, inv_mass: &[f64], frozen: &[bool]) {
        let (dt, ldt, hdt2) = (self.dt, self.lambda * self.dt, 0.5 * self.dt * self.dt);
        let hdt = 0.5 * self.dt;
        if let Some(im) = uniform(inv_mass, frozen) {
            let n = p.n_local;
            let x = p.x[..n].as_flattened_mut();
            let v = p.v[..n].as_flattened_mut();
            let vt = p.vt[..n].as_flattened_mut();
            let f = p.f[..n].as_flattened();
            for (((x, v), vt), f) in x.iter_mut().zip(v).zip(vt).zip(f) {
                let a = f * im;
                *x += dt * *v + hdt2 * a;
                *vt = *v + ldt * a;
                *v += hdt * a;
            }
            return;
        }
        for i in 0..p.n_local {
            let s = p.species[i] as usize;
            if frozen[s] {
                // Frozen particles move rigidly with their own velocity (a moving wall's;
                // zero for a fixed body), which also enters the pair force as v~.
                let v = p.v[i];
                for k in 0..3 {
                    p.x[i][k] += dt * v[k];
                }
                p.vt[i] = v;
                continue;
            }
            let im = inv_mass[s];
            let (x, v, f) = (&mut p.x[i], &mut p.v[i], &p.f[i]);
            for k in 0..3 {
                let a = f[k] * im;
                x[k] += dt * v[k] + hdt2 * a;
                p.vt[i][k] = v[k] + ldt * a;
                v[k] += hdt * a;
            }
        }
    }

    fn second_half(&self, p: &mut Particles, inv_mass: &[f64], frozen: &[bool]) {
        let hdt = 0.5 * self.dt;
        if let Some(im) = uniform(inv_mass, frozen) {
            let n = p.n_local;
            let v = p.v[..n].as_flattened_mut();
            for (v, f) in v.iter_mut().zip(p.f[..n].as_flattened()) {
                *v += hdt * f * im;
            }
            return;
        }
        for i in 0..p.n_local {
            let s = p.species[i] as usize;
            if frozen[s] {
                continue;
            }
            let im = inv_mass[s];
            let (v, f) = (&mut p.v[i], &p.f[i]);
            for k in 0..3 {
                v[k] += hdt * f[k] * im;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::NO_BODY;

    #[test]
    fn constant_force_is_integrated_exactly() {
        // Under a constant force velocity-Verlet is exact: x = x0 + v0 t + f t^2 / 2.
        let mut p = Particles::with_capacity(1, 0);
        p.push_local(
            0,
            0,
            NO_BODY,
            [0.0; 3],
            [1.0, 0.0, 0.0],
            [0.0; 3],
            [0.5, 0.0, 0.0],
            [0; 3],
            &[],
        );
        let vv = ModifiedVerlet {
            dt: 0.01,
            lambda: 0.65,
        };
        for _ in 0..100 {
            vv.first_half(&mut p, &[1.0], &[false]);
            vv.second_half(&mut p, &[1.0], &[false]);
        }
        assert!((p.x[0][0] - (1.0 + 0.25)).abs() < 1e-12);
        assert!((p.v[0][0] - 1.5).abs() < 1e-12);
    }
}
