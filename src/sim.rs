//! The engine: particles of one rank, its halo, and the step.
//!
//! # Step order (the one place it is written down)
//! Each call of [`Engine::step`] advances t -> t + dt. Items marked *(to come)* name where
//! the features of later issues go; nothing runs there yet.
//! 1. **integrate, first half**: x += dt v + dt^2/2 f/m; v~ = v + lambda dt f/m; v += dt/2 f/m;
//!    **walls** (when the scene has them): free particles that crossed a wall's surface in
//!    this move are reflected (bounce-back or specular) at the crossing point, and the
//!    momentum they give the wall is its drag (`physics/walls.rs`);
//! 2. **wrap** positions into the box, counting images;
//! 3. **decide** (one max-reduction) whether any particle moved more than skin/2 since the
//!    neighbour list was built; if so, **rebuild**:
//!    0. with `run.balance_every`, at every so many rebuilds the **slab balance** (one sum
//!    of the ranks' compute times) may move slab boundaries by whole columns;
//!    a. **exchange**: particles whose column belongs to a neighbour migrate;
//!    b. **sort** owned particles by cell (contiguous cells, contiguous halo columns);
//!    c. **borders**: first/last owned column -> neighbours' ghosts (id, species, body, x);
//!    d. **forward** v~ to the ghosts (only when the pair force needs velocities);
//!    e. cell list and half neighbour list within rc + skin; with Lowe-Andersen instead the
//!    thermostat's list: the copies of the cell columns this rank sweeps, put in their cells
//!    now, and their pairs within rc + skin in the sweep order (each pair on one rank only);
//!    f. with FBC or EBC walls, the owned free particles within reach + skin of a surface,
//!    the only ones the boundary force and its controllers can meet before the next rebuild;
//!
//!    otherwise **forward** x (and v~) to the existing ghosts;
//! 4. **forces**, each summed in fixed point:
//!    a. pairs: neighbour-list pair loop (owner-computes); with Lowe-Andersen instead the
//!    thermostat's listed pairs within rc now, in the sweep order, their conservative forces
//!    and step 6's random words (which depend on the pairs and the step only), then the
//!    ghost rows **reverse**-summed to their owners;
//!    b. **bonded** forces (filaments: FENE + LJ bonds, cosine bending): each term computed
//!    once, on the rank that owns a bond's first atom or an angle's middle one (its partners,
//!    within r_max <= rc, are owned or ghosts; the map from ids is made at each rebuild),
//!    the ghost rows **reverse**-summed to their owners;
//!    c. **external** forces: the species' body forces and the reverse-Poiseuille field;
//!    then the **wall** boundary force of FBC or EBC on free particles within rc of a
//!    surface, its reaction to the wall's drag (`physics/wall_force.rs`);
//! 5. **integrate, second half**: v += dt/2 f/m;
//! 6. **Lowe-Andersen** (only when it is the thermostat), on the pairs of step 4: forward v
//!    to the ghosts, the exchanges of the four colours with even x-corner, **settle** (the
//!    changed ghost velocities to their owners and the owners' to the ghosts, one message
//!    each way), the four odd colours, **reverse** the changed ghost velocities; the
//!    exchanges with wall particles add to the walls' drag;
//! 7. **controllers** (FBC's density correction, EBC's shear force): each step adds this
//!    rank's particles to integer sums; every `walls.update_every` steps the sums are
//!    reduced over all ranks ([`Transport::sum_i64`]) and the controllers updated from
//!    them, so their state is the same bits on any rank count (a correction beyond its
//!    bound is a fault, the same on every rank).
//!
//! Then the driver (`run/`), outside the engine: the **status** max-reduction (fault, signal,
//! output error, target error, the same verdict on every rank), then the **schedule**:
//! sample (one sum of the observables), snapshot, checkpoint, progress, history, target.
//!
//! DPD forces need no reverse communication: a pair with a ghost is computed on both ranks.
//! When the list is rebuilt changes no bit of the trajectory: every pair within rc is in any
//! valid list, and each pair's force does not depend on where or when it is found.

use crate::balance::SlabBalance;
use crate::comm::halo::{Halo, LostParticle};
use crate::comm::Transport;
use crate::domain::{Decomposition, SimBox};
use crate::particles::{Particles, SortScratch};
use crate::physics::bonded::{add_bonded, BondFault, CosineBend, FeneLj, Topology};
use crate::physics::external::ExternalForces;
use crate::physics::integrator::{Integrator, ModifiedVerlet};
use crate::physics::lowe_andersen::{LaCopy, LaGrid, LaWork, LoweAndersen};
use crate::physics::pair::{Conservative, Dpd, Linear, PairForce, Power, QuarterPower};
use crate::physics::pair_loop::{
    accumulate, CellList, NeighborList, Overflow, PairScratch, PairTables, FORCE_SCALE,
};
use crate::physics::wall_force::Runaway;
use crate::physics::walls::Walls;
use crate::rng::PairRng;
use crate::timing::{Section, Timers};

/// The pair force of a scene, chosen once so the loop is monomorphic.
pub enum PairKind {
    Conservative(Conservative),
    DpdLinear(Dpd<Linear>),
    DpdQuarter(Dpd<QuarterPower>),
    DpdPower(Dpd<Power>),
}

