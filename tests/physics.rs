//! Physics through the real binary: temperature of fluid 6 and momentum conservation.
//! The long checks against Table II (D, mu within 3 %) are in scripts/validate.sh.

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
    let scene = write(&dir, "s.toml", FLUID6);
    let out = dir.join("f6.h5");
    run_ok(2, &[scene.to_str().unwrap(), "--quiet", "--output", out.to_str().unwrap()]);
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
    let scene = write(&dir, "s.toml", &FLUID6.replace("k = 1.0", "k = 0.25").replace("steps = 8000", "steps = 4000"));
    let out = dir.join("f7.h5");
    run_ok(1, &[scene.to_str().unwrap(), "--quiet", "--output", out.to_str().unwrap()]);
    let (t, err) = result(&out, "temperature");
    assert!((t - 1.0).abs() < 0.02, "<kBT> = {t} +- {err}");
}
