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

/// A Lowe-Andersen fluid whose grid has 8 columns: room to move slab boundaries.
const LA_FLUID: &str = r#"
[box]
length = [12, 6, 6]
[fluid]
density = 3.0
a = 25.0
[thermostat]
kind = "lowe-andersen"
rate = 10.0
[run]
dt = 0.01
steps = 400
seed = 31
[observe]
every = 50
"#;

/// Slab boundaries that move during the run (the balance, forced by a skewed measurement
/// of one rank's time) change no bit: everything at once, and a Lowe-Andersen fluid, on 2
/// and 3 ranks against 1.
#[test]
fn moving_slab_boundaries_change_no_bit() {
    for (tag, text) in [("balance-everything", EVERYTHING), ("balance-la", LA_FLUID)] {
        let dir = scratch(tag);
        let scene = write(&dir, "scene.toml", text);
        let scene = scene.to_str().unwrap();
        let one = dir.join("r1.h5");
        let steps = ["--steps", "400"];
        run_ok(
            1,
            &[
                scene,
                "--quiet",
                steps[0],
                steps[1],
                "--output",
                one.to_str().unwrap(),
            ],
        );
        let reference = final_state_bits(&one);
        for (n, skew) in [(2, "1:3"), (3, "2:4")] {
            let out = dir.join(format!("r{n}.h5"));
            let args = [scene, steps[0], steps[1], "--set", "run.balance_every=1"];
            let o = out.to_str().unwrap();
            let r = run_env(
                n,
                &[&args[..], &["--output", o]].concat(),
                &[("DPD_PAR_BALANCE_SKEW", skew)],
            );
            assert!(r.status.success(), "{tag} on {n} ranks: {}", stderr(&r));
            let text = stdout(&r);
            let moves: u64 = text
                .lines()
                .find_map(|l| {
                    l.strip_prefix("slab balance: ")?
                        .split(' ')
                        .next()?
                        .parse()
                        .ok()
                })
                .unwrap_or_else(|| panic!("{tag} on {n} ranks: no balance line in {text}"));
            assert!(moves >= 1, "{tag} on {n} ranks: no boundary moved");
            assert!(
                final_state_bits(&out) == reference,
                "{tag}: the state on {n} ranks after {moves} boundary moves differs from 1 rank's"
            );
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

/// Guards the comparisons above against a frozen or trivially identical state: over 50
/// steps (t = 0.5) after 200 that relax the random start, the particles move as a thermal fluid's do, between the diffusive and
/// the ballistic limit (MSD = 0.46 for an exponential velocity memory of time D / kBT with
/// D = 0.3; at most 3 kBT t^2 = 0.75), and the final velocities are thermal.
#[test]
fn trajectories_move_as_a_thermal_fluid() {
    let dir = scratch("moves");
    let scene = write(&dir, "scene.toml", FLUID);
    let mut frames = Vec::new();
    for steps in ["200", "250"] {
        let out = dir.join(format!("s{steps}.h5"));
        let args = [scene.to_str().unwrap(), "--quiet", "--steps", steps];
        run_ok(
            1,
            &[&args[..], &["--output", out.to_str().unwrap()]].concat(),
        );
        let (x, v, id) = final_state_bits(&out);
        let f = |b: Vec<u64>| b.into_iter().map(f64::from_bits).collect::<Vec<_>>();
        frames.push((f(x), f(v), id));
    }
    let (x0, (x1, v1)) = (&frames[0].0, (&frames[1].0, &frames[1].1));
    assert_eq!(
        frames[0].2, frames[1].2,
        "the ids are not in the same order"
    );
    let l = [8.0, 7.0, 6.0];
    let n = x0.len() / 3;
    let mut msd = 0.0;
    for (k, (a, b)) in x0.iter().zip(x1).enumerate() {
        let d = b - a;
        let d = d - l[k % 3] * (d / l[k % 3]).round();
        msd += d * d / n as f64;
    }
    let kt = v1.iter().map(|u| u * u).sum::<f64>() / (3 * n) as f64;
    assert!(0.25 < msd && msd < 0.75, "MSD after t = 0.5: {msd}");
    assert!(
        (kt - 1.0).abs() < 0.1,
        "kBT from the final velocities: {kt}"
    );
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
    assert_vector_and_scalar_agree(
        "rank_invariance::the_vector_kernels_change_no_bit",
        &dir,
        &scene,
        "300",
    );
}