impl PairKind {
    pub fn needs_velocity(&self) -> bool {
        match self {
            PairKind::Conservative(_) => Conservative::NEEDS_VELOCITY,
            _ => Dpd::<Linear>::NEEDS_VELOCITY,
        }
    }

    fn set_step(&mut self, step: u64) {
        match self {
            PairKind::Conservative(_) => {}
            PairKind::DpdLinear(d) => d.step = step,
            PairKind::DpdQuarter(d) => d.step = step,
            PairKind::DpdPower(d) => d.step = step,
        }
    }

    pub fn describe(&self) -> String {
        match self {
            PairKind::Conservative(_) => "conservative only (no thermostat)".into(),
            PairKind::DpdLinear(_) => "DPD, k = 1 (linear envelope)".into(),
            PairKind::DpdQuarter(_) => "DPD, k = 0.25 (two square roots)".into(),
            PairKind::DpdPower(p) => format!("DPD, k = {} (powf)", p.envelope.0),
        }
    }
}

/// Per-species constants.
pub struct SpeciesTable {
    pub mass: Vec<f64>,
    pub inv_mass: Vec<f64>,
    pub frozen: Vec<bool>,
}

/// Something went wrong on this rank during a step.
#[derive(Clone, Copy, Debug)]
pub enum Fault {
    Overflow(Overflow),
    Lost(LostParticle),
    NonFinite {
        id: u32,
        what: &'static str,
        value: f64,
    },
    /// A wall controller's correction left its bound (the same on every rank).
    Controller(Runaway),
    /// A bonded term of particles `a` and `b` (a bond's two, an angle's first two) at
    /// distance r: a FENE bond at r >= r_max (`stretched`), or a force beyond the
    /// fixed-point range.
    Bond {
        a: u32,
        b: u32,
        r: f64,
        stretched: bool,
    },
    /// A bonded term's partner `b` of particle `a` is neither owned nor a ghost here.
    BondMissing {
        a: u32,
        b: u32,
    },
}

/// Step 4b's state: the scene's bonded terms by global id, and the ones this rank computes.
pub struct BondedState {
    bonds: Vec<[u32; 2]>,
    angles: Vec<[u32; 3]>,
    bond: FeneLj,
    bend: CosineBend,
    /// Local index of each global id here (the owned copy first), `u32::MAX` if absent.
    slot: Vec<u32>,
    /// In local indices: the bonds whose first atom this rank owns, the angles whose middle
    /// atom it owns (each term on exactly one rank; its partners within r_max <= rc are
    /// owned or ghosts).
    local: Topology,
    rows: Vec<[i64; 3]>,
}

pub struct Engine {
    pub bx: SimBox,
    pub dec: Decomposition,
    pub rc: f64,
    pub p: Particles,
    pub species: SpeciesTable,
    pub step: u64,
    pub dt: f64,
    pair: PairKind,
    tables: PairTables,
    external: ExternalForces,
    integrator: ModifiedVerlet,
    halo: Halo,
    cells: CellList,
    scratch: SortScratch,
    acc: Vec<[i64; 3]>,
    pair_scratch: PairScratch,
    /// Verlet skin; the decomposition's cells are at least rc + skin wide.
    skin: f64,
    nlist: NeighborList,
    x_built: Vec<[f64; 3]>,
    built: bool,
    pub rebuilds: u64,
    pub fault: Option<Fault>,
    la: Option<LoweState>,
    bonded: Option<BondedState>,
    /// Planar walls normal to z (reflection after the first half), when the scene has them.
    pub walls: Option<Walls>,
    /// Wall time per section of the step; the driver charges its own work to `Other`.
    pub timers: Timers,
    /// Slab boundaries moved by measured compute time (more than one rank only).
    pub balance: Option<SlabBalance>,
}

/// What the Lowe-Andersen step keeps between steps (see step 6).
pub struct LoweState {
    thermostat: LoweAndersen,
    pub grid: LaGrid,
    /// Frame columns `c0..=c1` this rank sweeps (corners `c0..c1`).
    c0: usize,
    c1: usize,
    ghost_v: Vec<[f64; 3]>,
    ghost_acc: Vec<[i64; 3]>,
    changed: Vec<bool>,
    copies: Vec<LaCopy>,
    work: LaWork,
    /// Momentum given to each frozen body in the last step.
    pub impulse: Vec<[f64; 3]>,
    /// A frozen partner exchanges with its species mass (else as an infinite mass).
    frozen_own_mass: bool,
}

#[allow(clippy::too_many_arguments)]
impl Engine {
    pub fn new(
        bx: SimBox,
        dec: Decomposition,
        rc: f64,
        p: Particles,
        species: SpeciesTable,
        a: &[f64],
        pair: PairKind,
        external: ExternalForces,
        dt: f64,
        lambda: f64,
        skin: f64,
    ) -> Self {
        let tables = PairTables::new(a, &species.frozen);
        let halo = Halo::new(p.extra_stride);
        Engine {
            bx,
            dec,
            rc,
            p,
            species,
            step: 0,
            dt,
            pair,
            tables,
            external,
            integrator: ModifiedVerlet { dt, lambda },
            halo,
            cells: CellList::default(),
            scratch: SortScratch::default(),
            acc: Vec::new(),
            pair_scratch: PairScratch::default(),
            skin,
            nlist: NeighborList::default(),
            x_built: Vec::new(),
            built: false,
            rebuilds: 0,
            fault: None,
            la: None,
            bonded: None,
            walls: None,
            timers: Timers::default(),
            balance: None,
        }
    }

