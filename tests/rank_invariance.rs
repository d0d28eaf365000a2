//! The headline promise: the same scene and seed give byte-identical positions and
//! velocities on 1, 2, 3 and 4 ranks. The single-rank run (no mpirun) is one side of every
//! comparison.

mod common;
use common::*;

const FLUID: &str = r#"
[box]
length = [8, 7, 6]
[fluid]
density = 3.0
a = 25.0
[thermostat]
kind = "dpd"
gamma = 4.5
k = 1.0
[run]
dt = 0.01
steps = 1000
seed = 2024
[observe]
every = 50
"#;

/// Everything at once: two species, a frozen body, body forces, reverse-Poiseuille forcing,
/// k = 0.25, Gaussian noise, MSD payload that migrates with the particles.
const EVERYTHING: &str = r#"
[box]
length = [8, 6, 7]
[fluid]
density = 3.0
a = 25.0
body_force = [0.002, 0.0, 0.001]
[[species]]
name = "heavy"
a = 16.0
mass = 2.0
body_force = [0.0, 0.003, 0.0]
[[species]]
name = "wall"
frozen = true
[[particles]]
species = "wall"
position = [4.0, 3.0, 3.5]
body = "bead"
[[particles]]
species = "wall"
position = [0.1, 5.9, 6.9]
[[particles]]
species = "heavy"
position = [7.95, 0.02, 3.0]
[[particles]]
species = "heavy"
position = [2.0, 2.0, 2.0]
[thermostat]
kind = "dpd"
gamma = 4.5
k = 0.25
noise = "gaussian"
[forcing]
kind = "reverse-poiseuille"
g = 0.01
[run]
dt = 0.01
steps = 1000
equilibrate = 100
seed = 77
[observe]
every = 20
momentum = true
[observe.msd]
window = 2.0
origins = 2
[observe.profile]
axis = "z"
bins = 14
"#;

fn compare_ranks(scene_text: &str, tag: &str, ranks: &[usize]) {
    let dir = scratch(tag);
    let scene = write(&dir, "scene.toml", scene_text);
    let scene = scene.to_str().unwrap();
    let mut reference = None;
    for &n in ranks {
        let out = dir.join(format!("r{n}.h5"));
        run_ok(n, &[scene, "--quiet", "--output", out.to_str().unwrap()]);
        let state = final_state_bits(&out);
        assert_eq!(state.2.len(), state.0.len() / 3);
        assert!(state.2.windows(2).all(|w| w[0] < w[1]), "rows sorted by id");
        match &reference {
            None => reference = Some(state),
            Some(r) => {
                assert_eq!(r.2, state.2, "{tag}: ids differ on {n} ranks");
                let first_x = r.0.iter().zip(&state.0).position(|(a, b)| a != b);
                let first_v = r.1.iter().zip(&state.1).position(|(a, b)| a != b);
                assert!(
                    first_x.is_none(),
                    "{tag}: positions differ on {n} ranks at word {first_x:?}"
                );
                assert!(
                    first_v.is_none(),
                    "{tag}: velocities differ on {n} ranks at word {first_v:?}"
                );
            }
        }
    }
}

#[test]
fn dpd_fluid_is_byte_identical_on_1_2_3_4_ranks() {
    compare_ranks(FLUID, "fluid", &[1, 2, 3, 4]);
}

#[test]
fn every_term_is_byte_identical_on_1_2_3_ranks() {
    compare_ranks(EVERYTHING, "everything", &[1, 2, 3]);
}

#[test]
fn trajectories_do_move_and_depend_on_the_seed() {
    // Guards the comparison above against a frozen or trivially identical state.
    let dir = scratch("seed");
    let scene = write(&dir, "scene.toml", FLUID);
    let a = dir.join("a.h5");
    let b = dir.join("b.h5");
    run_ok(
        1,
        &[
            scene.to_str().unwrap(),
            "--quiet",
            "--steps",
            "50",
            "--output",
            a.to_str().unwrap(),
        ],
    );
    run_ok(
        1,
        &[
            scene.to_str().unwrap(),
            "--quiet",
            "--steps",
            "50",
            "--set",
            "run.seed=2025",
            "--output",
            b.to_str().unwrap(),
        ],
    );
    let (xa, _, _) = final_state_bits(&a);
    let (xb, _, _) = final_state_bits(&b);
    assert_ne!(xa, xb);
}

#[test]
fn the_neighbour_list_skin_changes_no_bit() {
    // skin 0 rebuilds every step; 0.5 rarely. Both must give the same trajectory.
    let dir = scratch("skin");
    let scene = write(&dir, "scene.toml", FLUID);
    let mut states = Vec::new();
    for skin in ["0.0", "0.5"] {
        let out = dir.join(format!("s{skin}.h5"));
        let set = format!("run.skin={skin}");
        run_ok(
            1,
            &[
                scene.to_str().unwrap(),
                "--quiet",
                "--steps",
                "300",
                "--set",
                &set,
                "--output",
                out.to_str().unwrap(),
            ],
        );
        states.push(final_state_bits(&out));
    }
    assert!(
        states[0] == states[1],
        "trajectory depends on the Verlet skin"
    );
}

#[test]
fn the_vector_kernels_change_no_bit() {
    // DPD_PAR_SCALAR switches every AVX2/AVX-512 kernel off; on a CPU without them both
    // runs are scalar and the test still holds.
    let dir = scratch("scalar");
    let scene = write(&dir, "scene.toml", EVERYTHING);
    assert_vector_and_scalar_agree(&dir, &scene, "300");
}
