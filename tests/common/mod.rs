//! Helpers for the integration tests: run the real binary (alone or under mpirun) and read
//! its HDF5 output.
#![allow(dead_code)]

use dpd_par::output::h5::H5File;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_dpd-par")
}

/// A fresh scratch directory per test, removed when the test passes (kept when it fails,
/// to look at).
pub fn scratch(name: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!("dpd-par-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    Scratch(d)
}

pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn mpi_env(c: &mut Command) {
    c.env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_rmaps_base_oversubscribe", "1")
        .env("OMPI_MCA_mpi_yield_when_idle", "1")
        .env("OMPI_MCA_btl", "self,vader")
        .env("HDF5_USE_FILE_LOCKING", "FALSE");
}

/// Runs `dpd-par ARGS` on `n` ranks; n = 1 runs the binary directly (no mpirun).
pub fn run(n: usize, args: &[&str]) -> Output {
    run_env(n, args, &[])
}

/// [`run`] with extra environment variables (mpirun passes the environment on).
pub fn run_env(n: usize, args: &[&str], env: &[(&str, &str)]) -> Output {
    let (mut c, session) = command(n, args, env);
    let out = c.output().expect("cannot start dpd-par");
    let _ = std::fs::remove_dir_all(&session);
    out
}

/// The command that runs `dpd-par ARGS` on `n` ranks, and the OpenMPI session directory
/// to remove after it.
pub fn command(n: usize, args: &[&str], env: &[(&str, &str)]) -> (Command, PathBuf) {
    let mut c = if n == 1 {
        Command::new(bin())
    } else {
        let mut c = Command::new("mpirun");
        // Unbound: tests run two at a time, and each mpirun would pin its rank 0 to core 0.
        c.args([
            "-n",
            &n.to_string(),
            "--oversubscribe",
            "--bind-to",
            "none",
            bin(),
        ]);
        c
    };
    mpi_env(&mut c);
    // A session directory of its own: OpenMPI runs started at the same moment (tests run
    // two at a time) can otherwise race to create the shared one and fail in MPI_Init.
    static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let session = std::env::temp_dir().join(format!("dpd-par-ompi-{}-{k}", std::process::id()));
    std::fs::create_dir_all(&session).unwrap();
    c.env("OMPI_MCA_orte_tmpdir_base", &session);
    c.envs(env.iter().copied());
    c.args(args);
    (c, session)
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Runs and asserts success, returning stdout.
pub fn run_ok(n: usize, args: &[&str]) -> String {
    let o = run(n, args);
    assert!(
        o.status.success(),
        "dpd-par {args:?} on {n} ranks failed: {}\n{}",
        stderr(&o),
        stdout(&o)
    );
    stdout(&o)
}

pub fn read_f64(file: &Path, dataset: &str) -> Vec<f64> {
    let f = H5File::open_read(file).unwrap();
    f.read_f64(dataset).unwrap_or_else(|e| panic!("{e}")).0
}

pub fn read_i64(file: &Path, dataset: &str) -> Vec<i64> {
    let f = H5File::open_read(file).unwrap();
    f.read_i64(dataset).unwrap_or_else(|e| panic!("{e}")).0
}

/// Final-frame positions and velocities as raw bits, for byte-for-byte comparison.
pub fn final_state_bits(file: &Path) -> (Vec<u64>, Vec<u64>, Vec<i64>) {
    let x = read_f64(file, "/particles/all/position/value");
    let v = read_f64(file, "/particles/all/velocity/value");
    let id = read_i64(file, "/particles/all/id/value");
    let n = id.len();
    let last = |a: &[f64]| {
        a[a.len() - 3 * n..]
            .iter()
            .map(|x| x.to_bits())
            .collect::<Vec<_>>()
    };
    (last(&x), last(&v), id)
}

pub fn result(file: &Path, name: &str) -> (f64, f64) {
    let f = H5File::open_read(file).unwrap();
    let path = format!("/results/{name}");
    let v = f.read_f64(&path).unwrap_or_else(|e| panic!("{e}")).0[0];
    let e = f.get_attr_f64(&path, "stderr").unwrap();
    (v, e)
}

/// The `plateau` attribute of `/results/<name>`: whether its error can be trusted.
pub fn plateau(file: &Path, name: &str) -> bool {
    let f = H5File::open_read(file).unwrap();
    f.get_attr_i64(&format!("/results/{name}"), "plateau")
        .unwrap()
        == 1
}

/// Lines of stderr that report an error or an instability.
pub fn error_lines(o: &std::process::Output) -> Vec<String> {
    stderr(o)
        .lines()
        .filter(|l| l.starts_with("error:") || l.starts_with("unstable:"))
        .map(str::to_string)
        .collect()
}

/// What a refused run must show: exit `code`, no panic, exactly one error line, holding
/// every one of `must`; the line, or what is wrong.
pub fn one_error_line(o: &Output, code: i32, must: &[&str]) -> Result<String, String> {
    let err = stderr(o);
    if err.contains("panicked") || err.contains("internal error") {
        return Err(format!("panicked: {err}"));
    }
    if o.status.code() != Some(code) {
        return Err(format!("exit {:?}, not {code}: {err}", o.status.code()));
    }
    let lines = error_lines(o);
    if lines.len() != 1 {
        return Err(format!("{} error lines, not 1: {err}", lines.len()));
    }
    let missing: Vec<&&str> = must.iter().filter(|m| !lines[0].contains(**m)).collect();
    if !missing.is_empty() {
        return Err(format!("{:?} lacks {missing:?}", lines[0]));
    }
    Ok(lines[0].clone())
}

/// Runs `args` on `ranks`: [`one_error_line`] must hold; returns the line.
fn expect_one_error_line(ranks: usize, args: &[&str], code: i32, must: &[&str]) -> String {
    let o = run(ranks, args);
    one_error_line(&o, code, must).unwrap_or_else(|e| panic!("{args:?} on {ranks}: {e}"))
}

pub fn expect_input_error(ranks: usize, args: &[&str], must_contain: &[&str]) {
    expect_one_error_line(ranks, args, 2, must_contain);
}

/// Runs `args` (whose output file is `out`) on `ranks`, which must stop as unstable: exit 3,
/// one `unstable:` line (returned), and a readable file, whose status says so when the run
/// got past its first step (`stepped`).
pub fn expect_unstable(ranks: usize, args: &[&str], out: &Path, stepped: bool) -> String {
    let line = expect_one_error_line(ranks, args, 3, &[]);
    assert!(line.starts_with("unstable: step "), "{line}");
    let f = dpd_par::output::h5::H5File::open_read(out).expect("file readable after instability");
    if stepped {
        assert_eq!(f.get_attr_str("/parameters", "status").unwrap(), "unstable");
    }
    line
}

/// Writes `text` as a scene in `dir`, runs it quietly on `n` ranks into `<name>.h5` there,
/// and returns the output path.
pub fn run_scene(n: usize, dir: &Path, name: &str, text: &str) -> PathBuf {
    scene_run(n, dir, name, text, true).0
}

/// `run_scene` with the run's printed report (start-up, results, history) as well.
pub fn run_scene_report(n: usize, dir: &Path, name: &str, text: &str) -> (PathBuf, String) {
    scene_run(n, dir, name, text, false)
}

fn scene_run(n: usize, dir: &Path, name: &str, text: &str, quiet: bool) -> (PathBuf, String) {
    let scene = write(dir, &format!("{name}.toml"), text);
    let out = dir.join(format!("{name}.h5"));
    let mut args = vec![scene.to_str().unwrap(), "--output", out.to_str().unwrap()];
    if quiet {
        args.push("--quiet");
    }
    let report = run_ok(n, &args);
    (out, report)
}

/// Runs a scene with the vector kernels on 1 rank (and, on an AVX-512F host, once more with
/// `DPD_PAR_VECTOR=avx2`), then with `DPD_PAR_SCALAR` on 1 and on 2 ranks, and asserts that
/// the final states are equal and that each run reported the kernels it used.
pub fn assert_vector_and_scalar_agree(test: &str, dir: &Path, scene: &Path, steps: &str) {
    let best = dpd_par::cpu::host_best();
    let avx512 = dpd_par::cpu::host().avx512;
    let what = if avx512 {
        format!("{best} and AVX2 (the whole run) against scalar")
    } else {
        format!("{best} (the whole run) against scalar")
    };
    dpd_par::cpu::report_test_path(test, &what);
    let mut states = Vec::new();
    let scalar = [("DPD_PAR_SCALAR", "1")];
    let mut runs = vec![
        ("vector", 1, &[][..], format!("vector kernels: {best}\n")),
        (
            "scalar",
            1,
            &scalar[..],
            "vector kernels: none (DPD_PAR_SCALAR is set)\n".to_string(),
        ),
        (
            "scalar2",
            2,
            &scalar[..],
            "vector kernels: none (DPD_PAR_SCALAR is set)\n".to_string(),
        ),
    ];
    let avx2 = [("DPD_PAR_VECTOR", "avx2")];
    if avx512 {
        let want = "vector kernels: AVX2 (DPD_PAR_VECTOR=avx2 on an AVX-512F host)\n";
        runs.push(("avx2", 1, &avx2[..], want.to_string()));
    }
    for (tag, ranks, env, want) in runs {
        let out = dir.join(format!("{tag}.h5"));
        let args = [
            scene.to_str().unwrap(),
            "--steps",
            steps,
            "--output",
            out.to_str().unwrap(),
        ];
        let o = run_env(ranks, &args, env);
        assert!(o.status.success(), "{tag}: {}", stderr(&o));
        assert!(stdout(&o).contains(&want), "{tag}: {}", stdout(&o));
        states.push(final_state_bits(&out));
    }
    assert!(
        states[0] == states[1],
        "the vector kernels change the trajectory"
    );
    assert!(
        states[1] == states[2],
        "the scalar kernels differ on 2 ranks"
    );
    if avx512 {
        assert!(
            states[3] == states[1],
            "the AVX2 kernels change the trajectory"
        );
    }
}

/// Runs `scene` to step `at` on `first` ranks with a checkpoint there, then continues from
/// it on `then` ranks to the scene's end; returns the continued run's output file.
pub fn run_split(dir: &Path, scene: &str, at: u64, first: usize, then: usize) -> PathBuf {
    let ckpt = dir.join("split.checkpoint.h5");
    let ck = format!("output.checkpoint={:?}", ckpt.to_str().unwrap());
    let every = format!("output.checkpoint_every={at}");
    let steps = at.to_string();
    let head = dir.join("split-first.h5");
    run_ok(
        first,
        &[
            scene,
            "--quiet",
            "--steps",
            &steps,
            "--set",
            &every,
            "--set",
            &ck,
            "--output",
            head.to_str().unwrap(),
        ],
    );
    assert!(ckpt.exists(), "no checkpoint written at step {at}");
    let tail = dir.join(format!("split-then{then}.h5"));
    run_ok(
        then,
        &[
            scene,
            "--quiet",
            "--restart",
            ckpt.to_str().unwrap(),
            "--output",
            tail.to_str().unwrap(),
        ],
    );
    tail
}

/// `dpd-par SCENE --quiet --output OUT` on `n` ranks, which must succeed.
pub fn run_quiet(n: usize, scene: &str, out: &Path) -> String {
    run_ok(n, &[scene, "--quiet", "--output", out.to_str().unwrap()])
}

/// The run `one` (of `scene`) again on each of `ranks` (into `dir/r<n>.h5`) and split at step
/// `at` (2 ranks, then 3 after the restart): every final state must have `one`'s bits, and
/// each output goes to `also` with what it was, to compare more.
pub fn assert_same_bits_elsewhere(
    dir: &Path,
    scene: &str,
    one: &Path,
    ranks: &[usize],
    at: u64,
    also: impl Fn(&Path, &str),
) {
    let reference = final_state_bits(one);
    for &n in ranks {
        let out = dir.join(format!("r{n}.h5"));
        run_quiet(n, scene, &out);
        assert!(
            final_state_bits(&out) == reference,
            "state differs on {n} ranks"
        );
        also(&out, &format!("{n} ranks"));
    }
    let tail = run_split(dir, scene, at, 2, 3);
    assert!(
        final_state_bits(&tail) == reference,
        "state differs after the restart"
    );
    also(&tail, "restart");
}
