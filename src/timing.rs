//! Where a run's wall time goes, per rank and per section of the step (the breakdown LAMMPS
//! prints after a run). Laps between marks: one clock read per section boundary, about a
//! dozen per step, so timing costs nothing measurable and is always on.

use std::time::Instant;

/// A section of the step (`sim.rs` documents the order) or of the driver loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Section {
    /// Pair forces: the neighbour-list loop, or the Lowe-Andersen conservative forces.
    Pair = 0,
    /// Sorting by cell, the cell and neighbour lists, the Lowe-Andersen list build.
    Neighbour,
    /// Exchange, borders, forward and reverse, the step's reductions and the driver's status
    /// reduction after it, waits included: time a rank spends waiting for a slower one shows
    /// up here.
    Comm,
    /// Both halves of velocity-Verlet, wrapping, the finiteness check.
    Integrate,
    /// The Lowe-Andersen draws and sweeps.
    Thermostat,
    /// Observables, output, checkpoints and progress.
    Other,
}

pub const SECTIONS: usize = 6;

pub const NAMES: [&str; SECTIONS] = [
    "pair",
    "neighbour",
    "comm",
    "integrate",
    "thermostat",
    "other",
];

/// Seconds per [`Section`] since the last [`Timers::reset`].
#[derive(Clone, Debug)]
pub struct Timers {
    mark: Instant,
    total: [f64; SECTIONS],
}

impl Default for Timers {
    fn default() -> Self {
        Timers {
            mark: Instant::now(),
            total: [0.0; SECTIONS],
        }
    }
}

impl Timers {
    /// Charges the time since the previous lap (or reset) to `s`.
    #[inline]
    pub fn lap(&mut self, s: Section) {
        let now = Instant::now();
        self.total[s as usize] += now.duration_since(self.mark).as_secs_f64();
        self.mark = now;
    }

    pub fn reset(&mut self) {
        *self = Timers::default();
    }

    pub fn totals(&self) -> [f64; SECTIONS] {
        self.total
    }
}

/// Per-section minimum, mean and maximum over ranks, from every rank's totals one after
/// another (`SECTIONS` values per rank).
pub fn spread(all: &[f64]) -> [[f64; 3]; SECTIONS] {
    let ranks = (all.len() / SECTIONS).max(1);
    let mut out = [[f64::INFINITY, 0.0, f64::NEG_INFINITY]; SECTIONS];
    for r in all.chunks_exact(SECTIONS) {
        for (s, &v) in r.iter().enumerate() {
            out[s][0] = out[s][0].min(v);
            out[s][1] += v / ranks as f64;
            out[s][2] = out[s][2].max(v);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn laps_add_up_and_spread_over_ranks() {
        let mut t = Timers::default();
        std::thread::sleep(std::time::Duration::from_millis(2));
        t.lap(Section::Pair);
        t.lap(Section::Comm);
        let s = t.totals();
        assert!(s[Section::Pair as usize] >= 0.002);
        assert!(s[Section::Comm as usize] < s[Section::Pair as usize]);
        let all = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 3.0, 2.0, 1.0, 0.0, 5.0, 8.0];
        let sp = spread(&all);
        assert_eq!(sp[0], [1.0, 2.0, 3.0]);
        assert_eq!(sp[3], [0.0, 2.0, 4.0]);
        assert_eq!(sp[5], [6.0, 7.0, 8.0]);
    }
}
