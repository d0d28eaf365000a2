//! Bad input: one line naming file, key, value and rule; exit code 2; the same on 1 and 2
//! ranks; no panic, no deadlock. Instability: exit code 3 with step, particle, quantity and
//! a hint, and the HDF5 file stays readable.

mod common;
use common::*;

const GOOD: &str = r#"
[box]
length = [6, 6, 6]
[fluid]
density = 3.0
[run]
dt = 0.01
steps = 20
"#;

/// The error line dpd-par printed (mpirun adds its own banner; we want exactly one line).
#[test]
fn every_bad_input_gets_one_clear_line_and_exit_2() {
    let dir = scratch("errors");
    let good = write(&dir, "good.toml", GOOD);
    let g = good.to_str().unwrap();
    let out = dir.join("o.h5");
    let o = out.to_str().unwrap();
    let bad_toml = write(&dir, "bad.toml", "[box\nlength = [6, 6, 6]\n");
    let outside = write(
        &dir,
        "outside.toml",
        &format!("{GOOD}[[species]]\nname = \"s\"\nfrozen = true\n[[particles]]\nspecies = \"s\"\nposition = [6.5, 1, 1]\n"),
    );
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec![bad_toml.to_str().unwrap()],
            vec!["bad.toml", "malformed TOML", "line 1"],
        ),
        (
            vec![g, "--set", "run.colour=3"],
            vec!["good.toml", "'run.colour'", "unknown key"],
        ),
        (
            vec![g, "--set", "run.dt=\"big\""],
            vec!["'run.dt'", "\"big\"", "must be a number"],
        ),
        (vec![g, "--set", "run.dt=0"], vec!["'run.dt'", "= 0", "> 0"]),
        (
            vec![g, "--set", "fluid.density=-3"],
            vec!["'fluid.density'", "-3", "> 0"],
        ),
        (vec![g, "--set", "fluid.rc=0"], vec!["'fluid.rc'", "> 0"]),
        (
            vec![g, "--set", "box.length=[6,-6,6]"],
            vec!["'box.length'", "at least 3 rc"],
        ),
        (
            vec![outside.to_str().unwrap()],
            vec![
                "'particles[0].position'",
                "[6.5, 1.0, 1.0]",
                "inside the box",
            ],
        ),
        (
            vec![g, "--output", "/nonexistent-dir/x.h5"],
            vec!["'output.file'", "/nonexistent-dir/x.h5", "cannot create"],
        ),
        (
            vec!["/nonexistent-scene.toml"],
            vec!["/nonexistent-scene.toml", "cannot read scene file"],
        ),
        (
            vec![g, "--set", "thermostat.kind=lowe"],
            vec!["'thermostat.kind'", "\"lowe\"", "one of"],
        ),
        (
            vec![g, "--target-error", "-0.5"],
            vec!["'--target-error'", "-0.5", "(0, 1)"],
        ),
        (
            vec![g, "--restart", "/nonexistent.checkpoint.h5"],
            vec!["/nonexistent.checkpoint.h5"],
        ),
    ];
    for ranks in [1, 2] {
        for (args, must) in &cases {
            let mut a = args.clone();
            if !a.contains(&"--output") {
                a.extend(["--output", o]);
            }
            expect_input_error(ranks, &a, must);
        }
    }
}

#[test]
fn box_too_small_for_the_rank_count_names_the_largest_usable_count() {
    let dir = scratch("ranks");
    let scene = write(&dir, "s.toml", &GOOD.replace("[6, 6, 6]", "[3, 6, 6]"));
    let out = dir.join("o.h5");
    expect_input_error(
        4,
        &[scene.to_str().unwrap(), "--output", out.to_str().unwrap()],
        &["'box.length'", "4 ranks", "largest usable rank count is 3"],
    );
}

#[test]
fn check_validates_without_running() {
    let dir = scratch("check");
    let scene = write(&dir, "s.toml", GOOD);
    let out = dir.join("never.h5");
    let text = run_ok(
        1,
        &[
            scene.to_str().unwrap(),
            "--check",
            "--output",
            out.to_str().unwrap(),
        ],
    );
    assert!(text.contains("valid for 1 rank"));
    assert!(
        text.contains("[run]") && text.contains("lambda = 0.65"),
        "{text}"
    );
    assert!(!out.exists());
}

/// `--check` applies the rules that depend on the rank count too: a Lowe-Andersen box
/// whose grid cannot give every rank two columns is refused, as the run would be.
#[test]
fn check_refuses_a_lowe_andersen_grid_too_coarse_for_the_rank_count() {
    let dir = scratch("check-la");
    let scene = write(
        &dir,
        "s.toml",
        &GOOD.replace("[6, 6, 6]", "[8, 8, 8]").replace(
            "[run]",
            "[thermostat]\nkind = \"lowe-andersen\"\nrate = 10\n[run]",
        ),
    );
    let out = dir.join("never.h5");
    let s = scene.to_str().unwrap();
    let o = out.to_str().unwrap();
    run_ok(2, &[s, "--check", "--output", o]);
    expect_input_error(
        4,
        &[s, "--check", "--output", o],
        &["'box.length'", "use at most"],
    );
}

#[test]
fn instability_stops_with_step_particle_hint_and_a_readable_file() {
    let dir = scratch("unstable");
    let scene = write(&dir, "s.toml", GOOD);
    for ranks in [1, 2] {
        let out = dir.join(format!("u{ranks}.h5"));
        // A huge time step with a stiff repulsion blows up within a few steps.
        let o = out.to_str().unwrap();
        let args = [
            scene.to_str().unwrap(),
            "--set",
            "run.dt=0.5",
            "--set",
            "fluid.a=5000",
            "--output",
            o,
        ];
        let l = expect_unstable(ranks, &args, &out, true);
        assert!(l.contains("particle") && l.contains("hint:"), "{l}");
        let f = dpd_par::output::h5::H5File::open_read(&out).unwrap();
        assert!(f.exists("/particles/all/position/value"));
    }
}

#[test]
fn a_pair_force_beyond_the_fixed_point_range_is_reported() {
    let dir = scratch("overflow");
    let scene = write(&dir, "s.toml", GOOD);
    for ranks in [1, 2] {
        let out = dir.join(format!("o{ranks}.h5"));
        let o = out.to_str().unwrap();
        let args = [
            scene.to_str().unwrap(),
            "--set",
            "fluid.a=1e14",
            "--output",
            o,
        ];
        let l = expect_unstable(ranks, &args, &out, false);
        assert!(
            l.contains("beyond the fixed-point range") && l.contains("particle"),
            "{l}"
        );
    }
}
