//! Checkpoint and restart: continuing a checkpoint gives the same final bytes as an
//! uninterrupted run, also on a different rank count; a signal writes a checkpoint and
//! exits cleanly.

mod common;
use common::*;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const SCENE: &str = r#"
[box]
length = [8, 7, 6]
[fluid]
density = 3.0
body_force = [0.001, 0, 0]
[[species]]
name = "solid"
frozen = true
[[particles]]
species = "solid"
position = [4, 3.5, 3]
[thermostat]
kind = "dpd"
gamma = 4.5
[run]
dt = 0.01
steps = 1000
equilibrate = 100
seed = 99
[observe]
every = 10
[observe.msd]
window = 1.0
origins = 3
"#;

#[test]
fn restart_on_other_rank_counts_is_byte_identical() {
    let dir = scratch("restart");
    let scene = write(&dir, "scene.toml", SCENE);
    let scene = scene.to_str().unwrap();
    let full = dir.join("full.h5");
    run_ok(1, &[scene, "--quiet", "--output", full.to_str().unwrap()]);
    let reference = final_state_bits(&full);

    // 500 steps on 2 ranks with a checkpoint at 500, then the rest on 3 ranks and on 1.
    let first = dir.join("first.h5");
    let ckpt = dir.join("state.checkpoint.h5");
    let ck = format!("output.checkpoint={:?}", ckpt.to_str().unwrap());
    run_ok(
        2,
        &[
            scene,
            "--quiet",
            "--steps",
            "500",
            "--set",
            "output.checkpoint_every=500",
            "--set",
            &ck,
            "--output",
            first.to_str().unwrap(),
        ],
    );
    assert!(ckpt.exists(), "no checkpoint written");
    for n in [3, 1] {
        let second = dir.join(format!("second{n}.h5"));
        run_ok(
            n,
            &[
                scene,
                "--quiet",
                "--restart",
                ckpt.to_str().unwrap(),
                "--steps",
                "1000",
                "--output",
                second.to_str().unwrap(),
            ],
        );
        let state = final_state_bits(&second);
        assert_eq!(reference.2, state.2);
        assert!(
            reference.0 == state.0,
            "positions differ after restart on {n} ranks"
        );
        assert!(
            reference.1 == state.1,
            "velocities differ after restart on {n} ranks"
        );
        // Observable accumulators continue too: the sample count matches the full run.
        let (t_full, _) = result(&full, "temperature");
        let (t_rest, _) = result(&second, "temperature");
        assert!(
            (t_full - t_rest).abs() < 1e-9,
            "temperature {t_full} vs {t_rest}"
        );
        let (d_full, _) = result(&full, "diffusion");
        let (d_rest, _) = result(&second, "diffusion");
        assert!(
            (d_full - d_rest).abs() < 1e-9,
            "diffusion {d_full} vs {d_rest}"
        );
    }
    refuses_what_would_change_the_run(scene, &ckpt, &full, &dir);
}

/// The checkpoint of the test above refuses a scene that would change the trajectory or the
/// observers (one line naming the key, exit 2, on 1 and 2 ranks); a file that is not a
/// checkpoint, and a checkpoint with one byte changed, are refused too.
fn refuses_what_would_change_the_run(
    scene: &str,
    ckpt: &std::path::Path,
    output: &std::path::Path,
    dir: &std::path::Path,
) {
    let o = dir.join("never.h5");
    let (ck, o) = (ckpt.to_str().unwrap(), o.to_str().unwrap());
    for (set, key) in [
        (
            "run.dt=0.005",
            "'run.dt' = 0.005 differs from the checkpoint's 0.01",
        ),
        ("run.seed=7", "'run.seed'"),
        ("run.skin=0.4", "'run.skin'"),
        ("thermostat.gamma=3.0", "'thermostat.gamma'"),
        ("fluid.a=30.0", "'species[0].a' = 30.0"),
        ("observe.msd.window=2.0", "'observe.msd.window'"),
    ] {
        for ranks in [1, 2] {
            let args = [scene, "--restart", ck, "--set", set, "--output", o];
            expect_input_error(ranks, &args, &[key, "a restart may change only run.steps"]);
        }
    }
    let text = write(dir, "not-hdf5.h5", "plain text");
    // One byte changed in the middle of the file (the particle table).
    let mut bytes = std::fs::read(ckpt).unwrap();
    let at = bytes.len() / 2;
    bytes[at] ^= 0x5a;
    let corrupt = dir.join("corrupt.checkpoint.h5");
    std::fs::write(&corrupt, bytes).unwrap();
    for (file, words) in [
        (output.to_str().unwrap(), "is not a dpd-par checkpoint"),
        (text.to_str().unwrap(), "not-hdf5.h5"),
        (
            corrupt.to_str().unwrap(),
            "is corrupt: its data does not match the checksum",
        ),
    ] {
        for ranks in [1, 2] {
            let args = [scene, "--restart", file, "--output", o];
            expect_input_error(ranks, &args, &[words]);
        }
    }
}

