//! Finish: the final state, the headline numbers with their errors and wall time, the
//! curves and the run's facts into the file; the target-error verdict and the results on
//! rank 0's terminal.

use super::report::{print_history, print_results, print_sections};
use super::schedule::{Schedule, Stop};
use super::setup::Sim;
use super::{observers, state, Summary};
use crate::comm::Transport;
use crate::error::Failure;
use crate::observe::Observer;
use crate::output::RunOutput;
use crate::stats::Estimate;
use crate::timing::{self, Section};

pub fn finish(
    t: &dyn Transport,
    quiet: bool,
    mut sim: Sim,
    mut schedule: Schedule,
    stopped: Stop,
    startup: f64,
) -> Result<Summary, Failure> {
    sim.engine.timers.lap(Section::Other);
    let loop_seconds = schedule.progress.elapsed();
    let finishing = std::time::Instant::now();
    let mut per_rank = Vec::new();
    t.gather_f64(&sim.engine.timers.totals(), &mut per_rank);
    let sections = timing::spread(&per_rank);
    let steps_done = sim.engine.step - sim.start_step;
    let rate = steps_done as f64 * sim.n_particles() as f64 / loop_seconds.max(1e-9);
    let wall = schedule.wall(&sim);
    // Free particles that ended a step beyond a wall: an integer sum, 0 when all is well.
    let escapes = sim.engine.walls.as_ref().map(|w| {
        let mut n = [w.escapes as i64];
        t.sum_i64(&mut n);
        n[0]
    });
    schedule.progress.tick(
        sim.engine.step,
        &|| super::report::headline_text(&sim.observer),
        true,
    );
    state::write_snapshot(t, &mut sim).map_err(Failure::Io)?;
    let heads = sim.observer.headlines();
    let warning = heads
        .iter()
        .find(|(name, _)| *name == "temperature")
        .and_then(|(_, t)| super::advice::temperature_warning(&sim.scene, t));
    if let Some(out) = &sim.out {
        if let Some(w) = &warning {
            let f = &out.file;
            f.set_attr_str("/parameters", "temperature_warning", w)
                .map_err(Failure::Io)?;
        }
        let facts = RunFacts {
            wall,
            rate,
            escapes,
            stopped,
            startup,
        };
        write_results(out, &sim, &heads, &sections, &facts).map_err(Failure::Io)?;
    }
    // Printed even with --quiet: a biased run should not pass unseen.
    if let (Some(w), true) = (&warning, t.rank() == 0) {
        eprintln!("{w}");
    }
    if let (Some(rel), true) = (sim.target, t.rank() == 0) {
        println!("{}", target_line(&sim, rel, stopped));
    }
    if t.rank() == 0 && !quiet {
        print_results(
            &sim.scene,
            &sim.observer,
            &heads,
            wall,
            sim.n_free,
            sim.engine.step,
        );
        if let Some(n) = escapes {
            println!("  wall escapes: {n} particles ended a step beyond a wall (must be 0)");
        }
        let time = sim.engine.step as f64 * sim.engine.dt;
        schedule.history.push((wall, time, heads.clone()));
        print_history(&schedule.history, |n| {
            super::observers::is_body_detail(&sim.observer, n)
        });
        println!(
            "performance: {steps_done} steps in {loop_seconds:.2} s on {} rank(s): {rate:.3e} particle-steps/s, {} {}",
            t.size(),
            sim.engine.rebuilds,
            if sim.engine.lowe_andersen().is_some() {
                "Lowe-Andersen list builds"
            } else {
                "neighbour-list builds"
            }
        );
        print_sections(&sections, t.size());
        if let Some(b) = &sim.engine.balance {
            println!(
                "slab balance: {} moves, columns per rank at the end {}",
                b.moves,
                sim.engine.dec.columns_text()
            );
        }
        let finished = finishing.elapsed().as_secs_f64();
        println!(
            "start-up {startup:.2} s (scene, initial state, output set-up, first forces), finish {finished:.2} s (final snapshot, results): {:.1} % and {:.1} % of the loop",
            100.0 * startup / loop_seconds.max(1e-9),
            100.0 * finished / loop_seconds.max(1e-9)
        );
    }
    Ok(Summary {
        headlines: heads,
        wall_seconds: wall,
        interrupted: stopped == Stop::Signal,
    })
}

/// What the finish knows beyond the observers.
struct RunFacts {
    wall: f64,
    rate: f64,
    escapes: Option<i64>,
    stopped: Stop,
    startup: f64,
}

