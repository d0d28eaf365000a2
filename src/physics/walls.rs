//! Two planar walls normal to z, with surfaces at z = 0 and z = h; the fluid lies between.
//! The box of the engine is periodic with height h + 2 t: the upper wall's frozen layer
//! fills [h, h + t), the lower one's [h + t, h + 2 t), which is [-t, 0) seen across the
//! periodic boundary. Layers at least rc thick keep a fluid particle from seeing the far
//! wall through that boundary.
//!
//! A free particle whose move in the first half of the step took it across a surface is
//! reflected at the crossing point (design note `walls.md`): bounce-back sends it back with
//! v -> 2 U_w - v (and v~ likewise), specular reverses the normal component only. The
//! momentum it loses is given to the wall and counts as the wall's drag. Each particle is
//! reflected on the rank that owns it from its own state alone, so the bits do not depend
//! on the rank count. The walls' momentum also takes the reaction of FBC's and EBC's
//! boundary force (`wall_force.rs`) and Lowe-Andersen's exchanges with wall particles.

use super::wall_force::BoundaryForce;
use crate::particles::Particles;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reflection {
    BounceBack,
    Specular,
}

/// Which wall: 0 the lower (z = 0), 1 the upper (z = h).
pub const LOWER: usize = 0;
pub const UPPER: usize = 1;

pub struct Walls {
    /// The fluid's height: the upper surface.
    pub h: f64,
    /// Each wall's velocity (tangential).
    pub velocity: [[f64; 3]; 2],
    pub reflection: Reflection,
    /// Owned particles' positions before the step's move.
    x_old: Vec<[f64; 3]>,
    /// Momentum given to each wall by reflections since the last [`Walls::take_force`], and
    /// the steps it was summed over.
    impulse: [[f64; 3]; 2],
    impulse_steps: u64,
    /// Free particles that ended a step beyond a surface (must stay 0).
    pub escapes: u64,
    /// FBC's or EBC's boundary force (none for the plain frozen layers).
    pub boundary: Option<BoundaryForce>,
}

impl Walls {
    pub fn new(h: f64, velocity: [[f64; 3]; 2], reflection: Reflection) -> Self {
        Walls {
            h,
            velocity,
            reflection,
            x_old: Vec::new(),
            impulse: [[0.0; 3]; 2],
            impulse_steps: 0,
            escapes: 0,
            boundary: None,
        }
    }

    /// Step 4c: the boundary force on the owned free particles; the walls take its reaction.
    pub fn apply_boundary(&mut self, p: &mut Particles, dt: f64) {
        if let Some(b) = &self.boundary {
            let n = p.n_local;
            b.apply(&p.x, &p.species, &mut p.f[..n], &mut self.impulse, dt);
        }
    }

    /// After a neighbour-list rebuild: the boundary force's particles within its reach
    /// until the next one (`margin` the skin).
    pub fn index_near(&mut self, p: &Particles, margin: f64) {
        if let Some(b) = &mut self.boundary {
            let n = p.n_local;
            b.index_near(&p.x[..n], &p.species[..n], margin);
        }
    }

    /// Before the move: remember where the owned particles are.
    pub fn before_move(&mut self, p: &Particles) {
        self.impulse_steps += 1;
        self.x_old.clear();
        self.x_old.extend_from_slice(&p.x[..p.n_local]);
    }

    /// After the move (before wrapping): reflect every free particle that crossed a
    /// surface; count those still beyond one.
    pub fn reflect(&mut self, p: &mut Particles, frozen: &[bool], mass: &[f64], dt: f64) {
        let h = self.h;
        for i in 0..p.n_local {
            let z = p.x[i][2];
            if (0.0..h).contains(&z) {
                continue;
            }
            let s = p.species[i] as usize;
            if frozen[s] {
                continue;
            }
            let old = self.x_old[i];
            // A particle already beyond a surface before the move has escaped earlier.
            if !(0.0..h).contains(&old[2]) {
                self.escapes += 1;
                continue;
            }
            let w = if z < 0.0 { LOWER } else { UPPER };
            let v_before = p.v[i];
            self.bounce(p, i, old, w, dt);
            let m = mass[s];
            for k in 0..3 {
                self.impulse[w][k] -= m * (p.v[i][k] - v_before[k]);
            }
            if !(0.0..h).contains(&p.x[i][2]) {
                self.escapes += 1;
            }
        }
    }

