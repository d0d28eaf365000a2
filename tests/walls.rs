//! Walls: the same bits on any rank count and across a restart, a Couette flow with its
//! linear profile and no particle ever beyond a wall, and one-line errors for what walls
//! cannot take.

mod common;
use common::*;

/// Moving walls, a fixed body near the lower one, a body force: every wall term at once.
const WALLED: &str = r#"
[box]
length = [9, 6, 6]
[fluid]
density = 3.0
a = 25.0
body_force = [0.01, 0.0, 0.0]
[[species]]
name = "solid"
frozen = true
[[particles]]
species = "solid"
position = [4.5, 3.0, 1.5]
[thermostat]
kind = "dpd"
gamma = 4.5
[walls]
lower_velocity = [-0.4, 0.1, 0]
upper_velocity = [0.4, 0, 0]
equilibrate = 200
[run]
dt = 0.01
steps = 600
seed = 5
[observe]
every = 20
"#;

/// The walled scene with `boundary`; FBC's and EBC's controllers update every 50 steps,
/// so a run of 600 steps updates them 12 times.
fn walled(boundary: &str) -> String {
    let control = if boundary == "particles" {
        ""
    } else {
        "update_every = 50\n"
    };
    WALLED.replace(
        "[walls]\n",
        &format!("[walls]\nboundary = \"{boundary}\"\n{control}"),
    )
}

/// Runs `scene` on each rank count of `ranks`: no particle beyond a wall, and the same final
/// state on all, which it returns.
fn same_on_ranks(
    dir: &std::path::Path,
    scene: &str,
    ranks: &[usize],
    what: &str,
) -> (Vec<u64>, Vec<u64>, Vec<i64>) {
    let mut reference = None;
    for &n in ranks {
        let out = dir.join(format!("r{n}.h5"));
        run_quiet(n, scene, &out);
        assert_eq!(result(&out, "wall_escapes").0, 0.0, "{what}, {n} ranks");
        let state = final_state_bits(&out);
        match &reference {
            None => reference = Some(state),
            Some(r) => assert!(*r == state, "{what}: final state differs on {n} ranks"),
        }
    }
    reference.unwrap()
}

/// Each boundary kind: the same final state on 1-4 ranks, and a restart on 3 ranks from a
/// checkpoint written on 2, between two controller updates (step 325), continues bit for
/// bit with the controllers' state and sums from the checkpoint.
#[test]
fn walls_are_byte_identical_on_1_2_3_4_ranks_and_across_a_restart() {
    for boundary in ["particles", "fbc", "ebc"] {
        let dir = scratch(&format!("walls-ranks-{boundary}"));
        let scene = write(&dir, "scene.toml", &walled(boundary));
        let scene = scene.to_str().unwrap();
        let reference = same_on_ranks(&dir, scene, &[1, 2, 3, 4], boundary);
        let second = run_split(&dir, scene, 325, 2, 3);
        assert!(
            final_state_bits(&second) == reference,
            "{boundary}: restart on 3 ranks differs from the uninterrupted run"
        );
        let ckpt = dir.join("split.checkpoint.h5");
        if boundary == "particles" {
            continue;
        }
        // The controllers were active: 6 updates done, 25 steps summed, a correction made.
        let state = read_f64(&ckpt, "/checkpoint/controllers/state");
        assert_eq!(&state[..2], &[6.0, 25.0], "{boundary}: {state:?}");
        assert!(
            state[2..].iter().any(|&c| c != 0.0),
            "{boundary}: {state:?}"
        );
        assert!(read_i64(&ckpt, "/checkpoint/controllers/sums")
            .iter()
            .any(|&s| s != 0));
    }
}

/// Lowe-Andersen between walls (beyond the paper): the wall particles take part in the
/// exchanges with their wall's velocity; the same bits on 1-3 ranks (3 is the most this
/// box's six thermostat columns allow) and across a restart from 2 ranks on 3.
#[test]
fn lowe_andersen_walls_are_byte_identical_on_1_2_3_ranks_and_across_a_restart() {
    let dir = scratch("walls-la");
    let text = WALLED.replace(
        "kind = \"dpd\"\ngamma = 4.5",
        "kind = \"lowe-andersen\"\nrate = 20",
    );
    assert!(text.contains("lowe-andersen"));
    let scene = write(&dir, "scene.toml", &text);
    let scene = scene.to_str().unwrap();
    let reference = same_on_ranks(&dir, scene, &[1, 2, 3], "Lowe-Andersen walls");
    let second = run_split(&dir, scene, 325, 2, 3);
    assert!(final_state_bits(&second) == reference);
}