    /// Switches on step 4b for bonds and angles between global ids `0..n_ids`.
    pub fn enable_bonded(
        &mut self,
        bonds: Vec<[u32; 2]>,
        angles: Vec<[u32; 3]>,
        bond: FeneLj,
        bend: CosineBend,
        n_ids: usize,
    ) {
        self.bonded = Some(BondedState {
            bonds,
            angles,
            bond,
            bend,
            slot: vec![u32::MAX; n_ids],
            local: Topology::default(),
            rows: Vec::new(),
        });
        if self.built {
            self.map_bonded();
        }
    }

    pub fn bonded_terms(&self) -> Option<(usize, usize)> {
        self.bonded
            .as_ref()
            .map(|b| (b.bonds.len(), b.angles.len()))
    }

    /// After the borders: where every id is on this rank, and the terms it computes.
    fn map_bonded(&mut self) {
        let Some(b) = self.bonded.as_mut() else {
            return;
        };
        let p = &self.p;
        let n = p.n_local;
        b.slot.iter_mut().for_each(|s| *s = u32::MAX);
        for (i, &id) in p.id[..p.n_total()].iter().enumerate() {
            let s = &mut b.slot[id as usize];
            if *s == u32::MAX {
                *s = i as u32;
            }
        }
        b.local.bonds.clear();
        b.local.angles.clear();
        let slot = &b.slot;
        let mut missing = None;
        let mut find = |home: u32, id: u32| -> usize {
            let s = slot[id as usize];
            if s == u32::MAX {
                missing.get_or_insert(Fault::BondMissing { a: home, b: id });
                return slot[home as usize] as usize;
            }
            s as usize
        };
        for &[i, j] in &b.bonds {
            if (slot[i as usize] as usize) < n {
                b.local.bonds.push([find(i, i), find(i, j)]);
            }
        }
        for &[i, j, k] in &b.angles {
            if (slot[j as usize] as usize) < n {
                b.local.angles.push([find(j, i), find(j, j), find(j, k)]);
            }
        }
        if let Some(f) = missing {
            self.fault.get_or_insert(f);
        }
    }