    /// Reflects particle `i`, which moved from `old` across wall `w` in this step.
    fn bounce(&self, p: &mut Particles, i: usize, old: [f64; 3], w: usize, dt: f64) {
        let surface = if w == LOWER { 0.0 } else { self.h };
        let x = p.x[i];
        match self.reflection {
            Reflection::Specular => {
                p.x[i][2] = 2.0 * surface - x[2];
                p.v[i][2] = -p.v[i][2];
                p.vt[i][2] = -p.vt[i][2];
            }
            Reflection::BounceBack => {
                let u = self.velocity[w];
                // Fraction of the move before the crossing; the rest, relative to the
                // wall, is reversed.
                let f = (surface - old[2]) / (x[2] - old[2]);
                let rest = 1.0 - f;
                for k in 0..3 {
                    let d = x[k] - old[k];
                    let crossing = old[k] + f * d;
                    p.x[i][k] = crossing + rest * (2.0 * u[k] * dt - d);
                    p.v[i][k] = 2.0 * u[k] - p.v[i][k];
                    p.vt[i][k] = 2.0 * u[k] - p.vt[i][k];
                }
                // The crossing point is on the surface up to rounding; keep it inside.
                if w == LOWER && p.x[i][2] < 0.0 {
                    p.x[i][2] = 0.0;
                }
                if w == UPPER && p.x[i][2] >= self.h {
                    p.x[i][2] = f64::from_bits(self.h.to_bits() - 1);
                }
            }
        }
    }

    /// Momentum given to each wall outside the reflections (Lowe-Andersen's exchanges).
    pub fn add_momentum(&mut self, q: [[f64; 3]; 2]) {
        for w in 0..2 {
            for k in 0..3 {
                self.impulse[w][k] += q[w][k];
            }
        }
    }

    /// The mean force the reflections gave each wall since the last call: their momentum
    /// over the time it was summed over.
    pub fn take_force(&mut self, dt: f64) -> [[f64; 3]; 2] {
        let t = self.impulse_steps.max(1) as f64 * dt;
        let q = std::mem::take(&mut self.impulse);
        self.impulse_steps = 0;
        q.map(|w| w.map(|c| c / t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::NO_BODY;

    fn one(x_old: [f64; 3], x: [f64; 3], v: [f64; 3]) -> Particles {
        let mut p = Particles::with_capacity(1, 0);
        p.push_local(0, 0, NO_BODY, x_old, v, v, [0.0; 3], [0; 3], &[]);
        p.x[0] = x;
        p
    }

    /// Bounce-back off a resting wall: the particle ends where the reversed rest of its
    /// move takes it, with -v, and the wall takes 2 m v_z of momentum.
    #[test]
    fn bounce_back_reverses_the_rest_of_the_move() {
        let mut w = Walls::new(5.0, [[0.0; 3]; 2], Reflection::BounceBack);
        let mut p = one([1.0, 1.0, 0.1], [1.0, 1.0, 0.1], [0.2, 0.0, -0.3]);
        w.before_move(&p);
        p.x[0] = [1.02, 1.0, -0.2];
        w.reflect(&mut p, &[false], &[1.0], 0.1);
        let x = p.x[0];
        assert!((x[2] - 0.2).abs() < 1e-12, "{x:?}");
        assert!((x[0] - (1.0 - 0.02 / 3.0)).abs() < 1e-12, "{x:?}");
        assert_eq!(p.v[0], [-0.2, 0.0, 0.3]);
        let q = w.take_force(0.1);
        assert!((q[LOWER][2] + 6.0).abs() < 1e-12 && (q[LOWER][0] - 4.0).abs() < 1e-12);
        assert_eq!(w.escapes, 0);
    }

    /// Off a moving wall the velocity relative to the wall is reversed: a particle at rest
    /// in the wall's frame stays at rest in it.
    #[test]
    fn bounce_back_is_relative_to_the_wall() {
        let u = [0.5, 0.0, 0.0];
        let mut w = Walls::new(5.0, [[0.0; 3], u], Reflection::BounceBack);
        let mut p = one([1.0, 1.0, 4.95], [1.0, 1.0, 4.95], [0.5, 0.0, 0.2]);
        w.before_move(&p);
        p.x[0] = [1.05, 1.0, 5.05];
        w.reflect(&mut p, &[false], &[1.0], 0.1);
        assert_eq!(p.v[0], [0.5, 0.0, -0.2]);
        assert!((p.x[0][2] - 4.95).abs() < 1e-12 && (p.x[0][0] - 1.05).abs() < 1e-12);
    }

    #[test]
    fn specular_reverses_the_normal_component_only() {
        let mut w = Walls::new(5.0, [[0.0; 3]; 2], Reflection::Specular);
        let mut p = one([1.0, 1.0, 0.1], [1.0, 1.0, 0.1], [0.2, 0.0, -0.3]);
        w.before_move(&p);
        p.x[0] = [1.02, 1.0, -0.2];
        w.reflect(&mut p, &[false], &[1.0], 0.1);
        assert_eq!(p.x[0], [1.02, 1.0, 0.2]);
        assert_eq!(p.v[0], [0.2, 0.0, 0.3]);
    }

    /// A particle that was already beyond a surface is counted, not moved.
    #[test]
    fn escapes_are_counted() {
        let mut w = Walls::new(5.0, [[0.0; 3]; 2], Reflection::BounceBack);
        let mut p = one([1.0, 1.0, -0.1], [1.0, 1.0, -0.1], [0.0; 3]);
        w.before_move(&p);
        w.reflect(&mut p, &[false], &[1.0], 0.1);
        assert_eq!(w.escapes, 1);
    }
}
