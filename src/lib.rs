//! dpd-par: domain-decomposed dissipative particle dynamics whose trajectories are the same,
//! bit for bit, on any number of ranks. See README.md for the user's view and `sim.rs` for
//! the step order.

// Loops over the three components of a vector, or over parallel arrays, read clearer
// indexed.
#![allow(clippy::needless_range_loop)]

pub mod balance;
pub mod bodies;
pub mod checkpoint;
pub mod comm;
pub mod compact;
pub mod config;
pub mod cpu;
pub mod domain;
pub mod error;
pub mod observe;
pub mod output;
pub mod particles;
pub mod physics;
pub mod progress;
pub mod rng;
pub mod run;
pub mod sim;
pub mod stats;
pub mod timing;