/// Starts `dpd-par ARGS` on `ranks`, waits for the run's first periodic checkpoint (so it
/// is inside the step loop, whatever the machine's speed), sends `signal` (to mpirun, which
/// forwards it to the ranks) and returns the output once the run stopped.
fn interrupt(ranks: usize, args: &[&str], ckpt: &Path, signal: &str) -> Output {
    let (mut c, session) = command(ranks, args, &[]);
    let mut child = c
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !ckpt.exists() {
        assert!(t0.elapsed() < Duration::from_secs(120), "no checkpoint");
        assert!(
            child.try_wait().unwrap().is_none(),
            "ended before the signal"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let pid = child.id().to_string();
    let sent = Command::new("kill")
        .args([&format!("-{signal}"), &pid])
        .status();
    assert!(sent.unwrap().success());
    while child.try_wait().unwrap().is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(180),
            "did not stop after SIG{signal}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = child.wait_with_output().unwrap();
    let _ = std::fs::remove_dir_all(session);
    o
}

/// What an interrupted run must leave: the exit code the README documents (0 alone, 1 from
/// OpenMPI's mpirun after it forwarded the signal), the message, `status = "interrupted"`
/// in a readable output file, and a checkpoint of the step it stopped at.
fn assert_interrupted(o: &Output, ranks: usize, out: &Path, ckpt: &Path) -> i64 {
    let code = if ranks == 1 { 0 } else { 1 };
    assert_eq!(o.status.code(), Some(code), "{}", stderr(o));
    assert!(!stderr(o).contains("panicked"), "{}", stderr(o));
    let f = dpd_par::output::h5::H5File::open_read(out).unwrap();
    assert_eq!(
        f.get_attr_str("/parameters", "status").unwrap(),
        "interrupted"
    );
    assert!(!read_f64(out, "/particles/all/position/value").is_empty());
    let step = dpd_par::output::h5::H5File::open_read(ckpt)
        .unwrap()
        .get_attr_i64("/checkpoint", "step")
        .unwrap();
    assert!(
        stdout(o).contains(&format!("interrupted at step {step}")),
        "{}",
        stdout(o)
    );
    step
}

/// SIGTERM alone, SIGTERM and SIGINT through `mpirun -n 2`: the run stops at the step the
/// signal reached, and its checkpoint, continued on another rank count, gives the bytes of
/// an uninterrupted run.
#[test]
fn a_signal_stops_the_run_and_the_checkpoint_continues_bit_for_bit() {
    let dir = scratch("signal");
    let scene = write(&dir, "scene.toml", SCENE);
    let scene = scene.to_str().unwrap();
    for (ranks, signal, then) in [(1, "TERM", 2), (2, "TERM", 1), (2, "INT", 3)] {
        let tag = format!("{ranks}-{signal}");
        let out = dir.join(format!("sig{tag}.h5"));
        let ckpt = dir.join(format!("sig{tag}.checkpoint.h5"));
        let c = format!("output.checkpoint=\"{}\"", ckpt.display());
        let args = [scene, "--steps", "100000000", "--set", &c, "--set"];
        let rest = [
            "output.checkpoint_every=100",
            "--output",
            out.to_str().unwrap(),
        ];
        let o = interrupt(ranks, &[&args[..], &rest[..]].concat(), &ckpt, signal);
        let step = assert_interrupted(&o, ranks, &out, &ckpt);
        assert!(step >= 100, "stopped at {step}");
        let end = (step + 150).to_string();
        let (more, whole) = (
            dir.join(format!("more{tag}.h5")),
            dir.join(format!("whole{tag}.h5")),
        );
        let args = [scene, "--quiet", "--steps", &end, "--output"];
        let restart = ["--restart", ckpt.to_str().unwrap()];
        run_ok(
            then,
            &[&args[..], &[more.to_str().unwrap()], &restart[..]].concat(),
        );
        run_ok(1, &[&args[..], &[whole.to_str().unwrap()]].concat());
        let (a, b) = (final_state_bits(&whole), final_state_bits(&more));
        assert!(
            a == b,
            "{tag}: the continued run differs from the uninterrupted one"
        );
    }
}

/// A signal during a `--target-error` run: the continued run stops where the uninterrupted
/// one does (the error estimates are in the checkpoint), with the same bytes.
#[test]
fn a_signal_during_a_target_error_run_continues_to_the_same_stop() {
    let dir = scratch("signal-target");
    // The fluid alone: the temperature is the one headline number.
    let cut = SCENE.find("[[species]]").unwrap()..SCENE.find("[thermostat]").unwrap();
    let text = SCENE
        .replace(&SCENE[cut], "")
        .replace("body_force = [0.001, 0, 0]\n", "");
    let text = text.replace("[observe.msd]\nwindow = 1.0\norigins = 3\n", "");
    let scene = write(&dir, "scene.toml", &text);
    let scene = scene.to_str().unwrap();
    let (out, ckpt) = (dir.join("sig.h5"), dir.join("sig.checkpoint.h5"));
    let c = format!("output.checkpoint=\"{}\"", ckpt.display());
    let target = ["--target-error", "0.003", "--steps", "1000000"];
    let args = [scene, "--set", &c, "--set", "output.checkpoint_every=100"];
    let o = interrupt(
        2,
        &[&args[..], &target[..], &["--output", out.to_str().unwrap()]].concat(),
        &ckpt,
        "INT",
    );
    let step = assert_interrupted(&o, 2, &out, &ckpt);
    let (more, whole) = (dir.join("more.h5"), dir.join("whole.h5"));
    let restart = ["--restart", ckpt.to_str().unwrap(), "--output"];
    let continued = run_ok(
        2,
        &[
            &[scene][..],
            &target[..],
            &restart[..],
            &[more.to_str().unwrap()],
        ]
        .concat(),
    );
    let uninterrupted = run_ok(
        2,
        &[
            &[scene][..],
            &target[..],
            &["--output", whole.to_str().unwrap()],
        ]
        .concat(),
    );
    let stop = |text: &str| {
        let s = text.split("target error 3e-3 reached at step ").nth(1);
        s.and_then(|s| s.split(|c: char| !c.is_ascii_digit()).next())
            .and_then(|s| s.parse::<i64>().ok())
            .unwrap_or_else(|| panic!("no stop in {text}"))
    };
    let end = stop(&uninterrupted);
    assert!(
        step < end,
        "the signal (step {step}) came after the target ({end})"
    );
    assert_eq!(stop(&continued), end);
    assert!(final_state_bits(&whole) == final_state_bits(&more));
    // The observables are f64 sums in the particles' storage order, which a restart
    // changes: equal to round-off, not to the bit.
    let ((a, ea), (b, eb)) = (result(&whole, "temperature"), result(&more, "temperature"));
    assert!(
        (a - b).abs() < 1e-12 && (ea - eb).abs() < 1e-12 * ea,
        "{a} +- {ea} vs {b} +- {eb}"
    );
}

/// A walled scene with a profile: the per-bin averagers behind the profile's error bars and
/// temperature go into the checkpoint, so a restarted run (on another rank count) writes the
/// same error bars as the uninterrupted one.
#[test]
fn walls_profile_errors_continue_across_a_restart() {
    let dir = scratch("restart-profile");
    let scene = write(
        &dir,
        "walled.toml",
        r#"
[box]
length = [6, 6, 6]
[fluid]
density = 3.0
body_force = [0.01, 0, 0]
[thermostat]
kind = "dpd"
gamma = 4.5
[walls]
equilibrate = 100
[run]
dt = 0.01
steps = 800
equilibrate = 100
seed = 17
[observe]
every = 5
[observe.profile]
bins = 6
"#,
    );
    let scene = scene.to_str().unwrap();
    let full = dir.join("full.h5");
    run_quiet(1, scene, &full);
    let second = run_split(&dir, scene, 400, 1, 2);
    for name in [
        "density",
        "density_err",
        "velocity",
        "velocity_err",
        "temperature",
        "temperature_err",
    ] {
        let path = format!("/profile/{name}");
        let (a, b) = (read_f64(&full, &path), read_f64(&second, &path));
        assert_eq!(a.len(), b.len(), "{path}");
        for (x, y) in a.iter().zip(&b) {
            assert!(
                x.is_finite() && (x - y).abs() <= 1e-9 * x.abs().max(1e-3),
                "{path}: {a:?} vs {b:?}"
            );
        }
    }
}
