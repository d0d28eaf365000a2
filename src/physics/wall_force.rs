//! The boundary forces of the two wall models of the paper's Table IV (design note
//! `walls.md`). They act on free particles within rc of a surface in place of the frozen
//! layers' conservative force; the layers keep their dissipative and random forces, which
//! carry the wall's velocity into the fluid.
//! - **FBC** (Pivkin and Karniadakis, J. Comput. Phys. 207, 114 (2005); adaptive: PRL 96,
//!   206001 (2006)): the normal force of a uniform half-space of number density n beyond
//!   the surface, F(h) = pi n a (rc - h)^3 (rc + 3 h) / (12 rc) at distance h, plus a
//!   correction per bin k of h, which moves particles from bin k to bin k + 1: each update
//!   adds K (n_k - n_{k+1}) / n_interior (the last bin against the interior), until the
//!   density next to the wall is that of the interior.
//! - **EBC** (Fedosov, Pivkin and Karniadakis, J. Comput. Phys. 227, 2540 (2008)): the
//!   normal force of a half-space with the fluid's own structure,
//!   F(h) = n \int_{r > h} g(r) a (1 - r/rc) cos(theta) dV = pi n \int_h^rc g(r) a (1 - r/rc)
//!   (r^2 - h^2) dr (the cap integral done over the polar angle first; g = 1 gives FBC's),
//!   plus an adaptive shear force: the tangential velocity of two bins next to the surface
//!   extrapolated to it, v_s = 1.5 v_0 - 0.5 v_1, drives an integral controller
//!   F_s += K (v_s - U_w), and each particle at h < r_s feels -F_s (1 - h / r_s)^p.
//!
//! The controllers change only from integer sums over all ranks (the caller reduces
//! [`BoundaryForce::sums_mut`] before [`BoundaryForce::update`]), so the forces, and with
//! them the trajectory, are the same bits on any rank count.

use crate::particles::Particles;
use std::f64::consts::PI;

/// Velocities enter the shear controller's sums in fixed point with this scale.
const VELOCITY_SCALE: f64 = (1u64 << 32) as f64;

/// F(h) at equally spaced h in [0, rc], linearly interpolated; 0 from rc on.
#[derive(Clone, Debug)]
pub struct NormalTable {
    rc: f64,
    inv_dh: f64,
    f: Vec<f64>,
}

impl NormalTable {
    fn tabulate(rc: f64, nodes: usize, force: impl Fn(f64) -> f64) -> Self {
        let dh = rc / nodes as f64;
        NormalTable {
            rc,
            inv_dh: 1.0 / dh,
            f: (0..=nodes).map(|k| force(k as f64 * dh)).collect(),
        }
    }

    /// FBC: a uniform half-space of number density `n`.
    pub fn uniform(n: f64, a: f64, rc: f64, nodes: usize) -> Self {
        Self::tabulate(rc, nodes, |h| {
            PI * n * a * (rc - h).powi(3) * (rc + 3.0 * h) / (12.0 * rc)
        })
    }

    /// EBC: a half-space with radial distribution `g` (tabulated at bin centres `r`).
    pub fn from_rdf(n: f64, a: f64, rc: f64, r: &[f64], g: &[f64], nodes: usize) -> Self {
        let g_at = |x: f64| interpolate(r, g, x);
        Self::tabulate(rc, nodes, |h| {
            // Composite Simpson over [h, rc]; the integrand is smooth where g is.
            let m = 400;
            let dr = (rc - h) / m as f64;
            let f = |x: f64| g_at(x) * a * (1.0 - x / rc) * (x * x - h * h);
            let mut s = f(h) + f(rc);
            for k in 1..m {
                let w = if k % 2 == 1 { 4.0 } else { 2.0 };
                s += w * f(h + k as f64 * dr);
            }
            PI * n * s * dr / 3.0
        })
    }

    #[inline]
    pub fn at(&self, h: f64) -> f64 {
        if h >= self.rc {
            return 0.0;
        }
        let s = h.max(0.0) * self.inv_dh;
        let k = (s as usize).min(self.f.len() - 2);
        let t = s - k as f64;
        self.f[k] * (1.0 - t) + self.f[k + 1] * t
    }
}

