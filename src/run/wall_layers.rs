//! The frozen wall layers: cut from an equilibrated bulk of the scene's own fluid (not a
//! lattice), so the fluid next to a wall sees the structure it has in the bulk. Every rank
//! runs the same small bulk on its own (one-process transport, fixed seed), so all agree on
//! the layers to the bit.

use crate::comm::local::LocalTransport;
use crate::config::{Scene, WallBoundary, Walls};
use crate::domain::{Decomposition, SimBox};
use crate::observe::rdf::Rdf;
use crate::particles::{Particles, NO_BODY};
use crate::physics::external::ExternalForces;
use crate::physics::init::initial_state;
use crate::sim::{Engine, SpeciesTable};

/// Seeds the bulk apart from the fluid's own initial state.
const BULK_SEED: u64 = 0x5741_4c4c;

/// Frames of the bulk that g(r) is averaged over (EBC), and the steps between them.
const RDF_FRAMES: u64 = 100;
const RDF_SPACING: u64 = 10;
/// Bins of g(r) over [0, rc).
const RDF_BINS: usize = 50;

/// What the bulk run gives the walls.
pub struct Bulk {
    /// Positions of the lower and upper layer in the engine's box (height h + 2 t, see
    /// `physics/walls.rs`): the lower one in [h + t, h + 2 t), the upper one in [h, h + t).
    pub layers: [Vec<[f64; 3]>; 2],
    /// EBC: the bulk's g(r) within rc, (bin centres, g), averaged over the frames after the
    /// layers were cut.
    pub rdf: Option<(Vec<f64>, Vec<f64>)>,
}

pub fn wall_layers(scene: &Scene, w: &Walls) -> Bulk {
    let (l, rc, t) = (scene.box_length, scene.rc, w.thickness);
    let h = l[2];
    // The equilibrium structure depends on a, n and kT only, so the bulk may take the usual
    // DPD thermostat and time step whatever the scene's dynamics.
    let bulk = SimBox::new([l[0], l[1], (2.0 * t).max(3.0 * rc)]);
    let n = (scene.density * bulk.volume()).round() as usize;
    let fluid = &scene.species[0];
    let (dt, skin) = (0.01, Decomposition::verlet_skin(&bulk, rc, 1, 0.3));
    let mut p = Particles::with_capacity(n, 0);
    let seed = scene.run.seed ^ BULK_SEED;
    for q in initial_state(&[], n, &bulk, scene.kt, &[fluid.mass], &[false], seed) {
        p.push_local(q.id, 0, NO_BODY, q.x, q.v, q.v, [0.0; 3], [0; 3], &[]);
    }
    let mut e = Engine::new(
        bulk,
        Decomposition::new(&bulk, rc + skin, 0, 1),
        rc,
        p,
        SpeciesTable {
            mass: vec![fluid.mass],
            inv_mass: vec![1.0 / fluid.mass],
            frozen: vec![false],
        },
        &[fluid.a],
        Engine::dpd_pair(4.5, 1.0, scene.kt, dt, rc, seed, false),
        ExternalForces::new(vec![[0.0; 3]], &[false], None),
        dt,
        0.65,
        skin,
    );
    let t1 = LocalTransport;
    e.refresh_forces(&t1);
    for _ in 0..w.equilibrate {
        e.step(&t1);
    }
    // In id order, so the layers do not depend on how the bulk engine sorted them.
    let mut x = vec![[0.0; 3]; e.p.n_local];
    for i in 0..e.p.n_local {
        x[e.p.id[i] as usize] = e.p.x[i];
    }
    let mut layers = [Vec::new(), Vec::new()];
    for q in x {
        if q[2] < t {
            layers[0].push([q[0], q[1], h + t + q[2]]);
        } else if q[2] < 2.0 * t {
            layers[1].push([q[0], q[1], h + q[2] - t]);
        }
    }
    let rdf = (w.boundary == WallBoundary::Ebc).then(|| {
        let mut g = Rdf::new(rc, RDF_BINS);
        let mut flat = Vec::with_capacity(3 * e.p.n_local);
        for _ in 0..RDF_FRAMES {
            for _ in 0..RDF_SPACING {
                e.step(&t1);
            }
            flat.clear();
            flat.extend(e.p.x[..e.p.n_local].iter().flatten());
            g.sample(&flat, &bulk);
        }
        g.result()
    });
    Bulk { layers, rdf }
}
