//! The driver's steps after the engine's step and the status agreement, in this order:
//! sample, snapshot, checkpoint (also on a signal, which then stops the run), progress line,
//! error-against-time history, output flush, target error.

use super::report::{headline_text, HistoryRow};
use super::setup::Sim;
use super::status::Status;
use super::{observers, sample, state};
use crate::comm::Transport;
use crate::error::Failure;
use crate::progress::Progress;

/// Why the loop ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// `run.steps` reached.
    Steps,
    /// SIGINT or SIGTERM: the checkpoint is written.
    Signal,
    /// Every targeted headline number reached `--target-error`.
    Target,
}

impl Stop {
    /// The `/parameters@stopped_by` value.
    pub fn name(self) -> &'static str {
        match self {
            Stop::Steps => "run.steps",
            Stop::Signal => "signal",
            Stop::Target => "target_error",
        }
    }
}

pub struct Schedule {
    pub progress: Progress,
    /// Error against run time (rank 0): at 16, 32, 64, ... samples.
    pub history: Vec<HistoryRow>,
    last_history_samples: u64,
    last_target_check: u64,
    rank0: bool,
    quiet: bool,
}

impl Schedule {
    pub fn new(sim: &Sim, quiet: bool, rank0: bool) -> Self {
        Schedule {
            progress: Progress::new(
                sim.start_step,
                sim.scene.run.steps,
                sim.scene.output.progress_every,
                rank0 && !quiet,
            ),
            history: Vec::new(),
            last_history_samples: 0,
            last_target_check: 0,
            rank0,
            quiet,
        }
    }

    /// Wall time of the whole run, including the runs it continues.
    pub fn wall(&self, sim: &Sim) -> f64 {
        sim.wall_offset + self.progress.elapsed()
    }

    /// Everything due after a step; `Some` ends the loop. Output errors are kept in `st`
    /// and agreed on at the next reduction.
    pub fn after_step(
        &mut self,
        t: &dyn Transport,
        sim: &mut Sim,
        st: &mut Status,
    ) -> Result<Option<Stop>, Failure> {
        let step = sim.engine.step;
        match sample::sample_if_due(t, sim, step) {
            Err(f @ Failure::Unstable(_)) => return Err(sim.fail(t, f)),
            Err(Failure::Io(m)) | Err(Failure::Input(m)) => st.io(Err(m)),
            Ok(()) => {}
        }
        let o = &sim.scene.output;
        if o.snapshot_every > 0
            && step.is_multiple_of(o.snapshot_every)
            && step < sim.scene.run.steps
        {
            st.io(state::write_snapshot(t, sim));
        }
        let o = &sim.scene.output;
        if (o.checkpoint_every > 0 && step.is_multiple_of(o.checkpoint_every)) || st.interrupted() {
            state::write_checkpoint(t, sim, self.wall(sim))?;
        }
        if st.interrupted() {
            if self.rank0 && !self.quiet {
                println!(
                    "interrupted at step {step}: checkpoint written to {}",
                    sim.ckpt_path.display()
                );
            }
            return Ok(Some(Stop::Signal));
        }
        let printed = self
            .progress
            .tick(step, &|| headline_text(&sim.observer), false);
        self.log_history(sim, st);
        if let (true, Some(out)) = (printed, &sim.out) {
            st.io(out.flush());
        }
        if st.target_met() {
            return Ok(Some(Stop::Target));
        }
        self.check_target(sim, st);
        Ok(None)
    }

    /// At logarithmically spaced sample counts (16, 32, 64, ...).
    fn log_history(&mut self, sim: &Sim, st: &mut Status) {
        let n = sim.observer.samples;
        if !self.rank0 || n < 16 || !n.is_power_of_two() || n == self.last_history_samples {
            return;
        }
        self.last_history_samples = n;
        let wall = self.wall(sim);
        let time = sim.engine.step as f64 * sim.engine.dt;
        self.history.push((wall, time, sim.observer.headlines()));
        st.io(state::record_history(sim, wall));
    }

    /// Rank 0 decides every 16 samples; every rank learns it at the next reduction.
    fn check_target(&mut self, sim: &Sim, st: &mut Status) {
        let Some(rel) = sim.target else { return };
        let n = sim.observer.samples;
        if self.rank0 && n.is_multiple_of(16) && n != self.last_target_check {
            self.last_target_check = n;
            st.propose_target(observers::target_state(&sim.observer, rel).0);
        }
    }
}