/// Piecewise-linear interpolation through (x_k, y_k), constant beyond the ends.
fn interpolate(x: &[f64], y: &[f64], at: f64) -> f64 {
    if at <= x[0] {
        return y[0];
    }
    match x.iter().position(|&xk| xk >= at) {
        None => y[y.len() - 1],
        Some(k) => {
            let t = (at - x[k - 1]) / (x[k] - x[k - 1]);
            y[k - 1] * (1.0 - t) + y[k] * t
        }
    }
}

/// FBC's adaptive density correction: per wall, `bins` bins over 0 <= h < rc.
#[derive(Clone, Debug)]
pub struct DensityControl {
    pub bins: usize,
    pub gain: f64,
    /// Added normal force per wall and bin (into the fluid).
    pub correction: [Vec<f64>; 2],
}

/// EBC's adaptive shear force: per wall, two bins over 0 < h < `range`.
#[derive(Clone, Debug)]
pub struct ShearControl {
    pub range: f64,
    pub power: f64,
    pub gain: f64,
    /// The near-wall layer's Navier slip length b that the controller compensates: it drives
    /// v_s + b dv/dh (dv/dh from the two bins) to the wall's velocity, so that the interior's
    /// profile, not the layer's, extrapolates to it (0: the paper's controller).
    pub slip_length: f64,
    /// The tangential force F_s of each wall (x, y).
    pub force: [[f64; 2]; 2],
}

impl ShearControl {
    /// The controlled velocity at the surface from the two bins' means (centres range/4 and
    /// 3 range/4): 1.5 v_0 - 0.5 v_1, plus b (v_1 - v_0) / (range/2).
    fn surface_velocity(&self, v0: f64, v1: f64) -> f64 {
        let v_s = 1.5 * v0 - 0.5 * v1;
        match self.slip_length {
            0.0 => v_s,
            b => v_s + b * (v1 - v0) / (0.5 * self.range),
        }
    }
}

/// What a wall model asks of [`BoundaryForce`].
pub struct BoundarySpec {
    pub gap: f64,
    pub rc: f64,
    pub normal: NormalTable,
    /// Scale of the normal force per species (sqrt(a_s / a_fluid)).
    pub species_scale: Vec<f64>,
    /// Which species move (the frozen ones feel no boundary force).
    pub species_free: Vec<bool>,
    pub density: Option<DensityControl>,
    pub shear: Option<ShearControl>,
    pub update_every: u64,
    pub wall_velocity: [[f64; 3]; 2],
    /// Free particles in the gap (for the interior density FBC aims at).
    pub n_free: f64,
    /// Area of a wall, Lx Ly.
    pub area: f64,
}

/// A controller whose correction left its bound: the run stops instead of driving the fluid
/// with an ever larger force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Runaway {
    pub wall: usize,
    /// "density correction" or "shear force".
    pub what: &'static str,
    pub value: f64,
    pub limit: f64,
}

/// The boundary force of FBC or EBC with its controllers.
pub struct BoundaryForce {
    pub spec: BoundarySpec,
    /// This rank's sums since the last update: density counts (2 bins_d), then per wall
    /// the shear bins' (count, vx, vy) twice.
    sums: Vec<i64>,
    /// Steps sampled since the last update (the same on every rank).
    pub sampled: u64,
    /// Controller updates done.
    pub updates: u64,
    /// Owned free particles within reach + margin of a surface when they were last indexed
    /// (at each neighbour-list rebuild): no other particle comes within reach before the
    /// next one, so the force and the samples visit only these, in index order (the same
    /// sums). Until indexed, every particle is visited.
    near: Vec<u32>,
    indexed: bool,
}

/// Which wall of a gap `gap` wide is nearer to `z` (0 the lower), and the distance to it.
#[inline]
fn nearest(gap: f64, z: f64) -> (usize, f64) {
    let up = gap - z;
    if z <= up {
        (0, z)
    } else {
        (1, up)
    }
}

/// The indexed particles `near` (empty until indexed), or all of `0..n` when not indexed.
fn visited(near: &[u32], indexed: bool, n: usize) -> impl Iterator<Item = usize> + '_ {
    let all = (!indexed).then_some(0..n).into_iter().flatten();
    all.chain(near.iter().map(|&i| i as usize))
}