    /// Step 4b: this rank's bonded terms into the fixed-point rows; the ghosts' rows go back
    /// to their owners.
    fn bonded_forces(&mut self, t: &dyn Transport) {
        let Some(b) = self.bonded.as_mut() else {
            return;
        };
        let (n, total) = (self.p.n_local, self.p.n_total());
        b.rows.clear();
        b.rows.resize(total, [0; 3]);
        let r = add_bonded(&b.local, &self.p.x, &self.bx, &b.bond, &b.bend, &mut b.rows);
        if let Err(e) = r {
            let id = |i: usize| self.p.id[i];
            let fault = match e {
                BondFault::Stretched { i, j, r } => Fault::Bond {
                    a: id(i),
                    b: id(j),
                    r,
                    stretched: true,
                },
                BondFault::Force { term, .. } => {
                    let d = self.bx.min_image(&self.p.x[term[0]], &self.p.x[term[1]]);
                    Fault::Bond {
                        a: id(term[0]),
                        b: id(term[1]),
                        r: (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt(),
                        stretched: false,
                    }
                }
            };
            self.fault.get_or_insert(fault);
        }
        for (a, q) in self.acc.iter_mut().zip(&b.rows[..n]) {
            for c in 0..3 {
                a[c] += q[c];
            }
        }
        self.timers.lap(Section::Pair);
        self.halo.reverse_sum(t, &b.rows[n..], n, &mut self.acc);
        self.timers.lap(Section::Comm);
    }

    /// Switches on the Lowe-Andersen step on `grid` with exchange probability `prob` =
    /// Gamma dt. The caller has checked [`lowe_andersen_layout`].
    pub fn enable_lowe_andersen(
        &mut self,
        grid: LaGrid,
        prob: f64,
        kt: f64,
        seed: u64,
        n_bodies: usize,
        frozen_own_mass: bool,
    ) {
        let (c0, c1) = la_columns(&self.dec, self.dec.rank);
        self.la = Some(LoweState {
            thermostat: LoweAndersen::new(prob, kt, seed),
            grid,
            c0,
            c1,
            ghost_v: Vec::new(),
            ghost_acc: Vec::new(),
            changed: Vec::new(),
            copies: Vec::new(),
            work: LaWork::default(),
            impulse: vec![[0.0; 3]; n_bodies],
            frozen_own_mass,
        });
        if self.built {
            self.build_la();
        }
    }

    pub fn lowe_andersen(&self) -> Option<&LoweState> {
        self.la.as_ref()
    }

    /// The conservative force alone (no thermostat, or Lowe-Andersen's, which is step 6).
    pub fn conservative_pair(rc: f64) -> PairKind {
        PairKind::Conservative(Conservative { inv_rc: 1.0 / rc })
    }

    /// The DPD pair force (Eqs. 1-4) with weight exponent `k`; k = 1 and 1/4 get their own
    /// envelopes.
    pub fn dpd_pair(
        gamma: f64,
        k: f64,
        kt: f64,
        dt: f64,
        rc: f64,
        seed: u64,
        gaussian: bool,
    ) -> PairKind {
        let inv_rc = 1.0 / rc;
        // sigma^2 = 2 gamma kBT (Eq. 3b); the noise is a Wiener increment, hence 1/sqrt(dt).
        let sigma_dt = (2.0 * gamma * kt).sqrt() / dt.sqrt();
        let rng = PairRng::new(seed);
        if k == 1.0 {
            PairKind::DpdLinear(Dpd::new(Linear, inv_rc, gamma, sigma_dt, rng, gaussian))
        } else if k == 0.25 {
            PairKind::DpdQuarter(Dpd::new(
                QuarterPower,
                inv_rc,
                gamma,
                sigma_dt,
                rng,
                gaussian,
            ))
        } else {
            PairKind::DpdPower(Dpd::new(Power(k), inv_rc, gamma, sigma_dt, rng, gaussian))
        }
    }

    pub fn skin(&self) -> f64 {
        self.skin
    }

    pub fn describe_pair(&self) -> String {
        if self.la.is_some() {
            return "conservative only (the thermostat is Lowe-Andersen, step 6)".into();
        }
        self.pair.describe()
    }

    pub fn external_forces_active(&self) -> bool {
        self.external.is_active()
    }

    /// Rebuild (step 3a-e) and forces: used before the first step, and by tests.
    pub fn refresh_forces(&mut self, t: &dyn Transport) {
        self.rebuild(t);
        self.compute_forces(t);
    }

    /// Continues from a checkpoint whose particles were loaded at their positions of the
    /// last rebuild: rebuilds from those, as the interrupted run did (the Lowe-Andersen
    /// order comes from that build, and the next rebuild step from those positions), then
    /// moves every particle to `now[id]`. Forces come from the checkpoint.
    pub fn resume(&mut self, t: &dyn Transport, now: &[[f64; 3]]) {
        self.rebuild(t);
        for i in 0..self.p.n_local {
            self.p.x[i] = now[self.p.id[i] as usize];
        }
        let vt = if self.pair.needs_velocity() {
            Some(&mut self.p.vt[..])
        } else {
            None
        };
        self.halo.forward(t, &mut self.p.x, vt);
    }

    /// Owned particles' positions at the last rebuild (checkpoints keep them).
    pub fn built_positions(&self) -> &[[f64; 3]] {
        &self.x_built
    }

    /// One full step t -> t + dt (see the module doc for the order).
    pub fn step(&mut self, t: &dyn Transport) {
        if let Some(w) = &mut self.walls {
            w.before_move(&self.p);
        }
        self.integrator
            .first_half(&mut self.p, &self.species.inv_mass, &self.species.frozen);
        if let Some(w) = &mut self.walls {
            w.reflect(
                &mut self.p,
                &self.species.frozen,
                &self.species.mass,
                self.dt,
            );
        }
        for i in 0..self.p.n_local {
            self.bx.wrap(&mut self.p.x[i], &mut self.p.image[i]);
        }
        self.step += 1;
        self.timers.lap(Section::Integrate);
        let mut expired = [self.moved_too_far() as i64];
        self.timers.lap(Section::Neighbour);
        t.max_i64(&mut expired);
        self.timers.lap(Section::Comm);
        if expired[0] != 0 {
            self.balance_slabs(t);
            self.rebuild(t);
        } else {
            let vt = if self.pair.needs_velocity() {
                Some(&mut self.p.vt[..])
            } else {
                None
            };
            self.halo.forward(t, &mut self.p.x, vt);
            self.timers.lap(Section::Comm);
        }
        self.compute_forces(t);
        self.integrator
            .second_half(&mut self.p, &self.species.inv_mass, &self.species.frozen);
        self.timers.lap(Section::Integrate);
        if self.la.is_some() {
            self.lowe_andersen_step(t);
            self.walls_take_exchanges();
        }
        self.controllers(t);
        self.check_finite();
        self.timers.lap(Section::Integrate);
    }

    /// Step 4 with Lowe-Andersen: the thermostat's listed pairs within rc now (in the order
    /// step 6 needs), their conservative forces summed in fixed point; the rows of ghost
    /// copies go back to their owners. Replaces the neighbour-list loop: the pairs are
    /// needed in this order anyway.
    fn lowe_andersen_forces(&mut self, t: &dyn Transport) -> Option<Overflow> {
        let la = self.la.as_mut()?;
        let p = &self.p;
        let (n, total) = (p.n_local, p.n_total());
        la.work.load_x(|s| p.x[s as usize]);
        let (bx, rc, tables) = (&self.bx, self.rc, &self.tables);
        let overflow = match &self.pair {
            PairKind::Conservative(f) => la.work.select_forces(bx, rc, f, tables),
            _ => unreachable!("Lowe-Andersen runs with the conservative force only"),
        };
        la.ghost_acc.clear();
        la.ghost_acc.resize(total - n, [0; 3]);
        for (k, &s) in la.work.src.iter().enumerate() {
            let s = s as usize;
            let row = if s < n {
                &mut self.acc[s]
            } else {
                &mut la.ghost_acc[s - n]
            };
            for c in 0..3 {
                row[c] += la.work.acc[k][c];
            }
        }
        self.timers.lap(Section::Pair);
        // The words depend on the pairs and the step only: drawn before the reverse, which
        // waits on the neighbours, rather than after it in step 6.
        la.thermostat.draw(&mut la.work, self.step);
        self.timers.lap(Section::Thermostat);
        self.halo.reverse_sum(t, &la.ghost_acc, n, &mut self.acc);
        self.timers.lap(Section::Comm);
        overflow
    }

    /// Step 6, on the pairs step 4 found (positions have not moved since). Each particle has
    /// exactly one copy, on exactly one rank, that a phase may change; that copy's value is
    /// final for the phase and goes back to the owner.
    fn lowe_andersen_step(&mut self, t: &dyn Transport) {
        let Some(la) = self.la.as_mut() else { return };
        let p = &mut self.p;
        let (n, total) = (p.n_local, p.n_total());
        la.ghost_v.clear();
        la.ghost_v.resize(total - n, [0.0; 3]);
        la.impulse.iter_mut().for_each(|q| *q = [0.0; 3]);
        let last = la.work.ncols - 1;
        for px in 0..2 {
            if px == 0 {
                self.timers.lap(Section::Thermostat);
                self.halo.forward_ghosts(t, &p.v, &mut la.ghost_v, n);
                self.timers.lap(Section::Comm);
            }
            let (v, gv) = (&p.v, &la.ghost_v);
            let source = |s: u32| {
                let s = s as usize;
                if s < n {
                    v[s]
                } else {
                    gv[s - n]
                }
            };
            // Phase 1 keeps phase 0's velocities: only the edge columns can have changed
            // elsewhere (the left neighbour's sweep of column 0, the owner's of the ghosts).
            if px == 0 {
                la.work.load_v(source);
            } else {
                for j in [0, last] {
                    la.work.reload_v(la.work.column_entries(j), source);
                }
            }
            la.thermostat
                .sweep(&mut la.work, &self.bx, px, &mut la.impulse);
            la.changed.clear();
            la.changed.resize(total - n, false);
            // Back to the sources: after phase 0 the edge columns it changed (the halo
            // forwards column 0 and reverses the ghosts now), after phase 1 every column
            // either phase changed (interior columns are in both).
            for j in 0..=last {
                let edge = j == 0 || j == last;
                if !la.work.column_in_phase(j, px) || (px == 0 && !edge) {
                    continue;
                }
                for k in la.work.column_entries(j) {
                    let s = la.work.src[k] as usize;
                    if s < n {
                        p.v[s] = la.work.v[k];
                    } else {
                        la.ghost_v[s - n] = la.work.v[k];
                        la.changed[s - n] = true;
                    }
                }
            }
            self.timers.lap(Section::Thermostat);
            if px == 0 {
                self.halo
                    .settle_changed(t, &mut p.v, &mut la.ghost_v, &la.changed, n);
            } else {
                self.halo
                    .reverse_changed(t, &la.ghost_v, &la.changed, n, &mut p.v);
            }
            self.timers.lap(Section::Comm);
        }
    }

    /// Step 3e with Lowe-Andersen: the copies (owned and ghost) whose frame column (global
    /// column plus the periodic shift the halo applied to a ghost) is swept here, put in
    /// their cells at the present positions, and their pairs within rc + skin listed.
    fn build_la(&mut self) {
        let Some(la) = self.la.as_mut() else { return };
        let p = &self.p;
        let ncol = la.grid.n[0] as i64;
        let last = self.dec.nranks - 1;
        la.copies.clear();
        for i in 0..p.n_total() {
            let x = &p.x[i];
            let shift = if i < p.n_local {
                0
            } else if i < self.halo.ghosts_left.1 {
                -((self.dec.rank == 0) as i64)
            } else {
                (self.dec.rank == last) as i64
            };
            let f = la.grid.cell(0, x[0]) as i64 + shift * ncol;
            if f >= la.c0 as i64 && f <= la.c1 as i64 {
                la.copies.push(LaCopy {
                    src: i as u32,
                    id: p.id[i],
                    col: (f - la.c0 as i64) as usize,
                    cell_y: la.grid.cell(1, x[1]),
                    cell_z: la.grid.cell(2, x[2]),
                });
            }
        }
        let species = &self.species;
        let frozen_own_mass = la.frozen_own_mass;
        la.work
            .fill(la.c0, la.c1 - la.c0 + 1, la.grid.n, &la.copies, |s| {
                let s = s as usize;
                let sp = p.species[s];
                let own = species.inv_mass[sp as usize];
                let (im, im_mu) = match (species.frozen[sp as usize], frozen_own_mass) {
                    (false, _) => (own, own),
                    (true, false) => (0.0, 0.0),
                    (true, true) => (0.0, own),
                };
                (p.x[s], sp, im, im_mu, p.body[s])
            });
        la.work.build_list(&self.bx, self.rc + self.skin);
    }

    /// True when an owned particle moved more than skin/2 since the build (or there is no
    /// build yet); the step's max-reduction makes it true on every rank.
    fn moved_too_far(&self) -> bool {
        if !self.built {
            return true;
        }
        let lim = 0.25 * self.skin * self.skin;
        // Whole chunks without an early exit, so the loop vectorises.
        let x = &self.p.x[..self.p.n_local];
        x.chunks(64).zip(self.x_built.chunks(64)).any(|(xs, x0s)| {
            xs.iter().zip(x0s).fold(false, |far, (x, x0)| {
                let d = self.bx.min_image(x, x0);
                far | (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] >= lim)
            })
        })
    }

