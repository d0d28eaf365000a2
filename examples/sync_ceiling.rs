//! The machine's ceiling for a synchronous parallel code: every rank does the same fixed
//! amount of arithmetic per step (no memory traffic, no imbalance, no messages but the
//! reductions), then `SYNCS` max-reductions, as a dpd-par step does (the rebuild decision,
//! the status check). Run it on 1 rank and on 2; the ratio of the times is the best parallel
//! efficiency any code with that many synchronisations per step can show here. On a shared
//! virtual machine the host preempts one vCPU now and then, and the other rank waits for it
//! at the next reduction.
//!
//! ```text
//! cargo build --release --example sync_ceiling
//! mpirun -n 1 target/release/examples/sync_ceiling [ITERATIONS_PER_STEP] [STEPS] [SYNCS]
//! mpirun -n 2 target/release/examples/sync_ceiling [ITERATIONS_PER_STEP] [STEPS] [SYNCS]
//! ```
//! It prints the wall time (slowest rank), the time spent inside the reductions (mean over
//! ranks) and a checksum; every rank must agree on the checksum, which the program asserts.

use mpi::collective::SystemOperation;
use mpi::traits::*;
use std::hint::black_box;

/// A dependent chain of multiply-adds: the same time on every rank, touching no memory.
fn work(iterations: u64, mut x: f64) -> f64 {
    for _ in 0..iterations {
        x = black_box(x * 0.999_999_9 + 1e-7);
    }
    x
}

fn main() {
    let Some(universe) = mpi::initialize() else {
        eprintln!("sync_ceiling: MPI could not be initialised");
        std::process::exit(2);
    };
    let world = universe.world();
    // Every rank reads the same arguments, so a bad one stops all of them alike.
    let arg = |k: usize, default: u64| match std::env::args().nth(k) {
        None => default,
        Some(s) => s.parse::<u64>().unwrap_or_else(|_| {
            eprintln!("sync_ceiling: argument {k} = {s:?} is not a whole number");
            std::process::exit(2);
        }),
    };
    let (iterations, steps, syncs) = (arg(1, 1_000_000), arg(2, 1000), arg(3, 2).max(1));
    world.barrier();
    let t0 = mpi::time();
    let (mut x, mut waited) = (2.0f64, 0.0f64);
    for _ in 0..steps {
        for _ in 0..syncs {
            x = work(iterations / syncs, x);
            let w0 = mpi::time();
            let mut y = 0.0f64;
            world.all_reduce_into(&x, &mut y, SystemOperation::max());
            waited += mpi::time() - w0;
            x = y;
        }
    }
    let mut wall = 0.0f64;
    world.all_reduce_into(&(mpi::time() - t0), &mut wall, SystemOperation::max());
    let mut wait_sum = 0.0f64;
    world.all_reduce_into(&waited, &mut wait_sum, SystemOperation::sum());
    let mut x_min = 0.0f64;
    world.all_reduce_into(&x, &mut x_min, SystemOperation::min());
    assert_eq!(x_min, x, "every rank computes the same chain");
    if world.rank() == 0 {
        println!(
            "sync_ceiling: {} rank(s), {steps} steps of {iterations} iterations, {syncs} reductions per step: \
             {wall:.3} s, {:.3} s of it in the reductions (mean over ranks), checksum {x:.12}",
            world.size(),
            wait_sum / world.size() as f64,
        );
    }
}
