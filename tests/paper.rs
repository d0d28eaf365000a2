//! The paper's numbers in CI, from the shipped scenes: fluid 6's viscosity (reverse
//! Poiseuille) and self-diffusion within 5 % of Table II with errors below 2 %, and the drag
//! on a fixed particle equal to the momentum the fluid loses. The full-length checks (3 %,
//! every fluid) are `scripts/validate.sh` and `scripts/table2.sh`.

mod common;
use common::*;

/// Table II, fluid 6 (DPD, k = 1): mu and D.
const MU: f64 = 0.848;
const D: f64 = 0.299;

fn input(name: &str) -> String {
    format!("{}/inputs/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn assert_near_paper(file: &std::path::Path, name: &str, paper: f64) {
    let (v, err) = result(file, name);
    let dev = v / paper - 1.0;
    assert!(
        dev.abs() < 0.05 && err / v < 0.02,
        "{name} = {v} +- {err}: {:+.1} % from the paper's {paper}, error {:.1} %",
        100.0 * dev,
        100.0 * err / v
    );
}

#[test]
fn fluid6_viscosity_from_reverse_poiseuille_is_table_iis() {
    // The shipped scene, sampled for 150 time units after 150 to develop (5000 steps of
    // settling leave a transient that raises mu by about 1.5 %): an error of about 1.2 %.
    let dir = scratch("paper-mu");
    let out = dir.join("mu.h5");
    let scene = input("fluids/fluid6-viscosity.toml");
    let args = ["--quiet", "--set", "run.equilibrate=15000", "--set"];
    let rest = ["run.steps=30000", "--output", out.to_str().unwrap()];
    run_ok(1, &[&[scene.as_str()][..], &args[..], &rest[..]].concat());
    assert_near_paper(&out, "viscosity", MU);
}

#[test]
fn fluid6_diffusion_from_the_msd_is_table_iis() {
    let dir = scratch("paper-d");
    let out = dir.join("d.h5");
    let scene = input("fluids/fluid6-diffusion.toml");
    run_ok(1, &[&scene, "--quiet", "--output", out.to_str().unwrap()]);
    assert_near_paper(&out, "diffusion", D);
}

/// The drag on the fixed particle is the momentum the fluid loses to it: with velocity
/// Verlet the free particles' momentum changes by dt (N f - (F_k + F_k+1) / 2) from step k
/// to k + 1, so over the sampled steps dP/T equals N f minus the trapezoid mean of the drag,
/// to round-off, in each component (N f = 1.5 along x; a sample of the drag fluctuates by
/// about 16).
#[test]
fn the_drag_is_the_momentum_the_fluid_loses() {
    let dir = scratch("paper-drag");
    let out = dir.join("drag.h5");
    let scene = input("drag.toml");
    let args = [&scene, "--quiet", "--set", "run.steps=3000", "--set"];
    let rest = ["run.equilibrate=1000", "--set", "observe.every=1", "--set"];
    let more = ["observe.momentum=true", "--output", out.to_str().unwrap()];
    run_ok(2, &[&args[..], &rest[..], &more[..]].concat());
    let p = read_f64(&out, "/observables/momentum/value");
    let t = read_f64(&out, "/observables/momentum/time");
    let drag = read_f64(&out, "/observables/drag/value");
    let m = t.len();
    assert_eq!((m, p.len(), drag.len()), (2001, 3 * m, 3 * m));
    let span = t[m - 1] - t[0];
    for (c, nf) in [1.5, 0.0, 0.0].into_iter().enumerate() {
        let rate = (p[3 * (m - 1) + c] - p[c]) / span;
        let inner: f64 = (1..m - 1).map(|s| drag[3 * s + c]).sum();
        let mean = (inner + 0.5 * (drag[c] + drag[3 * (m - 1) + c])) / (m - 1) as f64;
        assert!(
            (rate - (nf - mean)).abs() < 1e-9,
            "component {c}: dP/dt = {rate}, N f - drag = {nf} - {mean}"
        );
    }
}
