//! Checkpoint and restart: continuing a checkpoint gives the same final bytes as an
//! uninterrupted run, also on a different rank count; a signal writes a checkpoint and
//! exits cleanly.

mod common;
use common::*;
use std::process::{Command, Stdio};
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
/// checkpoint is refused too.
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
    for (file, words) in [
        (output.to_str().unwrap(), "is not a dpd-par checkpoint"),
        (text.to_str().unwrap(), "not-hdf5.h5"),
    ] {
        for ranks in [1, 2] {
            let args = [scene, "--restart", file, "--output", o];
            expect_input_error(ranks, &args, &[words]);
        }
    }
}

#[test]
fn sigterm_writes_a_checkpoint_and_exits_cleanly() {
    let dir = scratch("signal");
    let scene = write(&dir, "scene.toml", SCENE);
    let out = dir.join("sig.h5");
    let ckpt = dir.join("sig.checkpoint.h5");
    let mut child = Command::new(bin())
        .args([
            scene.to_str().unwrap(),
            "--steps",
            "100000000",
            "--output",
            out.to_str().unwrap(),
        ])
        .env("HDF5_USE_FILE_LOCKING", "FALSE")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap()
        .success());
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "did not stop after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let o = child.wait_with_output().unwrap();
    assert!(
        status.success(),
        "exit {status:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("interrupted at step"));
    assert!(ckpt.exists());
    // The output is complete and readable, and the checkpoint restarts.
    let x = read_f64(&out, "/particles/all/position/value");
    assert!(!x.is_empty());
    let more = dir.join("more.h5");
    let step = {
        let f = dpd_par::output::h5::H5File::open_read(&ckpt).unwrap();
        f.get_attr_i64("/checkpoint", "step").unwrap()
    };
    let target = (step + 20).to_string();
    run_ok(
        1,
        &[
            scene.to_str().unwrap(),
            "--quiet",
            "--restart",
            ckpt.to_str().unwrap(),
            "--steps",
            &target,
            "--output",
            more.to_str().unwrap(),
        ],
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