/// Couette flow between walls at -U and +U: the profile is linear with slope 2U/H, the
/// walls feel opposite shear forces, nobody crosses a wall. The profile settles over a few
/// H^2 / (pi^2 nu) = 13 time units (nu = mu / rho = 0.28); sampling starts after 60.
#[test]
fn couette_profile_is_linear_and_walls_hold() {
    let dir = scratch("walls-couette");
    let scene = write(
        &dir,
        "couette.toml",
        r#"
[box]
length = [8, 6, 6]
[fluid]
density = 3.0
a = 25.0
[thermostat]
kind = "dpd"
gamma = 4.5
[walls]
lower_velocity = [-0.5, 0, 0]
upper_velocity = [0.5, 0, 0]
[run]
dt = 0.01
steps = 14000
equilibrate = 6000
seed = 8
[observe]
every = 10
[observe.profile]
bins = 12
"#,
    );
    let out = dir.join("c.h5");
    run_quiet(2, scene.to_str().unwrap(), &out);
    let z = read_f64(&out, "/profile/position");
    let v = read_f64(&out, "/profile/velocity");
    // Least squares over the bins away from the walls' first rc.
    let (mut n, mut sz, mut su, mut szz, mut szu) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, &zi) in z.iter().enumerate() {
        if zi > 1.0 && zi < 5.0 {
            let u = v[3 * i];
            n += 1.0;
            sz += zi;
            su += u;
            szz += zi * zi;
            szu += zi * u;
        }
    }
    let slope = (n * szu - sz * su) / (n * szz - sz * sz);
    let expected = 2.0 * 0.5 / 6.0;
    assert!(
        (slope / expected - 1.0).abs() < 0.1,
        "slope {slope} against 2U/H = {expected}"
    );
    let (lo, lo_err) = result(&out, "wall_drag_lower_x");
    let (up, up_err) = result(&out, "wall_drag_upper_x");
    // mu (2U/H) Lx Ly with fluid 6's mu = 0.85: 6.8 on each wall, opposite signs.
    assert!(
        lo > 0.0 && up < 0.0,
        "lower {lo} +- {lo_err}, upper {up} +- {up_err}"
    );
    assert!((lo + up).abs() < 4.0 * (lo_err + up_err), "{lo} + {up}");
    let (slip, slip_err) = result(&out, "slip_lower");
    assert!(
        slip.abs() < 0.05 + 3.0 * slip_err,
        "slip {slip} +- {slip_err}"
    );
    assert_eq!(result(&out, "wall_escapes").0, 0.0);
}