    /// Before a rebuild (whose exchange then moves the particles): maybe new slab
    /// boundaries from the ranks' compute times (`balance.rs`). Lowe-Andersen ranks keep
    /// the two columns its sweep needs, and follow their new columns.
    fn balance_slabs(&mut self, t: &dyn Transport) {
        let Some(b) = &mut self.balance else { return };
        let totals = self.timers.totals();
        let busy: f64 = [
            Section::Pair,
            Section::Neighbour,
            Section::Integrate,
            Section::Thermostat,
        ]
        .iter()
        .map(|&s| totals[s as usize])
        .sum();
        let min_cols = if self.la.is_some() { 2 } else { 1 };
        if b.before_build(t, &mut self.dec, busy, min_cols) {
            if let Some(la) = &mut self.la {
                (la.c0, la.c1) = la_columns(&self.dec, self.dec.rank);
            }
        }
        self.timers.lap(Section::Comm);
    }

    fn rebuild(&mut self, t: &dyn Transport) {
        self.p.clear_ghosts();
        if let Some(lost) = self.halo.exchange(t, &mut self.p, &self.dec) {
            self.fault.get_or_insert(Fault::Lost(lost));
        }
        self.timers.lap(Section::Comm);
        self.sort_owned();
        let (first, mut last) = (self.cells_column(1), self.cells_column(self.dec.ncx));
        if self.la.is_some() && self.bonded.is_none() {
            // The Lowe-Andersen sweep reads the right neighbour's first column only (its
            // pairs live on the rank left of their boundary), so nothing goes right: every
            // halo message of the step halves. Bonds need both sides.
            last = (last.1, last.1);
        }
        self.timers.lap(Section::Neighbour);
        self.halo.borders(t, &mut self.p, first, last);
        if self.pair.needs_velocity() {
            self.halo.forward(t, &mut self.p.vt, None);
        }
        self.timers.lap(Section::Comm);
        // Lowe-Andersen scenes list their pairs in the thermostat's cells and order.
        if self.la.is_some() {
            self.build_la();
        } else {
            self.build_list();
        }
        self.map_bonded();
        self.x_built.clear();
        self.x_built.extend_from_slice(&self.p.x[..self.p.n_local]);
        if let Some(w) = &mut self.walls {
            w.index_near(&self.p, self.skin);
        }
        self.built = true;
        self.rebuilds += 1;
        self.timers.lap(Section::Neighbour);
    }

