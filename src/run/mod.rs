//! The driver: scene -> engine -> loop -> results. After every step all ranks agree, in one
//! small reduction, on whether to stop (instability, signal) so no rank is left waiting.

mod report;

use crate::checkpoint;
use crate::comm::Transport;
use crate::config::{self, Scene};
use crate::domain::{Decomposition, SimBox};
use crate::error::Failure;
use crate::observe::stokes::{MomentumRelaxation, StokesReference};
use crate::observe::{ObserveSpec, Observer};
use crate::output::{RunOutput, Snapshot};
use crate::particles::{Particles, NO_BODY};
use crate::physics::external::BodyForces;
use crate::physics::init::{initial_state, PlacedSpec};
use crate::physics::lowe_andersen::LaGrid;
use crate::physics::pair_loop::FORCE_LIMIT;
use crate::progress::Progress;
use crate::sim::{lowe_andersen_layout, Engine, Fault, SpeciesTable};
use crate::stats::Estimate;
use crate::timing::{self, Section};
pub use report::fmt_est;
use report::{
    headline_text, print_history, print_results, print_sections, print_startup, HistoryRow,
};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Command-line options the driver needs (parsed in main.rs).
#[derive(Clone, Debug, Default)]
pub struct Options {
    pub scene: String,
    pub output: Option<String>,
    pub steps: Option<u64>,
    pub sets: Vec<String>,
    pub check: bool,
    pub restart: Option<String>,
    pub quiet: bool,
    /// `--target-error REL`, validated at the start of [`run`].
    pub target_error: Option<String>,
}

/// What a finished run reports back (rank 0 has the numbers).
#[derive(Debug, Default)]
pub struct Summary {
    pub headlines: Vec<(&'static str, Estimate)>,
    pub wall_seconds: f64,
    pub interrupted: bool,
}

/// Temperature above this many kBT stops the run as unstable.
const RUNAWAY_TEMPERATURE: f64 = 100.0;

/// Status words reduced (max) after every step.
const ST_FAULT: usize = 0;
const ST_SIGNAL: usize = 1;
const ST_IO: usize = 2;
/// Rank 0 found every targeted headline number at `--target-error`.
const ST_TARGET: usize = 3;

fn say(t: &dyn Transport, quiet: bool, msg: &str) {
    if t.rank() == 0 && !quiet {
        println!("{msg}");
    }
}

/// Rank 0 decides something that can fail (file creation); everyone gets the same verdict.
fn agree(t: &dyn Transport, local: Result<(), String>) -> Result<(), String> {
    let mut bytes = match (&local, t.rank()) {
        (Err(e), 0) => e.as_bytes().to_vec(),
        _ => Vec::new(),
    };
    t.broadcast_bytes(&mut bytes);
    if bytes.is_empty() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&bytes).into_owned())
    }
}

/// The `--target-error` value: a finite number in (0, 1).
fn target_error(o: &Options) -> Result<Option<f64>, Failure> {
    let Some(text) = &o.target_error else {
        return Ok(None);
    };
    match text.parse::<f64>() {
        Ok(v) if v > 0.0 && v < 1.0 => Ok(Some(v)),
        _ => Err(Failure::Input(format!(
            "{}: option '--target-error' = {text:?}: must be a relative error in (0, 1), e.g. 0.01",
            o.scene
        ))),
    }
}

/// Headline numbers a target error applies to: not the transverse drag components (zero
/// on average), and not the measured drag when the single-particle numbers use the balance.
fn targeted(ob: &Observer) -> Vec<(&'static str, Estimate)> {
    let balance = ob.spec.stokes.is_some_and(|s| s.force.is_some());
    ob.headlines()
        .into_iter()
        .filter(|(n, _)| *n != "drag_y" && *n != "drag_z" && !(balance && *n == "drag_x"))
        .collect()
}

