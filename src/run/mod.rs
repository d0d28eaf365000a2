//! The driver, in the order a run goes: load (scene, options, checkpoint) -> build
//! ([`setup`]: the engine, the observers, the output file) -> loop { the engine's step
//! (`sim.rs`), the status all ranks agree on ([`status`]), the schedule of sampling, output,
//! checkpoints and the target error ([`schedule`]) } -> finish ([`finish`]).

mod advice;
mod finish;
mod observers;
mod report;
mod sample;
mod schedule;
mod setup;
mod state;
mod status;
mod wall_layers;

use crate::checkpoint;
use crate::comm::Transport;
use crate::config::{self, Scene};
use crate::domain::Decomposition;
use crate::error::Failure;
use crate::stats::Estimate;
use crate::timing::Section;
pub use report::fmt_est;
use std::path::Path;
use std::sync::atomic::AtomicBool;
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
    /// `--target-error REL`, validated by [`load`].
    pub target_error: Option<String>,
}

/// What a finished run reports back (rank 0 has the numbers).
#[derive(Debug, Default)]
pub struct Summary {
    pub headlines: Vec<(String, Estimate)>,
    pub wall_seconds: f64,
    pub interrupted: bool,
}

/// Everything read before the engine exists.
pub struct Loaded {
    pub scene: Scene,
    /// The scene file as given, and resolved with every default.
    pub input_text: String,
    pub resolved: String,
    /// `--target-error`, a relative error in (0, 1).
    pub target: Option<f64>,
    pub restart: Option<checkpoint::Loaded>,
}

pub fn run(t: &dyn Transport, o: &Options, stop: Arc<AtomicBool>) -> Result<Summary, Failure> {
    let started = std::time::Instant::now();
    let loaded = load(t, o)?;
    if o.check {
        setup::check_layout(t, &o.scene, &loaded.scene)?;
        say(
            t,
            false,
            &format!(
                "# {}: valid for {} rank(s)\n{}",
                o.scene,
                t.size(),
                loaded.resolved
            ),
        );
        return Ok(Summary::default());
    }
    let (mut sim, restart) = setup::build(t, o, loaded)?;
    let mut status = status::Status::default();
    sim.start(t, restart.as_ref())?;
    // A fault found while setting up (before the first step) counts too.
    status.agree(t, &sim.engine, &stop)?;
    let mut schedule = schedule::Schedule::new(&sim, o.quiet, t.rank() == 0);
    if sim.start_step == 0 {
        sample::sample_if_due(t, &mut sim, 0).map_err(|f| sim.fail(t, f))?;
    }
    sim.engine.timers.reset();
    // Reading the scene, the initial state, the output file's set-up, the first forces.
    let startup = started.elapsed().as_secs_f64();
    let stopped = loop {
        if sim.engine.step >= sim.scene.run.steps {
            break schedule::Stop::Steps;
        }
        sim.engine.step(t);
        let agreed = status.agree(t, &sim.engine, &stop);
        // The status reduction is where a rank waits for a slower one: comm, as in the step.
        sim.engine.timers.lap(Section::Comm);
        if let Err(f) = agreed {
            return Err(sim.fail(t, f));
        }
        if let Some(why) = schedule.after_step(t, &mut sim, &mut status)? {
            break why;
        }
        sim.engine.timers.lap(Section::Other);
    };
    finish::finish(t, o.quiet, sim, schedule, stopped, startup)
}

/// The scene with the command line's overrides, checked against the rank count; the target
/// error; the checkpoint to continue from.
pub fn load(t: &dyn Transport, o: &Options) -> Result<Loaded, Failure> {
    let mut sets = o.sets.clone();
    if let Some(out) = &o.output {
        sets.push(format!("output.file={}", toml::Value::String(out.clone())));
    }
    if let Some(n) = o.steps {
        sets.push(format!("run.steps={n}"));
    }
    let (input_text, scene) = config::load(&o.scene, &sets)?;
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
    let target = target_error(o)?;
    let restart = o
        .restart
        .as_deref()
        .filter(|_| !o.check)
        .map(|path| {
            checkpoint::read(Path::new(path))
                .map_err(|e| Failure::Input(format!("{}: --restart: {e}", o.scene)))
        })
        .transpose()?;
    let resolved = scene.to_toml();
    if let (Some(r), Some(path)) = (&restart, &o.restart) {
        // Every rank read the same checkpoint: the same verdict everywhere.
        let newer = config::restart::compare(&r.scene_toml, &resolved).map_err(|e| {
            Failure::Input(format!(
                "{}: --restart '{path}': {e}; a restart may change only run.steps, output.*, observe.every and run.balance_every",
                o.scene
            ))
        })?;
        if t.rank() == 0 && !newer.is_empty() {
            eprintln!(
                "note: --restart '{path}': keys newer than the checkpoint, taken from the scene: {}",
                newer.join(", ")
            );
        }
    }
    Ok(Loaded {
        resolved,
        scene,
        input_text,
        target,
        restart,
    })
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

fn say(t: &dyn Transport, quiet: bool, msg: &str) {
    if t.rank() == 0 && !quiet {
        println!("{msg}");
    }
}