    fn build_list(&mut self) {
        self.cells.build(
            &self.dec,
            &self.p,
            &self.scratch.cell_of,
            self.halo.ghosts_left,
            self.halo.ghosts_right,
        );
        self.nlist.build(
            &self.cells,
            &self.bx,
            self.rc,
            self.skin,
            &self.p,
            &self.tables,
            &mut self.pair_scratch,
        );
    }

    fn sort_owned(&mut self) {
        let n = self.p.n_local;
        self.scratch.cell_of.clear();
        for i in 0..n {
            let x = &self.p.x[i];
            let c = self.dec.cell_index(self.dec.local_column(x[0]), x);
            self.scratch.cell_of.push(c as u32);
        }
        self.p
            .sort_by_key(self.dec.n_ext_cells(), &mut self.scratch);
        // cell_of now must follow the new order: it is the sorted key sequence.
        let count = &self.scratch.count;
        let cell_of = &mut self.scratch.cell_of;
        for c in 0..self.dec.n_ext_cells() {
            for slot in count[c]..count[c + 1] {
                cell_of[slot as usize] = c as u32;
            }
        }
    }

    /// Owned index range of extended column `cx` (owned particles are sorted by cell).
    fn cells_column(&self, cx: usize) -> (usize, usize) {
        let per = self.dec.ncy * self.dec.ncz;
        let count = &self.scratch.count;
        (count[cx * per] as usize, count[(cx + 1) * per] as usize)
    }

