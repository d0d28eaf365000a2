//! What a finished run's numbers say about its settings: a temperature that departs from the
//! set kT names its likely cause and the stability map's safe time step.

use crate::config::{Forcing, Scene, ThermostatKind};
use crate::stats::Estimate;

/// The DPD integrator's safe time steps from the stability map (`scripts/stability.sh`,
/// docs/results/stability.md; a random start in a 6^3 box of n = 3, gamma = 4.5, kT = 1,
/// 200 time units per point): (a, k, lambda, largest dt with <kBT> within 1 %, within 3 %),
/// 0 where no mapped dt (the smallest is 0.005) stays within.
const SAFE_DT: [(f64, f64, f64, f64, f64); 16] = [
    (25.0, 1.0, 0.5, 0.02, 0.04),
    (25.0, 1.0, 0.65, 0.06, 0.07),
    (25.0, 0.25, 0.5, 0.02, 0.04),
    (25.0, 0.25, 0.65, 0.015, 0.06),
    (100.0, 1.0, 0.5, 0.02, 0.03),
    (100.0, 1.0, 0.65, 0.02, 0.05),
    (100.0, 0.25, 0.5, 0.02, 0.03),
    (100.0, 0.25, 0.65, 0.005, 0.02),
    (400.0, 1.0, 0.5, 0.01, 0.015),
    (400.0, 1.0, 0.65, 0.005, 0.015),
    (400.0, 0.25, 0.5, 0.015, 0.02),
    (400.0, 0.25, 0.65, 0.0, 0.01),
    (1000.0, 1.0, 0.5, 0.005, 0.01),
    (1000.0, 1.0, 0.65, 0.005, 0.005),
    (1000.0, 0.25, 0.5, 0.01, 0.015),
    (1000.0, 0.25, 0.65, 0.0, 0.005),
];

/// A departure counts when it exceeds both 2 % of kT and 3 standard errors.
const RELATIVE: f64 = 0.02;
const SIGMAS: f64 = 3.0;

/// The warning for the measured `<kBT>` of the free particles (peculiar where the scene
/// drives a flow), or None when it is within 2 % or 3 standard errors of kT (a hot run
/// whose sampling began before the random start relaxed needs only the 2 %), when its
/// error is unknown, or without a thermostat (NVE has no set temperature).
pub fn temperature_warning(scene: &Scene, t: &Estimate) -> Option<String> {
    let kt = scene.kt;
    let dev = t.mean / kt - 1.0;
    let a = largest_a(scene);
    // Samples taken while the random start still relaxes drift, so their error is large:
    // a hot run that started sampling too early is warned without the 3 errors.
    let early = start_note(scene).filter(|_| dev > 0.0);
    let significant = (t.mean - kt).abs() > SIGMAS * t.stderr || early.is_some();
    if scene.thermostat.kind == ThermostatKind::None
        || !t.stderr.is_finite()
        || dev.abs() <= RELATIVE
        || !significant
    {
        return None;
    }
    let mut causes: Vec<String> = early.into_iter().collect();
    let dt = scene.run.dt;
    let settle = scene.run.equilibrate as f64 * dt;
    if causes.is_empty() && settle < 2.0 {
        // At any a the random start's heat takes a time unit or more to leave.
        causes.push(format!(
            "a short run.equilibrate after a random start ({} steps, {settle} time units; lengthen it)",
            scene.run.equilibrate
        ));
    }
    if scene.thermostat.kind == ThermostatKind::LoweAndersen {
        causes.push(format!(
            "Lowe-Andersen at Gamma dt = {:.3}: its temperature error grows with Gamma dt (docs/results/la-stability.md)",
            scene.thermostat.rate * dt
        ));
    }
    causes.push(dt_against_a(dt, a, scene.thermostat.k, scene.run.lambda));
    if dev > 0.0 && driven(scene) {
        causes.push(
            "a driven flow's viscous heating (a smaller force or wall speed heats less)".into(),
        );
    }
    Some(format!(
        "warning: <kBT> = {:.4} +- {:.4} departs from kT = {kt} by {:+.1} % (more than {} %{}); likely cause: {}",
        t.mean,
        t.stderr,
        100.0 * dev,
        100.0 * RELATIVE,
        if (t.mean - kt).abs() > SIGMAS * t.stderr {
            format!(" and {SIGMAS} standard errors")
        } else {
            String::new()
        },
        causes.join("; or ")
    ))
}

