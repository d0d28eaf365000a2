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

/// The inverse mass shared by every free species, if they share one.
fn free_inverse_mass(inv_mass: &[f64], frozen: &[bool]) -> Option<f64> {
    let mut free = inv_mass
        .iter()
        .zip(frozen)
        .filter(|(_, &f)| !f)
        .map(|(&m, _)| m);
    let im = free.next()?;
    free.all(|m| m == im).then_some(im)
}

/// Calls `free` on each maximal run of consecutive owned free particles and `rigid` on each
/// frozen one, in index order. Cell-sorted walls and bodies leave long runs, over which the
/// kicks run as flat arrays of x, y and z that vectorise.
fn by_runs(
    p: &mut Particles,
    frozen: &[bool],
    mut free: impl FnMut(&mut Particles, std::ops::Range<usize>),
    mut rigid: impl FnMut(&mut Particles, usize),
) {
    let n = p.n_local;
    if !frozen.contains(&true) {
        return free(p, 0..n);
    }
    let mut i = 0;
    while i < n {
        if frozen[p.species[i] as usize] {
            rigid(p, i);
            i += 1;
            continue;
        }
        let start = i;
        while i < n && !frozen[p.species[i] as usize] {
            i += 1;
        }
        free(p, start..i);
    }
}

impl ModifiedVerlet {
    /// Steps 1, 2 and the first half kick of particles `r`, all of inverse mass `im`.
    fn first_flat(&self, p: &mut Particles, r: std::ops::Range<usize>, im: f64) {
        let (dt, ldt, hdt2) = (self.dt, self.lambda * self.dt, 0.5 * self.dt * self.dt);
        let hdt = 0.5 * self.dt;
        let x = p.x[r.clone()].as_flattened_mut();
        let v = p.v[r.clone()].as_flattened_mut();
        let vt = p.vt[r.clone()].as_flattened_mut();
        let f = p.f[r].as_flattened();
        for (((x, v), vt), f) in x.iter_mut().zip(v).zip(vt).zip(f) {
            let a = f * im;
            *x += dt * *v + hdt2 * a;
            *vt = *v + ldt * a;
            *v += hdt * a;
        }
    }

    /// The second half kick of particles `r`, all of inverse mass `im`.
    fn second_flat(&self, p: &mut Particles, r: std::ops::Range<usize>, im: f64) {
        let hdt = 0.5 * self.dt;
        let v = p.v[r.clone()].as_flattened_mut();
        for (v, f) in v.iter_mut().zip(p.f[r].as_flattened()) {
            *v += hdt * f * im;
        }
    }
}

/// Frozen particles move rigidly with their own velocity (a moving wall's; zero for a fixed
/// body), which also enters the pair force as v~.
fn move_rigidly(p: &mut Particles, i: usize, dt: f64) {
    let v = p.v[i];
    for k in 0..3 {
        p.x[i][k] += dt * v[k];
    }
    p.vt[i] = v;
}

impl Integrator for ModifiedVerlet {
    fn first_half(&self, p: &mut Particles, inv_mass: &[f64], frozen: &[bool]) {
        let (dt, ldt, hdt2) = (self.dt, self.lambda * self.dt, 0.5 * self.dt * self.dt);
        let hdt = 0.5 * self.dt;
        if let Some(im) = free_inverse_mass(inv_mass, frozen) {
            // The same arithmetic per element as the loop below: the same bits.
            by_runs(
                p,
                frozen,
                |p, r| self.first_flat(p, r, im),
                |p, i| move_rigidly(p, i, dt),
            );
            return;
        }
        for i in 0..p.n_local {
            let s = p.species[i] as usize;
            if frozen[s] {
                move_rigidly(p, i, dt);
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
        if let Some(im) = free_inverse_mass(inv_mass, frozen) {
            by_runs(p, frozen, |p, r| self.second_flat(p, r, im), |_, _| {});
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

    /// Free and frozen particles interleaved in runs: the flat kicks over the runs give the
    /// bits of the particle-by-particle loop (the path taken when masses differ).
    #[test]
    fn runs_of_free_particles_match_the_loop_bit_for_bit() {
        let species = [0u16, 0, 1, 0, 1, 1, 0, 0, 0, 1];
        let mut p = Particles::with_capacity(species.len(), 0);
        for (k, &s) in species.iter().enumerate() {
            let c = k as f64;
            p.push_local(
                k as u32,
                s,
                NO_BODY,
                [0.1 * c, 1.3 - 0.2 * c, 0.7 * c],
                [0.3 - 0.1 * c, 0.05 * c, -0.2],
                [0.0; 3],
                [1.1 * c - 4.0, 0.37, -0.9 * c],
                [0; 3],
                &[],
            );
        }
        let vv = ModifiedVerlet {
            dt: 0.013,
            lambda: 0.65,
        };
        let frozen = [false, true];
        let mut runs = p.clone();
        vv.first_half(&mut runs, &[0.8, 0.8], &frozen);
        vv.second_half(&mut runs, &[0.8, 0.8], &frozen);
        // A third, unused species of another mass sends the same particles down the loop.
        let mut looped = p.clone();
        vv.first_half(&mut looped, &[0.8, 0.8, 0.5], &[false, true, false]);
        vv.second_half(&mut looped, &[0.8, 0.8, 0.5], &[false, true, false]);
        let bits = |q: &Particles| -> Vec<u64> {
            [&q.x, &q.v, &q.vt]
                .iter()
                .flat_map(|a| a.iter().flatten().map(|c| c.to_bits()))
                .collect()
        };
        assert_eq!(bits(&runs), bits(&looped));
        // The frozen ones moved rigidly and kept v~ = v.
        assert_eq!(runs.x[2][0], p.x[2][0] + 0.013 * p.v[2][0]);
        assert_eq!(runs.vt[5], p.v[5]);
        assert_ne!(runs.x[0], p.x[0]);
    }
}