/// The extreme case of the design: dt = 0.04 (four times the usual) with the walls moving
/// at Mach 0.3 (U = 1.14, c = 3.8) in opposite directions; nobody may end a step beyond a
/// wall, and the run must stay stable.
#[test]
fn no_particle_crosses_a_wall_at_dt_0_04_and_mach_0_3() {
    let dir = scratch("walls-extreme");
    let scene = write(&dir, "w.toml", WALLED);
    let out = dir.join("x.h5");
    run_ok(
        2,
        &[
            scene.to_str().unwrap(),
            "--quiet",
            "--steps",
            "1500",
            "--set",
            "run.dt=0.04",
            "--set",
            "walls.lower_velocity=[-1.14, 0, 0]",
            "--set",
            "walls.upper_velocity=[1.14, 0, 0]",
            "--output",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(result(&out, "wall_escapes").0, 0.0);
    let (t, _) = result(&out, "temperature");
    assert!((t - 1.0).abs() < 0.05, "temperature {t}");
}

#[test]
fn what_walls_cannot_take_is_a_one_line_error() {
    let dir = scratch("walls-errors");
    let scene = write(&dir, "w.toml", WALLED);
    let s = scene.to_str().unwrap();
    let out = dir.join("never.h5");
    let o = out.to_str().unwrap();
    for (set, must) in [
        (
            "walls.upper_velocity=[0.1, 0, 0.2]",
            vec!["'walls.upper_velocity'", "z component must be 0"],
        ),
        (
            "walls.thickness=0.5",
            vec!["'walls.thickness'", "at least rc"],
        ),
        (
            "walls.boundary=\"lattice\"",
            vec!["'walls.boundary'", "one of"],
        ),
        (
            "walls.density_gain=1",
            vec!["'walls.density_gain'", "\"fbc\" or \"ebc\""],
        ),
        (
            "box.length=[9, 6, 2]",
            vec!["'box.length'", "at least 3 rc"],
        ),
        (
            "particles[0].position=[4.5, 3.0, 0]",
            vec!["'particles[0].position'", "lower wall's surface"],
        ),
        ("walls.update_every=0", vec!["'walls.update_every'", ">= 1"]),
        (
            "walls.shear_range=3.5",
            vec!["'walls.shear_range'", "half the gap"],
        ),
        (
            "walls.density_bins=0",
            vec!["'walls.density_bins'", "1 to 1000"],
        ),
        (
            "forcing.kind=\"reverse-poiseuille\"",
            vec!["'forcing.kind'", "[walls]"],
        ),
        (
            "particles[0].position=[4.5, 3.0, 6.5]",
            vec!["'particles[0].position'", "inside the box"],
        ),
        (
            "walls.slip_length=-0.1",
            vec!["'walls.slip_length'", ">= 0"],
        ),
        (
            "walls.slip_length=1.5",
            vec!["'walls.slip_length'", "at most walls.shear_range"],
        ),
    ] {
        for ranks in [1, 2] {
            let mut args = vec![s, "--check", "--output", o, "--set", set];
            for extra in [
                "walls.update_every=0",
                "walls.shear_range=3.5",
                "walls.density_bins=0",
                "walls.slip_length=-0.1",
                "walls.slip_length=1.5",
            ] {
                if set == extra {
                    args.extend(["--set", "walls.boundary=\"ebc\""]);
                }
            }
            if set.starts_with("forcing") {
                args.extend(["--set", "forcing.g=0.01"]);
            }
            expect_input_error(ranks, &args, &must);
        }
    }
}

/// A controller driven past its bound (a density gain of 10^6: the first update's
/// correction is far beyond it) stops the run with exit 3, naming the wall, the correction
/// and the bound, the same on 1 and 2 ranks, and leaves a readable file.
#[test]
fn a_runaway_controller_stops_the_run() {
    let dir = scratch("walls-runaway");
    let scene = write(&dir, "w.toml", &walled("fbc"));
    for ranks in [1, 2] {
        let out = dir.join(format!("r{ranks}.h5"));
        let o = out.to_str().unwrap();
        let args = [
            scene.to_str().unwrap(),
            "--set",
            "walls.density_gain=1e6",
            "--output",
            o,
        ];
        let l = expect_unstable(ranks, &args, &out, true);
        assert!(
            l.starts_with("unstable: step 50: the ")
                && l.contains("wall's density correction")
                && l.contains("beyond its bound")
                && l.contains("hint: lower walls.density_gain"),
            "{l}"
        );
    }
}

/// Table IV's scenes: the wall corrections refuse what they do not describe.
#[test]
fn wall_corrections_refuse_the_wrong_scene() {
    let root = env!("CARGO_MANIFEST_DIR");
    let uniform = format!("{root}/inputs/walls/table4-uniform.toml");
    let poiseuille = format!("{root}/inputs/walls/table4-poiseuille.toml");
    let periodic = format!("{root}/inputs/single-particle.toml");
    for (scene, set, must) in [
        (
            &uniform,
            "reference.drag=\"balance\"",
            vec!["'reference.drag'", "measured"],
        ),
        (
            &uniform,
            "reference.correction=\"wall-poiseuille\"",
            vec!["'fluid.body_force'", "Eq. 15"],
        ),
        (
            &uniform,
            "walls.upper_velocity=[0.05, 0, 0]",
            vec!["'walls.upper_velocity'", "Eq. 14"],
        ),
        (
            &uniform,
            "reference.correction=\"hasimoto\"",
            vec!["'reference.correction'", "periodic"],
        ),
        (
            &poiseuille,
            "particles[0].position=[7.5, 3.0, 3.0]",
            vec!["'reference.height'", "H/4"],
        ),
        (
            &poiseuille,
            "reference.velocity_err=0.01",
            vec!["'reference.velocity_err'", "needs reference.velocity"],
        ),
        (
            &periodic,
            "reference.velocity=0.1",
            vec!["'reference.velocity'", "needs [walls]"],
        ),
    ] {
        expect_input_error(1, &[scene, "--check", "--set", set], &must);
    }
}
