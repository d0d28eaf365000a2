//! `dpd-par SCENE.toml [--output FILE] [--steps N] [--set key.path=value ...] [--check]
//! [--restart CHECKPOINT]`. Exit codes: 0 done (or interrupted with a checkpoint), 2 bad input,
//! 3 unstable run, 4 I/O failure mid-run.

use clap::Parser;
use dpd_par::comm::local::LocalTransport;
use dpd_par::comm::mpi_transport::MpiTransport;
use dpd_par::comm::Transport;
use dpd_par::run::{run, Options};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

#[derive(Parser, Debug)]
#[command(
    name = "dpd-par",
    version,
    about = "Parallel DPD, bit-for-bit identical on any rank count"
)]
struct Cli {
    /// Scene file (TOML).
    scene: String,
    /// Output HDF5 file (overrides output.file).
    #[arg(long)]
    output: Option<String>,
    /// Total steps counted from step 0 (overrides run.steps).
    #[arg(long)]
    steps: Option<u64>,
    /// Override a scene key: --set run.dt=0.005 (the value is TOML; a bare word is a string).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Validate and print the resolved scene without running.
    #[arg(long)]
    check: bool,
    /// Continue from a checkpoint written by output.checkpoint_every or a signal.
    #[arg(long)]
    restart: Option<String>,
    /// Stop once every headline number has this relative standard error (e.g. 0.01).
    #[arg(long, value_name = "REL", allow_hyphen_values = true)]
    target_error: Option<String>,
    /// Print nothing but errors and warnings.
    #[arg(long)]
    quiet: bool,
}

fn main() {
    let cli = Cli::try_parse().unwrap_or_else(|e| {
        // Before MPI starts, the launcher's rank variable says who prints: one line, not
        // one per rank.
        if launcher_rank() == 0 {
            let _ = e.print();
        }
        std::process::exit(if e.use_stderr() { 2 } else { 0 });
    });
    // A closed pipe ends the process quietly, as for any Unix tool (`dpd-par --check | head`),
    // instead of a panic in println!.
    // SAFETY: called before any thread exists; SIG_DFL is a valid disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    std::panic::set_hook(Box::new(|info| {
        eprintln!("internal error (please report): {info}");
        std::process::exit(70);
    }));
    let opts = Options {
        scene: cli.scene,
        output: cli.output,
        steps: cli.steps,
        sets: cli.sets,
        check: cli.check,
        restart: cli.restart,
        quiet: cli.quiet,
        target_error: cli.target_error,
    };
    let code = if launcher().is_none() {
        // Started without a launcher: one rank, and no MPI to start (MPI_Init alone costs
        // some 0.3 s, 4-10 % of a 1000-step bench). The same bits as `mpirun -n 1`.
        run_on(&LocalTransport, &opts)
    } else {
        let Some(universe) = mpi::initialize() else {
            eprintln!("error: MPI could not be initialised");
            std::process::exit(2);
        };
        run_on(&MpiTransport::new(universe.world()), &opts)
        // `universe` drops here: MPI_Finalize on every rank before exiting.
    };
    std::process::exit(code);
}

/// Runs with SIGINT and SIGTERM turned into a clean stop; the exit code.
fn run_on(t: &dyn Transport, opts: &Options) -> i32 {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, Arc::clone(&stop));
    }
    match run(t, opts, stop) {
        Ok(_) => 0,
        Err(f) => {
            if t.rank() == 0 {
                eprintln!("{f}");
            }
            f.exit_code()
        }
    }
}

/// This process's rank as an MPI launcher (OpenMPI, MPICH/PMI, PMIx, Slurm) announces it,
/// or None when no launcher started it.
fn launcher() -> Option<u32> {
    [
        "OMPI_COMM_WORLD_RANK",
        "PMIX_RANK",
        "PMI_RANK",
        "SLURM_PROCID",
    ]
    .iter()
    .find_map(|k| std::env::var(k).ok()?.parse().ok())
}

fn launcher_rank() -> u32 {
    launcher().unwrap_or(0)
}