    #[inline(never)]
    fn compute_forces(&mut self, t: &dyn Transport) {
        let n = self.p.n_local;
        self.acc.clear();
        self.acc.resize(n, [0; 3]);
        self.pair.set_step(self.step);
        if self.la.is_some() {
            if let Some(o) = self.lowe_andersen_forces(t) {
                self.fault.get_or_insert(Fault::Overflow(o));
            }
            self.bonded_forces(t);
            self.finish_forces();
            self.timers.lap(Section::Pair);
            return;
        }
        let (cells, bx, rc, tables, p, acc) = (
            &self.nlist,
            &self.bx,
            self.rc,
            &self.tables,
            &self.p,
            &mut self.acc[..],
        );
        let sc = &mut self.pair_scratch;
        let overflow = match &self.pair {
            PairKind::Conservative(f) => accumulate(f, cells, bx, rc, tables, p, acc, sc),
            PairKind::DpdLinear(f) => accumulate(f, cells, bx, rc, tables, p, acc, sc),
            PairKind::DpdQuarter(f) => accumulate(f, cells, bx, rc, tables, p, acc, sc),
            PairKind::DpdPower(f) => accumulate(f, cells, bx, rc, tables, p, acc, sc),
        };
        if let Some(o) = overflow {
            self.fault.get_or_insert(Fault::Overflow(o));
        }
        self.bonded_forces(t);
        self.finish_forces();
        self.timers.lap(Section::Pair);
    }

    /// Fixed-point pair sums to forces, plus the body forces.
    fn finish_forces(&mut self) {
        let n = self.p.n_local;
        let inv = 1.0 / FORCE_SCALE;
        let active = self.external.is_active();
        for i in 0..n {
            let q = self.acc[i];
            let mut f = [q[0] as f64 * inv, q[1] as f64 * inv, q[2] as f64 * inv];
            if active {
                let s = self.p.species[i] as usize;
                let b = self.external.at(s, &self.p.x[i], self.species.frozen[s]);
                for k in 0..3 {
                    f[k] += b[k];
                }
            }
            self.p.f[i] = f;
        }
        if let Some(w) = &mut self.walls {
            w.apply_boundary(&mut self.p, self.dt);
        }
    }

    /// With walls, the last two bodies of Lowe-Andersen's impulses are the walls: their
    /// exchanges join the walls' momentum, summed over every step like the reflections.
    fn walls_take_exchanges(&mut self) {
        if let (Some(w), Some(la)) = (&mut self.walls, &self.la) {
            let nb = la.impulse.len() - 2;
            w.add_momentum([la.impulse[nb], la.impulse[nb + 1]]);
        }
    }

    /// Step 7: the wall controllers sample this step and, when due, update from their
    /// integer sums over all ranks.
    fn controllers(&mut self, t: &dyn Transport) {
        let Some(b) = self.walls.as_mut().and_then(|w| w.boundary.as_mut()) else {
            return;
        };
        // Both are no-ops without controllers.
        b.sample(&self.p);
        if b.due(self.step) {
            t.sum_i64(b.sums_mut());
            if let Err(r) = b.update() {
                self.fault.get_or_insert(Fault::Controller(r));
            }
        }
    }

    fn check_finite(&mut self) {
        if self.fault.is_some() {
            return;
        }
        for i in 0..self.p.n_local {
            let v = self.p.v[i];
            let s = v[0] + v[1] + v[2];
            if !s.is_finite() {
                self.fault = Some(Fault::NonFinite {
                    id: self.p.id[i],
                    what: "velocity",
                    value: s,
                });
                return;
            }
        }
    }

    /// Total fixed-point force over owned particles (exactly zero for pair forces alone).
    pub fn fixed_point_force_sum(&self) -> [i64; 3] {
        let mut s = [0i64; 3];
        for q in &self.acc {
            for k in 0..3 {
                s[k] = s[k].wrapping_add(q[k]);
            }
        }
        s
    }
}

/// Frame columns `(c0, c1)` of the Lowe-Andersen grid whose corners `rank` sweeps: the
/// columns of its slab (Lowe-Andersen slabs are cut along the grid's columns) and the first
/// one of its right neighbour, which its ghosts hold.
pub fn la_columns(dec: &Decomposition, rank: usize) -> (usize, usize) {
    (dec.columns_before(rank), dec.columns_before(rank + 1))
}

