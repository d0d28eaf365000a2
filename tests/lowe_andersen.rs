//! Lowe-Andersen through the real binary: byte-identical trajectories on 1-4 ranks and after
//! a restart on another rank count, the temperature at Gamma dt = 1, exact momentum, and
//! the input rules.

mod common;
use common::*;

/// Two species (one twice as heavy), a frozen body with drag, a body force, MSD payload.
const MIXED: &str = r#"
[box]
length = [11, 6, 7]
[fluid]
density = 3.0
a = 25.0
body_force = [0.01, 0.0, 0.0]
[[species]]
name = "heavy"
a = 16.0
mass = 2.0
[[species]]
name = "bead"
frozen = true
[[particles]]
species = "bead"
position = [4.0, 3.0, 3.5]
[[particles]]
species = "bead"
position = [10.99, 0.01, 6.99]
[[particles]]
species = "heavy"
position = [0.02, 3.0, 3.0]
[thermostat]
kind = "lowe-andersen"
rate = 50.0
[run]
dt = 0.01
steps = 1000
equilibrate = 100
seed = 5
[observe]
every = 10
drag = true
[observe.msd]
window = 1.0
origins = 2
"#;

#[test]
fn lowe_andersen_is_byte_identical_on_1_2_3_4_ranks() {
    let dir = scratch("la-ranks");
    let scene = write(&dir, "scene.toml", MIXED);
    let scene = scene.to_str().unwrap();
    let mut reference = None;
    for n in [1, 2, 3, 4] {
        let out = dir.join(format!("r{n}.h5"));
        let every = ["--set", "observe.every=1", "--set", "observe.momentum=true"];
        let args = [scene, "--quiet", "--output", out.to_str().unwrap()];
        run_ok(n, &[&args[..], &every[..]].concat());
        let state = final_state_bits(&out);
        match &reference {
            None => reference = Some(state),
            Some(r) => {
                assert!(r.0 == state.0, "positions differ on {n} ranks");
                assert!(r.1 == state.1, "velocities differ on {n} ranks");
            }
        }
    }
    // The drag includes the momentum the exchanges give the beads: the free particles'
    // momentum changes by (N f - drag) dt in every step and component (N f = 3 * 462 *
    // 0.01 = 13.86 in x). The fluid is still accelerating, and a sample of the drag
    // fluctuates by about 200, so this is the check that can tell.
    let r1 = dir.join("r1.h5");
    let p = read_f64(&r1, "/observables/momentum/value");
    let t = read_f64(&r1, "/observables/momentum/time");
    let drag = read_f64(&r1, "/observables/drag/value");
    let (m, beads) = (t.len(), 2);
    assert_eq!((p.len(), drag.len()), (3 * m, 3 * beads * m));
    let span = t[m - 1] - t[0];
    for (c, nf) in [13.86, 0.0, 0.0].into_iter().enumerate() {
        let rate = (p[3 * (m - 1) + c] - p[c]) / span;
        let total = |s: usize| {
            (0..beads)
                .map(|b| drag[3 * (beads * s + b) + c])
                .sum::<f64>()
        };
        let mean = (1..m).map(total).sum::<f64>() / (m - 1) as f64;
        assert!(
            (rate - (nf - mean)).abs() < 0.05,
            "component {c}: dP/dt = {rate}, N f - drag = {nf} - {mean}"
        );
    }
}

#[test]
fn lowe_andersen_restart_on_another_rank_count_is_byte_identical() {
    let dir = scratch("la-restart");
    let scene = write(&dir, "scene.toml", MIXED);
    let scene = scene.to_str().unwrap();
    let full = dir.join("full.h5");
    run_ok(2, &[scene, "--quiet", "--output", full.to_str().unwrap()]);
    let second = run_split(&dir, scene, 400, 3, 1);
    let (a, b) = (final_state_bits(&full), final_state_bits(&second));
    assert!(a.0 == b.0, "positions differ after restart");
    assert!(a.1 == b.1, "velocities differ after restart");
}

const PURE: &str = r#"
[box]
length = [6, 6, 6]
[fluid]
density = 3.0
a = 25.0
[thermostat]
kind = "lowe-andersen"
rate = 100.0
[run]
dt = 0.01
steps = 6000
equilibrate = 500
seed = 8
[observe]
every = 10
momentum = true
"#;

#[test]
fn temperature_holds_at_gamma_dt_one_and_momentum_is_exact() {
    let dir = scratch("la-temp");
    let out = run_scene(2, &dir, "t", PURE);
    let (t, err) = result(&out, "temperature");
    assert!(err > 0.0 && err < 0.003, "stderr {err}");
    assert!(
        (t - 1.0).abs() < 0.01,
        "<kBT> = {t} +- {err} at Gamma dt = 1"
    );
    let p = read_f64(&out, "/observables/momentum/value");
    let worst = p.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(worst < 1e-9, "total momentum drifted to {worst}");
}

#[test]
fn lowe_andersen_input_rules() {
    let dir = scratch("la-errors");
    let good = write(&dir, "la.toml", PURE);
    let g = good.to_str().unwrap();
    let out = dir.join("o.h5");
    let o = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec![g, "--set", "thermostat.rate=150"],
            vec!["'thermostat.rate'", "150", "Gamma*dt = 1.5 exceeds 1"],
        ),
        (
            vec![g, "--set", "thermostat.rate=-1"],
            vec!["'thermostat.rate'", "-1", "> 0"],
        ),
        (
            vec![g, "--set", "thermostat.gamma=4.5"],
            vec!["'thermostat.gamma'", "does not apply", "lowe-andersen"],
        ),
        (
            vec![g, "--set", "box.length=[6,3.5,6]"],
            vec!["'box.length'", "at least 4 rc"],
        ),
    ];
    for ranks in [1, 2] {
        for (args, must) in &cases {
            let mut a = args.clone();
            a.extend(["--output", o]);
            expect_input_error(ranks, &a, must);
        }
    }
    // 6 cells along x cannot give 4 ranks two columns each.
    expect_input_error(
        4,
        &[g, "--output", o],
        &["'box.length'", "Lowe-Andersen cell columns"],
    );
}

#[test]
fn the_vector_kernels_change_no_bit_with_lowe_andersen() {
    // A second bead within rc of the first, so a frozen-frozen pair is dropped too.
    let text = format!("{MIXED}\n[[particles]]\nspecies = \"bead\"\nposition = [4.5, 3.0, 3.5]\n");
    let dir = scratch("la-scalar");
    let scene = write(&dir, "scene.toml", &text);
    assert_vector_and_scalar_agree(
        "lowe_andersen::the_vector_kernels_change_no_bit_with_lowe_andersen",
        &dir,
        &scene,
        "300",
    );
}
