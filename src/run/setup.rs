//! Build: the scene turned into the engine (decomposition, species, pair force, external
//! forces, particles from the initial state or a checkpoint), the observers and the output
//! file, and the start: the first forces, the start-up report and the run's facts.

use super::state::finish_unstable;
use super::status::agree;
use super::wall_layers::{wall_layers, Bulk};
use super::{observers, report, Loaded, Options};
use crate::balance::SlabBalance;
use crate::checkpoint;
use crate::comm::Transport;
use crate::config::{self, Noise, Reflection, Scene, ThermostatKind, WallBoundary};
use crate::domain::{Decomposition, SimBox};
use crate::error::Failure;
use crate::observe::Observer;
use crate::output::RunOutput;
use crate::particles::record::Field;
use crate::particles::{Particles, NO_BODY};
use crate::physics::bonded::{CosineBend, FeneLj};
use crate::physics::external::ExternalForces;
use crate::physics::init::{initial_state, PlacedSpec};
use crate::physics::lowe_andersen::LaGrid;
use crate::physics::wall_force::{
    BoundaryForce, BoundarySpec, DensityControl, NormalTable, ShearControl,
};
use crate::physics::walls::{self, Walls};
use crate::sim::{lowe_andersen_layout, Engine, PairKind, SpeciesTable};
use std::path::PathBuf;

/// A run being driven: its scene, engine, observers and output.
pub struct Sim {
    pub scene: Scene,
    pub resolved: String,
    pub target: Option<f64>,
    /// `--quiet`: print nothing but errors.
    pub quiet: bool,
    pub engine: Engine,
    pub observer: Observer,
    /// On rank 0 only.
    pub out: Option<RunOutput>,
    pub ckpt_path: PathBuf,
    pub start_step: u64,
    /// Wall time of the runs this one continues.
    pub wall_offset: f64,
    /// Free particles (the observers' count).
    pub n_free: usize,
    /// Frozen wall particles (after the fluid and the placed ones).
    pub n_wall: usize,
    /// Gather buffers, reused.
    pub rows: Vec<f64>,
    pub gathered: Vec<f64>,
}

impl Sim {
    pub fn n_particles(&self) -> usize {
        self.scene.n_fluid() + self.scene.particles.len() + self.n_wall
    }

    /// An instability after the output exists: the last state goes into the file first.
    pub fn fail(&mut self, t: &dyn Transport, f: Failure) -> Failure {
        if let Failure::Unstable(_) = f {
            if let Err(g) = finish_unstable(t, self) {
                return g;
            }
        }
        f
    }

    /// The start: facts and report, then the forces of step 0 (or the checkpoint's state).
    pub fn start(
        &mut self,
        t: &dyn Transport,
        restart: Option<&checkpoint::Loaded>,
    ) -> Result<(), Failure> {
        // Every particle has exactly one owner (an integer sum: the same on any rank count).
        let mut owned = [self.engine.p.n_local as i64];
        t.sum_i64(&mut owned);
        if owned[0] != self.n_particles() as i64 {
            return Err(Failure::Input(format!(
                "the ranks own {} particles, the scene has {} (a checkpoint of another scene?)",
                owned[0],
                self.n_particles()
            )));
        }
        let mut counts = Vec::new();
        t.gather_f64(&[self.engine.p.n_local as f64], &mut counts);
        if t.rank() == 0 && !self.quiet {
            report::print_startup(
                &self.scene,
                &self.engine,
                &self.observer,
                &counts,
                self.start_step,
            );
            if let (0, Some(note)) = (self.start_step, super::advice::start_note(&self.scene)) {
                println!("  note: {note}");
            }
        }
        self.write_facts(t)?;
        match restart {
            None => self.engine.refresh_forces(t),
            Some(l) => {
                let layout = checkpoint::layout(self.engine.p.extra_stride);
                let rows = l.rows.chunks_exact(l.width);
                let top = rows.clone().map(|r| layout.id(r) as usize).max();
                let mut now = vec![[f64::NAN; 3]; top.map_or(0, |m| m + 1)];
                for r in rows {
                    now[layout.id(r) as usize] = layout.vec3(r, Field::X);
                }
                self.engine.resume(t, &now);
            }
        }
        Ok(())
    }