impl BoundaryForce {
    pub fn new(spec: BoundarySpec) -> Self {
        let n =
            spec.density.as_ref().map_or(0, |d| 2 * d.bins) + spec.shear.as_ref().map_or(0, |_| 12);
        BoundaryForce {
            spec,
            sums: vec![0; n],
            sampled: 0,
            updates: 0,
            near: Vec::new(),
            indexed: false,
        }
    }

    pub fn has_controllers(&self) -> bool {
        !self.sums.is_empty()
    }

    /// The distance within which the force or a controller acts on a particle.
    fn reach(&self) -> f64 {
        let shear_range = self.spec.shear.as_ref().map_or(0.0, |c| c.range);
        self.spec.rc.max(shear_range)
    }

    /// Indexes the owned free particles within reach + `margin` of a surface. `margin` must
    /// bound how far any particle moves before the next indexing: the skin, since the list
    /// is rebuilt before any particle moves skin / 2 from where it was built (or from here).
    pub fn index_near(&mut self, x: &[[f64; 3]], species: &[u16], margin: f64) {
        let limit = self.reach() + margin;
        self.near.clear();
        for (i, xi) in x.iter().enumerate() {
            let free = self.spec.species_free[species[i] as usize];
            if free && nearest(self.spec.gap, xi[2]).1 < limit {
                self.near.push(i as u32);
            }
        }
        self.indexed = true;
    }

    /// Adds the boundary force to each free particle's `f`; the wall's reaction over `dt`
    /// goes to `momentum` (the wall's drag).
    pub fn apply(
        &self,
        x: &[[f64; 3]],
        species: &[u16],
        f: &mut [[f64; 3]],
        momentum: &mut [[f64; 3]; 2],
        dt: f64,
    ) {
        let s = &self.spec;
        let shear_range = s.shear.as_ref().map_or(0.0, |c| c.range);
        let reach = self.reach();
        // An integer power by multiplications: powf took as long as the rest of the pass.
        let whole_power = s
            .shear
            .as_ref()
            .and_then(|c| (c.power.fract() == 0.0).then_some(c.power as i32));
        for i in visited(&self.near, self.indexed, f.len()) {
            let fi = &mut f[i];
            let sp = species[i] as usize;
            if !s.species_free[sp] {
                continue;
            }
            let scale = s.species_scale[sp];
            let (w, h) = nearest(s.gap, x[i][2]);
            if h >= reach {
                continue;
            }
            // Into the fluid: +z from the lower wall, -z from the upper one.
            let sign = if w == 0 { 1.0 } else { -1.0 };
            let mut normal = s.normal.at(h);
            if let (Some(d), true) = (&s.density, h < s.rc) {
                let bin = ((h / s.rc * d.bins as f64) as usize).min(d.bins - 1);
                normal += d.correction[w][bin];
            }
            let mut add = [0.0, 0.0, sign * normal * scale];
            if let (Some(c), true) = (&s.shear, h < shear_range) {
                let u = 1.0 - h / c.range;
                let weight = whole_power.map_or_else(|| u.powf(c.power), |k| u.powi(k));
                add[0] -= c.force[w][0] * weight;
                add[1] -= c.force[w][1] * weight;
            }
            for k in 0..3 {
                fi[k] += add[k];
                momentum[w][k] -= add[k] * dt;
            }
        }
    }

    /// One step's sample of the controllers' integer sums, from this rank's particles.
    pub fn sample(&mut self, p: &Particles) {
        if !self.has_controllers() {
            return;
        }
        self.sampled += 1;
        let s = &self.spec;
        let nd = s.density.as_ref().map_or(0, |d| d.bins);
        let sums = &mut self.sums;
        for i in visited(&self.near, self.indexed, p.n_local) {
            if !s.species_free[p.species[i] as usize] {
                continue;
            }
            let (w, h) = nearest(s.gap, p.x[i][2]);
            if nd > 0 && h < s.rc {
                let bin = ((h / s.rc * nd as f64) as usize).min(nd - 1);
                sums[w * nd + bin] += 1;
            }
            if let Some(c) = &s.shear {
                if h < c.range {
                    let bin = ((2.0 * h / c.range) as usize).min(1);
                    let k = 2 * nd + 6 * w + 3 * bin;
                    sums[k] += 1;
                    sums[k + 1] += (p.v[i][0] * VELOCITY_SCALE).round() as i64;
                    sums[k + 2] += (p.v[i][1] * VELOCITY_SCALE).round() as i64;
                }
            }
        }
    }