/// The headline numbers, the curves and the run's facts into the file.
fn write_results(
    out: &RunOutput,
    sim: &Sim,
    heads: &[(String, Estimate)],
    sections: &[[f64; 3]; timing::SECTIONS],
    facts: &RunFacts,
) -> Result<(), String> {
    let (wall, rate, stopped) = (facts.wall, facts.rate, facts.stopped);
    let unconverged = sim.observer.unconverged();
    for (name, e) in heads {
        out.result(name, e, wall, !unconverged.contains(name))?;
    }
    if let Some(n) = facts.escapes {
        let e = Estimate {
            mean: n as f64,
            stderr: 0.0,
            n_eff: 1.0,
        };
        out.result("wall_escapes", &e, wall, true)?;
    }
    state::record_history(sim, wall)?;
    write_curves(out, &sim.observer)?;
    let f = &out.file;
    f.set_attr_i64("/parameters", "final_step", sim.engine.step as i64)?;
    f.set_attr_f64("/parameters", "particle_steps_per_second", rate)?;
    f.set_attr_f64("/parameters", "seconds_startup", facts.startup)?;
    for (name, s) in timing::NAMES.iter().zip(sections) {
        for (stat, v) in ["min", "mean", "max"].iter().zip(s) {
            f.set_attr_f64("/parameters", &format!("seconds_{name}_{stat}"), *v)?;
        }
    }
    let status = match stopped {
        Stop::Signal => "interrupted",
        _ => "completed",
    };
    f.set_attr_str("/parameters", "status", status)?;
    out.flush()?;
    if let Some(rel) = sim.target {
        f.set_attr_f64("/parameters", "target_error", rel)?;
        f.set_attr_str("/parameters", "stopped_by", stopped.name())?;
    }
    Ok(())
}

/// Whether `--target-error` was reached, by which numbers, and the worst of them.
fn target_line(sim: &Sim, rel: f64, stopped: Stop) -> String {
    let (_, worst) = observers::target_state(&sim.observer, rel);
    let names: Vec<String> = observers::targeted(&sim.observer)
        .into_iter()
        .map(|h| h.0)
        .collect();
    let worst = worst.map_or("no samples".into(), |(n, r)| {
        format!("worst {n} at {r:.2e}")
    });
    let step = sim.engine.step;
    match stopped {
        Stop::Target => format!(
            "target error {rel:e} reached at step {step} by every targeted number ({}; {worst})",
            names.join(", ")
        ),
        Stop::Signal | Stop::Steps => {
            let why = if stopped == Stop::Signal {
                format!("interrupted at step {step}")
            } else {
                format!("run.steps = {} ran out first", sim.scene.run.steps)
            };
            format!(
                "target error {rel:e} not reached: {why} ({worst}; targeted: {})",
                names.join(", ")
            )
        }
    }
}

fn write_curves(out: &RunOutput, ob: &Observer) -> Result<(), String> {
    let f = &out.file;
    if let (Some([z, rho, vx, vy, vz]), Some((axis, _))) = (ob.profile(), ob.spec.profile) {
        let n = z.len();
        f.write_f64("/profile/position", &z, &[n])?;
        f.write_f64("/profile/density", &rho, &[n])?;
        let v: Vec<f64> = (0..n).flat_map(|i| [vx[i], vy[i], vz[i]]).collect();
        f.write_f64("/profile/velocity", &v, &[n, 3])?;
        f.set_attr_i64("/profile", "axis", axis as i64)?;
        f.set_attr_i64("/profile", "samples", ob.profile_samples as i64)?;
        if let Some(e) = ob.profile_errors() {
            f.write_f64("/profile/density_err", &e.density_err, &[n])?;
            let v: Vec<f64> = e.velocity_err.iter().flatten().copied().collect();
            f.write_f64("/profile/velocity_err", &v, &[n, 3])?;
            f.write_f64("/profile/temperature", &e.temperature, &[n])?;
            f.write_f64("/profile/temperature_err", &e.temperature_err, &[n])?;
            f.set_attr_f64("/profile", "max_density_deviation", max_deviation(&rho))?;
            f.set_attr_f64(
                "/profile",
                "temperature_spread",
                max_deviation(&e.temperature),
            )?;
        }
        if let Some(res) = ob.poiseuille_residual() {
            f.set_attr_f64("/profile", "poiseuille_amplitude", ob.amplitude.mean())?;
            f.set_attr_f64("/profile", "poiseuille_rms_residual_over_umax", res)?;
        }
    }
    if let Some(r) = &ob.rdf {
        let (rr, g) = r.result();
        f.write_f64("/rdf/r", &rr, &[rr.len()])?;
        f.write_f64("/rdf/g", &g, &[g.len()])?;
        f.set_attr_i64("/rdf", "samples", r.samples as i64)?;
    }
    if let Some(m) = &ob.msd {
        let (tt, msd) = m.curve();
        f.write_f64("/msd/time", &tt, &[tt.len()])?;
        f.write_f64("/msd/msd", &msd, &[msd.len()])?;
        let (a, b) = m.fit_window();
        f.set_attr_f64("/msd", "fit_from", a)?;
        f.set_attr_f64("/msd", "fit_to", b)?;
        f.set_attr_i64("/msd", "windows", m.n_curves as i64)?;
    }
    Ok(())
}

/// max over bins of |x_b / mean - 1|, the mean over the bins with a finite value (NaN when
/// none has one, or their mean is 0: a run that sampled nothing).
fn max_deviation(x: &[f64]) -> f64 {
    let finite: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
    let mean = finite.iter().sum::<f64>() / finite.len() as f64;
    if finite.is_empty() || mean == 0.0 {
        return f64::NAN;
    }
    finite
        .iter()
        .map(|v| (v / mean - 1.0).abs())
        .fold(0.0, f64::max)
}