    /// The run's facts as `/parameters` attributes.
    fn write_facts(&self, t: &dyn Transport) -> Result<(), Failure> {
        let Some(out) = &self.out else { return Ok(()) };
        let f = &out.file;
        let w = |r: Result<(), String>| r.map_err(Failure::Io);
        w(f.set_attr_i64("/parameters", "n_ranks", t.size() as i64))?;
        w(f.set_attr_i64("/parameters", "n_particles", self.n_particles() as i64))?;
        w(f.set_attr_i64("/parameters", "start_step", self.start_step as i64))?;
        w(f.set_attr_str("/parameters", "pair_force", &self.engine.describe_pair()))?;
        // The analysis scripts take Eq. 10's coefficient from here, not a copy of their own.
        if self.observer.spec.stokes.is_some() {
            w(f.set_attr_f64(
                "/parameters",
                "hasimoto_coefficient",
                crate::observe::stokes::HASIMOTO,
            ))?;
        }
        Ok(())
    }
}

/// The scene turned into a run (the checkpoint, if any, comes back for [`Sim::start`]).
pub fn build(
    t: &dyn Transport,
    o: &Options,
    l: Loaded,
) -> Result<(Sim, Option<checkpoint::Loaded>), Failure> {
    let scene = l.scene;
    let bulk = scene.walls.as_ref().map(|w| wall_layers(&scene, w));
    let n_wall = bulk
        .as_ref()
        .map_or(0, |b| b.layers[0].len() + b.layers[1].len());
    let bx = engine_box(&scene);
    let (dec, skin, la_grid) = decompose(t, &o.scene, &scene, &bx)?;
    let species = species_table(&scene);
    let n_free = scene.n_fluid()
        + scene
            .particles
            .iter()
            .filter(|p| !species.frozen[p.species])
            .count();
    // The observers see the fluid's box: with walls, the gap between them.
    let fluid_box = SimBox::new(scene.box_length);
    let mut observer = Observer::new(observers::spec(&scene, n_free), fluid_box, n_free);
    let stride = observer.msd_stride();
    let mut p = Particles::with_capacity((n_free + n_wall) / t.size() * 2 + 64, stride);
    let n_total = scene.n_fluid() + scene.particles.len() + n_wall;
    let (start_step, wall_offset) = match &l.restart {
        None => {
            initial_particles(t, &scene, &dec, &species, &mut p);
            if let Some(b) = &bulk {
                wall_particles(t, &scene, &dec, &b.layers, &mut p);
            }
            (0, 0.0)
        }
        Some(c) => {
            let path = o.restart.as_deref().unwrap_or("");
            restored_particles(t, path, n_total, &dec, c, &mut p)?;
            observer.restore(&c.observer).map_err(Failure::Input)?;
            (c.step, c.wall_seconds)
        }
    };
    let a = species_a(&scene);
    let external = external_forces(&scene, &species.frozen);
    let (dt, lambda) = (scene.run.dt, scene.run.lambda);
    let mut engine = Engine::new(
        bx,
        dec,
        scene.rc,
        p,
        species,
        &a,
        pair_force(&scene),
        external,
        dt,
        lambda,
        skin,
    );
    engine.step = start_step;
    if let (Some(w), Some(b)) = (&scene.walls, &bulk) {
        engine.walls = Some(engine_walls(&scene, w, b, &engine.species, n_free));
    }
    if let Some(c) = &l.restart {
        restore_controllers(t, &mut engine, c)?;
    }
    if let (Some(b), false) = (&scene.bonded, scene.filaments.is_empty()) {
        let (bonds, angles) = filament_topology(&scene);
        let bond = FeneLj {
            k_s: b.k_s,
            r_max: b.r_max,
            eps: b.eps,
            sigma: b.sigma,
        };
        engine.enable_bonded(bonds, angles, bond, CosineBend { k_b: b.k_b }, n_total);
    }
    if let Some(grid) = la_grid {
        let th = &scene.thermostat;
        engine.enable_lowe_andersen(
            grid,
            th.rate * dt,
            scene.kt,
            scene.run.seed,
            // The walls' particles are slots after the scene's: their exchanges are drag.
            scene.n_slots() + 2 * scene.walls.is_some() as usize,
            th.frozen_own_mass,
        );
    }
    if t.size() > 1 && scene.run.balance_every > 0 {
        let every = scene.run.balance_every;
        engine.balance = Some(SlabBalance::new(every, t.size(), balance_skew()));
    }
    let out = create_output(t, &o.scene, &scene, &l.input_text, &l.resolved)?;
    if let (Some(out), false) = (&out, scene.filaments.is_empty()) {
        // H5MD's connectivity: the bonds as pairs of particle ids, so a viewer draws chains.
        let (bonds, _) = filament_topology(&scene);
        let ids: Vec<i64> = bonds.iter().flatten().map(|&i| i as i64).collect();
        let f = &out.file;
        f.write_i64("/connectivity/filament_bonds", &ids, &[bonds.len(), 2])
            .and_then(|_| {
                f.set_attr_str(
                    "/connectivity/filament_bonds",
                    "particles_group",
                    "/particles/all",
                )
            })
            .map_err(Failure::Io)?;
    }
    let sim = Sim {
        ckpt_path: PathBuf::from(&scene.output.checkpoint),
        scene,
        resolved: l.resolved,
        target: l.target,
        quiet: o.quiet,
        engine,
        observer,
        out,
        start_step,
        wall_offset,
        n_free,
        n_wall,
        rows: Vec::new(),
        gathered: Vec::new(),
    };
    Ok((sim, l.restart))
}