/// Time for the heat a uniform random start releases to relax to within 2 % of kT at
/// n = 3, gamma = 4.5: measured 5.4, 9.0 and 11.7 time units at a = 100, 400 and 1000
/// (the temperature first peaks near 0.06 a kT), about 2.5 ln(a / 10).
pub fn start_relaxation(a: f64) -> f64 {
    (2.5 * (a / 10.0).ln()).max(0.0)
}

/// When run.equilibrate is shorter than the random start's relaxation, for a >= 100 (where
/// it was measured, and the start heats the fluid to 7 kT and more): what that does.
pub fn start_note(scene: &Scene) -> Option<String> {
    let a = largest_a(scene);
    let (relax, settle) = (
        start_relaxation(a),
        scene.run.equilibrate as f64 * scene.run.dt,
    );
    (a >= 100.0 && settle < relax).then(|| {
        format!(
            "the random start's heat: at a = {a} it takes about {relax:.1} time units to relax to within 2 % of kT, and run.equilibrate = {} steps is {settle} time units (lengthen it)",
            scene.run.equilibrate
        )
    })
}

/// dt against the conservative force, with the map's row for the nearest k and lambda and
/// the smallest mapped a at or above the scene's (a conservative choice), or the largest a.
fn dt_against_a(dt: f64, a: f64, k: f64, lambda: f64) -> String {
    let nearest = |x: f64, grid: [f64; 2]| {
        if (x - grid[0]).abs() <= (x - grid[1]).abs() {
            grid[0]
        } else {
            grid[1]
        }
    };
    let (k_row, l_row) = (nearest(k, [1.0, 0.25]), nearest(lambda, [0.65, 0.5]));
    let rows: Vec<_> = SAFE_DT
        .iter()
        .filter(|r| r.1 == k_row && r.2 == l_row)
        .collect();
    let row = rows
        .iter()
        .find(|r| r.0 >= a)
        .unwrap_or(&rows[rows.len() - 1]);
    let one = if row.3 > 0.0 {
        format!("within 1 % up to dt = {} and ", row.3)
    } else {
        "within 1 % at no mapped dt (the smallest is 0.005) and ".into()
    };
    let beyond = if a > row.0 {
        " (beyond the map: smaller still)"
    } else {
        ""
    };
    // Below the map's 1 % dt the step is not what biases the temperature: say so.
    let (verdict, tail) = if row.3 > 0.0 && dt <= row.3 {
        ("is not long", ", so dt alone does not explain it")
    } else {
        ("is long", "")
    };
    format!(
        "dt = {dt} {verdict} for a = {a} (k = {k}, lambda = {lambda}): the stability map keeps <kBT> {one}within 3 % up to dt = {} for a = {}, k = {k_row}, lambda = {l_row}{beyond} (docs/results/stability.md){tail}",
        row.4, row.0
    )
}

/// The largest conservative coefficient: a_ij = sqrt(a_i a_j) is at most it.
fn largest_a(scene: &Scene) -> f64 {
    scene.species.iter().map(|s| s.a).fold(0.0, f64::max)
}

