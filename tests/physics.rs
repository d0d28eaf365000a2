//! Physics through the real binary: temperature of fluid 6 and momentum conservation.
//! Table II's mu and D are checked in tests/paper.rs (5 %) and scripts/validate.sh (3 %).

mod common;
use common::*;

const FLUID6: &str = r#"
[box]
length = [8, 8, 8]
[fluid]
density = 3.0
a = 25.0
[thermostat]
kind = "dpd"
gamma = 4.5
k = 1.0
[run]
dt = 0.01
lambda = 0.65
steps = 8000
equilibrate = 1000
seed = 31
[observe]
every = 10
momentum = true
"#;

#[test]
fn fluid6_temperature_is_within_one_percent_and_momentum_is_conserved() {
    let dir = scratch("fluid6");
    let out = run_scene(2, &dir, "f6", FLUID6);
    let (t, err) = result(&out, "temperature");
    assert!(err > 0.0 && err < 0.003, "stderr {err}");
    assert!((t - 1.0).abs() < 0.01, "<kBT> = {t} +- {err}");
    let p = read_f64(&out, "/observables/momentum/value");
    assert!(p.len() >= 3 * 700);
    let worst = p.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(worst < 1e-9, "total momentum drifted to {worst}");
}

#[test]
fn k_quarter_runs_hotter_viscous_fluid_without_drift() {
    // Fluid 7 (k = 0.25) at the same dt: stable, temperature within 2 %.
    let dir = scratch("fluid7");
    let scene = write(
        &dir,
        "s.toml",
        &FLUID6
            .replace("k = 1.0", "k = 0.25")
            .replace("steps = 8000", "steps = 4000"),
    );
    let out = dir.join("f7.h5");
    run_ok(
        1,
        &[
            scene.to_str().unwrap(),
            "--quiet",
            "--output",
            out.to_str().unwrap(),
        ],
    );
    let (t, err) = result(&out, "temperature");
    assert!((t - 1.0).abs() < 0.02, "<kBT> = {t} +- {err}");
}

#[test]
fn snapshots_rdf_msd_and_profile_are_written() {
    let dir = scratch("curves");
    let text = format!(
        "{}\n[observe.rdf]\nr_max = 3.0\nbins = 30\nevery = 50\n[observe.msd]\nwindow = 2.0\norigins = 2\n[observe.profile]\naxis = \"y\"\nbins = 8\n[output]\nsnapshot_every = 500\n",
        FLUID6.replace("steps = 8000", "steps = 2000").replace("equilibrate = 1000", "equilibrate = 500")
    );
    let scene = write(&dir, "s.toml", &text);
    let out = dir.join("c.h5");
    run_ok(
        2,
        &[
            scene.to_str().unwrap(),
            "--quiet",
            "--output",
            out.to_str().unwrap(),
        ],
    );
    // Frames at 500, 1000, 1500 and the final 2000.
    let steps = read_i64(&out, "/particles/all/position/step");
    assert_eq!(steps, vec![500, 1000, 1500, 2000]);
    let g = read_f64(&out, "/rdf/g");
    for v in &g[20..] {
        assert!((v - 1.0).abs() < 0.05, "g(r) far from 1 at large r: {g:?}");
    }
    assert!(g[0] < 0.8, "no correlation hole at r -> 0: {g:?}");
    let msd = read_f64(&out, "/msd/msd");
    assert!(
        msd.windows(2).all(|w| w[1] >= w[0]),
        "MSD not monotonic: {msd:?}"
    );
    let (d, de) = result(&out, "diffusion");
    // The paper's 0.299 is for L = 10 and long windows; a window of 2 time units in an 8^3
    // box gives some 8 % less (0.275 +- 0.002). tests/paper.rs checks the shipped scene.
    assert!(
        d > 0.26 && d < 0.30 && de > 0.0 && de < 0.01,
        "D = {d} +- {de}"
    );
    let rho = read_f64(&out, "/profile/density");
    assert_eq!(rho.len(), 8);
    assert!(rho.iter().all(|r| (r - 3.0).abs() < 0.1), "{rho:?}");
}

#[test]
fn target_error_stops_the_run_and_says_so() {
    let dir = scratch("target");
    let scene = write(&dir, "s.toml", FLUID6);
    let out = dir.join("t.h5");
    let text = run_ok(
        1,
        &[
            scene.to_str().unwrap(),
            "--target-error",
            "0.004",
            "--set",
            "run.steps=100000",
            "--output",
            out.to_str().unwrap(),
        ],
    );
    assert!(text.contains("target error 4e-3 reached at step"), "{text}");
    let steps = read_i64(&out, "/particles/all/position/step");
    let last = *steps.last().unwrap();
    assert!(last < 100_000 && last > 1000, "stopped at {last}");
    let (t, err) = result(&out, "temperature");
    assert!(err / t <= 0.004, "{t} +- {err}");
}