/// The rules that depend on the rank count (the slabs, the Lowe-Andersen grid), for
/// `--check`.
pub fn check_layout(t: &dyn Transport, file: &str, scene: &Scene) -> Result<(), Failure> {
    decompose(t, file, scene, &engine_box(scene)).map(|_| ())
}

/// The slabs and the Verlet skin. Lowe-Andersen: the skin and the grid follow from the scene
/// alone (they fix the sweep order), and the slabs are cut along the grid's columns.
fn decompose(
    t: &dyn Transport,
    file: &str,
    scene: &Scene,
    bx: &SimBox,
) -> Result<(Decomposition, f64, Option<LaGrid>), Failure> {
    let rc = scene.rc;
    if scene.thermostat.kind != ThermostatKind::LoweAndersen {
        let skin = Decomposition::verlet_skin(bx, rc, t.size(), scene.run.skin);
        let dec = Decomposition::new(bx, rc + skin, t.rank(), t.size());
        return Ok((dec, skin, None));
    }
    let too_small = |(k, l): (usize, f64)| {
        Failure::Input(format!(
            "{file}: key 'box.length' = {:?}: Lowe-Andersen needs side {k} ({l}) to hold 4 cells of at least rc = {rc}",
            scene.box_length
        ))
    };
    let skin = LaGrid::skin(bx, rc, scene.run.skin).map_err(too_small)?;
    let grid = LaGrid::new(bx, rc + skin).map_err(too_small)?;
    let skin = grid.filling_skin(rc, 1.5 * skin);
    let dec = Decomposition::with_columns(bx, grid.n[0], rc + skin, t.rank(), t.size());
    lowe_andersen_layout(&dec, &grid).map_err(|e| {
        Failure::Input(format!(
            "{file}: key 'box.length' = {:?}: on {} rank(s): {e}",
            scene.box_length,
            t.size()
        ))
    })?;
    Ok((dec, skin, Some(grid)))
}

fn engine_walls(
    scene: &Scene,
    w: &config::Walls,
    bulk: &Bulk,
    species: &SpeciesTable,
    n_free: usize,
) -> Walls {
    let reflection = match w.reflection {
        Reflection::BounceBack => walls::Reflection::BounceBack,
        Reflection::Specular => walls::Reflection::Specular,
    };
    let velocity = [w.lower_velocity, w.upper_velocity];
    let mut walls = Walls::new(scene.box_length[2], velocity, reflection);
    walls.boundary = boundary_force(scene, w, bulk, species, n_free);
    walls
}

/// FBC's or EBC's boundary force (`physics/wall_force.rs`): the fluid's a and density, and
/// for EBC the bulk's g(r).
fn boundary_force(
    scene: &Scene,
    w: &config::Walls,
    bulk: &Bulk,
    species: &SpeciesTable,
    n_free: usize,
) -> Option<BoundaryForce> {
    let (n, rc, l) = (scene.density, scene.rc, scene.box_length);
    let a = scene.species[0].a;
    let normal = match (w.boundary, &bulk.rdf) {
        (WallBoundary::Particles, _) => return None,
        (WallBoundary::Ebc, Some((r, g))) => NormalTable::from_rdf(n, a, rc, r, g, NORMAL_NODES),
        _ => NormalTable::uniform(n, a, rc, NORMAL_NODES),
    };
    let a_of = species_a(scene);
    let bins = w.density_bins as usize;
    let spec = BoundarySpec {
        gap: l[2],
        rc,
        normal,
        species_scale: a_of
            .iter()
            .map(|&s| if a > 0.0 { (s / a).sqrt() } else { 1.0 })
            .collect(),
        species_free: species.frozen.iter().map(|&f| !f).collect(),
        density: (w.density_gain > 0.0).then(|| DensityControl {
            bins,
            gain: w.density_gain,
            correction: [vec![0.0; bins], vec![0.0; bins]],
        }),
        shear: (w.shear_gain > 0.0).then_some(ShearControl {
            range: w.shear_range,
            power: w.shear_power,
            gain: w.shear_gain,
            slip_length: w.slip_length,
            force: [[0.0; 2]; 2],
        }),
        update_every: w.update_every,
        wall_velocity: [w.lower_velocity, w.upper_velocity],
        n_free: n_free as f64,
        area: l[0] * l[1],
    };
    Some(BoundaryForce::new(spec))
}