    pub fn due(&self, step: u64) -> bool {
        self.has_controllers() && step.is_multiple_of(self.spec.update_every)
    }

    /// This rank's sums; the caller sums them over ranks in place before [`Self::update`].
    pub fn sums_mut(&mut self) -> &mut [i64] {
        &mut self.sums
    }

    pub fn sums(&self) -> &[i64] {
        &self.sums
    }

    /// The largest |correction| or |F_s| a controller may reach: twice the half-space's
    /// normal force at the surface plus 10 kT/rc, so a wall's own force scale (a correction
    /// that large means the controller is fighting something it cannot fix).
    pub fn limit(&self) -> f64 {
        2.0 * self.spec.normal.at(0.0) + 10.0
    }

    /// Updates the controllers from the globally summed `sums` (then zero on every rank);
    /// the same state on every rank, so the same verdict on the bound.
    pub fn update(&mut self) -> Result<(), Runaway> {
        let samples = self.sampled.max(1) as f64;
        let s = &mut self.spec;
        let nd = s.density.as_ref().map_or(0, |d| d.bins);
        if let Some(d) = &mut s.density {
            let vol = s.area * s.rc / nd as f64;
            let near: i64 = self.sums[..2 * nd].iter().sum();
            // The interior's density: what the bins within rc of a wall do not hold.
            let interior = (s.n_free - near as f64 / samples) / (s.area * (s.gap - 2.0 * s.rc));
            if interior > 0.0 {
                let n = |w: usize, b: usize| match b < nd {
                    true => self.sums[w * nd + b] as f64 / samples / vol,
                    false => interior,
                };
                for w in 0..2 {
                    for b in 0..nd {
                        // The force in bin b moves particles from b to b + 1: it grows while
                        // b is denser than b + 1 (a discrete diffusion of the deviation, so
                        // neighbouring bins do not fight), the last bin against the interior.
                        d.correction[w][b] += d.gain * (n(w, b) - n(w, b + 1)) / interior;
                    }
                }
            }
        }
        if let Some(c) = &mut s.shear {
            for w in 0..2 {
                let k = 2 * nd + 6 * w;
                let mean = |b: usize, comp: usize| {
                    let count = self.sums[k + 3 * b];
                    (count > 0).then(|| {
                        self.sums[k + 3 * b + 1 + comp] as f64 / VELOCITY_SCALE / count as f64
                    })
                };
                for comp in 0..2 {
                    if let (Some(v0), Some(v1)) = (mean(0, comp), mean(1, comp)) {
                        let slip = c.surface_velocity(v0, v1) - s.wall_velocity[w][comp];
                        c.force[w][comp] += c.gain * slip;
                    }
                }
            }
        }
        self.sums.iter_mut().for_each(|x| *x = 0);
        self.sampled = 0;
        self.updates += 1;
        self.check_bound()
    }

    /// The first correction beyond [`Self::limit`], if any (NaN counts as beyond).
    pub fn check_bound(&self) -> Result<(), Runaway> {
        let limit = self.limit();
        let s = &self.spec;
        let density = s.density.iter().flat_map(|d| {
            (0..2).flat_map(move |w| {
                d.correction[w]
                    .iter()
                    .map(move |&v| (w, "density correction", v))
            })
        });
        let shear = s.shear.iter().flat_map(|c| {
            (0..2).flat_map(move |w| c.force[w].iter().map(move |&v| (w, "shear force", v)))
        });
        match density
            .chain(shear)
            .find(|&(_, _, v)| v.is_nan() || v.abs() > limit)
        {
            Some((wall, what, value)) => Err(Runaway {
                wall,
                what,
                value,
                limit,
            }),
            None => Ok(()),
        }
    }

    /// The controllers' state for a checkpoint: (values, globally summed `sums`, which the
    /// caller reduces). Values: updates, sampled, the density corrections, the shear forces.
    pub fn state(&self) -> Vec<f64> {
        let mut v = vec![self.updates as f64, self.sampled as f64];
        if let Some(d) = &self.spec.density {
            v.extend(d.correction.iter().flatten());
        }
        if let Some(c) = &self.spec.shear {
            v.extend(c.force.iter().flatten());
        }
        v
    }