/// Whether the scene drives a flow: a body force, reverse-Poiseuille forcing or a moving wall.
fn driven(scene: &Scene) -> bool {
    let force = scene.species.iter().any(|s| s.body_force != [0.0; 3]);
    let walls = scene
        .walls
        .as_ref()
        .is_some_and(|w| w.lower_velocity != [0.0; 3] || w.upper_velocity != [0.0; 3]);
    force || walls || !matches!(scene.forcing, Forcing::None)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(extra: &str) -> Scene {
        scene_set(extra, &[])
    }

    /// The test scene with `extra` appended and `--set` overrides.
    fn scene_set(extra: &str, sets: &[&str]) -> Scene {
        let text = format!(
            "[box]\nlength = [6, 6, 6]\n[fluid]\ndensity = 3.0\n[run]\ndt = 0.01\nsteps = 10\nequilibrate = 2000\n{extra}"
        );
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        crate::config::parse("s.toml", &text, &sets).unwrap()
    }

    fn t(mean: f64, stderr: f64) -> Estimate {
        Estimate {
            mean,
            stderr,
            n_eff: 100.0,
        }
    }

    #[test]
    fn only_a_departure_beyond_2_percent_and_3_errors_is_warned() {
        let s = scene("");
        assert!(temperature_warning(&s, &t(1.019, 0.001)).is_none());
        assert!(temperature_warning(&s, &t(1.05, 0.02)).is_none());
        assert!(temperature_warning(&s, &t(1.05, f64::NAN)).is_none());
        let w = temperature_warning(&s, &t(0.97, 0.002)).unwrap();
        // dt = 0.01 is below the map's 1 % dt for a = 25: not blamed.
        assert!(
            w.contains("by -3.0 %")
                && w.contains("is not long for a = 25")
                && w.contains("dt alone does not explain it"),
            "{w}"
        );
        let long = scene_set("", &["run.dt=0.08", "run.equilibrate=200"]);
        let w = temperature_warning(&long, &t(1.05, 0.002)).unwrap();
        assert!(
            w.contains("dt = 0.08 is long for a = 25") && !w.contains("does not explain"),
            "{w}"
        );
        let unsettled = scene_set("", &["run.equilibrate=0"]);
        let w = temperature_warning(&unsettled, &t(1.05, 0.002)).unwrap();
        assert!(
            w.contains("likely cause: a short run.equilibrate after a random start (0 steps"),
            "{w}"
        );
        // a = 25, k = 1, lambda = 0.65: the map's row.
        assert!(
            w.contains("within 1 % up to dt = 0.06 and within 3 % up to dt = 0.07"),
            "{w}"
        );
        let nve = scene("[thermostat]\nkind = \"none\"\n");
        assert!(temperature_warning(&nve, &t(0.9, 0.001)).is_none());
    }

    #[test]
    fn the_causes_follow_the_scene() {
        let la = scene("[thermostat]\nkind = \"lowe-andersen\"\nrate = 50.0\n");
        let w = temperature_warning(&la, &t(0.95, 0.001)).unwrap();
        assert!(w.contains("Lowe-Andersen at Gamma dt = 0.500"), "{w}");
        let hot = scene("[forcing]\nkind = \"reverse-poiseuille\"\ng = 0.1\n");
        let w = temperature_warning(&hot, &t(1.05, 0.001)).unwrap();
        assert!(w.contains("a driven flow's viscous heating"), "{w}");
        let w = temperature_warning(&hot, &t(0.95, 0.001)).unwrap();
        assert!(!w.contains("heating"), "{w}");
        // a = 700 takes the a = 1000 row; a = 5000 the same, beyond the map.
        let stiff = scene("[[species]]\nname = \"s\"\na = 700.0\n");
        let w = temperature_warning(&stiff, &t(0.95, 0.001)).unwrap();
        assert!(
            w.contains("for a = 1000, k = 1, lambda = 0.65 (docs"),
            "{w}"
        );
        let short = crate::config::parse(
            "s.toml",
            "[box]\nlength = [6, 6, 6]\n[fluid]\ndensity = 3.0\na = 1000.0\n[run]\ndt = 0.01\nsteps = 10\nequilibrate = 100\n",
            &[],
        )
        .unwrap();
        let w = temperature_warning(&short, &t(1.5, 0.01)).unwrap();
        assert!(
            w.contains("likely cause: the random start's heat: at a = 1000"),
            "{w}"
        );
        assert!((start_relaxation(1000.0) - 11.5).abs() < 0.1);
    }
}