/// The wall controllers continue from the checkpoint's state; rank 0 takes the sums.
fn restore_controllers(
    t: &dyn Transport,
    engine: &mut Engine,
    c: &checkpoint::Loaded,
) -> Result<(), Failure> {
    let b = engine.walls.as_mut().and_then(|w| w.boundary.as_mut());
    let r = match (b.filter(|b| b.has_controllers()), &c.controllers) {
        (None, None) => Ok(()),
        (Some(b), Some((values, sums))) => b.restore(values, sums, t.rank() == 0),
        _ => {
            Err("the checkpoint's wall controllers do not match the scene's walls.boundary".into())
        }
    };
    r.map_err(Failure::Input)
}

/// Nodes of the tabulated normal wall force over [0, rc].
const NORMAL_NODES: usize = 200;

/// The engine's box: the scene's, or with walls the gap plus a frozen layer beyond each
/// surface (`physics/walls.rs`).
fn engine_box(scene: &Scene) -> SimBox {
    let mut l = scene.box_length;
    if let Some(w) = &scene.walls {
        l[2] += 2.0 * w.thickness;
    }
    SimBox::new(l)
}

/// The scene's species, and with walls one more: the frozen wall particles, of the fluid's
/// a and mass.
fn species_table(scene: &Scene) -> SpeciesTable {
    let mut t = SpeciesTable {
        mass: scene.species.iter().map(|s| s.mass).collect(),
        inv_mass: scene.species.iter().map(|s| 1.0 / s.mass).collect(),
        frozen: scene.species.iter().map(|s| s.frozen).collect(),
    };
    if scene.walls.is_some() {
        let m = scene.species[0].mass;
        t.mass.push(m);
        t.inv_mass.push(1.0 / m);
        t.frozen.push(true);
    }
    t
}

/// The conservative a of each species of [`species_table`]: the wall particles' is the
/// fluid's, or 0 with FBC and EBC, whose boundary force replaces it.
fn species_a(scene: &Scene) -> Vec<f64> {
    let mut a: Vec<f64> = scene.species.iter().map(|s| s.a).collect();
    if let Some(w) = &scene.walls {
        let plain = w.boundary == WallBoundary::Particles;
        a.push(if plain { scene.species[0].a } else { 0.0 });
    }
    a
}

/// DPD's pair force, or the conservative force alone (no thermostat, or Lowe-Andersen's,
/// which acts after the step).
fn pair_force(scene: &Scene) -> PairKind {
    let th = &scene.thermostat;
    match th.kind {
        ThermostatKind::Dpd => Engine::dpd_pair(
            th.gamma,
            th.k,
            scene.kt,
            scene.run.dt,
            scene.rc,
            scene.run.seed,
            th.noise == Noise::Gaussian,
        ),
        ThermostatKind::LoweAndersen | ThermostatKind::None => Engine::conservative_pair(scene.rc),
    }
}

fn external_forces(scene: &Scene, frozen: &[bool]) -> ExternalForces {
    let mut per_species: Vec<[f64; 3]> = scene.species.iter().map(|s| s.body_force).collect();
    per_species.resize(frozen.len(), [0.0; 3]);
    ExternalForces::new(
        per_species,
        frozen,
        scene
            .forcing
            .reverse_poiseuille_g()
            .map(|g| (g, scene.box_length[2] / 2.0)),
    )
}

/// The initial state (the same on every rank count); each rank keeps the particles it owns.
fn initial_particles(
    t: &dyn Transport,
    scene: &Scene,
    dec: &Decomposition,
    species: &SpeciesTable,
    p: &mut Particles,
) {
    let placed: Vec<PlacedSpec> = scene
        .particles
        .iter()
        .map(|q| PlacedSpec {
            species: q.species as u16,
            // The particle record's body field holds the drag slot.
            body: q.slot.map(|b| b as u16).unwrap_or(NO_BODY),
            x: q.position,
        })
        .collect();
    let bx = SimBox::new(scene.box_length);
    let zero = vec![0.0; p.extra_stride];
    for mut q in initial_state(
        &placed,
        scene.n_fluid(),
        &bx,
        scene.kt,
        &species.mass,
        &species.frozen,
        scene.run.seed,
    ) {
        if q.species == 0 {
            for k in 0..3 {
                q.v[k] += scene.initial_velocity[k];
            }
        }
        if dec.owner(&q.x) == t.rank() {
            p.push_local(
                q.id, q.species, q.body, q.x, q.v, q.v, [0.0; 3], [0; 3], &zero,
            );
        }
    }
}

