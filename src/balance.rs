//! Slab balance: at every `every`-th list build the ranks share their compute time since the
//! last balance (one sum over ranks) and move slab boundaries by whole columns where
//! [`balanced_cut`] predicts a gain at two balances in a row, as LAMMPS's `fix balance`
//! does for its slabs. On a shared machine one core can run a third slower than the other
//! for seconds at a time, and an equal cut then leaves the faster rank waiting at every
//! exchange.
//!
//! No bit of a trajectory depends on where the slabs are cut (each pair's force and the
//! Lowe-Andersen order are fixed by the particles alone), so the balance changes only speed.

use crate::comm::Transport;
use crate::domain::{balanced_cut, Decomposition};

/// A move must promise this much (a fraction of the slowest rank's time).
const GAIN: f64 = 0.05;

pub struct SlabBalance {
    every: u64,
    builds: u64,
    /// This rank's compute seconds at the last balance.
    mark: f64,
    cost: Vec<f64>,
    cut: Vec<usize>,
    /// The previous balance's proposal: a cut is taken when two balances in a row propose
    /// it, so that a moment's noise on one core moves nothing.
    pending: Vec<usize>,
    /// Testing aid: rank r's measured time is multiplied by the factor, to force moves.
    skew: Option<(usize, f64)>,
    /// Boundary moves so far.
    pub moves: u64,
}

impl SlabBalance {
    pub fn new(every: u64, nranks: usize, skew: Option<(usize, f64)>) -> Self {
        SlabBalance {
            every,
            builds: 0,
            mark: f64::INFINITY,
            cost: vec![0.0; nranks],
            cut: Vec::with_capacity(nranks + 1),
            pending: Vec::with_capacity(nranks + 1),
            skew,
            moves: 0,
        }
    }

    pub fn every(&self) -> u64 {
        self.every
    }

    /// Called before every list build with this rank's compute seconds so far; on every
    /// `every`-th build all ranks agree on their costs and maybe move the boundaries of
    /// `dec` (every rank the same, from the same sums). True when they moved.
    pub fn before_build(
        &mut self,
        t: &dyn Transport,
        dec: &mut Decomposition,
        busy: f64,
        min_cols: usize,
    ) -> bool {
        self.builds += 1;
        if !self.builds.is_multiple_of(self.every) {
            return false;
        }
        // The timers restart with the loop: the first interval after that is not whole.
        let mut spent = if busy >= self.mark {
            busy - self.mark
        } else {
            0.0
        };
        self.mark = busy;
        if let Some((r, f)) = self.skew {
            if r == dec.rank {
                spent *= f;
            }
        }
        self.cost.iter_mut().for_each(|c| *c = 0.0);
        self.cost[dec.rank] = spent;
        // One contribution per slot: the sums are exact, the same bits on every rank.
        t.sum_f64(&mut self.cost);
        if !balanced_cut(dec.col_starts(), &self.cost, min_cols, GAIN, &mut self.cut) {
            self.pending.clear();
            return false;
        }
        if self.cut != self.pending {
            std::mem::swap(&mut self.cut, &mut self.pending);
            return false;
        }
        dec.set_columns(&self.cut);
        self.pending.clear();
        self.moves += 1;
        true
    }
}