/// The targeted number furthest from `rel` (name, relative error), and whether all reach it
/// with enough independent samples for the error to be trusted.
fn target_state(ob: &Observer, rel: f64) -> (bool, Option<(&'static str, f64)>) {
    let mut worst: Option<(&'static str, f64)> = None;
    let mut all = ob.samples >= 64;
    for (name, e) in targeted(ob) {
        let r = if e.mean != 0.0 && e.stderr.is_finite() {
            (e.stderr / e.mean).abs()
        } else {
            f64::INFINITY
        };
        all &= r <= rel && e.n_eff >= 10.0;
        if worst.is_none_or(|w| r > w.1) {
            worst = Some((name, r));
        }
    }
    (all, worst)
}

pub fn load_scene(t: &dyn Transport, o: &Options) -> Result<(String, Scene), Failure> {
    let mut sets = o.sets.clone();
    if let Some(out) = &o.output {
        sets.push(format!("output.file={}", toml::Value::String(out.clone())));
    }
    if let Some(n) = o.steps {
        sets.push(format!("run.steps={n}"));
    }
    let (text, scene) = config::load(&o.scene, &sets)?;
    let max = Decomposition::max_ranks(scene.box_length[0], scene.rc);
    if t.size() > max {
        return Err(Failure::Input(format!(
            "{}: key 'box.length' = {:?}: too small for {} ranks; the largest usable rank count is {max} (each slab needs a column at least rc = {} wide)",
            o.scene,
            scene.box_length,
            t.size(),
            scene.rc
        )));
    }
    Ok((text, scene))
}

pub fn run(t: &dyn Transport, o: &Options, stop_flag: Arc<AtomicBool>) -> Result<Summary, Failure> {
    let (input_text, scene) = load_scene(t, o)?;
    let target = target_error(o)?;
    let resolved = scene.to_toml();
    if o.check {
        say(
            t,
            false,
            &format!("# {}: valid for {} rank(s)\n{resolved}", o.scene, t.size()),
        );
        return Ok(Summary::default());
    }
    let restart = o
        .restart
        .as_deref()
        .map(|path| checkpoint::read(Path::new(path)))
        .transpose()
        .map_err(Failure::Input)?;

    // ---- set-up ----------------------------------------------------------------------
    let bx = SimBox::new(scene.box_length);
    // Lowe-Andersen: the skin and the grid follow from the scene alone (they fix the sweep
    // order), and the slabs are cut along the grid's columns.
    let la_grid = if scene.thermostat.kind == "lowe-andersen" {
        let too_small = |(k, l): (usize, f64)| {
            Failure::Input(format!(
                "{}: key 'box.length' = {:?}: Lowe-Andersen needs side {k} ({l}) to hold 4 cells of at least rc = {}",
                o.scene, scene.box_length, scene.rc
            ))
        };
        let skin = LaGrid::skin(&bx, scene.rc, scene.run.skin).map_err(too_small)?;
        let grid = LaGrid::new(&bx, scene.rc + skin).map_err(too_small)?;
        let skin = grid.filling_skin(scene.rc, 1.5 * skin);
        Some((grid, skin))
    } else {
        None
    };
    let (skin, dec) = match &la_grid {
        Some((g, skin)) => (
            *skin,
            Decomposition::with_columns(&bx, g.n[0], scene.rc + skin, t.rank(), t.size()),
        ),
        None => {
            let skin = Decomposition::verlet_skin(&bx, scene.rc, t.size(), scene.run.skin);
            (
                skin,
                Decomposition::new(&bx, scene.rc + skin, t.rank(), t.size()),
            )
        }
    };
    if let Some((g, _)) = &la_grid {
        lowe_andersen_layout(&dec, g).map_err(|e| {
            Failure::Input(format!(
                "{}: key 'box.length' = {:?}: on {} rank(s): {e}",
                o.scene,
                scene.box_length,
                t.size()
            ))
        })?;
    }
    let species = SpeciesTable {
        mass: scene.species.iter().map(|s| s.mass).collect(),
        inv_mass: scene.species.iter().map(|s| 1.0 / s.mass).collect(),
        frozen: scene.species.iter().map(|s| s.frozen).collect(),
    };
    let a: Vec<f64> = scene.species.iter().map(|s| s.a).collect();
    let th = &scene.thermostat;
    let pair = Engine::make_pair(
        &th.kind,
        th.gamma,
        th.k,
        scene.kt,
        scene.run.dt,
        scene.rc,
        scene.run.seed,
        th.noise == config::Noise::Gaussian,
    );
    let body = BodyForces::new(
        scene.species.iter().map(|s| s.body_force).collect(),
        &species.frozen,
        scene
            .reverse_poiseuille_g
            .map(|g| (g, scene.box_length[2] / 2.0)),
    );
    let n_fluid = scene.n_fluid();
    let n_free = n_fluid
        + scene
            .particles
            .iter()
            .filter(|p| !species.frozen[p.species])
            .count();
    let spec = observe_spec(&scene, n_free);
    let mut observer = Observer::new(spec, bx, n_free);
    let stride = observer.msd_stride();
    let mut p = Particles::with_capacity(n_free / t.size() * 2 + 64, stride);
    let mut start_step = 0;
    let mut wall_offset = 0.0;
    match &restart {
        None => {
            let placed: Vec<PlacedSpec> = scene
                .particles
                .iter()
                .map(|q| PlacedSpec {
                    species: q.species as u16,
                    body: q.body.map(|b| b as u16).unwrap_or(NO_BODY),
                    x: q.position,
                })
                .collect();
            let zero = vec![0.0; stride];
            for mut q in initial_state(
                &placed,
                n_fluid,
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
        Some(l) => {
            if l.width != checkpoint::FIXED_WORDS + stride {
                return Err(Failure::Input(format!(
                    "{}: checkpoint rows have {} words, this scene needs {} (observe.msd must match the run that wrote it)",
                    o.restart.as_deref().unwrap_or(""),
                    l.width,
                    checkpoint::FIXED_WORDS + stride
                )));
            }
            if l.rows.len() / l.width != n_fluid + scene.particles.len() {
                return Err(Failure::Input(format!(
                    "{}: checkpoint holds {} particles, the scene {}",
                    o.restart.as_deref().unwrap_or(""),
                    l.rows.len() / l.width,
                    n_fluid + scene.particles.len()
                )));
            }
            // Particles start where they were at the last rebuild (`Engine::resume`).
            for r in l.rows.chunks_exact(l.width) {
                let x = [r[15], r[16], r[17]];
                if dec.owner(&x) == t.rank() {
                    let v = [r[6], r[7], r[8]];
                    p.push_local(
                        r[0] as u32,
                        r[1] as u16,
                        r[2] as u16,
                        x,
                        v,
                        v,
                        [r[9], r[10], r[11]],
                        [r[12] as i32, r[13] as i32, r[14] as i32],
                        &r[checkpoint::FIXED_WORDS..],
                    );
                }
            }
            observer.restore(&l.observer).map_err(Failure::Input)?;
            start_step = l.step;
            wall_offset = l.wall_seconds;
        }
    }
    let total_steps = scene.run.steps;
    let mut engine = Engine::new(
        bx,
        dec.clone(),
        scene.rc,
        p,
        species,
        &a,
        pair,
        body,
        scene.run.dt,
        scene.run.lambda,
        skin,
    );
    engine.step = start_step;
    if let Some((grid, _)) = la_grid {
        engine.enable_lowe_andersen(
            grid,
            th.rate * scene.run.dt,
            scene.kt,
            scene.run.seed,
            scene.bodies.len(),
            th.frozen_own_mass,
        );
    }

    // ---- output file: rank 0 creates it, every rank learns whether that worked --------
    let out_path = PathBuf::from(&scene.output.file);
    let created = if t.rank() == 0 {
        RunOutput::create(&out_path, &input_text, &resolved, scene.box_length).map(Some)
    } else {
        Ok(None)
    };
    let (out, verdict) = match created {
        Ok(o) => (o, Ok(())),
        Err(e) => (None, Err(e)),
    };
    agree(t, verdict).map_err(|e| {
        Failure::Input(format!(
            "{}: key 'output.file' = {:?}: {e}",
            o.scene, scene.output.file
        ))
    })?;
    let ckpt_path = PathBuf::from(&scene.output.checkpoint);

    // ---- start-up report --------------------------------------------------------------
    let mut counts = Vec::new();
    t.gather_f64(&[engine.p.n_local as f64], &mut counts);
    if t.rank() == 0 && !o.quiet {
        print_startup(&scene, &engine, &observer, &counts, start_step);
    }
    if let Some(out) = &out {
        let f = &out.file;
        let w = |r: Result<(), String>| r.map_err(Failure::Io);
        w(f.set_attr_i64("/parameters", "n_ranks", t.size() as i64))?;
        w(f.set_attr_i64(
            "/parameters",
            "n_particles",
            (n_fluid + scene.particles.len()) as i64,
        ))?;
        w(f.set_attr_i64("/parameters", "start_step", start_step as i64))?;
        w(f.set_attr_str("/parameters", "pair_force", &engine.describe_pair()))?;
        // The analysis scripts take Eq. 10's coefficient from here, not a copy of their own.
        if observer.spec.stokes.is_some() {
            w(f.set_attr_f64(
                "/parameters",
                "hasimoto_coefficient",
                crate::observe::stokes::HASIMOTO,
            ))?;
        }
    }

    match &restart {
        None => engine.refresh_forces(t),
        Some(l) => {
            let top = l.rows.chunks_exact(l.width).map(|r| r[0] as usize).max();
            let mut now = vec![[f64::NAN; 3]; top.map_or(0, |m| m + 1)];
            for r in l.rows.chunks_exact(l.width) {
                now[r[0] as usize] = [r[3], r[4], r[5]];
            }
            engine.resume(t, &now);
        }
    }
    let stop = stop_flag;
    let mut progress = Progress::new(start_step, total_steps, t.rank() == 0 && !o.quiet);
    let mut rows = Vec::new();
    let mut gathered = Vec::new();
    let mut status = [0i64; 4];
    let mut target_met = false;
    let mut last_target_check = 0;
    // An output error on rank 0 is agreed on at the next status reduction, so no rank waits.
    let mut io_err: Option<String> = None;
    let mut interrupted = false;
    let mut history: Vec<HistoryRow> = Vec::new();
    let mut last_history_samples = 0;
    let dt = scene.run.dt;
    let io = |r: Result<(), String>| r.map_err(Failure::Io);

    // A fault found while setting up (before the first step) counts too.
    check_status(t, &engine, &mut status, &stop, &mut io_err)?;
    if start_step == 0 {
        sample_if_due(
            t,
            &mut engine,
            &mut observer,
            &out,
            0,
            &mut rows,
            &mut gathered,
        )?;
    }

    // ---- the loop -------------------------------------------------------------------
    engine.timers.reset();
    while engine.step < total_steps {
        engine.step(t);
        let step = engine.step;
        let checked = check_status(t, &engine, &mut status, &stop, &mut io_err);
        // The status reduction is where a rank waits for a slower one: comm, as in the step.
        engine.timers.lap(Section::Comm);
        match checked {
            Err(f @ Failure::Unstable(_)) => {
                finish_unstable(t, &mut engine, &out, &mut rows, &mut gathered, dt)?;
                return Err(f);
            }
            Err(f) => return Err(f),
            Ok(()) => {}
        }
        match sample_if_due(
            t,
            &mut engine,
            &mut observer,
            &out,
            step,
            &mut rows,
            &mut gathered,
        ) {
            Err(f @ Failure::Unstable(_)) => {
                finish_unstable(t, &mut engine, &out, &mut rows, &mut gathered, dt)?;
                return Err(f);
            }
            Err(Failure::Io(m)) | Err(Failure::Input(m)) => {
                io_err.get_or_insert(m);
            }
            Ok(()) => {}
        }
        let snap_due = scene.output.snapshot_every > 0
            && step.is_multiple_of(scene.output.snapshot_every)
            && step < total_steps;
        if snap_due {
            let s = gather_snapshot(t, &engine, &mut rows, &mut gathered);
            if let (Some(out), Some(s)) = (&out, s) {
                if let Err(m) = out.snapshot(step, step as f64 * dt, &s) {
                    io_err.get_or_insert(m);
                }
            }
        }
        let interrupt = status[ST_SIGNAL] != 0;
        let ckpt_due =
            scene.output.checkpoint_every > 0 && step.is_multiple_of(scene.output.checkpoint_every);
        if ckpt_due || interrupt {
            write_checkpoint(
                t,
                &engine,
                &observer,
                &ckpt_path,
                wall_offset + progress.elapsed(),
                &resolved,
                &mut rows,
                &mut gathered,
            )?;
        }
        if interrupt {
            say(
                t,
                o.quiet,
                &format!(
                    "interrupted at step {step}: checkpoint written to {}",
                    ckpt_path.display()
                ),
            );
            interrupted = true;
            break;
        }
        let printed = progress.tick(step, &|| headline_text(&observer), false);
        // Error against run time, at logarithmically spaced sample counts (16, 32, 64, ...).
        let n = observer.samples;
        let log_due = n >= 16 && n.is_power_of_two() && n != last_history_samples;
        if t.rank() == 0 && log_due {
            last_history_samples = n;
            history.push((
                wall_offset + progress.elapsed(),
                step as f64 * dt,
                observer.headlines(),
            ));
            if let Some(out) = &out {
                if let Err(Failure::Io(m)) = record_history(
                    out,
                    &observer,
                    step,
                    step as f64 * dt,
                    wall_offset + progress.elapsed(),
                ) {
                    io_err.get_or_insert(m);
                }
            }
        }
        if printed {
            if let Some(out) = &out {
                if let Err(m) = out.flush() {
                    io_err.get_or_insert(m);
                }
            }
        }
        // Rank 0 decides (every 16 samples); every rank learns it at the next reduction.
        if status[ST_TARGET] != 0 {
            target_met = true;
            break;
        }
        if let Some(rel) = target {
            if t.rank() == 0 && n.is_multiple_of(16) && n != last_target_check {
                last_target_check = n;
                status[ST_TARGET] = target_state(&observer, rel).0 as i64;
            }
        }
        engine.timers.lap(Section::Other);
    }
    engine.timers.lap(Section::Other);
    let loop_seconds = progress.elapsed();
    let mut per_rank = Vec::new();
    t.gather_f64(&engine.timers.totals(), &mut per_rank);
    let sections = timing::spread(&per_rank);
    let steps_done = engine.step - start_step;

    // ---- results ---------------------------------------------------------------------
    let wall = wall_offset + progress.elapsed();
    progress.tick(engine.step, &|| headline_text(&observer), true);
    let s = gather_snapshot(t, &engine, &mut rows, &mut gathered);
    let heads = observer.headlines();
    if let Some(out) = &out {
        let step = engine.step;
        if let Some(s) = s {
            io(out.snapshot(step, step as f64 * dt, &s))?;
        }
        let unconverged = observer.unconverged();
        for (name, e) in &heads {
            io(out.result(name, e, wall, !unconverged.contains(name)))?;
        }
        record_history(out, &observer, step, step as f64 * dt, wall)?;
        write_curves(out, &observer)?;
        io(out
            .file
            .set_attr_i64("/parameters", "final_step", step as i64))?;
        let rate =
            steps_done as f64 * (n_fluid + scene.particles.len()) as f64 / loop_seconds.max(1e-9);
        io(out
            .file
            .set_attr_f64("/parameters", "particle_steps_per_second", rate))?;
        for (name, s) in timing::NAMES.iter().zip(&sections) {
            io(out
                .file
                .set_attr_f64("/parameters", &format!("seconds_{name}_max"), s[2]))?;
        }
        io(out.file.set_attr_str(
            "/parameters",
            "status",
            if interrupted {
                "interrupted"
            } else {
                "completed"
            },
        ))?;
        io(out.flush())?;
    }
    let stopped_by = if target_met {
        "target_error"
    } else if interrupted {
        "signal"
    } else {
        "run.steps"
    };
    if let (Some(rel), Some(out)) = (target, &out) {
        io(out.file.set_attr_f64("/parameters", "target_error", rel))?;
        io(out
            .file
            .set_attr_str("/parameters", "stopped_by", stopped_by))?;
    }
    if let (Some(rel), true) = (target, t.rank() == 0) {
        let (_, worst) = target_state(&observer, rel);
        let names: Vec<&str> = targeted(&observer).iter().map(|h| h.0).collect();
        let worst = worst.map_or("no samples".into(), |(n, r)| {
            format!("worst {n} at {r:.2e}")
        });
        println!(
            "{}",
            if target_met {
                format!(
                    "target error {rel:e} reached at step {} by every targeted number ({}; {worst})",
                    engine.step,
                    names.join(", ")
                )
            } else {
                let why = if interrupted {
                    format!("interrupted at step {}", engine.step)
                } else {
                    format!("run.steps = {total_steps} ran out first")
                };
                format!(
                    "target error {rel:e} not reached: {why} ({worst}; targeted: {})",
                    names.join(", ")
                )
            }
        );
    }
    if t.rank() == 0 && !o.quiet {
        print_results(&scene, &observer, &heads, wall, n_free, engine.step);
        history.push((wall, engine.step as f64 * dt, heads.clone()));
        print_history(&history);
        let n_part = (n_fluid + scene.particles.len()) as f64;
        println!(
            "performance: {} steps in {loop_seconds:.2} s on {} rank(s): {:.3e} particle-steps/s, {} {}",
            steps_done,
            t.size(),
            steps_done as f64 * n_part / loop_seconds.max(1e-9),
            engine.rebuilds,
            if engine.lowe_andersen().is_some() {
                "Lowe-Andersen list builds"
            } else {
                "neighbour-list builds"
            }
        );
        print_sections(&sections, t.size());
    }
    Ok(Summary {
        headlines: heads,
        wall_seconds: wall,
        interrupted,
    })
}

fn observe_spec(scene: &Scene, n_free: usize) -> ObserveSpec {
    let ob = &scene.observe;
    ObserveSpec {
        every: ob.every,
        first: scene.run.equilibrate,
        dt: scene.run.dt,
        kt: scene.kt,
        n_bodies: scene.bodies.len(),
        momentum: ob.momentum,
        drag: ob.drag,
        streaming: ob.streaming_velocity,
        profile: ob.profile.as_ref().map(|p| (p.axis, p.bins)),
        viscosity: if ob.viscosity {
            scene.reverse_poiseuille_g.map(|g| {
                (
                    g,
                    n_free as f64 / scene.box_length.iter().product::<f64>(),
                    scene.rc,
                )
            })
        } else {
            None
        },
        msd: ob.msd.as_ref().map(|m| (m.window, m.origins, m.fit_from)),
        rdf: ob.rdf.as_ref().map(|r| (r.r_max, r.bins, r.every)),
        stokes: ob.reference.as_ref().map(|r| StokesReference {
            mu: (r.viscosity, r.viscosity_err),
            r_se: (r.stokes_einstein_radius, r.stokes_einstein_radius_err),
            rho: scene.density * scene.species[0].mass,
            length: scene.box_length[0],
            force: r.balance.then(|| total_body_force_x(scene)),
        }),
        relaxation: relaxation(scene),
    }
}

/// The streaming velocity's momentum relaxation: frozen bodies in a uniformly driven fluid.
fn relaxation(scene: &Scene) -> Option<MomentumRelaxation> {
    let force = total_body_force_x(scene);
    let ob = &scene.observe;
    let driven = force != 0.0 && scene.reverse_poiseuille_g.is_none();
    (ob.streaming_velocity && driven && !scene.bodies.is_empty()).then(|| MomentumRelaxation {
        force,
        mass: free_total(scene, |s| s.mass),
        kt: scene.kt,
    })
}

/// The per-step agreement: fault (max of an encoded key) and signal.
fn check_status(
    t: &dyn Transport,
    e: &Engine,
    status: &mut [i64; 4],
    stop: &AtomicBool,
    io_err: &mut Option<String>,
) -> Result<(), Failure> {
    let (code, id) = match e.fault {
        None => (0i64, 0u32),
        Some(Fault::Lost(l)) => (1, l.id),
        Some(Fault::NonFinite { id, .. }) => (2, id),
        Some(Fault::Overflow(o)) => (3, o.id_a.min(o.id_b)),
    };
    // Highest code wins, then the lowest id: the same report on any rank count.
    status[ST_FAULT] = if code == 0 {
        0
    } else {
        (code << 32) | (u32::MAX - id) as i64
    };
    status[ST_SIGNAL] = stop.load(Ordering::Relaxed) as i64;
    status[ST_IO] = io_err.is_some() as i64;
    // ST_TARGET is set by the caller on rank 0 and travels with this reduction.
    t.max_i64(status);
    if status[ST_IO] != 0 {
        let mine = io_err.take().map_or(Ok(()), Err);
        let msg = agree(t, mine)
            .err()
            .unwrap_or_else(|| "output failed on another rank".into());
        return Err(Failure::Io(format!("step {}: {msg}", e.step)));
    }
    if status[ST_FAULT] == 0 {
        return Ok(());
    }
    let code = status[ST_FAULT] >> 32;
    let id = u32::MAX - (status[ST_FAULT] & 0xffff_ffff) as u32;
    // The rank that saw it contributes the value; others add zero.
    let mine = match e.fault {
        Some(Fault::Overflow(o)) if code == 3 && o.id_a.min(o.id_b) == id => o.value,
        Some(Fault::NonFinite { id: i, value, .. }) if code == 2 && i == id => value,
        Some(Fault::Lost(l)) if code == 1 && l.id == id => l.x[0],
        _ => 0.0,
    };
    let mut v = [mine, 0.0];
    if !mine.is_finite() {
        v = [0.0, 1.0];
    }
    t.sum_f64(&mut v);
    let value = if v[1] > 0.0 { f64::NAN } else { v[0] };
    let step = e.step;
    let msg = match code {
        3 => format!(
            "step {step}: particle {id}: pair force = {value:e} is beyond the fixed-point range (|F| < {FORCE_LIMIT:e} per pair); hint: reduce run.dt or the conservative a, or check for overlapping placed particles"
        ),
        2 => format!("step {step}: particle {id}: velocity = {value} is not finite; hint: reduce run.dt (and check a, gamma, body forces)"),
        _ => format!(
            "step {step}: particle {id}: moved past a whole neighbouring slab in one step (x = {value}); hint: reduce run.dt or use fewer ranks"
        ),
    };
    Err(Failure::Unstable(msg))
}

fn sample_if_due(
    t: &dyn Transport,
    e: &mut Engine,
    ob: &mut Observer,
    out: &Option<RunOutput>,
    step: u64,
    rows: &mut Vec<f64>,
    gathered: &mut Vec<f64>,
) -> Result<(), Failure> {
    if let Some((_, _, every)) = ob.spec.rdf {
        if step >= ob.spec.first && step.is_multiple_of(every) {
            rows.clear();
            for i in 0..e.p.n_local {
                if !e.species.frozen[e.p.species[i] as usize] {
                    rows.extend_from_slice(&e.p.x[i]);
                }
            }
            t.gather_f64(rows, gathered);
            if t.rank() == 0 {
                if let Some(r) = &mut ob.rdf {
                    r.sample(gathered, &e.bx);
                }
            }
        }
    }
    if !ob.is_sample_step(step) {
        return Ok(());
    }
    let impulse = e.lowe_andersen().map(|l| &l.impulse[..]).unwrap_or(&[]);
    ob.fill_local(
        &e.p,
        &e.species.mass,
        &e.species.frozen,
        impulse,
        1.0 / e.dt,
    );
    t.sum_f64(&mut ob.buf);
    ob.absorb(step);
    ob.after_absorb(step, &mut e.p);
    let temp = ob.last_temperature;
    if !temp.is_finite() || temp > RUNAWAY_TEMPERATURE * ob.spec.kt {
        // Name the fastest particle: max of |v|^2 (positive f64 bits order like integers),
        // then the lowest id that has it.
        let mut best = (f64::NEG_INFINITY, u32::MAX);
        for i in 0..e.p.n_local {
            let v = e.p.v[i];
            let v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
            let v2 = if v2.is_finite() { v2 } else { f64::MAX };
            if v2 > best.0 || (v2 == best.0 && e.p.id[i] < best.1) {
                best = (v2, e.p.id[i]);
            }
        }
        let mut key = [if best.0 >= 0.0 {
            best.0.to_bits() as i64
        } else {
            -1
        }];
        t.max_i64(&mut key);
        let mut who = [if key[0] >= 0 && best.0.to_bits() as i64 == key[0] {
            -(best.1 as i64)
        } else {
            i64::MIN
        }];
        t.max_i64(&mut who);
        let speed = f64::from_bits(key[0].max(0) as u64).sqrt();
        return Err(Failure::Unstable(format!(
            "step {step}: particle {}: speed = {speed:.4e} while the temperature = {temp:.4e} kBT exceeds {RUNAWAY_TEMPERATURE} kT; hint: reduce run.dt (or the forcing, or a)",
            -who[0]
        )));
    }
    if let Some(out) = out {
        let time = step as f64 * ob.spec.dt;
        let io = |r: Result<(), String>| r.map_err(Failure::Io);
        io(out.series("temperature", step, time, &[temp], &[]))?;
        if ob.spec.momentum {
            io(out.series("momentum", step, time, &ob.last_momentum, &[3]))?;
        }
        if ob.spec.drag {
            io(out.series("drag", step, time, &ob.last_drag, &[ob.spec.n_bodies, 3]))?;
        }
        if ob.spec.streaming {
            io(out.series("streaming_velocity", step, time, &ob.last_streaming, &[3]))?;
        }
    }
    Ok(())
}

/// After an instability: the last state goes into the file, which stays readable.
fn finish_unstable(
    t: &dyn Transport,
    e: &mut Engine,
    out: &Option<RunOutput>,
    rows: &mut Vec<f64>,
    gathered: &mut Vec<f64>,
    dt: f64,
) -> Result<(), Failure> {
    let s = gather_snapshot(t, e, rows, gathered);
    if let Some(out) = out {
        if let Some(s) = s {
            let _ = out.snapshot(e.step, e.step as f64 * dt, &s);
        }
        let _ = out.file.set_attr_str("/parameters", "status", "unstable");
        let _ = out
            .file
            .set_attr_i64("/parameters", "final_step", e.step as i64);
        out.flush().map_err(Failure::Io)?;
    }
    Ok(())
}

const SNAP_WORDS: usize = 11;

/// Whole-system particle state on rank 0, sorted by id (None elsewhere).
fn gather_snapshot(
    t: &dyn Transport,
    e: &Engine,
    rows: &mut Vec<f64>,
    gathered: &mut Vec<f64>,
) -> Option<Snapshot> {
    rows.clear();
    let p = &e.p;
    for i in 0..p.n_local {
        rows.push(p.id[i] as f64);
        rows.push(p.species[i] as f64);
        rows.extend_from_slice(&p.x[i]);
        rows.extend_from_slice(&p.v[i]);
        rows.extend(p.image[i].iter().map(|&k| k as f64));
    }
    t.gather_f64(rows, gathered);
    if t.rank() != 0 {
        return None;
    }
    let sorted = checkpoint::sort_rows(gathered, SNAP_WORDS);
    let n = sorted.len() / SNAP_WORDS;
    let mut s = Snapshot {
        id: Vec::with_capacity(n),
        species: Vec::with_capacity(n),
        x: Vec::with_capacity(3 * n),
        v: Vec::with_capacity(3 * n),
        image: Vec::with_capacity(3 * n),
    };
    for r in sorted.chunks_exact(SNAP_WORDS) {
        s.id.push(r[0] as i64);
        s.species.push(r[1] as i64);
        s.x.extend_from_slice(&r[2..5]);
        s.v.extend_from_slice(&r[5..8]);
        s.image.extend(r[8..11].iter().map(|&k| k as i64));
    }
    Some(s)
}

#[allow(clippy::too_many_arguments)]
fn write_checkpoint(
    t: &dyn Transport,
    e: &Engine,
    ob: &Observer,
    path: &Path,
    wall: f64,
    resolved: &str,
    rows: &mut Vec<f64>,
    gathered: &mut Vec<f64>,
) -> Result<(), Failure> {
    checkpoint::pack_local(&e.p, e.built_positions(), rows);
    t.gather_f64(rows, gathered);
    let width = checkpoint::FIXED_WORDS + e.p.extra_stride;
    let r = if t.rank() == 0 {
        let sorted = checkpoint::sort_rows(gathered, width);
        checkpoint::write(
            path,
            e.step,
            wall,
            t.size(),
            &sorted,
            width,
            &ob.to_state(),
            resolved,
        )
    } else {
        Ok(())
    };
    agree(t, r).map_err(|m| Failure::Io(format!("checkpoint at step {}: {m}", e.step)))
}

fn record_history(
    out: &RunOutput,
    ob: &Observer,
    step: u64,
    time: f64,
    wall: f64,
) -> Result<(), Failure> {
    for (name, e) in ob.headlines() {
        if e.mean.is_finite() {
            out.history(name, step, time, wall, &e)
                .map_err(Failure::Io)?;
        }
    }
    Ok(())
}

fn write_curves(out: &RunOutput, ob: &Observer) -> Result<(), Failure> {
    let f = &out.file;
    let io = |r: Result<(), String>| r.map_err(Failure::Io);
    if let (Some([z, rho, vx, vy, vz]), Some((axis, _))) = (ob.profile(), ob.spec.profile) {
        let n = z.len();
        io(f.write_f64("/profile/position", &z, &[n]))?;
        io(f.write_f64("/profile/density", &rho, &[n]))?;
        let v: Vec<f64> = (0..n).flat_map(|i| [vx[i], vy[i], vz[i]]).collect();
        io(f.write_f64("/profile/velocity", &v, &[n, 3]))?;
        io(f.set_attr_i64("/profile", "axis", axis as i64))?;
        io(f.set_attr_i64("/profile", "samples", ob.profile_samples as i64))?;
        if let Some(res) = ob.poiseuille_residual() {
            io(f.set_attr_f64("/profile", "poiseuille_amplitude", ob.amplitude.mean()))?;
            io(f.set_attr_f64("/profile", "poiseuille_rms_residual_over_umax", res))?;
        }
    }
    if let Some(r) = &ob.rdf {
        let (rr, g) = r.result();
        io(f.write_f64("/rdf/r", &rr, &[rr.len()]))?;
        io(f.write_f64("/rdf/g", &g, &[g.len()]))?;
        io(f.set_attr_i64("/rdf", "samples", r.samples as i64))?;
    }
    if let Some(m) = &ob.msd {
        let (tt, msd) = m.curve();
        io(f.write_f64("/msd/time", &tt, &[tt.len()]))?;
        io(f.write_f64("/msd/msd", &msd, &[msd.len()]))?;
        let (a, b) = m.fit_window();
        io(f.set_attr_f64("/msd", "fit_from", a))?;
        io(f.set_attr_f64("/msd", "fit_to", b))?;
        io(f.set_attr_i64("/msd", "windows", m.n_curves as i64))?;
    }
    Ok(())
}

/// Total body force along x on the free particles: the mean drag in a steady state.
fn total_body_force_x(scene: &Scene) -> f64 {
    free_total(scene, |s| s.body_force[0])
}

/// Sum of a species property over the free particles: the fluid, then the placed ones.
fn free_total(scene: &Scene, of: impl Fn(&config::Species) -> f64) -> f64 {
    of(&scene.species[0]) * scene.n_fluid() as f64
        + scene
            .particles
            .iter()
            .map(|p| &scene.species[p.species])
            .filter(|s| !s.frozen)
            .map(of)
            .sum::<f64>()
}