/// Every filament's bonds (consecutive beads) and bending triples, by particle id (a placed
/// particle's id is its index).
fn filament_topology(scene: &Scene) -> (Vec<[u32; 2]>, Vec<[u32; 3]>) {
    let (mut bonds, mut angles) = (Vec::new(), Vec::new());
    for f in &scene.filaments {
        let ids: Vec<u32> = (f.first..f.first + f.n).map(|i| i as u32).collect();
        bonds.extend(ids.windows(2).map(|w| [w[0], w[1]]));
        angles.extend(ids.windows(3).map(|w| [w[0], w[1], w[2]]));
    }
    (bonds, angles)
}

/// The frozen wall layers (ids after the fluid's and the placed particles'), each particle
/// moving with its wall; wall w is drag slot `n_slots + w`.
fn wall_particles(
    t: &dyn Transport,
    scene: &Scene,
    dec: &Decomposition,
    layers: &[Vec<[f64; 3]>; 2],
    p: &mut Particles,
) {
    let Some(w) = &scene.walls else { return };
    let species = scene.species.len() as u16;
    let zero = vec![0.0; p.extra_stride];
    let mut id = (scene.n_fluid() + scene.particles.len()) as u32;
    for (k, (layer, u)) in layers
        .iter()
        .zip([w.lower_velocity, w.upper_velocity])
        .enumerate()
    {
        let body = (scene.n_slots() + k) as u16;
        for &x in layer {
            if dec.owner(&x) == t.rank() {
                p.push_local(id, species, body, x, u, u, [0.0; 3], [0; 3], &zero);
            }
            id += 1;
        }
    }
}

/// The checkpoint's particles that this rank owns, at their positions of the last rebuild
/// (`Engine::resume` rebuilds from them, then moves them to where they are now).
fn restored_particles(
    t: &dyn Transport,
    path: &str,
    n: usize,
    dec: &Decomposition,
    c: &checkpoint::Loaded,
    p: &mut Particles,
) -> Result<(), Failure> {
    let layout = checkpoint::layout(p.extra_stride);
    if c.width != layout.width {
        return Err(Failure::Input(format!(
            "{path}: checkpoint rows have {} words, this scene needs {} (observe.msd must match the run that wrote it)",
            c.width, layout.width
        )));
    }
    if c.rows.len() / c.width != n {
        return Err(Failure::Input(format!(
            "{path}: checkpoint holds {} particles, the scene {n}",
            c.rows.len() / c.width
        )));
    }
    for r in c.rows.chunks_exact(c.width) {
        let x_built = layout.vec3(r, Field::XBuilt);
        if dec.owner(&x_built) == t.rank() {
            layout.push_owned(r, p);
            let last = p.n_local - 1;
            p.x[last] = x_built;
        }
    }
    Ok(())
}

/// Rank 0 creates the file; every rank learns whether that worked.
fn create_output(
    t: &dyn Transport,
    file: &str,
    scene: &Scene,
    input_text: &str,
    resolved: &str,
) -> Result<Option<RunOutput>, Failure> {
    let path = PathBuf::from(&scene.output.file);
    let created = if t.rank() == 0 {
        RunOutput::create(&path, input_text, resolved, scene.box_length).map(Some)
    } else {
        Ok(None)
    };
    let (out, verdict) = match created {
        Ok(o) => (o, Ok(())),
        Err(e) => (None, Err(e)),
    };
    agree(t, verdict).map_err(|e| {
        Failure::Input(format!(
            "{file}: key 'output.file' = {:?}: {e}",
            scene.output.file
        ))
    })?;
    Ok(out)
}

/// `DPD_PAR_BALANCE_SKEW=r:f`, a testing aid: rank r's measured compute time counts f
/// times, so that the slab balance moves boundaries on a machine whose ranks run evenly.
fn balance_skew() -> Option<(usize, f64)> {
    let v = std::env::var("DPD_PAR_BALANCE_SKEW").ok()?;
    let (r, f) = v.split_once(':')?;
    Some((r.parse().ok()?, f.parse().ok()?))
}