#[test]
fn streaming_velocity_error_covers_the_momentum_relaxation() {
    // Fluid 6 past one fixed particle, sampled for 18 time units: the fluid's momentum relaxes
    // over tau = M U/F (about 200 here), far beyond what blocking 180 samples can see.
    let dir = scratch("relaxation");
    let scene = r#"
[box]
length = [6, 6, 6]
[fluid]
density = 3.0
a = 25.0
body_force = [0.002, 0, 0]
initial_velocity = [0.3, 0, 0]
[[species]]
name = "solid"
a = 25.0
frozen = true
[[particles]]
species = "solid"
position = [3, 3, 3]
[thermostat]
kind = "dpd"
gamma = 4.5
k = 1.0
[run]
dt = 0.01
steps = 2000
equilibrate = 200
seed = 8
[observe]
every = 10
drag = true
streaming_velocity = true
"#;
    let (out, text) = run_scene_report(1, &dir, "s", scene);
    assert!(text.contains("stderr from the relaxation model"), "{text}");
    // stderr^2 = 2 (kT/M)(tau/T)[1 - (tau/T)(1 - exp(-T/tau))], M = 648, F = 648 f.
    let (u, se) = result(&out, "streaming_velocity");
    let t: f64 = text
        .split("sampled ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .unwrap()
        .parse()
        .unwrap();
    let (m, f) = (648.0, 648.0 * 0.002);
    let x = m * u / f / t;
    let want = (2.0 / m * x * (1.0 - x * (1.0 - (-1.0 / x).exp()))).sqrt();
    assert!(
        (se / want - 1.0).abs() < 1e-3,
        "{se} against {want} (U = {u}, T = {t})"
    );
    assert!(se > 0.01 && se < 0.05, "{se}");
    // The model sets U's error, so it counts as trusted although blocking saw no plateau.
    assert!(plateau(&out, "streaming_velocity"));
}

/// A run whose temperature departs from kT by more than 2 % and 3 standard errors says so
/// at the end and in /parameters, naming dt against a; fluid 6 at dt = 0.01 does not.
#[test]
fn a_biased_temperature_is_warned_and_a_good_one_is_not() {
    let dir = scratch("warning");
    let small = FLUID6
        .replace("length = [8, 8, 8]", "length = [6, 6, 6]")
        .replace("steps = 8000", "steps = 3000");
    let scene = write(&dir, "s.toml", &small);
    for (a, warned) in [("1000", true), ("25", false)] {
        let out = dir.join(format!("a{a}.h5"));
        let set = format!("fluid.a={a}");
        let args = [
            scene.to_str().unwrap(),
            "--quiet",
            "--set",
            &set,
            "--output",
        ];
        let o = run(1, &[&args[..], &[out.to_str().unwrap()]].concat());
        assert!(o.status.success(), "{}", stderr(&o));
        let f = dpd_par::output::h5::H5File::open_read(&out).unwrap();
        let attr = f.get_attr_str("/parameters", "temperature_warning");
        let (t, err) = result(&out, "temperature");
        if warned {
            let line = stderr(&o);
            assert!(line.starts_with("warning: <kBT> = "), "{line}");
            for words in [
                "more than 2 % and 3 standard errors",
                "is long for a = 1000",
            ] {
                assert!(line.contains(words), "{line}");
            }
            assert_eq!(attr.unwrap(), line.trim_end());
            assert!(
                (t - 1.0).abs() > 0.02 && (t - 1.0).abs() > 3.0 * err,
                "{t} +- {err}"
            );
        } else {
            assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
            assert!(attr.is_err(), "{attr:?}");
            assert!((t - 1.0).abs() < 0.02, "{t} +- {err}");
        }
    }
}

/// Extreme starts: placed particles 1e-6 apart run (the conservative force is bounded by a),
/// two at one point are an input error, and a random start at a = 1000 (its first
/// temperature near 60 kT) runs with the relaxation it needs stated and finite results.
#[test]
fn extreme_starts_run_or_stop_with_a_clear_message() {
    let dir = scratch("extreme");
    let small = FLUID6
        .replace("length = [8, 8, 8]", "length = [6, 6, 6]")
        .replace("steps = 8000", "steps = 1400")
        .replace("equilibrate = 1000", "equilibrate = 400");
    let pair = |z: &str| {
        format!("{small}[[species]]\nname = \"b\"\n[[particles]]\nspecies = \"b\"\nposition = [1.0, 1.0, 1.0]\n[[particles]]\nspecies = \"b\"\nposition = [1.0, 1.0, {z}]\n")
    };
    let close = write(&dir, "close.toml", &pair("1.000001"));
    let out = dir.join("close.h5");
    run_ok(
        1,
        &[
            close.to_str().unwrap(),
            "--quiet",
            "--output",
            out.to_str().unwrap(),
        ],
    );
    let (t, _) = result(&out, "temperature");
    assert!((t - 1.0).abs() < 0.05, "{t}");
    let same = write(&dir, "same.toml", &pair("1.0"));
    let words = [
        "'particles[1].position'",
        "[1.0, 1.0, 1.0]",
        "particles[0]'s position",
    ];
    for ranks in [1, 2] {
        expect_input_error(
            ranks,
            &[same.to_str().unwrap(), "--output", out.to_str().unwrap()],
            &words,
        );
    }
    let hot = write(&dir, "hot.toml", &small.replace("a = 25.0", "a = 1000.0"));
    let out = dir.join("hot.h5");
    let text = run_ok(
        1,
        &[hot.to_str().unwrap(), "--output", out.to_str().unwrap()],
    );
    assert!(
        text.contains("note: the random start's heat: at a = 1000"),
        "{text}"
    );
    let (t, err) = result(&out, "temperature");
    assert!(t.is_finite() && err.is_finite() && t > 0.5, "{t} +- {err}");
}