    /// Restores [`Self::state`]; `sums` (the global sums at the checkpoint) go to the rank
    /// that passes `owner` (any one rank), the others start from zero.
    pub fn restore(&mut self, values: &[f64], sums: &[i64], owner: bool) -> Result<(), String> {
        let bad = || "wall controller state in the checkpoint does not match the scene".to_string();
        if values.len() != self.state().len() || sums.len() != self.sums.len() {
            return Err(bad());
        }
        self.updates = values[0] as u64;
        self.sampled = values[1] as u64;
        let mut at = 2;
        if let Some(d) = &mut self.spec.density {
            for x in d.correction.iter_mut().flatten() {
                *x = values[at];
                at += 1;
            }
        }
        if let Some(c) = &mut self.spec.shear {
            for x in c.force.iter_mut().flatten() {
                *x = values[at];
                at += 1;
            }
        }
        for (x, &y) in self.sums.iter_mut().zip(sums) {
            *x = if owner { y } else { 0 };
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::NO_BODY;

    /// The cap integral with g = 1 is the closed form, and the closed form is the direct
    /// sum of a(1 - r/rc) cos(theta) over a fine lattice filling the half-space.
    #[test]
    fn normal_force_of_a_uniform_half_space() {
        let (n, a, rc) = (3.0, 25.0, 1.0);
        let u = NormalTable::uniform(n, a, rc, 100);
        let r: Vec<f64> = (0..50).map(|k| (k as f64 + 0.5) / 50.0).collect();
        let g = vec![1.0; 50];
        let e = NormalTable::from_rdf(n, a, rc, &r, &g, 100);
        for k in 0..=20 {
            let h = k as f64 * 0.05;
            assert!(
                (u.at(h) - e.at(h)).abs() < 1e-9,
                "h {h}: {} {}",
                u.at(h),
                e.at(h)
            );
        }
        assert_eq!(u.at(1.0), 0.0);
        // pi n a / 12 at contact.
        assert!((u.at(0.0) - PI * 75.0 / 12.0).abs() < 1e-12);
        // A lattice of spacing d, density 1/d^3, beyond z = h = 0.3.
        let (d, h) = (0.02, 0.3);
        let m = (rc / d) as i64 + 1;
        let mut sum = 0.0;
        for i in -m..=m {
            for j in -m..=m {
                for k in 0..=m {
                    let q = [i as f64 * d, j as f64 * d, h + (k as f64 + 0.5) * d];
                    let r = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
                    if r < rc {
                        sum += a * (1.0 - r / rc) * q[2] / r;
                    }
                }
            }
        }
        let lattice = sum * d.powi(3);
        let exact = u.at(h) / n;
        assert!((lattice / exact - 1.0).abs() < 5e-3, "{lattice} {exact}");
    }

    fn spec(density: Option<DensityControl>, shear: Option<ShearControl>) -> BoundarySpec {
        BoundarySpec {
            gap: 5.0,
            rc: 1.0,
            normal: NormalTable::uniform(3.0, 25.0, 1.0, 100),
            species_scale: vec![1.0, 1.0],
            species_free: vec![true, false],
            density,
            shear,
            update_every: 10,
            wall_velocity: [[0.0; 3], [0.5, 0.0, 0.0]],
            n_free: 4.0,
            area: 1.0,
        }
    }

    fn particles(at: &[([f64; 3], [f64; 3], u16)]) -> Particles {
        let mut p = Particles::with_capacity(at.len(), 0);
        for (k, (x, v, s)) in at.iter().enumerate() {
            p.push_local(k as u32, *s, NO_BODY, *x, *v, *v, [0.0; 3], [0; 3], &[]);
        }
        p
    }

    /// After indexing, the force and the samples visit only the particles near a surface,
    /// and give what the visit of every particle gives as long as none has moved more
    /// than the margin since.
    #[test]
    fn the_indexed_particles_give_the_full_visits_sums() {
        let at: Vec<([f64; 3], [f64; 3], u16)> = (0..50)
            .map(|k| {
                let z = 0.05 + 0.098 * k as f64;
                (
                    [0.1 * k as f64, 0.0, z],
                    [0.01 * k as f64, -0.02, 0.0],
                    (k % 7 == 3) as u16,
                )
            })
            .collect();
        let make = || {
            let mut b = shear(1.0, 0.0);
            b.spec.density = Some(DensityControl {
                bins: 4,
                gain: 1.0,
                correction: [vec![0.1, 0.2, 0.3, 0.4], vec![0.4, 0.3, 0.2, 0.1]],
            });
            b.sums = vec![0; 2 * 4 + 12];
            b
        };
        let p0 = particles(&at);
        let (mut full, mut listed) = (make(), make());
        listed.index_near(&p0.x, &p0.species, 0.3);
        assert!(
            listed.near.len() < 40,
            "{} of 50 indexed",
            listed.near.len()
        );
        // Every particle moves by 0.28 towards the middle or away from it.
        let mut p = p0.clone();
        for (k, x) in p.x.iter_mut().enumerate() {
            x[2] += if k % 2 == 0 { 0.28 } else { -0.28 };
        }
        let (mut f1, mut f2) = (vec![[0.0; 3]; 50], vec![[0.0; 3]; 50]);
        let (mut q1, mut q2) = ([[0.0; 3]; 2], [[0.0; 3]; 2]);
        full.apply(&p.x, &p.species, &mut f1, &mut q1, 0.01);
        listed.apply(&p.x, &p.species, &mut f2, &mut q2, 0.01);
        assert_eq!(f1, f2);
        assert_eq!(q1, q2);
        assert!(f1.iter().any(|f| f[2] != 0.0));
        full.sample(&p);
        listed.sample(&p);
        assert_eq!(full.sums, listed.sums);
        assert!(full.sums.iter().any(|&c| c != 0));
    }

    /// A shear controller (range 1, p 2) on [`spec`]'s walls.
    fn shear(gain: f64, slip_length: f64) -> BoundaryForce {
        let c = ShearControl {
            range: 1.0,
            power: 2.0,
            gain,
            slip_length,
            force: [[0.0; 2]; 2],
        };
        BoundaryForce::new(spec(None, Some(c)))
    }

    /// Fluid faster than the upper wall (0.5) next to it: bins at h 0.25 (v 0.8) and 0.75
    /// (v 0.7), so v_s = 0.85.
    fn slipping_at_the_upper_wall() -> Particles {
        particles(&[
            ([0.5, 0.5, 4.75], [0.8, 0.0, 0.0], 0),
            ([0.5, 0.5, 4.25], [0.7, 0.0, 0.0], 0),
        ])
    }

    /// The force points into the fluid from each wall, frozen species feel none, and the
    /// walls take the reaction.
    #[test]
    fn the_normal_force_pushes_into_the_fluid_and_the_wall_takes_the_reaction() {
        let b = BoundaryForce::new(spec(None, None));
        let p = particles(&[
            ([0.5, 0.5, 0.2], [0.0; 3], 0),
            ([0.5, 0.5, 4.9], [0.0; 3], 0),
            ([0.5, 0.5, 2.5], [0.0; 3], 0),
            ([0.5, 0.5, 0.1], [0.0; 3], 1),
        ]);
        let mut f = vec![[0.0; 3]; 4];
        let mut q = [[0.0; 3]; 2];
        b.apply(&p.x, &p.species, &mut f, &mut q, 0.1);
        let n = &b.spec.normal;
        assert_eq!(f[0], [0.0, 0.0, n.at(0.2)]);
        assert!((f[1][2] + n.at(0.1)).abs() < 1e-12, "{:?}", f[1]);
        assert_eq!(f[2], [0.0; 3]);
        assert_eq!(f[3], [0.0; 3]);
        assert!((q[0][2] + 0.1 * n.at(0.2)).abs() < 1e-12);
        assert!((q[1][2] - 0.1 * f[1][2].abs()).abs() < 1e-12);
    }

    /// The shear controller: fluid faster than the upper wall near it raises F_s, which
    /// then slows the particles there; the sums are reset after the update.
    #[test]
    fn the_shear_controller_opposes_slip() {
        let mut b = shear(2.0, 0.0);
        let p = slipping_at_the_upper_wall();
        b.sample(&p);
        b.update().unwrap();
        let fs = b.spec.shear.as_ref().unwrap().force[1];
        assert!((fs[0] - 2.0 * 0.35).abs() < 1e-9 && fs[1] == 0.0, "{fs:?}");
        assert_eq!(b.spec.shear.as_ref().unwrap().force[0], [0.0; 2]);
        assert!(b.sums().iter().all(|&s| s == 0));
        let mut f = vec![[0.0; 3]; 2];
        b.apply(&p.x, &p.species, &mut f, &mut [[0.0; 3]; 2], 0.1);
        assert!((f[0][0] + 0.7 * 0.75f64.powi(2)).abs() < 1e-9, "{:?}", f[0]);
    }

    /// The density controller pushes out of a bin denser than the next one and pulls into
    /// one thinner than the interior; the state survives a restore.
    #[test]
    fn the_density_controller_flattens_and_restores() {
        let d = DensityControl {
            bins: 2,
            gain: 1.0,
            correction: [vec![0.0; 2], vec![0.0; 2]],
        };
        let mut b = BoundaryForce::new(spec(Some(d), None));
        // 4 free particles, gap 5, area 1: interior 3 rc long. Two in the lower wall's first
        // bin (volume 0.5), none elsewhere near a wall: interior density 2/3.
        let p = particles(&[
            ([0.5, 0.5, 0.1], [0.0; 3], 0),
            ([0.5, 0.5, 0.3], [0.0; 3], 0),
            ([0.5, 0.5, 2.0], [0.0; 3], 0),
            ([0.5, 0.5, 3.0], [0.0; 3], 0),
        ]);
        b.sample(&p);
        b.update().unwrap();
        // Lower wall: bin 0 holds 4 per unit volume against 0 in bin 1 (correction 6), bin 1
        // 0 against the interior (-1); the upper wall's bins are empty (0, then -1).
        let c = b.spec.density.as_ref().unwrap().correction.clone();
        assert!((c[0][0] - 4.0 / (2.0 / 3.0)).abs() < 1e-12, "{c:?}");
        assert_eq!([c[0][1], c[1][0], c[1][1]], [-1.0, 0.0, -1.0]);
        let mut again = BoundaryForce::new(spec(
            Some(DensityControl {
                bins: 2,
                gain: 1.0,
                correction: [vec![0.0; 2], vec![0.0; 2]],
            }),
            None,
        ));
        again.restore(&b.state(), b.sums(), true).unwrap();
        assert_eq!(again.state(), b.state());
        assert!(again.restore(&[0.0], b.sums(), true).is_err());
    }

    /// A controller pushed past its bound stops the run: the update names the wall, the
    /// correction and the bound; within the bound it does not.
    #[test]
    fn a_runaway_controller_is_reported() {
        let mut b = shear(1.0, 0.0);
        // Uniform half-space of n = 3, a = 25: F(0) = pi n a rc / 12 = 19.635, so the bound
        // is 2 F(0) + 10 = 49.27.
        let limit = b.limit();
        assert!(
            (limit - (std::f64::consts::PI * 75.0 / 6.0 + 10.0)).abs() < 1e-3,
            "{limit}"
        );
        // Slip 0.35 at the upper wall (the test above): F_s grows by 0.35 an update.
        let p = slipping_at_the_upper_wall();
        b.spec.shear.as_mut().unwrap().force[1][0] = limit - 0.3;
        b.sample(&p);
        let r = b.update().unwrap_err();
        assert_eq!((r.wall, r.what, r.limit), (1, "shear force", limit));
        assert!((r.value - (limit + 0.05)).abs() < 1e-9, "{r:?}");
        b.spec.shear.as_mut().unwrap().force[1][0] = 0.0;
        b.sample(&p);
        assert!(b.update().is_ok());
        b.spec.shear.as_mut().unwrap().force[0][1] = f64::NAN;
        assert_eq!(b.check_bound().unwrap_err().wall, 0);
    }

    /// With a slip length b the two-bin controller drives v_s + b dv/dh (not v_s) to the
    /// wall's velocity: the bins of the shear test above (v 0.8 at h 0.25, 0.7 at 0.75, upper
    /// wall at 0.5) with b = 0.1 give 0.85 + 0.1 (-0.2) - 0.5 = 0.33.
    #[test]
    fn a_slip_length_shifts_the_controllers_target() {
        let mut b = shear(1.0, 0.1);
        let p = slipping_at_the_upper_wall();
        b.sample(&p);
        b.update().unwrap();
        let fs = b.spec.shear.as_ref().unwrap().force[1];
        assert!((fs[0] - 0.33).abs() < 1e-9, "{fs:?}");
    }
}
