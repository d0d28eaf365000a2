//! The force contract's rank-count part (the rest is `src/physics/contract.rs`): every
//! force law gives byte-identical positions and velocities on 1, 2 and 3 ranks. The scene
//! is small, with heavy particles on the slab boundaries of 2 and 3 ranks; the three runs
//! of a law go at once (mostly start-up).

mod common;
use common::*;

/// 9 x 6 x 6 holds the six Lowe-Andersen columns three ranks need (two each).
const SCENE: &str = r#"
[box]
length = [9, 6, 6]
[fluid]
density = 3.0
a = 25.0
[[species]]
name = "heavy"
a = 16.0
mass = 2.0
[[particles]]
species = "heavy"
position = [2.99, 3.0, 3.0]
[[particles]]
species = "heavy"
position = [3.01, 3.3, 3.0]
[[particles]]
species = "heavy"
position = [4.51, 0.02, 5.99]
[[particles]]
species = "heavy"
position = [8.99, 5.99, 0.01]
[run]
dt = 0.01
steps = 200
seed = 31
[output]
snapshot_every = 100
"#;

/// Runs the scene with `thermostat` on 1, 2 and 3 ranks and asserts that every snapshot
/// (steps 100 and 200) has the same ids, positions and velocities, bit for bit, and that
/// the particles moved between them.
fn same_bits_on_1_2_3_ranks(tag: &str, thermostat: &str) {
    let dir = scratch(&format!("contract-{tag}"));
    let text = format!("{SCENE}[thermostat]\n{thermostat}\n");
    let scene = write(&dir, "scene.toml", &text);
    let t = std::time::Instant::now();
    let runs: Vec<_> = [1, 2, 3]
        .map(|n| {
            let (scene, out) = (scene.clone(), dir.join(format!("r{n}.h5")));
            std::thread::spawn(move || {
                let args = [scene.to_str().unwrap(), "--quiet", "--output"];
                run_ok(n, &[&args[..], &[out.to_str().unwrap()]].concat());
                out
            })
        })
        .into_iter()
        .map(|h| h.join().expect("a run failed"))
        .collect();
    let state = |f: &std::path::Path| {
        let bits = |d: &str| {
            read_f64(f, d)
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        let id = read_i64(f, "/particles/all/id/value");
        (
            id,
            bits("/particles/all/position/value"),
            bits("/particles/all/velocity/value"),
        )
    };
    let one = state(&runs[0]);
    let n = one.0.len() / 2;
    assert_eq!(one.1.len(), 2 * 3 * n, "{tag}: two snapshots");
    assert!(one.0[..n].windows(2).all(|w| w[0] < w[1]), "rows by id");
    assert_ne!(one.1[..3 * n], one.1[3 * n..], "{tag}: nothing moved");
    for (k, f) in runs.iter().enumerate().skip(1) {
        let (id, x, v) = state(f);
        let ranks = k + 1;
        assert_eq!(id, one.0, "{tag}: ids differ on {ranks} ranks");
        let first = |a: &[u64], b: &[u64]| a.iter().zip(b).position(|(p, q)| p != q);
        let (fx, fv) = (first(&one.1, &x), first(&one.2, &v));
        let at = |w: Option<usize>| {
            let id = |w: usize| one.0[w / 3];
            w.map(|w| format!("step {}, id {}", 100 * (1 + w / (3 * n)), id(w % (3 * n))))
        };
        assert!(
            fx.is_none() && fv.is_none(),
            "{tag}: 1 and {ranks} ranks differ: positions first at {:?}, velocities at {:?}",
            at(fx),
            at(fv)
        );
    }
    println!(
        "{tag}: {n} particles, 2 snapshots byte-identical on 1, 2, 3 ranks ({:.1} s)",
        t.elapsed().as_secs_f64()
    );
}

#[test]
fn contract_dpd_k_1_same_bits_on_1_2_3_ranks() {
    same_bits_on_1_2_3_ranks("dpd-k1", "kind = \"dpd\"\ngamma = 4.5\nk = 1.0");
}

#[test]
fn contract_dpd_k_quarter_same_bits_on_1_2_3_ranks() {
    same_bits_on_1_2_3_ranks("dpd-k0.25", "kind = \"dpd\"\ngamma = 4.5\nk = 0.25");
}

#[test]
fn contract_dpd_k_half_gaussian_same_bits_on_1_2_3_ranks() {
    same_bits_on_1_2_3_ranks(
        "dpd-k0.5",
        "kind = \"dpd\"\ngamma = 4.5\nk = 0.5\nnoise = \"gaussian\"",
    );
}

#[test]
fn contract_conservative_none_same_bits_on_1_2_3_ranks() {
    same_bits_on_1_2_3_ranks("none", "kind = \"none\"");
}

#[test]
fn contract_lowe_andersen_same_bits_on_1_2_3_ranks() {
    same_bits_on_1_2_3_ranks("lowe-andersen", "kind = \"lowe-andersen\"\nrate = 20.0");
}