/// Checks that the slabs suit the Lowe-Andersen sweep: they are cut along the grid's
/// columns (so a ghost layer is one grid column), and every rank sweeps at least two.
pub fn lowe_andersen_layout(dec: &Decomposition, grid: &LaGrid) -> Result<(), String> {
    assert_eq!(dec.ncx_global, grid.n[0], "slabs must follow the grid");
    for r in 0..dec.nranks {
        let k = dec.columns_of(r);
        if k < 2 {
            return Err(format!(
                "rank {r} would sweep {k} Lowe-Andersen cell columns (needs 2; the grid has {} columns of {:.4} >= rc + skin); use at most {} ranks",
                grid.n[0],
                grid.w[0],
                grid.n[0] / 2
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::comm::local::LocalTransport;
    use crate::particles::NO_BODY;
    use crate::physics::init::initial_state;

    fn engine(l: [f64; 3], n: usize, k: f64) -> Engine {
        let bx = SimBox::new(l);
        let skin = Decomposition::verlet_skin(&bx, 1.0, 1, 0.3);
        let dec = Decomposition::new(&bx, 1.0 + skin, 0, 1);
        let mut p = Particles::with_capacity(n, 0);
        for q in initial_state(&[], n, &bx, 1.0, &[1.0], &[false], 3) {
            p.push_local(q.id, 0, NO_BODY, q.x, q.v, q.v, [0.0; 3], [0; 3], &[]);
        }
        let species = SpeciesTable {
            mass: vec![1.0],
            inv_mass: vec![1.0],
            frozen: vec![false],
        };
        let pair = Engine::dpd_pair(4.5, k, 1.0, 0.01, 1.0, 9, false);
        let external = ExternalForces::new(vec![[0.0; 3]], &[false], None);
        Engine::new(
            bx,
            dec,
            1.0,
            p,
            species,
            &[25.0],
            pair,
            external,
            0.01,
            0.65,
            skin,
        )
    }

    /// The fixed-point pair forces of every pair within rc (a = 25) by brute force, leaving
    /// out the pairs `skip` names; also how many it left out.
    fn all_pairs(e: &Engine, skip: impl Fn(usize, usize) -> bool) -> (Vec<[i64; 3]>, usize) {
        let p = &e.p;
        let (mut brute, mut skipped) = (vec![[0i64; 3]; p.n_local], 0);
        for i in 0..p.n_local {
            for j in i + 1..p.n_local {
                let d = e.bx.min_image(&p.x[i], &p.x[j]);
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                if r2 >= 1.0 {
                    continue;
                }
                if skip(i, j) {
                    skipped += 1;
                    continue;
                }
                let dv = [0, 1, 2].map(|c| p.vt[i][c] - p.vt[j][c]);
                let dd = d[0] * dv[0] + d[1] * dv[1] + d[2] * dv[2];
                let (lo, hi) = (p.id[i].min(p.id[j]), p.id[i].max(p.id[j]));
                let s = match &e.pair {
                    PairKind::DpdLinear(f) => f.f_over_r(r2, dd, 25.0, lo, hi),
                    PairKind::DpdQuarter(f) => f.f_over_r(r2, dd, 25.0, lo, hi),
                    PairKind::DpdPower(f) => f.f_over_r(r2, dd, 25.0, lo, hi),
                    PairKind::Conservative(f) => f.f_over_r(r2, dd, 25.0, lo, hi),
                };
                for c in 0..3 {
                    let q = (s * d[c] * FORCE_SCALE).round_ties_even() as i64;
                    brute[i][c] += q;
                    brute[j][c] -= q;
                }
            }
        }
        (brute, skipped)
    }

    /// The cell/ghost pair loop gives exactly the fixed-point forces of an all-pairs loop.
    #[test]
    fn pair_loop_matches_all_pairs_bit_for_bit() {
        for (l, k) in [
            ([6.0, 5.0, 7.0], 1.0),
            ([3.0, 3.5, 4.0], 0.25),
            ([8.0, 6.0, 5.0], 0.5),
            // Narrow in x: the skin must shrink so that three columns remain.
            ([3.2, 10.0, 10.0], 1.0),
        ] {
            let n = (3.0 * l[0] * l[1] * l[2]) as usize;
            let mut e = engine(l, n, k);
            let t = LocalTransport;
            e.refresh_forces(&t);
            assert!(e.fault.is_none());
            let (brute, _) = all_pairs(&e, |_, _| false);
            assert_eq!(e.acc, brute, "box {l:?}");
            // Newton's third law holds exactly in fixed point: momentum is conserved.
            assert_eq!(e.fixed_point_force_sum(), [0, 0, 0]);
        }
    }

    /// With frozen particles (a wall's layer, say), the list holds no frozen-frozen pair and
    /// the forces are those of all pairs but those, bit for bit.
    #[test]
    fn frozen_pairs_leave_the_list_not_the_forces() {
        let l = [6.0, 6.0, 7.0];
        let mut e = engine(l, 756, 1.0);
        for i in 0..e.p.n_local {
            if e.p.x[i][2] > 5.0 {
                e.p.species[i] = 1;
                e.p.vt[i] = [0.0; 3];
            }
        }
        e.species = SpeciesTable {
            mass: vec![1.0; 2],
            inv_mass: vec![1.0; 2],
            frozen: vec![false, true],
        };
        e.tables = PairTables::new(&[25.0, 25.0], &e.species.frozen);
        let t = LocalTransport;
        e.refresh_forces(&t);
        let p = &e.p;
        let (brute, frozen_pairs) = all_pairs(&e, |i, j| p.species[i] == 1 && p.species[j] == 1);
        assert!(frozen_pairs > 500, "{frozen_pairs}");
        assert_eq!(e.acc, brute);
        assert!(e
            .nlist
            .pairs()
            .all(|(i, j)| p.species[i] == 0 || p.species[j] == 0));
    }

    #[test]
    fn momentum_is_conserved_to_round_off() {
        let mut e = engine([6.0, 6.0, 6.0], 648, 1.0);
        let t = LocalTransport;
        e.refresh_forces(&t);
        let p0: [f64; 3] = (0..3)
            .map(|c| e.p.v.iter().map(|v| v[c]).sum::<f64>())
            .collect::<Vec<_>>()
            .try_into()
            .unwrap();
        for _ in 0..500 {
            e.step(&t);
            assert_eq!(e.fixed_point_force_sum(), [0, 0, 0]);
        }
        for c in 0..3 {
            let p: f64 = e.p.v.iter().map(|v| v[c]).sum();
            assert!((p - p0[c]).abs() < 1e-10, "component {c}: {p} vs {}", p0[c]);
        }
        assert!(e.fault.is_none());
    }
}
